"""Plant models, the sampled-data simulator and the IEEE 24-bus case."""

import json
import math
import subprocess
import sys

import control
import numpy as np
import pytest

from tests.cli_run import run as run_in_process
from vsps_toolbox.cases import ieee24, ieee24_grid
from vsps_toolbox.cases.ieee24 import D_SYS0, H_SYS0
from vsps_toolbox.models import GenerationGroup, GridParameters, InfeasibleDispatchError, build_plant
from vsps_toolbox.models.turbine import efficiency, optimal_point
from vsps_toolbox.simulation import InputStep, LoadStep, Scenario, SimulationResult, simulate
from vsps_toolbox.simulation.metrics import frequency_metrics


def am_closed_form(t, dp, R=0.05, H=4.0, K_m=0.95, F_H=0.3, T_R=8.0, D=1.0):
    """Anderson & Mirheydar (1990), eq. for the frequency after a load step ``dp`` (pu)."""
    wn2 = (D * R + K_m) / (2 * H * R * T_R)
    wn = math.sqrt(wn2)
    zeta = (2 * H * R + (D * R + K_m * F_H) * T_R) / (2 * (D * R + K_m)) * wn
    wr = wn * math.sqrt(1 - zeta**2)
    alpha = math.sqrt((1 - 2 * T_R * zeta * wn + T_R**2 * wn2) / (1 - zeta**2))
    phi = math.atan2(wr * T_R, 1 - zeta * wn * T_R) - math.atan2(math.sqrt(1 - zeta**2), -zeta)
    return -(R * dp / (D * R + K_m)) * (1 + alpha * np.exp(-zeta * wn * t) * np.sin(wr * t + phi))


def test_anderson_mirheydar_reheat_model_matches_its_closed_form(stock):
    """The engine, on a grid of one low-order reheat group (H = 4, D = 1, 100 MVA), with the
    plant's VSPS units holding constant power, reproduces the SFR model's step response."""
    grid = GridParameters((GenerationGroup("sfr", "low_order_reheat", 100.0, 50.0, 4.0),),
                          d_sys=1.0)
    plant = build_plant(grid, [stock], [200.0], "vsps")
    dp = 0.05
    res = simulate(plant, [], Scenario("step", (LoadStep(0.0, dp * 100.0),)), 30.0,
                   progress=False, record_dt=0.005)
    sim = res["omega_pcc"] - 1.0
    ref = am_closed_form(res.t, dp)
    assert np.min(sim) == pytest.approx(np.min(ref), rel=0.005)  # nadir within 0.5 %
    assert res.t[np.argmin(sim)] == pytest.approx(res.t[np.argmin(ref)], abs=0.02)
    np.testing.assert_allclose(sim, ref, atol=2e-5 * 1.0)
    # and python-control's step response of the same transfer function agrees
    R, H, K_m, F_H, T_R, D = 0.05, 4.0, 0.95, 0.3, 8.0, 1.0
    s = control.tf("s")
    G = 1 / (2 * H * s + D)
    gov = (K_m / R) * (1 + F_H * T_R * s) / (1 + T_R * s)
    y = control.step_response(-dp * G / (1 + G * gov), T=res.t).outputs
    np.testing.assert_allclose(ref, y, atol=1e-9)


@pytest.mark.parametrize("kind", ["vsps", "fsps"])
@pytest.mark.parametrize("n", [1, 2, 5, 8])
def test_steady_states_balance_power(stock, kind, n):
    grid = ieee24_grid()
    plant = build_plant(grid, [stock] * n, [200.0 + 5 * i for i in range(n)], kind)
    assert plant.residual() < 1e-10
    y = plant.outputs_at(plant.x0, plant.u0)
    hyd = stock.hydraulics
    q = np.array([y[f"q[{i + 1}]"] for i in range(n)])
    for i, _op in enumerate(plant.unit_ops):
        tag = f"[{i + 1}]"
        # turbine power (with the efficiency at the held speed), shaft balance, head
        eta = 1.0
        if kind == "vsps":
            p_h = hyd.a_t * y[f"h{tag}"] * q[i]
            eta = efficiency(y[f"omega_r{tag}"], p_h / stock.rated_power_pu, y[f"h{tag}"],
                             stock.turbine.k_eta)
            assert 0.9999 < eta <= 1.0  # the optimizer's speed is near the optimum
            w_opt = optimal_point(y[f"P_e{tag}"], hyd.h_0, rated_power_pu=stock.rated_power_pu,
                                  d_f=stock.shaft.d_f, a_t=hyd.a_t)[0]
            assert y[f"omega_r{tag}"] == pytest.approx(w_opt, rel=1e-12)
        assert y[f"P_m{tag}"] == pytest.approx(eta * hyd.a_t * y[f"h{tag}"] * q[i], rel=1e-12)
        loss = stock.shaft.d_f * y[f"omega_r{tag}"] ** 2 if kind == "vsps" else 0.0
        assert y[f"P_m{tag}"] - y[f"P_e{tag}"] == pytest.approx(loss, abs=1e-12)
        assert y[f"h{tag}"] == pytest.approx(hyd.h_0 - hyd.f_pc * q.sum() ** 2
                                             - hyd.f_p * q[i] ** 2, rel=1e-12)
        assert y[f"P_e{tag}"] == pytest.approx((200.0 + 5 * i) / 277.8, rel=1e-12)
    assert y["omega_pcc"] == 1.0


