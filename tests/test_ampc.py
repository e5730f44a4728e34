"""The adaptive MPC: its QP against another solver, the LQR and Kalman limits, the exact
discretization, the closed loop on the stock case and on 1-8 units, fallbacks, the objective
treatments and the unconstrained linear equivalent."""

import json

import control
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from tests.cli_run import run as run_in_process
from vsps_toolbox.cases import ieee24, ieee24_grid
from vsps_toolbox.controllers import AMPC, AMPCSettings, Controller
from vsps_toolbox.controllers.ampc import KalmanFilter
from vsps_toolbox.errors import ParameterError
from vsps_toolbox.linear import closed_loop, linearize, modes
from vsps_toolbox.models import build_plant
from vsps_toolbox.simulation import LoadStep, Noise, Scenario, SimulationResult, simulate
from vsps_toolbox.simulation.metrics import controller_summary, frequency_metrics

clarabel = pytest.importorskip("clarabel")


@pytest.fixture(scope="module")
def stock_runs():
    """The paper's case, 20 s, under the AMPC (defaults) and under VIC (defaults)."""
    out = {}
    for controller in ("ampc", "vic"):
        case = ieee24("vsps", controller)
        out[controller] = (case, simulate(case.plant, case.controllers, case.scenario, 20.0,
                                          progress=False))
    return out


def _clarabel(qp):
    """Solve PIQP's form with Clarabel: equalities in a zero cone, the finite sides of the
    two-sided rows and bounds in a nonnegative cone."""
    n = qp["P"].shape[0]
    rows, rhs = [qp["A"]], [qp["b"]]
    G, eye = qp["G"].tocsr(), sp.eye(n, format="csr")
    for M, lo, hi in ((G, qp["h_l"], qp["h_u"]), (eye, qp["x_l"], qp["x_u"])):
        up, dn = np.isfinite(hi), np.isfinite(lo)
        rows += [M[up], -M[dn]]
        rhs += [hi[up], -lo[dn]]
    A = sp.vstack(rows).tocsc()
    b = np.concatenate(rhs)
    cones = [clarabel.ZeroConeT(qp["A"].shape[0]),
             clarabel.NonnegativeConeT(A.shape[0] - qp["A"].shape[0])]
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-10
    sol = clarabel.DefaultSolver(sp.triu(qp["P"]).tocsc(), qp["c"], A, b, cones, st).solve()
    assert str(sol.status) == "Solved"
    return np.array(sol.x)


def test_the_qp_re_solved_by_clarabel_gives_the_same_objective_and_moves(stock_runs):
    case, _ = stock_runs["ampc"]
    ampc = AMPC(case.plant)  # a fresh controller, stopped in the transient (limits active)
    res = simulate(case.plant, [ampc], case.scenario, 1.5, progress=False)
    d = res.diagnostics_frame("ampc")
    assert "gate_rate" in d["active"].iloc[-1]  # the gate at its rate limit: a real QP
    qp = ampc.last_qp
    assert set(qp) == {"P", "c", "A", "b", "G", "h_l", "h_u", "x_l", "x_u", "x", "const"}
    P = qp["P"]
    assert abs(P - P.T).max() == 0.0  # full symmetric
    x = _clarabel(qp)
    z = qp["x"]

    def obj(v):
        return 0.5 * v @ (P @ v) + qp["c"] @ v

    assert obj(x) == pytest.approx(obj(z), rel=1e-7, abs=1e-9)
    assert obj(z) + qp["const"] == pytest.approx(d["objective"].iloc[-1], rel=1e-12)
    L = ampc.layout
    np.testing.assert_allclose(L.u(x)[0], L.u(z)[0], atol=2e-6)  # the applied move
    np.testing.assert_allclose(L.u(x), L.u(z), atol=1e-4)  # and the plan
    # PIQP's solution is feasible for the data handed over
    np.testing.assert_allclose(qp["A"] @ z, qp["b"], atol=1e-7)
    gz = qp["G"] @ z
    assert np.all(gz <= qp["h_u"] + 1e-7) and np.all(gz >= qp["h_l"] - 1e-7)
    assert np.all(z <= qp["x_u"] + 1e-7) and np.all(z >= qp["x_l"] - 1e-7)


def test_the_pattern_is_fixed_at_set_up():
    case = ieee24("vsps", "ampc", settings=AMPCSettings(N=15, Nc=5))
    ampc = case.controllers[0]
    seen = []
    solve = ampc._solve_qp

    def spy(qp):
        seen.append({k: (qp[k].indices.copy(), qp[k].indptr.copy()) for k in ("P", "A", "G")})
        return solve(qp)

    ampc._solve_qp = spy
    simulate(case.plant, case.controllers, case.scenario, 1.0, progress=False)
    for s in seen[1:]:
        for k in ("P", "A", "G"):
            np.testing.assert_array_equal(s[k][0], seen[0][k][0])
            np.testing.assert_array_equal(s[k][1], seen[0][k][1])


