"""Every physical term of the model blocks against an independent computation.

Linear parts: the block's exact (automatic-differentiation) linearization against the transfer
function of its documented block diagram, built with python-control, compared over frequency;
a term deleted or with its sign flipped changes the response. Limits: the nonlinear block
integrated by SciPy (the CasADi right-hand side), against the limit's value. Steady states of
the plant: power balances with friction, losses and load damping.
"""

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vsps_toolbox.models import blocks
from vsps_toolbox.models.core import ModelBuilder
from vsps_toolbox.params.plant import ConverterParameters, HydraulicParameters, ServoParameters

W = np.logspace(-3, 2.5, 60)  # rad/s


def single(build, n_in=1, u0=0.0):
    """A model of one block: inputs ``u0``..; the block's output is ``y``."""
    b = ModelBuilder("block")
    us = [b.input(f"u{k}", u0 if np.isscalar(u0) else u0[k]) for k in range(n_in)]
    y = build(b, *us)
    if isinstance(y, (list, tuple)):
        for k, yk in enumerate(y):
            b.output(f"y{k}", yk)
    else:
        b.output("y", y)
    return b.build()


def linear(model, x=None, u=None):
    x = model.x0 if x is None else x
    u = model.u0 if u is None else u
    _, _, A, B, C, D = (np.asarray(v) for v in model.taylor(x, u, model.p0))
    return control.ss(A, B, C, D)


def same_response(sys_a, sys_b, rtol=1e-8):
    ra = np.asarray(control.frequency_response(sys_a, W).complex)
    rb = np.asarray(control.frequency_response(sys_b, W).complex)
    np.testing.assert_allclose(ra, rb, rtol=rtol, atol=rtol * np.max(np.abs(rb)))


def simulate(model, u_of_t, t_end, x0=None, max_step=0.01):
    """Integrate the block with SciPy (BDF, exact Jacobian), the inputs a function of t."""
    p = model.p0

    def f(t, x):
        return np.asarray(model.f(x, u_of_t(t), p)).ravel()

    def jac(t, x):
        return np.asarray(model.taylor(x, u_of_t(t), p)[2])

    sol = solve_ivp(f, (0.0, t_end), model.x0 if x0 is None else x0, method="BDF", jac=jac,
                    rtol=1e-9, atol=1e-11, max_step=max_step, dense_output=True)
    assert sol.success
    t = np.linspace(0.0, t_end, int(round(t_end / max_step)) + 1)
    xs = sol.sol(t)
    ys = np.array([np.asarray(model.h(xs[:, k], u_of_t(tk), p)).ravel()
                   for k, tk in enumerate(t)])
    return t, xs.T, ys


s = control.tf("s")


# --- linear parts against their transfer functions ----------------------------------------

def test_lag_and_its_non_windup_limit():
    m = single(lambda b, u: blocks.lag(b, "x", u, 0.7))
    same_response(linear(m), 1 / (0.7 * s + 1))
    m = single(lambda b, u: blocks.lag(b, "x", u, 0.2, lo=-0.3, hi=0.5))
    t, _, y = simulate(m, lambda t: [1.0 if t < 2.0 else -1.0], 4.0)
    assert y[:, 0].max() == pytest.approx(0.5, abs=1e-3) and y[:, 0].min() == pytest.approx(
        -0.3, abs=1e-3)
    # no windup: leaves the upper limit as soon as the input reverses
    k = np.searchsorted(t, 2.05)
    assert y[k, 0] < 0.5 - 0.1


def test_servo_linear_response_rate_and_travel_limits():
    p = ServoParameters(k_a=4.0, t_a=0.08, rate_max=0.15, g_min=0.1, g_max=0.9)
    m = single(lambda b, u: blocks.servo(b, "", u, p, 0.5), u0=0.5)
    same_response(linear(m)[0, 0], p.k_a / (p.t_a * s**2 + s + p.k_a))  # G / G_cmd
    # a large step: the gate moves at the rate limit, then stops at its travel limit
    t, _, y = simulate(m, lambda t: [2.0], 6.0)
    g, rate = y[:, 0], y[:, 1]
    assert rate.max() == pytest.approx(p.rate_max, rel=1e-3)
    assert np.all(rate <= p.rate_max * (1 + 1e-6))
    assert g.max() == pytest.approx(p.g_max, abs=1e-3) and g[-1] <= p.g_max + 1e-6
    t, _, y = simulate(m, lambda t: [-2.0], 6.0)
    assert y[:, 1].min() == pytest.approx(-p.rate_max, rel=1e-3)
    assert y[-1, 0] == pytest.approx(p.g_min, abs=1e-3) and y[:, 0].min() >= p.g_min - 1e-6