def test_infeasible_dispatch_is_a_clear_error(stock):
    import dataclasses

    from vsps_toolbox.params.plant import ServoParameters

    grid = ieee24_grid()
    with pytest.raises(InfeasibleDispatchError, match=r"held speed omega_r = 0.8 pu is outside "
                       r"the speed range \[0.85, 1.15\]"):
        build_plant(grid, [stock, stock], [120.0, 200.0], "vsps", speeds=[0.8, 0.9])
    with pytest.raises(InfeasibleDispatchError, match="outside the converter's power range"):
        build_plant(grid, [stock], [10.0], "vsps")
    small = dataclasses.replace(stock, servo=ServoParameters(g_max=0.5))
    with pytest.raises(InfeasibleDispatchError, match=r"gate opening G = 0.73.* outside the "
                       r"servo's travel \[0.075, 0.5\]"):
        build_plant(grid, [small], [200.0], "fsps")


def test_events_fire_at_their_times(stock):
    grid = GridParameters((GenerationGroup("sfr", "low_order_reheat", 1000.0, 500.0, 4.0),))
    plant = build_plant(grid, [stock], [200.0], "vsps")
    p0 = plant.unit_ops[0].P_e
    res = simulate(plant, [], Scenario("p step", (InputStep(1.234, "P_ref[1]", p0 + 0.05),
                                                  LoadStep(2.5, 20.0))), 4.0,
                   progress=False, record_dt=0.001)
    pe, _w = res["P_e[1]"], res["omega_pcc"]
    assert 1.234 in np.round(res.t, 9)
    before, after = res.t <= 1.234 + 1e-9, res.t > 1.234 + 1e-9
    assert np.all(pe[before] == pytest.approx(p0, abs=1e-12))
    assert np.all(pe[after] > p0)
    # the power loop is 1/(t_p s + 1): 63.2 % after one time constant
    for k in np.nonzero(after & (res.t < 2.0))[0]:
        tau = (res.t[k] - 1.234) / stock.dfim.t_p
        # 5e-4 of the step (2.5e-5 pu): CVODES restarts at every 1 ms breakpoint here, each
        # with its own first-step error at rtol 1e-7
        assert (pe[k] - p0) / 0.05 == pytest.approx(1 - math.exp(-tau), abs=5e-4)
    assert res["P_load"][res.t < 2.5].max() == 0.0
    assert res["P_load"][-1] == pytest.approx(0.2)


@pytest.mark.slow
def test_quasi_steady_sharing_equals_droop_sharing():
    """After a small load step (no limit reached), eq. (1): domega = -dP/(sum S_j/delta_j + D),
    and each group carries S_j/delta_j of it."""
    case = ieee24("vsps", load_step_mw=10.0)  # VSPS at constant power: no share
    res = simulate(case.plant, case.controllers, case.scenario, 300.0, progress=False,
                   record_dt=0.1)
    grid = case.plant.grid
    dp = 0.3  # 3 x 10 MW on 100 MVA
    expected = -dp / (grid.droop_sum + grid.d_sys)
    dw = res["omega_pcc"][-1] - 1.0
    assert dw == pytest.approx(expected, rel=0.01)
    for g in grid.groups:
        if g.droop_share and g.kind != "battery":
            share = res[f"dP[{g.name}]"][-1]
            assert share == pytest.approx(-g.droop_share * dw, rel=0.02), g.name


def test_the_ieee24_case_meets_the_papers_inertia_and_damping():
    grid = ieee24_grid()
    assert grid.h_sys == pytest.approx(H_SYS0, abs=1e-9)
    assert grid.d_sys == D_SYS0
    total = sum(g.capacity_mw for g in grid.groups) + 500.0
    assert total == pytest.approx(3405.0)  # RTS-24 capacity kept
    disp = sum(g.dispatch_mw for g in grid.groups) + 400.0
    assert disp == pytest.approx(2850.0)  # RTS-24 load