def test_unconstrained_long_horizon_first_move_is_the_lqr_law(stock):
    """No active constraint, a long horizon, the quadratic objective: the first move equals
    dlqr's on the same discrete model (state augmented with the last command, input the move)
    and weights. One unit: with two, moving power from one unit to the other leaves the cost
    unchanged (a neutral direction the finite and the infinite horizon resolve differently).
    Measured: 4e-5 and 5e-4 relative, from the QP's linearization at the perturbed estimate
    (it scales with the perturbation)."""
    s = AMPCSettings(N=300, Nc=300, objective="literal", no_reverse=False, plan_weight=0.0,
                     prediction="lti", p_pcc=1e4, p_i=10.0, r_p=1.0, r_g=1.0, p_share=2.0)
    plant = build_plant(ieee24_grid(), [stock], [200.0], "vsps")
    ampc = AMPC(plant, s)
    mp = ampc.model_plant
    m = mp.model
    dx = np.zeros(len(m.states))
    dx[m.index("state", "omega_pcc")] = -2e-4  # a small initial deviation: nothing binds
    dx[m.index("state", "omega_r[1]")] = 1e-4
    u0 = mp.u0[ampc._iu_ctrl]
    out = ampc.plan_for(mp.x0 + dx, 0.0, u0)
    assert out["status"] == "solved"
    assert out["diagnostics"]["n_active"] == 0
    du = out["u0"] - u0
    # the same problem as an LQR
    st = ampc.predictor.at(mp.x0, mp.u0)
    Ad, Bd = st.Ad[0], st.Bd[0][:, ampc._iu_ctrl]
    nx, nu = Ad.shape[0], Bd.shape[1]
    Aa = np.block([[Ad, Bd], [np.zeros((nu, nx)), np.eye(nu)]])
    Ba = np.vstack([Bd, np.eye(nu)])
    C = st.C[0]
    rows = [m.index("output", "omega_pcc"), m.index("output", "omega_r[1]")]
    Q = np.zeros((nx + nu, nx + nu))
    Q[:nx, :nx] = C[rows].T @ np.diag([s.p_pcc, s.p_i]) @ C[rows]
    Q[nx, nx] = s.p_share  # the power command from its share: a cost on the command state
    K, _, _ = control.dlqr(Aa, Ba, Q, np.diag([s.r_p, s.r_g]))
    du_lqr = -K @ np.concatenate([dx, np.zeros(nu)])
    np.testing.assert_allclose(du, du_lqr, rtol=2e-3)
    assert abs(du[0]) > 1e-3  # a real move, not two zeros


def test_the_kalman_filters_steady_gain_equals_dlqe():
    """At the steady state (a fixed model), the AMPC's own time-varying filter converges to the
    stationary filter of control.dlqe (predictor gain A_a K, prior covariance P)."""
    case = ieee24("vsps", "ampc", settings=AMPCSettings(N=10, Nc=3))
    ampc = case.controllers[0]
    simulate(case.plant, case.controllers, Scenario("none"), 40.0, progress=False)
    mp, m = ampc.model_plant, ampc.model_plant.model
    st = ampc.predictor.at(mp.x0, mp.u0)
    nx = len(m.states)
    Aa = np.eye(nx + 1)
    Aa[:nx, :nx] = st.Ad[0]
    Aa[:nx, nx] = st.Bd[0][:, ampc._iu_load]
    C = np.hstack([st.C[0][ampc._iy_meas], np.zeros((len(ampc._iy_meas), 1))])
    L, P, _ = control.dlqe(Aa, np.eye(nx + 1), C, ampc.process_cov, ampc.measurement_cov)
    # the filter's recursion on the fixed model converges to it ...
    kf = KalmanFilter(np.zeros(nx + 1), np.eye(nx + 1) * 1e-6, ampc.process_cov,
                      ampc.measurement_cov)
    for _ in range(5000):
        kf.correct(np.zeros(len(C)), np.zeros(len(C)), C)
        kf.predict(np.zeros(nx + 1), Aa)
    # (entries below 1e-7 of the largest are at the Riccati solvers' rounding level: the
    # covariances span ten decades)
    tol_L, tol_P = 1e-7 * np.abs(L).max(), 1e-7 * np.abs(P).max()
    np.testing.assert_allclose(Aa @ kf.gain, L, rtol=1e-5, atol=tol_L)
    np.testing.assert_allclose(kf.P, P, rtol=1e-5, atol=tol_P)
    # ... and so does the AMPC's own filter in the loop (400 samples, the model moving with
    # the estimate)
    np.testing.assert_allclose(Aa @ ampc.estimator.gain, L, rtol=2e-3, atol=10 * tol_L)
    K, P2 = ampc.estimator.stationary(Aa, C, ampc.process_cov, ampc.measurement_cov)
    np.testing.assert_allclose(P2, P, rtol=1e-6, atol=tol_P)
    np.testing.assert_allclose(Aa @ K, L, rtol=1e-6, atol=tol_L)