def test_penstock_linearization_is_the_hand_derived_one():
    """Two units on a shared conduit, every term nonzero: T_W dq/dt = h_0 - f_pc (sum q)^2
    - f_p q^2 - (q/(a_t G))^2 linearized by hand."""
    hp = HydraulicParameters(t_w=1.3, t_wc=0.45, f_p=0.03, f_pc=0.02, h_0=1.1, a_t=1.2,
                             q_nl=0.05)
    G0 = np.array([0.7, 0.8])
    # the steady flows for those gates: solve the head balance
    from scipy.optimize import fsolve

    def res(q):
        return hp.h_0 - hp.f_pc * q.sum() ** 2 - hp.f_p * q**2 - (q / (hp.a_t * G0)) ** 2

    q0 = fsolve(res, [0.8, 0.8], xtol=1e-14)
    m = single(lambda b, g1, g2: blocks.penstock(b, ["[1]", "[2]"], [g1, g2], hp, q0)[0],
               n_in=2, u0=G0)
    f, _, A, B, *_ = (np.asarray(v) for v in m.taylor(q0, G0, m.p0))
    assert np.max(np.abs(f)) < 1e-12  # the hand-solved flows are the model's steady state
    T = hp.t_w * np.eye(2) + hp.t_wc * np.ones((2, 2))
    dres_dq = -(2 * hp.f_pc * q0.sum() * np.ones((2, 2))
                + np.diag(2 * hp.f_p * q0 + 2 * q0 / (hp.a_t * G0) ** 2))
    dres_dg = np.diag(2 * q0**2 / (hp.a_t**2 * G0**3))
    np.testing.assert_allclose(A, np.linalg.solve(T, dres_dq), rtol=1e-12)
    np.testing.assert_allclose(B, np.linalg.solve(T, dres_dg), rtol=1e-12)
    # the heads at the turbines
    _, h, _, _, C, D = (np.asarray(v) for v in m.taylor(q0, G0, m.p0))


def test_turbine_power_terms():
    hp = HydraulicParameters(a_t=1.2, q_nl=0.08)
    q, h, g, d_t, dw, eta = 0.7, 0.95, 0.65, 0.4, 0.01, 0.93
    p = float(blocks.turbine_power(q, h, g, hp, d_t, dw, eta))
    assert p == pytest.approx(eta * 1.2 * 0.95 * (0.7 - 0.08) - 0.4 * 0.65 * 0.01, rel=1e-14)
    # the damping term brakes an overspeeding turbine and pushes an underspeeding one
    assert float(blocks.turbine_power(q, h, g, hp, d_t, -dw, eta)) > p


def test_power_loop_and_the_converters_power_range():
    conv = ConverterParameters(p_min=0.1, p_max=0.95)
    m = single(lambda b, u: blocks.power_loop(b, "", u, 0.05, conv, 0.5), u0=0.5)
    same_response(linear(m), 1 / (0.05 * s + 1))
    _, _, y = simulate(m, lambda t: [1.5], 1.0)
    assert y[-1, 0] == pytest.approx(0.95, abs=1e-6) and y[:, 0].max() <= 0.95 + 1e-9
    _, _, y = simulate(m, lambda t: [-0.5], 1.0)
    assert y[-1, 0] == pytest.approx(0.1, abs=1e-6)


def test_vsps_shaft_swing_with_friction():
    from vsps_toolbox.params.plant import ShaftParameters

    sh = ShaftParameters(h=3.1, d_f=0.02)

    def build(b, pm, pe):
        w = b.state("omega_r", 0.9)
        blocks.vsps_shaft(b, "", w, pm, pe, sh)
        return w

    m = single(build, n_in=2, u0=[0.8, 0.78])
    w = 0.9
    f = float(np.asarray(m.f([w], [0.8, 0.78], m.p0)).ravel()[0])
    assert f == pytest.approx(((0.8 - 0.78) / w - 0.02 * w) / (2 * 3.1), rel=1e-14)
    # steady with the friction loss d_f w^2 between mechanical and electrical power
    pe = 0.8 - 0.02 * w**2
    assert abs(float(np.asarray(m.f([w], [0.8, pe], m.p0)).ravel()[0])) < 1e-15