def test_fsps_and_vsps_runs_and_result_round_trip(tmp_path):
    out = {}
    for kind in ("fsps", "vsps"):
        case = ieee24(kind)
        res = simulate(case.plant, case.controllers, case.scenario, 10.0, progress=False)
        out[kind] = frequency_metrics(res)
    # FSPS units respond through their governors; VSPS at constant power does not
    assert out["fsps"]["max_deviation_hz"] < out["vsps"]["max_deviation_hz"]
    assert 0.5 < out["fsps"]["max_deviation_hz"] < 1.5
    df = res.to_pandas()
    assert df.index.name == "t_s" and "omega_pcc" in df and len(df) == len(res.t)
    p = res.save(tmp_path / "r")
    back = SimulationResult.load(p)
    np.testing.assert_array_equal(back["omega_pcc"], res["omega_pcc"])
    assert back.meta["kind"] == "vsps"
    with pytest.raises(Exception, match="exists"):
        res.save(tmp_path / "r")


@pytest.mark.cli
def test_cli_simulate_json_and_errors(tmp_path):
    f = tmp_path / "m.json"
    p = subprocess.run([sys.executable, "-m", "vsps_toolbox.cli", "simulate", "ieee24",
                        "--units", "fsps", "--duration", "5", "--json", str(f), "--out",
                        str(tmp_path / "o"), "--quiet"], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    doc = json.loads(f.read_text())
    assert {"case", "units", "plant", "duration_s", "metrics", "limits", "wall_time_s",
            "realtime_factor"} <= set(doc)
    import jsonschema

    from vsps_toolbox.simulation.metrics import report_schema

    jsonschema.validate(doc, report_schema())  # the published schema, every key documented
    assert doc["units"] == doc["kind"] == "fsps" and doc["units_online"] == 2
    assert doc["load_step_mw"] == 300.0 and "+300 MW" in doc["title"]
    m = doc["metrics"]
    assert m["time_s"] == m["max_deviation_time_s"] and m["nadir_hz"] == -m["max_deviation_hz"]
    assert m["max_deviation_hz"] == pytest.approx(60.0 * m["max_deviation_pu"])
    assert set(doc["limits"]) == {"unit1", "unit2"}
    lim = doc["limits"]["unit1"]
    assert {"i_r", "i_s", "u_r", "omega_r_min", "omega_r_max", "G_position", "G_rate"} <= set(lim)
    assert lim["i_r"] is None and 0.0 < lim["G_position"] < 1.0  # FSPS: no DFIM limits
    assert (tmp_path / "o" / "ieee24-fsps-reduced.png").exists()
    bad = run_in_process("simulate", "ieee24", "--units", "xyz")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_unit_trip_and_renewable_ramp(stock):
    from vsps_toolbox.simulation import RenewableRamp, UnitTrip

    case = ieee24("fsps")
    res = simulate(case.plant, case.controllers,
                   Scenario("trip", (UnitTrip(1.0, 2),)), 3.0, progress=False)
    pe2 = res["P_e[2]"]
    assert np.all(pe2[res.t > 1.0 + 1e-9] == 0.0) and pe2[0] > 0.7
    assert res["omega_r[2]"][-1] > 1.0  # load rejection: the tripped unit overspeeds
    assert res["omega_pcc"][-1] < 1.0   # and the grid loses 200 MW
    ramp = Scenario("ramp", (RenewableRamp(0.5, 1.5, -50.0, steps=10),))
    assert len(ramp.events) == 10 and sum(e.mw for e in ramp.events) == pytest.approx(50.0)
    res = simulate(case.plant, case.controllers, ramp, 2.0, progress=False)
    assert res["P_load"][-1] == pytest.approx(0.5)
    k = np.argmin(np.abs(res.t - 1.0))
    assert res["P_load"][k] == pytest.approx(0.25)  # half-way up the staircase


def test_plant_limit_outputs_are_the_derivations(stock):
    from vsps_toolbox import EquivalentConstraints
    from vsps_toolbox.symbolic import OperatingPoint

    case = ieee24("vsps")
    y = case.plant.outputs_at(case.plant.x0, case.plant.u0)
    op = case.plant.unit_ops[0]
    ex = EquivalentConstraints(stock).exact(OperatingPoint(op.P_e, op.omega_r))
    for name in ("I_r", "I_s", "U_r"):
        assert y[f"{name}[1]"] == pytest.approx(ex[name], rel=1e-12)


def test_detailed_and_reduced_vsps_agree_for_a_small_power_step(stock):
    """The detailed dq DFIM with vector control against the reduced power loop: a 0.05 pu
    power-command step on unit 1, no governor (both shafts decelerate alike)."""
    grid = ieee24_grid()
    out = {}
    for plant in ("reduced", "detailed"):
        p = build_plant(grid, [stock, stock], [200.0, 200.0], "vsps", plant)
        assert p.residual() < 1e-10
        p_ref = p.u0[p.model.index("input", "P_ref[1]")]
        r = simulate(p, [], Scenario("dp", (InputStep(0.5, "P_ref[1]", p_ref + 0.05),)), 3.0,
                     progress=False, record_dt=0.005)
        out[plant] = {k: r[k] - r[k][0] for k in ("P_e[1]", "I_r[1]", "U_r[1]", "omega_r[1]")}
    red, det = out["reduced"], out["detailed"]
    # measured: P_e within 0.0024 pu (4.8 % of the step), I_r within 0.0021 pu (2.6 % of its
    # change), omega_r within 3.2e-4 pu; the detailed machine's stator-power loop gives up its
    # rotor copper loss, so its P_e settles 2 % low
    assert np.max(np.abs(red["P_e[1]"] - det["P_e[1]"])) < 0.003
    assert np.max(np.abs(red["I_r[1]"] - det["I_r[1]"])) < 0.003
    assert np.max(np.abs(red["U_r[1]"] - det["U_r[1]"])) < 0.001
    assert np.max(np.abs(red["omega_r[1]"] - det["omega_r[1]"])) < 5e-4
    assert det["P_e[1]"][-1] == pytest.approx(0.05, rel=0.03)


def test_detailed_plant_runs_the_case_as_the_reduced_one_predicts(stock):
    """The verification plant under VIC (power commands that move): the detailed machine's
    own rotor current and the frequency agree with the reduced plant's within what the rotor
    losses and the current loops explain."""
    out = {}
    for plant in ("reduced", "detailed"):
        case = ieee24("vsps", "vic", plant=plant)
        res = simulate(case.plant, case.controllers, case.scenario, 3.0, progress=False,
                       record_dt=0.01)  # one time grid for both
        out[plant] = res
    red, det = out["reduced"], out["detailed"]
    dev = [np.max(np.abs(r["omega_pcc"] - 1.0)) for r in (red, det)]
    # measured: 0.25 % apart in the peak deviation, 0.0028 pu in the rotor current, which
    # itself rises by 0.129 pu
    assert dev[1] == pytest.approx(dev[0], rel=0.01)
    assert np.max(np.abs(red["I_r[1]"] - det["I_r[1]"])) < 0.01
    assert det["I_r[1]"].max() > det["I_r[1]"][0] + 0.1  # the current did move


def _write_chart(path, k_eta=1.5):
    from vsps_toolbox.models.turbine import efficiency

    rows = ["power,head,omega_r,eta"]
    for w in np.linspace(0.7, 1.3, 25):
        for h in np.linspace(0.8, 1.2, 9):
            for p in np.linspace(0.3, 1.3, 21):
                rows.append(f"{p},{h},{w},{0.93 * efficiency(w, p, h, k_eta)}")
    path.write_text("\n".join(rows))
    return path


def test_a_tabulated_hill_chart_replaces_the_surface(tmp_path, stock):
    from vsps_toolbox import load_unit, save_unit
    from vsps_toolbox.models.turbine import HillChart, optimal_speed

    chart = HillChart.from_csv(_write_chart(tmp_path / "chart.csv"))
    for p, h in ((0.8, 1.0), (0.9, 0.95), (0.7, 1.1)):
        # interpolation on the chart finds the law's optimum (to the 0.00075 speed grid)
        assert chart.optimal_speed(p, h) == pytest.approx(optimal_speed(p, h), abs=2e-3)
        assert chart.eta(optimal_speed(p, h), p, h) == pytest.approx(1.0, abs=1e-3)
    unit_file = save_unit(stock.replace(hill_chart="chart.csv"), tmp_path / "u.toml")
    unit = load_unit(unit_file)
    a = build_plant(ieee24_grid(), [stock], [200.0], "vsps")
    b = build_plant(ieee24_grid(), [unit], [200.0], "vsps")
    assert b.residual() < 1e-10
    assert b.unit_ops[0].omega_r == pytest.approx(a.unit_ops[0].omega_r, abs=2e-3)
    (tmp_path / "bad.csv").write_text("power,head\n1,2\n")
    with pytest.raises(Exception, match="expected the columns power, head, omega_r, eta"):
        HillChart.from_csv(tmp_path / "bad.csv")


def test_noise_and_computation_delay(stock):
    from vsps_toolbox.controllers import VSPSSpeedGovernor
    from vsps_toolbox.simulation import Noise

    case = ieee24("vsps")
    ctrl = [VSPSSpeedGovernor(stock, i + 1, 200.0 / 277.8, sample_time=0.02, delay=0.01)
            for i in range(2)]
    res = simulate(case.plant, ctrl, case.scenario, 3.0, progress=False,
                   noise=Noise({"omega_r[1]": 1e-4}, seed=3))
    g1, g2 = res["G_ref[1]"], res["G_ref[2]"]
    assert np.std(np.diff(g1)) > 10 * np.std(np.diff(g2))  # only unit 1 reads a noisy speed
    # the delayed output reaches the plant 0.01 s after each 0.02 s sample
    changes = res.t[1:][np.abs(np.diff(g1)) > 0]
    assert np.allclose(np.round(changes / 0.01) % 2, 1)


def test_grid_round_trips_through_toml(tmp_path):
    from vsps_toolbox.errors import ParameterError

    grid = ieee24_grid()
    path = grid.to_toml(tmp_path / "grid.toml")
    back = GridParameters.from_toml(path)
    assert back == grid and back.h_sys == pytest.approx(H_SYS0)
    path.write_text(path.read_text().replace('kind = "hydro"', 'kind = "fusion"'))
    with pytest.raises(ParameterError, match="kind = 'fusion'; valid: TGOV1, IEEEG1, HYGOV, GAST, "
                       "DROOP, .*steam_reheat"):
        GridParameters.from_toml(path)


@pytest.mark.slow
def test_long_runs_keep_the_sample_grid_and_bad_events_fail_early(stock):
    from vsps_toolbox.controllers import Controller
    from vsps_toolbox.errors import ParameterError

    class Clock(Controller):
        name, outputs, measurements = "clock", (), ("omega_pcc",)

        def linear_equivalent(self, plant=None, x=None, u=None):
            raise NotImplementedError("a clock has no linear law")

        def reset(self, y0, u0):
            self.times = []

        def step(self, t, y):
            self.times.append(t)
            return {}

    case = ieee24("vsps")
    clock = Clock(0.05)
    res = simulate(case.plant, [clock], Scenario("none"), 3000.0, progress=False, record_dt=1.0)
    k = np.arange(len(clock.times))
    # 60001 samples, each on its own instant k * 0.05 s: no drift into the next grid step
    assert len(clock.times) == 60001
    np.testing.assert_allclose(clock.times, k * 0.05, atol=1e-9)
    assert np.allclose(np.diff(res.t), 1.0)
    with pytest.raises(ParameterError, match=r"no input 'Pref\[1\]'"):
        simulate(case.plant, [], Scenario("typo", (InputStep(1.0, "Pref[1]", 0.5),)), 2.0,
                 progress=False)


def test_ieeeg1_group_droop_and_reheat(stock):
    """An IEEEG1 group: steady response -k (k1 + k3 + k5) domega (eq. 1 with its power droop)."""
    grid = GridParameters((GenerationGroup("steam", "ieeeg1", 500.0, 400.0, 5.0),), d_sys=0.2)
    plant = build_plant(grid, [stock], [200.0], "vsps")
    res = simulate(plant, [], Scenario("step", (LoadStep(0.0, 10.0),)), 120.0, progress=False,
                   record_dt=0.1)
    dw = res["omega_pcc"][-1] - 1.0
    g = grid.groups[0]
    assert res["dP[steam]"][-1] == pytest.approx(-g.droop_share * dw, rel=1e-3)
    assert dw == pytest.approx(-0.1 / (g.droop_share + 0.2), rel=1e-3)


@pytest.mark.parametrize("power", [0.3, 0.5, 0.75, 0.8, 0.9, 1.0])
def test_part_load_runs_at_the_lowest_speed(stock, power):
    """Below the power whose optimal speed is the range's lowest, the unit runs there with the
    hill chart's efficiency (variable speed at part load); the steady state balances power, the
    plant says the speed is limited, and the governor's reference is that speed."""
    from vsps_toolbox.controllers import VSPSSpeedGovernor
    from vsps_toolbox.models.turbine import optimal_speed

    mw = power * stock.unit.rated_power_mw
    plant = build_plant(ieee24_grid(), [stock], [mw], "vsps")
    assert plant.residual() < 1e-10
    op = plant.unit_ops[0]
    y = plant.outputs_at(plant.x0, plant.u0)
    d = stock.dfim
    p_h = stock.hydraulics.a_t * y["h[1]"] * y["q[1]"]
    free = optimal_speed(p_h / stock.rated_power_pu, stock.hydraulics.h_0)
    limited = not d.speed_min <= free <= d.speed_max
    assert op.speed_limited == limited
    expected_w = min(max(free, d.speed_min), d.speed_max) if limited else free
    assert op.omega_r == pytest.approx(expected_w, abs=2e-3)
    eta = efficiency(op.omega_r, p_h / stock.rated_power_pu, y["h[1]"], stock.turbine.k_eta)
    assert y["P_m[1]"] == pytest.approx(eta * p_h, rel=1e-12)  # the chart's efficiency there
    assert y["P_m[1]"] - y["P_e[1]"] == pytest.approx(stock.shaft.d_f * op.omega_r ** 2, abs=1e-12)
    if limited:
        assert eta < 1.0  # off the optimum
    gov = VSPSSpeedGovernor(stock, 1, op.P_e)
    assert gov.optimum(op.P_e)[0] == pytest.approx(op.omega_r, abs=1e-9 if limited else 2e-3)


def test_detailed_stator_flux_mode_is_resolved_not_aliased(stock):
    """The detailed DFIM's P_e ripple after the step is its stator-flux mode (the linearization's
    pair near the grid frequency), recorded at 1 ms by default; at 10 ms it aliases into a
    sample-to-sample alternation."""
    from vsps_toolbox.linear.linearize import linearize

    case = ieee24("vsps", plant="detailed")
    assert case.plant.record_dt == pytest.approx(1e-3)
    ev = np.linalg.eigvals(linearize(case.plant).A)
    pair = ev[np.argmax(np.abs(ev.imag))]
    f_mode, tau = abs(pair.imag) / (2 * np.pi), -1.0 / pair.real
    assert 55.0 < f_mode < 62.0 and 0.1 < tau < 1.0

    def ripple(res):
        w = int(round(0.05 / (res.t[1] - res.t[0])))
        return res["P_e[1]"] - np.convolve(res["P_e[1]"], np.ones(w) / w, mode="same")

    res = simulate(case.plant, case.controllers, case.scenario, 1.2, progress=False)
    assert res.t[1] - res.t[0] == pytest.approx(1e-3)
    r, t = ripple(res), res.t
    sel = (t > 0.05) & (t < 1.1)
    spec = np.abs(np.fft.rfft(r[sel] - r[sel].mean()))
    f_peak = np.fft.rfftfreq(int(sel.sum()), 1e-3)[1 + np.argmax(spec[1:])]
    assert abs(f_peak - f_mode) < 2.0
    early, late = (np.ptp(r[(t > a) & (t < a + 0.3)]) for a in (0.1, 0.6))
    assert 1e-4 < early < 1e-3  # the ~3e-4 pu the 10 ms figure showed as chatter
    assert np.exp(0.5 / tau) / 2 < early / late < 2 * np.exp(0.5 / tau)  # decays as the mode
    coarse = simulate(case.plant, case.controllers, case.scenario, 1.2, progress=False,
                      record_dt=0.01)
    d = np.diff(coarse["P_e[1]"][(coarse.t > 0.05) & (coarse.t < 1.1)])
    assert np.mean(np.sign(d[1:]) != np.sign(d[:-1])) > 0.5  # aliased: alternates


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.update(extra=1), "unknown key 'extra'; valid: d_sys, h_extra, frequency_hz, [[group]]"),
    (lambda d: d["group"][0].update(colour="red"), "[[group]] 1 has unknown key 'colour'"),
    (lambda d: d["group"][1].pop("capacity_mw"), "[[group]] 2 is missing 'capacity_mw'"),
    (lambda d: d.update(group=[]), "a grid needs at least one [[group]]"),
    (lambda d: d.update(d_sys=-0.1), "d_sys = -0.1 must be >= 0"),
    (lambda d: d["group"][0].update(dispatch_mw=1e4), "dispatch_mw = 10000 outside [0, 80] MW"),
    (lambda d: d["group"][0].update(params={"t9": 1.0}), "unknown parameter 't9' for kind steam"),
])
def test_grid_files_are_validated_with_the_key_and_the_group(tmp_path, edit, message):
    import tomli_w

    from vsps_toolbox.errors import ParameterError

    path = ieee24_grid().to_toml(tmp_path / "grid.toml")
    import tomllib

    doc = tomllib.loads(path.read_text())
    edit(doc)
    path.write_text(tomli_w.dumps(doc))
    with pytest.raises(ParameterError) as err:
        GridParameters.from_toml(path)
    assert message in str(err.value) and str(path) in str(err.value)
    with pytest.raises(ValueError, match="cannot read a grid"):
        GridParameters.from_toml(tmp_path / "missing.toml")