def test_the_discretization_is_exact():
    """ZOH by one expm of the augmented matrix: A_d, B_d equal control.c2d; the affine term at
    a point off equilibrium equals integrating the linearized ODE over the sample."""
    case = ieee24("vsps", "ampc")
    ampc = case.controllers[0]
    plant = case.plant
    T = ampc.sample_time
    st = ampc.predictor.at(plant.x0, plant.u0)
    d = control.c2d(linearize(plant), T, "zoh")
    np.testing.assert_allclose(st.Ad[0], d.A, rtol=1e-9, atol=1e-12)
    cols = ampc.predictor.columns  # the commands and the disturbance (the others are held)
    assert sorted(cols) == sorted([*ampc._iu_ctrl, ampc._iu_load])
    np.testing.assert_allclose(st.Bd[0][:, cols], d.B[:, cols], rtol=1e-9, atol=1e-12)
    x = plant.x0.copy()
    x[plant.model.index("state", "omega_pcc")] -= 0.01
    x[plant.model.index("state", "q[1]")] += 0.02
    u = plant.u0.copy()
    u[plant.model.index("input", "P_load")] = 1.5
    f, _, A, B, _, _ = plant.model.linearization(x, u)
    st = ampc.predictor.at(x, u)
    sol = solve_ivp(lambda t, e: A @ e + f, (0.0, T), np.zeros(len(x)), method="Radau",
                    rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(st.g[0], sol.y[:, -1], rtol=1e-6, atol=1e-11)


def test_the_stock_case_keeps_every_limit_and_beats_vic(stock_runs):
    case, res = stock_runs["ampc"]
    _, vic = stock_runs["vic"]
    for i, u in enumerate(case.plant.units, start=1):
        d = u.dfim
        assert res[f"I_r[{i}]"].max() <= d.i_r_max
        assert res[f"I_s[{i}]"].max() <= d.i_s_max
        assert res[f"U_r[{i}]"].max() <= d.u_r_max
        assert d.speed_min <= res[f"omega_r[{i}]"].min() and res[f"omega_r[{i}]"].max() <= \
            d.speed_max
        assert u.servo.g_min <= res[f"G[{i}]"].min() and res[f"G[{i}]"].max() <= u.servo.g_max
        assert np.abs(res[f"G_rate[{i}]"]).max() <= u.servo.rate_max * (1 + 1e-6)
        c = u.converter
        assert c.p_min <= res[f"P_ref[{i}]"].min() and res[f"P_ref[{i}]"].max() <= c.p_max
    ampc = frequency_metrics(res)["max_deviation_hz"]
    assert ampc < frequency_metrics(vic)["max_deviation_hz"]
    d = res.diagnostics_frame("ampc")
    assert (d["status"] == "solved").all() and (d["fallback"] == "none").all()
    assert d["slack_max"].max() < 1e-6
    # the KF finds the 300 MW (3 pu on 100 MVA) imbalance within two samples
    assert d["d_hat"].iloc[2:].to_numpy() == pytest.approx(3.0, rel=0.01)
    # eq. (1): the target is the droop sharing of the grid's groups, the units and the load
    grid = case.plant.grid
    share = grid.droop_sum + sum(u.unit.rated_power_mw / 100.0 / AMPCSettings().droop
                                 for u in case.plant.units) + grid.d_sys
    np.testing.assert_allclose(d["domega_target"], -d["d_hat"] / share, rtol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 4, 8])
def test_one_to_eight_units(stock, n):
    plant = build_plant(ieee24_grid(), [stock] * n, [200.0] * n, "vsps")
    ampc = AMPC(plant, AMPCSettings(N=15, Nc=5))
    assert ampc.outputs == tuple(o for i in range(1, n + 1) for o in (f"P_ref[{i}]",
                                                                      f"G_ref[{i}]"))
    res = simulate(plant, [ampc], Scenario("step", (LoadStep(0.0, 50.0 * n),)), 1.0,
                   progress=False)
    d = res.diagnostics_frame("ampc")
    assert len(d) == 11 and (d["status"] == "solved").all()
    for i in range(1, n + 1):  # every unit answers the step with more power
        assert res[f"P_e[{i}]"][-1] > res[f"P_e[{i}]"][0] + 0.01


def test_injected_solver_failures_fall_back_and_the_run_completes():
    case = ieee24("vsps", "ampc", settings=AMPCSettings(max_failures=2))
    ampc = case.controllers[0]
    solve = ampc._solve_qp
    calls = {"n": 0}

    def failing(qp):
        calls["n"] += 1
        z, status, it = solve(qp)
        if 5 <= calls["n"] < 12:  # steps 4..10 (t = 0.4..1.0 s) fail: status, then NaN
            return (z, "injected failure", it) if calls["n"] < 9 else (z * np.nan, status, it)
        return z, status, it

    ampc._solve_qp = failing
    res = simulate(case.plant, case.controllers, case.scenario, 3.0, progress=False)
    d = res.diagnostics_frame("ampc")
    fb = d["fallback"].to_numpy()
    assert list(fb[4:11]) == ["shifted_plan", "shifted_plan", "droop", "droop", "droop",
                              "droop", "droop"]
    assert d["status"].iloc[4] == "injected failure"
    assert d["status"].iloc[9] == "non-finite solution"
    assert (fb[11:] == "none").all() and (fb[:4] == "none").all()
    # the shifted plan applies the failed step's move of the last plan
    assert np.all(np.isfinite(res["P_ref[1]"])) and res.t[-1] == pytest.approx(3.0)
    assert controller_summary(res)["ampc"]["fallbacks"] == 7