TGOV1 = dict(R=0.05, T1=0.5, T2=3.0, T3=10.0, VMAX=0.95, VMIN=0.0, Dt=0.4)


def test_tgov1_response_turbine_damping_and_valve_limits():
    k, p0 = TGOV1, 0.9
    m = single(lambda b, dw: blocks.tgov1(b, "", dw, p0=p0, **k))
    same_response(linear(m), -(1 / k["R"]) / (k["T1"] * s + 1) * (1 + k["T2"] * s)
                  / (1 + k["T3"] * s) - k["Dt"])
    # the valve limits are absolute positions: at 0.9 it can open 0.05, close 0.9
    _, _, y = simulate(m, lambda t: [-0.02], 80.0, max_step=0.05)  # wants +0.4
    assert y[-1, 0] == pytest.approx(0.05 + 0.02 * k["Dt"], rel=1e-3)
    _, _, y = simulate(m, lambda t: [0.1], 80.0, max_step=0.05)  # wants -2.0, closes to 0
    assert y[-1, 0] == pytest.approx(-0.9 - 0.1 * k["Dt"], rel=1e-3)


IEEEG1 = dict(K=20.0, T1=0.2, T2=1.0, T3=0.1, UO=0.1, UC=-0.2, PMAX=1.0, PMIN=0.0, T4=0.4,
              T5=9.0, T6=0.5, T7=2.0, K1=0.2, K2=0.05, K3=0.3, K4=0.05, K5=0.2, K6=0.05,
              K7=0.1, K8=0.05)


def test_ieeeg1_lead_lag_four_stages_both_shafts_normalized():
    """Every stage and both shafts: the lead-lag K (1 + T2 s)/(1 + T1 s), the valve servo, the
    four lags, the fractions K1..K8 (here summing to 1) and, doubled, normalized to the same."""
    k = IEEEG1
    m = single(lambda b, dw: blocks.ieeeg1(b, "", dw, p0=0.6, **k))
    gv = -k["K"] * (1 + k["T2"] * s) / (1 + k["T1"] * s) / (k["T3"] * s + 1)
    x4 = gv / (k["T4"] * s + 1)
    x5 = x4 / (k["T5"] * s + 1)
    x6 = x5 / (k["T6"] * s + 1)
    x7 = x6 / (k["T7"] * s + 1)
    ref = ((k["K1"] + k["K2"]) * x4 + (k["K3"] + k["K4"]) * x5 + (k["K5"] + k["K6"]) * x6
           + (k["K7"] + k["K8"]) * x7)
    same_response(linear(m), ref)
    doubled = {**k, **{f"K{i}": 2 * k[f"K{i}"] for i in range(1, 9)}}
    m2 = single(lambda b, dw: blocks.ieeeg1(b, "", dw, p0=0.6, **doubled))
    same_response(linear(m2), ref)  # normalized to sum 1, as PSS/E and ANDES do
    assert float(np.real(control.dcgain(linear(m)))) == pytest.approx(-k["K"], rel=1e-10)


def test_ieeeg1_valve_rate_and_travel():
    k = {**IEEEG1, "T1": 0.0, "T2": 0.0, "K7": 0.0, "K8": 0.0}
    m = single(lambda b, dw: blocks.ieeeg1(b, "", dw, p0=0.8, **k))
    assert "g1_ll" not in m.states and "g1_x7" not in m.states
    t, x, y = simulate(m, lambda t: [-0.05], 100.0, max_step=0.02)  # wants +1.0: opens to 1
    valve = x[:, m.states.index("g1_gv")]
    assert np.max(np.diff(valve) / np.diff(t)) == pytest.approx(k["UO"], rel=1e-3)
    assert valve.max() == pytest.approx(0.2, abs=1e-4) and y[-1, 0] == pytest.approx(0.2, rel=1e-3)
    t, x, _ = simulate(m, lambda t: [0.05], 60.0, max_step=0.02)  # closes at UC to PMIN = 0
    valve = x[:, m.states.index("g1_gv")]
    assert np.min(np.diff(valve) / np.diff(t)) == pytest.approx(k["UC"], rel=1e-3)
    assert valve[-1] == pytest.approx(-0.8, abs=1e-4)