def test_grid_file_values_reach_the_grid(tmp_path):
    """Every field written is the one read back (each one changed from its default)."""
    from vsps_toolbox.models.grid import GenerationGroup

    grid = GridParameters((GenerationGroup("g", "hydro", 120.0, 60.0, 3.3, (4, 9),
                                           {"r": 0.04, "t_w": 1.1}),
                           GenerationGroup("b", "battery", 50.0, 0.0, 0.0, (2,), {"r": 0.03})),
                          d_sys=0.7, h_extra=1.5)
    back = GridParameters.from_toml(grid.to_toml(tmp_path / "g.toml"))
    assert back == grid
    assert back.h_sys == pytest.approx(1.5 + 3.3 * 120.0 / 100.0)  # the battery has no inertia
    # droop shares: HYGOV's gate droop r acts through a_t, its turbine damping d_turb at the
    # dispatch's gate g0 = 0.5/1.2 + 0.08 adds; the battery's droop acts directly
    hydro = 1.2 * (1.2 / 0.04 + 0.2 * (0.5 / 1.2 + 0.08))
    assert back.groups[0].droop_share == pytest.approx(hydro, rel=1e-12)
    assert back.groups[1].droop_share == pytest.approx(0.5 / 0.03)
    assert back.droop_sum == pytest.approx(hydro + 0.5 / 0.03)