def test_a_time_budget_counts_as_failure_and_the_droop_law_is_safe():
    case = ieee24("vsps", "ampc", settings=AMPCSettings(time_budget=1e-9))
    res = simulate(case.plant, case.controllers, case.scenario, 8.0, progress=False)
    d = res.diagnostics_frame("ampc")
    assert d["status"].iloc[1].startswith("time budget exceeded")
    assert (d["fallback"].iloc[1:] == "droop").all()
    # the droop law on the speed governors holds the units inside their speed range and
    # still answers the step
    for i in (1, 2):
        assert res[f"omega_r[{i}]"].min() >= case.plant.units[0].dfim.speed_min - 1e-3
        assert res[f"P_e[{i}]"].max() > res[f"P_e[{i}]"][0] + 0.01


#: The tracking formulation of eq. (2) (the defaults before the peak objective, issue 19).
EQ2 = dict(objective="one_sided", no_reverse=True, plan_weight=300.0, N=40, Nc=10,
           blocking="hold", p_pcc=1e5, p_i=0.1, overshoot_weight=0.01, slack_linear=1e4,
           slack_quadratic=1e4)


def test_literal_eq2_cuts_power_first_the_one_sided_form_does_not():
    """Eq. (2) as printed (both-sided tracking, no no-reverse bound, no proximal term, the
    paper's LTI prediction) lowers the power command below the dispatch right after the load
    step (it banks rotor energy for the frequency's later fall) and chatters; the one-sided
    form with the no-reverse bound (the settings EQ2; the default objective is the peak's)
    never lowers it below the dispatch during the under-frequency and does not chatter."""
    literal = AMPCSettings(objective="literal", no_reverse=False, plan_weight=0.0,
                           prediction="lti")
    out = {}
    for name, s in (("literal", literal), ("default", AMPCSettings(**EQ2))):
        case = ieee24("vsps", "ampc", settings=s)
        res = simulate(case.plant, case.controllers, case.scenario, 6.0, progress=False)
        p = res["P_ref[1]"]
        p_set = case.plant.u0[case.plant.model.index("input", "P_ref[1]")]  # the dispatch
        out[name] = (p_set, p[res.t <= 1.0].min(), np.abs(np.diff(p[res.t >= 2.0])).mean())
    p_set, low, chatter = out["literal"]
    assert low < p_set - 0.1
    p_set, low, chatter_d = out["default"]
    # the no-reverse bound is a QP row: PIQP keeps it to its primal tolerance (eps_abs 1e-8
    # on the scaled problem); 10 eps_abs leaves room for the scaling (seen: 9.6e-9 below)
    assert low >= p_set - 10 * AMPCSettings().eps_abs
    assert chatter_d < 0.2 * chatter


@pytest.mark.slow
def test_ltv_prediction_improves_on_lti(stock_runs):
    _, ltv = stock_runs["ampc"]  # the default is "ltv"
    case = ieee24("vsps", "ampc", settings=AMPCSettings(prediction="lti"))
    lti = simulate(case.plant, case.controllers, case.scenario, 20.0, progress=False)
    a, b = (frequency_metrics(r)["max_deviation_hz"] for r in (ltv, lti))
    assert a < b  # measured: 0.753 Hz vs 0.792 Hz


def test_linear_equivalent_is_discrete_and_predicts_a_small_step():
    """The unconstrained controller (quadratic objective, no proximal term, LTI) in closed
    loop with the ZOH-sampled plant: its response to a 3 MW step equals the nonlinear
    simulation with the AMPC at the sample instants."""
    s = AMPCSettings(objective="literal", plan_weight=0.0, prediction="lti")
    case = ieee24("vsps", "ampc", settings=s, load_step_mw=1.0)
    ampc = case.controllers[0]
    K = ampc.linear_equivalent(case.plant)
    assert K.dt == ampc.sample_time
    assert list(K.input_labels) == list(ampc.measurements)
    assert list(K.output_labels) == list(ampc.outputs)
    lin = linearize(case.plant)
    cl = closed_loop(lin, [K], ["P_load"], ["omega_pcc"])
    assert cl.dt == ampc.sample_time
    # asymptotically stable: without p_share one mode stays neutral (moving power from one
    # unit to the other at equal speeds costs nothing in eq. (2), |z| = 1 to 1e-9)
    assert np.abs(np.linalg.eigvals(cl.A)).max() < 0.999
    assert max(m.real for m in modes(cl)) < 0  # continuous equivalents of log z
    s0 = s.replace(p_share=0.0)
    K0 = AMPC(case.plant, s0).linear_equivalent(case.plant)
    z0 = np.sort(np.abs(np.linalg.eigvals(closed_loop(lin, [K0], ["P_load"], ["omega_pcc"]).A)))
    assert abs(z0[-1] - 1.0) < 1e-8 and z0[-2] < 0.999
    res = simulate(case.plant, case.controllers, case.scenario, 6.0, progress=False,
                   record_dt=ampc.sample_time)
    n = len(res.t)
    y = control.forced_response(cl * 0.03, T=np.arange(n) * ampc.sample_time,
                                U=np.ones(n)).outputs.ravel()
    dw = res["omega_pcc"] - 1.0
    assert np.max(np.abs(y - dw)) < 0.05 * np.max(np.abs(dw))