HYGOV = dict(R=0.05, r=0.3, Tr=5.0, Tf=0.05, Tg=0.5, VELM=0.2, GMAX=0.9, GMIN=0.0, Tw=1.25,
             At=1.2, Dt=0.2, qNL=0.08)


def test_hygov_small_signal_is_its_block_diagram():
    """HYGOV linearized by hand around its equilibrium (h = 1, g = q): e = -dw - R dc,
    e_f = e / (Tf s + 1), dc = e_f (Tr s + 1) / (r Tr s), dg = dc / (Tg s + 1),
    Tw s dq = -dh, dh = 2 dq / q0 - 2 dg / g0, dP = At ((q0 - qNL) dh + dq) - Dt g0 dw."""
    p0 = 0.6
    k = HYGOV
    m = single(lambda b, dw: blocks.hygov(b, "", dw, p0=p0, **k))
    q0 = p0 / k["At"] + k["qNL"]
    g0 = q0
    f, y, *_ = (np.asarray(v) for v in m.taylor(m.x0, m.u0, m.p0))
    assert np.max(np.abs(f)) < 1e-14 and y.ravel()[0] == pytest.approx(p0, rel=1e-14)
    pi = (k["Tr"] * s + 1) / (k["r"] * k["Tr"] * s)
    filt = 1 / (k["Tf"] * s + 1)
    dc_dw = -filt * pi / (1 + k["R"] * filt * pi)  # the permanent droop's feedback
    dg = dc_dw / (k["Tg"] * s + 1)
    # water column: Tw s dq = -(2 dq/q0 - 2 dg/g0)  ->  dq = (2/g0) dg / (Tw s + 2/q0)
    dq = (2 / g0) * dg / (k["Tw"] * s + 2 / q0)
    dh = 2 * dq / q0 - 2 * dg / g0
    dp = k["At"] * ((q0 - k["qNL"]) * dh + dq) - k["Dt"] * g0
    same_response(linear(m), dp, rtol=1e-7)
    # in steady state the permanent droop sets the gate: dg = -dw / R
    assert float(np.real(control.dcgain(linear(m)))) == pytest.approx(
        -k["At"] / k["R"] - k["Dt"] * g0, rel=1e-8)


def test_hygov_limits_act_on_the_gate_command_before_the_servo():
    """PSS/E's HYGOV limits the gate command c (velocity VELM, travel GMIN..GMAX); the servo
    Tg follows it unlimited: c ramps at exactly VELM, the gate g lags behind it."""
    k = HYGOV
    m = single(lambda b, dw: blocks.hygov(b, "", dw, p0=0.6, **k))
    ci, gi = m.states.index("hygov_c"), m.states.index("hygov_g")
    t, x, _ = simulate(m, lambda t: [-0.05], 30.0, max_step=0.01)
    c, g = x[:, ci], x[:, gi]
    assert np.max(np.diff(c) / np.diff(t)) == pytest.approx(k["VELM"], rel=1e-3)
    assert c.max() == pytest.approx(k["GMAX"], abs=1e-4)
    assert np.max(np.diff(g) / np.diff(t)) < 0.999 * k["VELM"]  # the servo's lag after c
    assert np.all(g <= k["GMAX"] + 1e-6) and g[-1] == pytest.approx(k["GMAX"], abs=1e-3)
    t, x, _ = simulate(m, lambda t: [0.5], 30.0, max_step=0.01)
    c = x[:, ci]
    assert np.min(np.diff(c) / np.diff(t)) == pytest.approx(-k["VELM"], rel=1e-3)
    assert c.min() == pytest.approx(k["GMIN"], abs=1e-4)


GAST = dict(R=0.05, T1=0.4, T2=0.1, T3=3.0, AT=0.9, KT=2.0, VMAX=1.0, VMIN=0.0, Dt=0.3)