def test_power_droop_of_every_kind():
    from vsps_toolbox.models.grid import DEFAULTS, GenerationGroup

    d = DEFAULTS
    expect = {"steam": d["steam"]["r"], "steam_reheat": d["steam_reheat"]["r"],
              "battery": d["battery"]["r"],
              "hydro": 1.0 / (d["hydro"]["a_t"] / d["hydro"]["r"] + d["hydro"]["d_turb"]
                              * (0.5 / d["hydro"]["a_t"] + d["hydro"]["q_nl"])),
              "low_order_reheat": d["low_order_reheat"]["r"] / d["low_order_reheat"]["k_m"],
              "ieeeg1": 1.0 / (d["ieeeg1"]["k"] * (d["ieeeg1"]["k1"] + d["ieeeg1"]["k3"]
                                                   + d["ieeeg1"]["k5"])),
              "wind": float("inf"), "solar": float("inf")}
    for kind, droop in expect.items():
        g = GenerationGroup("x", kind, 100.0, 50.0, 1.0)
        assert g.power_droop == pytest.approx(droop)
        assert g.synchronous == (kind not in ("battery", "wind", "solar"))
        assert g.droop_share == (0.0 if droop == float("inf") else pytest.approx(1.0 / droop))


def test_the_lazy_exports_resolve_and_unknown_names_fail():
    import vsps_toolbox
    import vsps_toolbox.controllers as c

    for name in c.__all__:
        assert name == "CONTROLLERS" or getattr(c, name).__name__ == name
    assert set(c.__all__) <= set(dir(c))
    with pytest.raises(AttributeError, match="has no attribute 'Nope'"):
        c.Nope  # noqa: B018
    for name in vsps_toolbox.__all__:
        getattr(vsps_toolbox, name)
    with pytest.raises(AttributeError):
        vsps_toolbox.Nope  # noqa: B018