def test_diagnostics_reach_the_table_and_the_saved_files(tmp_path, stock_runs):
    _, res = stock_runs["ampc"]
    df = res.to_pandas()
    for col in ("ampc.t_solve_s", "ampc.status", "ampc.active", "ampc.d_hat", "omega_pcc"):
        assert col in df.columns
    assert df["ampc.t_solve_s"].notna().all()
    back = SimulationResult.load(res.save(tmp_path / "r"))
    assert back.diagnostics["ampc"][5] == pytest.approx(res.diagnostics["ampc"][5]) or \
        back.diagnostics["ampc"][5] == res.diagnostics["ampc"][5]
    for key in ("t_estimate_s", "t_linearize_s", "t_discretize_s", "t_constraints_s",
                "t_build_s", "t_solve_s", "iterations", "objective", "slack_max", "active",
                "fallback", "status"):
        assert key in res.diagnostics["ampc"][5], key


def test_controllers_see_only_their_measurements_and_share_the_noise(stock):
    class Recorder(Controller):
        def __init__(self, name, dt, measurements):
            super().__init__(dt)
            self.name, self.measurements, self.outputs = name, measurements, ()

        def reset(self, y0, u0):
            self.seen = {}

        def step(self, t, y):
            self.seen[round(t, 6)] = dict(y)
            return {}

        def linear_equivalent(self, plant=None, x=None, u=None):
            return control.ss([], [], [], np.zeros((0, len(self.measurements))), 0,
                              inputs=list(self.measurements))

    case = ieee24("vsps")
    a = Recorder("a", 0.02, ("omega_pcc",))
    b = Recorder("b", 0.05, ("omega_pcc", "P_e[1]"))
    simulate(case.plant, [a, b], case.scenario, 1.0, progress=False,
             noise=Noise({"omega_pcc": 1e-3}, seed=4))
    assert all(set(y) == {"omega_pcc"} for y in a.seen.values())
    assert all(set(y) == {"omega_pcc", "P_e[1]"} for y in b.seen.values())
    common = sorted(set(a.seen) & set(b.seen))
    assert len(common) == 11  # every 0.1 s
    for t in common:
        assert a.seen[t]["omega_pcc"] == b.seen[t]["omega_pcc"]
    vals = [a.seen[t]["omega_pcc"] for t in sorted(a.seen)]
    assert np.std(np.diff(vals)) > 5e-4  # and it is noise


def test_settings_are_validated():
    with pytest.raises(ParameterError, match="Nc = 50 must not exceed N = 40"):
        AMPCSettings(N=40, Nc=50)
    with pytest.raises(ParameterError, match=r"Nc = 70 must not exceed N = 60 \(horizon_s = 6 s"):
        AMPCSettings(Nc=70)
    with pytest.raises(ParameterError, match=r"objective = 'quadratic': expected one of "
                                              r"'one_sided', 'literal', 'peak'"):
        AMPCSettings(objective="quadratic")
    with pytest.raises(ParameterError, match=r"N = -1 is outside the valid range \[0, 2000\]"):
        AMPCSettings(N=-1)
    with pytest.raises(ParameterError, match=r"horizon_s = 0.0 is outside the valid range \(0, 600\]"):
        AMPCSettings(horizon_s=0.0)
    with pytest.raises(ParameterError, match="unknown setting 'horizon'"):
        AMPCSettings.from_mapping({"horizon": 10})
    with pytest.raises(ParameterError, match="measurement_std"):
        AMPCSettings(measured=("omega_pcc", "q"))
    case = ieee24("vsps")
    with pytest.raises(ParameterError, match="no signal 'speed'"):
        AMPC(case.plant, AMPCSettings(measured=("omega_pcc", "speed"),
                                      measurement_std={"omega_pcc": 1e-5, "speed": 1e-4}))
    with pytest.raises(ParameterError, match="never measured"):
        AMPC(case.plant, AMPCSettings(measured=("omega_pcc", "dP[nuclear]"),
                                      measurement_std={"omega_pcc": 1e-5,
                                                       "dP[nuclear]": 1e-3}))
    with pytest.raises(ParameterError, match="variable-speed units"):
        AMPC(ieee24("fsps").plant)


@pytest.mark.cli
def test_cli_simulate_ampc(tmp_path):
    f = tmp_path / "m.json"
    p = run_in_process("simulate", "ieee24", "--units", "vsps", "--controller", "ampc",
                       "--set", "N=20", "--duration", "3", "--json", str(f), "--quiet")
    assert p.returncode == 0, p.stderr
    doc = json.loads(f.read_text())
    assert doc["controller"] == "ampc" and doc["settings"]["N"] == 20
    d = doc["diagnostics"]["ampc"]
    assert d["steps"] == 31 and d["fallbacks"] == 0
    assert 0 < d["solve_time_median_ms"] <= d["solve_time_p99_ms"]
    assert d["most_active"][0]["constraint"].startswith(("gate_rate", "rotor_speed"))
    assert "solve time median" in p.stdout
    bad = run_in_process("simulate", "ieee24", "--controller", "ampc", "--set", "N=zero")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "--set N=zero" in bad.stderr and "expected an integer in [0, 2000]" in bad.stderr