def test_gast_small_signal_and_its_limits():
    """Below the load limit GAST is -(1/R)/((T1 s+1)(T2 s+1)) - Dt; a large drop in speed
    opens the fuel valve until the exhaust-temperature limit AT + KT (AT - x3) holds it
    (steady state: x3 = x2 = AT), a rise closes it to VMIN."""
    k, p0 = GAST, 0.7
    m = single(lambda b, dw: blocks.gast(b, "", dw, p0=p0, **k))
    same_response(linear(m), -(1 / k["R"]) / ((k["T1"] * s + 1) * (k["T2"] * s + 1)) - k["Dt"])
    _, x, y = simulate(m, lambda t: [-0.05], 60.0, max_step=0.02)  # wants +1.0 pu
    # at AT, below the valve's VMAX: the temperature limit, not the valve, holds it
    assert y[-1, 0] == pytest.approx(k["AT"] - p0 + 0.05 * k["Dt"], rel=1e-3)
    # until the measured temperature (T3) catches up the valve runs to VMAX, never above
    assert x[:, m.states.index("gast_v")].max() == pytest.approx(k["VMAX"] - p0, abs=1e-6)
    _, _, y = simulate(m, lambda t: [0.2], 60.0, max_step=0.02)  # wants -4 pu: VMIN
    assert y[-1, 0] == pytest.approx(k["VMIN"] - p0 - 0.2 * k["Dt"], rel=1e-3)


def test_converter_droop_gains_deadband_lag_and_limits():
    k = dict(Ddn=20.0, Dup=50.0, fdbd1=-0.001, fdbd2=0.002, Tlag=0.03, Pmax=0.5, Pmin=-1.0)
    m = single(lambda b, dw: blocks.converter_droop(b, "", dw, p0=0.0, **k))
    # inside the deadband: no droop in the linearization at nominal frequency
    assert float(np.real(control.dcgain(linear(m)))) == 0.0
    # under-frequency beyond the deadband: Dup; at the other side Ddn
    lin_up = linear(m, x=[50.0 * 0.004], u=[-0.005])
    same_response(lin_up, -k["Dup"] / (k["Tlag"] * s + 1))
    lin_dn = linear(m, x=[-20.0 * 0.003], u=[0.005])
    same_response(lin_dn, -k["Ddn"] / (k["Tlag"] * s + 1))
    _, _, y = simulate(m, lambda t: [-0.005], 1.0)
    assert y[-1, 0] == pytest.approx(k["Dup"] * 0.004, rel=1e-6)
    _, _, y = simulate(m, lambda t: [-0.05], 1.0)  # wants 2.45 pu: Pmax
    assert y[-1, 0] == pytest.approx(0.5, abs=1e-6)
    lin = single(lambda b, dw: blocks.converter_droop(b, "", dw, p0=0.0, **{
        **k, "Ddn": 50.0, "fdbd1": 0.0, "fdbd2": 0.0}))
    same_response(linear(lin), -50.0 / (k["Tlag"] * s + 1))


def test_low_order_reheat_transfer_function():
    r, k_m, f_h, t_r = 0.05, 0.95, 0.3, 8.0
    m = single(lambda b, dw: blocks.low_order_reheat(b, "", dw, r, k_m, f_h, t_r))
    same_response(linear(m), -(k_m / r) * (1 + f_h * t_r * s) / (1 + t_r * s))


# --- the plant's steady states and the grid's balance --------------------------------------

def test_vsps_steady_state_carries_the_friction_loss(stock):
    from vsps_toolbox.cases import ieee24_grid
    from vsps_toolbox.models.plant import build_plant

    p = build_plant(ieee24_grid(), [stock, stock], [200.0, 200.0], "vsps")
    y = p.outputs_at(p.x0, p.u0)
    for i in (1, 2):
        w = y[f"omega_r[{i}]"]
        assert y[f"P_m[{i}]"] - y[f"P_e[{i}]"] == pytest.approx(stock.shaft.d_f * w**2,
                                                                rel=1e-9)
        assert y[f"P_e[{i}]"] == pytest.approx(200.0 / stock.unit.rated_apparent_power_mva)