@pytest.mark.parametrize("power", [0.3, 0.9])
def test_detailed_plant_reports_part_load_as_the_reduced_plant_does(stock, power):
    """The detailed plant's steady state keeps the speed it was built at and says whether that
    speed is the range's end (part load), as the reduced plant does."""
    mw = power * stock.unit.rated_power_mw
    reduced = build_plant(ieee24_grid(), [stock], [mw], "vsps")
    detailed = build_plant(ieee24_grid(), [stock], [mw], "vsps", "detailed")
    assert detailed.unit_ops[0].speed_limited == reduced.unit_ops[0].speed_limited
    assert detailed.unit_ops[0].omega_r == pytest.approx(reduced.unit_ops[0].omega_r, abs=1e-12)
    assert reduced.unit_ops[0].speed_limited is (power == 0.3)


@pytest.mark.parametrize("kind", ["vsps", "fsps"])
def test_a_cached_model_at_a_new_point_equals_a_fresh_build(stock, kind):
    """Plants of one structure share their model's equations (built once); each point gets its
    own values. At a second operating point the cached model's values and its dynamics equal
    those of a model built from scratch there."""
    from vsps_toolbox.models import plant as plant_module

    grid = ieee24_grid()
    build_plant(grid, [stock, stock], [150.0, 150.0], kind)          # fills the cache
    cached = build_plant(grid, [stock, stock], [210.0, 190.0], kind)  # from it
    plant_module._MODELS.clear()
    fresh = build_plant(grid, [stock, stock], [210.0, 190.0], kind)
    assert cached.model is not fresh.model
    for a, b in ((cached.x0, fresh.x0), (cached.u0, fresh.u0), (cached.model.p0, fresh.model.p0)):
        assert np.array_equal(a, b)
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = fresh.x0 * (1 + 0.01 * rng.standard_normal(fresh.x0.size))
        u = fresh.u0 + 0.01 * rng.standard_normal(fresh.u0.size)
        f1, h1, A1, *_ = cached.model.linearization(x, u)
        f2, h2, A2, *_ = fresh.model.linearization(x, u)
        assert np.allclose(f1, f2, rtol=1e-12, atol=1e-14) and np.allclose(A1, A2, rtol=1e-12)
    # the plants' values are their own: changing one leaves the other and the cache alone
    cached.model.p0[:] = 0.0
    again = build_plant(grid, [stock, stock], [210.0, 190.0], kind)
    assert np.array_equal(again.model.p0, fresh.model.p0)