@pytest.mark.slow
def test_the_detailed_plant_under_the_ampc_keeps_every_limit():
    """The verification plant (dq DFIM with vector control) under the AMPC, whose prediction
    model is the reduced plant of the same grid, units and dispatch: every limit holds (the
    machine's own currents and voltage), the arrest (the first 5 s) within 2 % of the reduced
    plant's, the run's largest deviation within 3 %: with one QP per sample (the default
    settings) the detailed plant's frequency creeps a little past its arrest until the gate's
    hold (10 s after the step) and a little more as it starts."""
    case = ieee24("vsps", "ampc", plant="detailed")
    ampc = case.controllers[0]
    assert ampc.model_plant is not case.plant and ampc.model_plant.level == "reduced"
    res = simulate(case.plant, case.controllers, case.scenario, 20.0, progress=False)
    for i, u in enumerate(case.plant.units, start=1):
        d = u.dfim
        assert res[f"I_r[{i}]"].max() <= d.i_r_max and res[f"I_s[{i}]"].max() <= d.i_s_max
        assert res[f"U_r[{i}]"].max() <= d.u_r_max
        assert res[f"omega_r[{i}]"].min() >= d.speed_min
    red = ieee24("vsps", "ampc")
    ref = simulate(red.plant, red.controllers, red.scenario, 20.0, progress=False)
    def arrest(r):
        t = np.asarray(r.t)
        return float(((1.0 - np.asarray(r["omega_pcc"])) * case.plant.frequency_hz)[t <= 5.0]
                     .max())

    assert arrest(res) == pytest.approx(arrest(ref), rel=0.02)  # measured 0.7254 / 0.7192 Hz
    a, b = (frequency_metrics(r)["max_deviation_hz"] for r in (res, ref))
    assert a == pytest.approx(b, rel=0.03)  # measured 0.7342 Hz at 11.9 s against 0.7192


@pytest.mark.slow
def test_discrete_loop_margins_of_the_ampc(stock):
    """vsps analyze's path for the AMPC: the loop is discrete (the plant sampled by a ZOH),
    and its margins equal python-control's stability_margins of the same loop's response on
    another grid (linear in frequency, up to Nyquist). python-control's margins straight from
    the 50-state discrete system fall back from its polynomial method and report phase
    crossings at frequencies where the response has none."""
    from vsps_toolbox.controllers import analysis_controllers
    from vsps_toolbox.linear import AnalysisPoint, analyze_point, loop_margins, loop_transfer

    r = analyze_point(stock, AnalysisPoint(power=0.8, controller="ampc"), ieee24_grid(),
                      analysis_controllers)
    assert r["ok"] and r["timebase"] == AMPCSettings().sample_time
    assert r["closed_loop_stable"] and {"P_ref[1]", "G_ref[1]"} <= set(r["margins"])
    case = ieee24("vsps", "ampc")
    K = case.controllers[0].linear_equivalent(case.plant)
    L = loop_transfer(linearize(case.plant), [K], "P_ref[1]")
    assert L.dt == K.dt
    m = loop_margins(L)
    w = np.linspace(1e-4, np.pi / L.dt, 40001)
    resp = np.asarray(control.frequency_response(L, w).complex).ravel()
    gm, pm, *_ = control.stability_margins(control.frd(resp, w))
    assert np.isfinite(m.gm_db) and m.gm_db == pytest.approx(20 * np.log10(gm), rel=1e-3)
    assert (m.pm_deg == pm == np.inf) or m.pm_deg == pytest.approx(pm, rel=1e-3)
    assert m.sm == pytest.approx(np.min(np.abs(1 + resp)), rel=1e-3)
    alpha = 1 / np.max(np.abs((1 - resp) / (2 * (1 + resp))))  # balanced disk margin
    assert m.disk == pytest.approx(alpha, rel=1e-2)


def test_the_rows_bound_the_exact_currents_of_the_plan(stock):
    """A unit whose converter lets it exceed its currents (p_max = 1.4 pu), a large imbalance,
    rotors with energy to spare: the plan's exact stator and rotor currents (the derivation's
    limit functions along the predicted P_e, omega_r, omega_pcc) end at the rows' bound,
    the limit less the margin, once the rows are relinearized along the plan (LTV iterations);
    the first plan, linearized at the estimate only, overshoots by the expansions' second-order
    term (measured: 1.088 after one iteration, 0.990 after three)."""
    import dataclasses

    from vsps_toolbox import EquivalentConstraints
    from vsps_toolbox.params.plant import ConverterParameters
    from vsps_toolbox.symbolic import OperatingPoint

    unit = dataclasses.replace(stock, converter=ConverterParameters(p_min=0.1, p_max=1.4))
    plant = build_plant(ieee24_grid(), [unit, unit], [200.0, 200.0], "vsps")
    ampc = AMPC(plant, AMPCSettings(plan_weight=0.0))
    m = ampc.model_plant.model
    x = ampc.model_plant.x0.copy()
    for i in (1, 2):
        x[m.index("state", f"omega_r[{i}]")] = 1.1
    x[m.index("state", "omega_pcc")] = 0.99
    ec = EquivalentConstraints(unit)
    d = unit.dfim

    def peak(out, name, limit):
        X = out["plan"]["x"]
        return max(ec.exact(OperatingPoint(X[k, m.index("state", "P_e[1]")],
                                           X[k, m.index("state", "omega_r[1]")],
                                           X[k, m.index("state", "omega_pcc")]))[name]
                   for k in range(len(X))) / limit

    first = ampc.plan_for(x, 6.0)
    assert "stator_current unit 1" in first["diagnostics"]["active"]
    assert peak(first, "I_s", d.i_s_max) > 1.0
    out = ampc.plan_for(x, 6.0, iterations=4)
    assert out["status"] == "solved"
    margin = ampc.settings.margin
    for name, limit in (("I_s", d.i_s_max), ("I_r", d.i_r_max)):
        assert peak(out, name, limit) == pytest.approx(1.0 - margin, abs=2e-3), name