def test_grid_balance_after_a_step_with_saturating_groups():
    """After a 300 MW step (VSPS units at constant power): every droop group gives its droop
    share of the frequency deviation or stops at its headroom, and the power balances with the
    load damping: sum dP_j - D dw = dP_load."""
    from vsps_toolbox.cases import ieee24
    from vsps_toolbox.simulation import simulate as run

    case = ieee24("vsps")
    res = run(case.plant, case.controllers, case.scenario, 150.0, progress=False)
    dw = res["omega_pcc"][-1] - 1.0
    total = 0.0
    for g in case.plant.grid.groups:
        if g.droop_share == 0.0:
            continue
        dp = res[f"dP[{g.name}]"][-1]
        headroom = (g.capacity_mw - g.dispatch_mw) / 100.0
        total += dp
        if g.kind == "hydro":  # at its gate limit g_max: below both
            assert dp < min(-g.droop_share * dw, headroom)
        else:
            assert dp == pytest.approx(min(-g.droop_share * dw, headroom), rel=1e-4)
    assert total - case.plant.grid.d_sys * dw == pytest.approx(3.0, rel=1e-7)
    assert res["P_plant"][-1] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.slow
def test_a_small_step_shares_by_droop_and_the_initial_rocof_is_the_inertias():
    """A 20 MW step, nothing saturates: dw = -dP / (D + sum S_j/delta_j + the HYGOV damping
    term), and the frequency starts falling at dP / (2 H_sys)."""
    from vsps_toolbox.cases import ieee24
    from vsps_toolbox.simulation import LoadStep, Scenario
    from vsps_toolbox.simulation import simulate as run

    case = ieee24("vsps")
    grid = case.plant.grid
    m = case.plant.model
    u = case.plant.u0.copy()
    u[m.index("input", "P_load")] = 0.2
    f = np.asarray(m.f(case.plant.x0, u, m.p0)).ravel()
    assert f[m.index("state", "omega_pcc")] == pytest.approx(-0.2 / (2 * grid.h_sys), rel=1e-12)
    res = run(case.plant, case.controllers, Scenario("20 MW", (LoadStep(0.0, 20.0, 5),)),
              500.0, progress=False)  # the HYGOV's slowest mode: r_t t_r / r = 30 s
    dw = res["omega_pcc"][-1] - 1.0
    hydro = next(g for g in grid.groups if g.kind == "hydro")
    # HYGOV's steady gain, by hand: the gate moves by -dw/R, the turbine damping Dt g0 adds
    g0 = hydro.dispatch_mw / hydro.capacity_mw / hydro.value("a_t") + hydro.value("q_nl")
    share = hydro.capacity_mw / 100.0 * (hydro.value("a_t") / hydro.value("r")
                                         + hydro.value("d_turb") * g0)
    assert hydro.droop_share == pytest.approx(share, rel=1e-12)
    beta = grid.d_sys + grid.droop_sum
    assert dw == pytest.approx(-0.2 / beta, rel=1e-4)
    for g in grid.groups:
        if g.droop_share:
            assert res[f"dP[{g.name}]"][-1] == pytest.approx(-g.droop_share * dw, rel=1e-4)


def test_identical_units_share_the_conduit_in_their_steady_state():
    """Two identical units on a shared conduit with friction (the stock unit has none): the
    one flow both carry gives the net head h_0 - f_pc (2 q)^2 - f_p q^2, the model balances,
    and a slightly different dispatch (the general solve) lands next to it."""
    from dataclasses import replace

    from vsps_toolbox import load_unit
    from vsps_toolbox.cases import ieee24_grid
    from vsps_toolbox.models.plant import build_plant

    stock = load_unit("paper-250MW")
    unit = replace(stock, hydraulics=replace(stock.hydraulics, f_pc=0.05))
    p = build_plant(ieee24_grid(), [unit, unit], [200.0, 200.0])
    h = unit.hydraulics
    q = p.unit_ops[0].q
    assert p.unit_ops[0].h == pytest.approx(h.h_0 - h.f_pc * (2 * q) ** 2 - h.f_p * q**2,
                                            rel=1e-14)
    assert p.residual() < 1e-12
    near = build_plant(ieee24_grid(), [unit, unit], [200.0, 199.999]).unit_ops[0]
    assert near.q == pytest.approx(q, rel=1e-5) and near.h == pytest.approx(p.unit_ops[0].h,
                                                                             rel=1e-5)