def test_recording_does_not_perturb_the_run():
    """Recording instants between breakpoints come from CVODES in the same call (it stops at
    each, without a restart): the states at the controllers' samples are the same for any
    recording interval to the integrator's tolerance, and so are the instants between them
    recorded at 1 ms and at 5 ms."""
    case = ieee24("vsps", "vic", plant="detailed")
    runs = {dt: simulate(case.plant, case.controllers, case.scenario, 0.5, progress=False,
                         record_dt=dt) for dt in (0.001, 0.005, 0.01)}
    names = case.plant.model.states
    X = {dt: np.array([r[n] for n in names]).T for dt, r in runs.items()}
    # every 10 ms, a controller sample: there the three runs hold the same state
    on = {dt: np.isclose(np.round(r.t / 0.01), r.t / 0.01, rtol=0, atol=1e-9)
          for dt, r in runs.items()}
    tol = 1e-6  # pu: the states' size times rtol = 1e-7, with margin for 50 samples
    np.testing.assert_allclose(X[0.001][on[0.001]], X[0.01][on[0.01]], rtol=0, atol=tol)
    np.testing.assert_allclose(X[0.005][on[0.005]], X[0.01][on[0.01]], rtol=0, atol=tol)
    # between samples: the 5 ms instants, interpolated in both runs, agree to the tolerance
    assert len(runs[0.001].t) == 501 and len(runs[0.005].t) == 101
    mid = np.isclose(np.round(runs[0.001].t / 0.005), runs[0.001].t / 0.005, rtol=0, atol=1e-9)
    np.testing.assert_allclose(X[0.001][mid], X[0.005], rtol=0, atol=tol)
    # and the inputs recorded between samples are the held ones
    u = runs[0.001]["P_ref[1]"]
    assert np.all(u[1:10] == u[0]) and np.all(u[11:20] == u[10])
    # the instants inside an interval are the trajectory from its start with the inputs held
    # (SciPy's BDF from the recorded state, an independent integration)
    from scipy.integrate import solve_ivp

    m, r = case.plant.model, runs[0.001]
    k0 = int(np.argmin(np.abs(r.t - 0.05)))
    U = np.array([r[n][k0] for n in m.inputs])
    sol = solve_ivp(lambda _t, x: np.asarray(m.f(x, U, m.p0)).ravel(), (0.0, 0.01),
                    X[0.001][k0], method="BDF", rtol=1e-10, atol=1e-12,
                    jac=lambda _t, x: m.linearization(x, U)[2],
                    t_eval=np.arange(1, 10) * 1e-3)
    np.testing.assert_allclose(X[0.001][k0 + 1:k0 + 10], sol.y.T, rtol=0, atol=tol)


def test_a_run_uses_one_blas_thread_and_restores_the_callers_setting():
    """The plant's and the controllers' matrices are small: BLAS runs on one thread while a
    run lasts (the tuned AMPC's step took 215 ms with OpenBLAS on two threads, 85 ms on
    one), seen by a controller's step; afterwards the caller's setting is back."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from vsps_toolbox.cases import ieee24

    def blas_threads():
        return sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})

    case = ieee24("vsps", "vic")
    seen = []
    step = case.controllers[0].step

    def watched(t, y):
        if not seen:
            seen.append(blas_threads())
        return step(t, y)

    case.controllers[0].step = watched
    with threadpool_limits(2, user_api="blas"):
        before = blas_threads()
        simulate(case.plant, case.controllers, case.scenario, 0.05, progress=False)
        assert seen == [[1]]
        assert blas_threads() == before