def _plan_defect(ampc, x, d, plan):
    """The largest one-sample error of a plan's states against the nonlinear model
    integrated (CVODES, tight) from each planned state with the planned commands, pu."""
    import casadi as ca

    m, mp = ampc.model_plant.model, ampc.model_plant
    X, U = plan["x"], plan["u"]
    xs = np.vstack([x[None], X])
    u = np.tile(mp.u0, (len(U), 1))
    u[:, ampc._iu_load] = d
    u[:, ampc._iu_ctrl] = U
    xv, uv = ca.MX.sym("x", len(x)), ca.MX.sym("u", len(mp.u0))
    F = ca.integrator("F", "cvodes", {"x": xv, "p": uv, "ode": m.f(xv, uv, m.p0)}, 0.0,
                      ampc.predictor.T, {"abstol": 1e-12, "reltol": 1e-10})
    end = np.asarray(F.map(len(U))(x0=xs[:-1].T, p=u.T)["xf"]).T
    return float(np.max(np.abs(end - xs[1:])))


def test_sqp_iterations_bring_the_plan_to_the_nonlinear_model():
    """A 300 MW imbalance from the steady state: the first plan, linearized at the steady
    state, is off the nonlinear model by the grid governors' valve saturation and the water
    column (measured 0.065 pu in a governor's valve over one sample); relinearized along its
    own plan (sequential QPs at one instant) the error falls below a quarter of it (measured
    0.0086 pu after three), and a step with ``sqp_iterations`` solves that many QPs."""
    case = ieee24("vsps", "ampc")
    errs = {}
    for it in (1, 3):
        ampc = AMPC(case.plant, AMPCSettings(plan_weight=0.0))
        x = ampc.model_plant.x0.copy()
        out = ampc.plan_for(x, 3.0, iterations=it)
        assert out["status"] == "solved"
        assert out["diagnostics"]["sqp_iterations"] == it
        errs[it] = _plan_defect(ampc, x, 3.0, out["plan"])
    assert errs[1] > 0.01
    assert errs[3] < 0.25 * errs[1]
    for prediction, n in (("ltv", 3), ("lti", 1)):  # the LTI prediction has nothing to iterate
        s = AMPCSettings(sqp_iterations=3, prediction=prediction)
        c = ieee24("vsps", "ampc", settings=s)
        res = simulate(c.plant, c.controllers, c.scenario, 0.25, progress=False)
        assert [r["sqp_iterations"] for r in res.diagnostics["ampc"]] == [n] * 3
    with pytest.raises(ParameterError, match="sqp_iterations"):
        AMPCSettings(sqp_iterations=0)


def test_each_qp_is_linearized_at_the_right_step_of_the_plan():
    """The next sample's QP linearizes its stage k at the last plan's step k + 1 (the plan
    one step on: the real-time iteration); a further QP at the same instant at the plan's step
    k (the shift undone). The misaligned order (the same instant's QP at step k + 1) lowers a
    large imbalance's plan error by accident of a grid governor's valve saturating (measured
    0.0013 pu against 0.0086 after three QPs; on the smooth states both 0.0015): this pins
    the order the sequential QP means."""
    case = ieee24("vsps", "ampc")
    pts = {}
    a = AMPC(case.plant, AMPCSettings(plan_weight=0.0))
    x = a.model_plant.x0.copy()
    a.plan_for(x, 3.0)
    first = {k: a.plan[k].copy() for k in ("x", "u")}
    a.plan_for(x, 3.0)  # as the next sample would
    pts["next"] = a._lin.xbar
    b = AMPC(case.plant, AMPCSettings(plan_weight=0.0))
    b.plan_for(x, 3.0, iterations=2)
    pts["same"] = b._lin.xbar
    N = len(first["x"])
    assert N > 10
    # stage 0 at the estimate, stage k at the plan's step k + 1 (next) or k (same instant)
    np.testing.assert_array_equal(pts["next"][0], x)
    np.testing.assert_array_equal(pts["same"][0], x)
    np.testing.assert_allclose(pts["next"][1:N], first["x"][1:N], rtol=0, atol=1e-12)
    np.testing.assert_allclose(pts["same"][1:N], first["x"][:N - 1], rtol=0, atol=1e-12)
    assert np.abs(first["x"][1:N] - first["x"][:N - 1]).max() > 1e-3  # the two differ


def test_no_reverse_keeps_the_power_command_from_going_against_the_imbalance():
    """Without the proximal term the quadratic objective lowers the power command after the
    load step (banking rotor energy); the no-reverse bound keeps it at or above the dispatch."""
    out = {}
    for no_reverse in (True, False):
        s = AMPCSettings(plan_weight=0.0, prediction="lti", no_reverse=no_reverse)
        case = ieee24("vsps", "ampc", settings=s)
        res = simulate(case.plant, case.controllers, case.scenario, 1.0, progress=False)
        p_set = case.plant.u0[case.plant.model.index("input", "P_ref[1]")]  # the dispatch
        out[no_reverse] = (p_set, res["P_ref[1]"].min())
    # to PIQP's primal tolerance (10 eps_abs: see test_literal_eq2_cuts_power_first_...)
    assert out[True][1] >= out[True][0] - 10 * AMPCSettings().eps_abs
    assert out[False][1] < out[False][0] - 0.1


@pytest.mark.slow
def test_the_proximal_term_stops_the_chatter():
    """Two units on one penstock take turns between mirror-image plans without the proximal
    term: the power commands chatter sample to sample; with it they do not (the tracking
    formulation of eq. (2), where it was found; the peak objective chatters less without it,
    measured 4.5e-4 pu per sample)."""
    out = {}
    w_on = EQ2["plan_weight"]
    for w in (0.0, w_on):
        case = ieee24("vsps", "ampc", settings=AMPCSettings(**{**EQ2, "plan_weight": w}))
        res = simulate(case.plant, case.controllers, case.scenario, 12.0, progress=False)
        p = res["P_ref[1]"][res.t >= 6.0]
        out[w] = np.abs(np.diff(p)).mean()
    assert out[0.0] > 1e-3 and out[w_on] < 0.05 * out[0.0]


def test_one_sided_tracking_is_eq2_below_the_target_and_weighs_less_above():
    """At the load step's first instant the frequency is above its new target: eq. (2)
    literally penalizes that and plans less power at first than the one-sided form; with the
    overshoot weight at 1 the one-sided form is eq. (2) exactly (1/2 p e^2 through t >= -e)."""
    case = ieee24("vsps")
    plans = {}
    for name, kw in (("literal", {"objective": "literal"}),
                     ("one_sided", {"objective": "one_sided"}),
                     ("one_sided_1", {"objective": "one_sided", "overshoot_weight": 1.0})):
        a = AMPC(case.plant, AMPCSettings(**{**EQ2, "no_reverse": False, "plan_weight": 0.0,
                                             "prediction": "lti", **kw}))
        out = a.plan_for(a.model_plant.x0, 3.0)
        assert out["status"] == "solved"
        plans[name] = (out["plan"]["u"], out["diagnostics"]["objective"])
    assert plans["literal"][0][0, 0] < plans["one_sided"][0][0, 0] - 0.02
    np.testing.assert_allclose(plans["one_sided_1"][0], plans["literal"][0], atol=1e-5)
    assert plans["one_sided_1"][1] == pytest.approx(plans["literal"][1], rel=1e-6)


def test_the_droop_fallbacks_speed_guard_scales_the_power_near_the_speed_limits():
    """The safe law gives no power from a rotor at its floor, half of its droop command at
    half the guard band (0.02 pu) above it, all of it further up; likewise below the
    ceiling for a power reduction."""
    from vsps_toolbox.controllers.ampc.controller import SPEED_GUARD

    case = ieee24("vsps", "ampc", settings=AMPCSettings(max_failures=0))
    ampc = case.controllers[0]
    plant = case.plant
    y0 = plant.outputs_at(plant.x0, plant.u0)
    u0 = dict(zip(plant.model.inputs, plant.u0.tolist(), strict=True))
    d = plant.units[0].dfim

    def dp(w_r, w_pcc):
        ampc.reset({k: y0[k] for k in ampc.measurements}, {k: u0[k] for k in ampc.outputs})
        ampc.plan, ampc.failures = None, 1
        y = {**y0, "omega_pcc": w_pcc, "omega_r[1]": w_r, "omega_r[2]": w_r}
        u = ampc._fallback(plant.x0.copy(), y, {})
        return u[0] - u0["P_ref[1]"]

    gain = ampc.settings.fallback_droop_gain
    assert dp(0.95, 0.99) == pytest.approx(0.01 * gain, rel=1e-9)
    assert dp(d.speed_min + 0.5 * SPEED_GUARD, 0.99) == pytest.approx(0.005 * gain, rel=1e-9)
    assert dp(d.speed_min, 0.99) == pytest.approx(0.0, abs=1e-12)
    assert dp(d.speed_max - 0.5 * SPEED_GUARD, 1.01) == pytest.approx(-0.005 * gain, rel=1e-9)
    assert dp(1.0, 1.01) == pytest.approx(-0.01 * gain, rel=1e-9)
