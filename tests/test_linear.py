"""Linear analysis: linearization, transfer functions, modes, margins, sweeps."""

import dataclasses
import json
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import control
import numpy as np
import pytest

from tests.cli_run import run as run_in_process
from vsps_toolbox.cases import ieee24, ieee24_grid
from vsps_toolbox.controllers import FSPSGovernor, analysis_controllers
from vsps_toolbox.linear import (
    AnalysisPoint,
    analyze_point,
    closed_loop,
    gate_to_power,
    grid_points,
    linearize,
    load_to_frequency,
    loop_margins,
    loop_transfer,
    modes,
    power_command_to_power,
    rotor_voltage_to_power,
    sweep,
    track_modes,
    unit_controllers,
)
from vsps_toolbox.models import build_plant
from vsps_toolbox.simulation import simulate


@pytest.mark.parametrize("kind", ["vsps", "fsps"])
def test_exact_jacobians_equal_python_controls_finite_differences(kind):
    plant = ieee24(kind).plant
    m = plant.model
    lin = linearize(plant)
    nl = control.nlsys(lambda t, x, u, params: np.asarray(m.f(x, u, m.p0)).ravel(),
                       lambda t, x, u, params: np.asarray(m.h(x, u, m.p0)).ravel(),
                       states=len(m.states), inputs=len(m.inputs), outputs=len(m.outputs))
    fd = control.linearize(nl, plant.x0, plant.u0, eps=1e-7)
    for a, b in ((lin.A, fd.A), (lin.B, fd.B), (lin.C, fd.C), (lin.D, fd.D)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
    assert list(lin.state_labels) == m.states and "P_load" in lin.input_labels
    assert "omega_r[1]" in lin.output_labels


def test_gate_to_power_is_the_classical_water_column(stock):
    """One unit, no losses, no shared conduit: P_m/G = (1 - G0 T_w s)/(1 + G0 T_w s / 2)."""
    hyd = dataclasses.replace(stock.hydraulics, f_p=0.0, t_wc=0.0)
    unit = dataclasses.replace(stock, hydraulics=hyd)
    plant = build_plant(ieee24_grid(), [unit], [200.0], "fsps")
    g0 = plant.unit_ops[0].G
    tf = gate_to_power(plant)
    z, p = control.zeros(tf), control.poles(tf)
    assert z.real == pytest.approx([1 / (g0 * hyd.t_w)], rel=1e-9)  # non-minimum phase
    assert p.real == pytest.approx([-2 / (g0 * hyd.t_w)], rel=1e-9)
    assert float(control.dcgain(tf)) == pytest.approx(1.0, rel=1e-9)


def test_gate_to_power_couples_units_on_the_shared_penstock():
    tf = gate_to_power(ieee24("vsps").plant)
    assert tf.ninputs == 2 and tf.noutputs == 2
    # opening unit 1's gate draws water through the shared conduit: unit 2's power dips
    resp = control.step_response(tf, T=np.linspace(0, 2, 201))
    assert resp.outputs[1, 0, 1:20].min() < -1e-3
    dc = control.dcgain(tf)
    assert abs(dc[1, 0]) < 1e-9 * abs(dc[0, 0])  # no shared-conduit loss: no coupling at DC


def test_power_loop_and_eq12(stock):
    pl = power_command_to_power(stock, ieee24_grid())
    assert float(control.dcgain(pl)) == pytest.approx(1.0, abs=0.02)  # rotor losses ~1 %
    t = np.linspace(0, 0.4, 4001)
    y = control.step_response(pl, T=t).outputs.ravel()
    t63 = t[np.argmax(y >= 0.632 * y[-1])]
    assert t63 == pytest.approx(stock.dfim.t_p, abs=0.005)  # the closed loop is ~1/(t_p s + 1)
    tf12 = rotor_voltage_to_power(stock, 0.8, 0.9)
    k = stock.dfim.l_m * 0.9 / (stock.dfim.l_s * stock.dfim.r_r)
    assert float(control.dcgain(tf12)) == pytest.approx(k, rel=1e-12)
    t_r = stock.dfim.sigma * stock.dfim.l_r / (stock.dfim.r_r * stock.omega_b)
    assert control.poles(tf12)[0].real == pytest.approx(-1 / t_r, rel=1e-12)


@pytest.mark.parametrize("kind", ["fsps", "vsps"])
def test_linear_closed_loop_matches_the_nonlinear_simulation(kind):
    """A 3 MW load step: the linear P_load -> omega_pcc against the simulator (with the discrete
    controllers at 10 ms); measured agreement: a few per cent of the peak deviation."""
    case = ieee24(kind, load_step_mw=1.0)
    res = simulate(case.plant, case.controllers, case.scenario, 10.0, progress=False)
    lin = load_to_frequency(case.plant, case.controllers)
    y = control.step_response(lin * 0.03, T=res.t).outputs.ravel()
    dw = res["omega_pcc"] - 1.0
    err = np.max(np.abs(y - dw)) / np.max(np.abs(dw))
    assert err < 0.05, err


def test_modes_participation_and_damping():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])  # omega_n = 2, zeta = 0.1
    sys = control.ss(A, [[0], [1]], [[1, 0]], 0, states=["x", "v"])
    (m,) = modes(sys)
    assert m.frequency_hz == pytest.approx(np.sqrt(4 - 0.04) / (2 * np.pi))
    assert m.damping == pytest.approx(0.1)
    assert sum(m.participation.values()) == pytest.approx(1.0)
    assert m.to_dict()["dominant_states"] == ["x", "v"] or set(m.dominant_states()) == {"x", "v"}
    fsps = ieee24("fsps")
    cl = load_to_frequency(fsps.plant, fsps.controllers)
    ms = modes(cl)
    em = [x for x in ms if x.frequency_hz > 1.0][0]  # the electromechanical mode of the FSPS
    assert set(em.dominant_states()) & {"delta[1]", "delta[2]", "omega_r[1]", "omega_r[2]"}


def test_mode_tracking_follows_crossing_modes():
    def sysk(a):
        return control.ss(np.diag([-1.0 - a, -2.0 + a]), np.eye(2), np.eye(2), 0,
                          states=["a", "b"])

    lists = [modes(sysk(a)) for a in np.linspace(0, 2, 9)]
    order = track_modes(lists)
    first = lists[0][order[0, 0]]
    last = lists[-1][order[-1, 0]]
    assert max(first.participation, key=first.participation.get) == \
        max(last.participation, key=last.participation.get)


def test_loop_margins_against_known_values():
    s = control.tf("s")
    L = control.ss(4 / (s + 1) ** 3)  # -180 deg at sqrt(3): |L| = 0.5 -> GM = 2 (6.02 dB)
    m = loop_margins(L)
    assert m.gm_db == pytest.approx(20 * np.log10(2), abs=1e-3)
    w = np.logspace(-3, 3, 20000)
    fr = np.asarray(control.frequency_response(L, w).complex).ravel()
    assert m.sm == pytest.approx(np.min(np.abs(1 + fr)), rel=1e-3)
    # disk margin: alpha = 1 / max |S - T|/2 ... = 1/||(1 - L)/(2(1 + L))|| for skew 0
    alpha = 1 / np.max(np.abs((1 - fr) / (2 * (1 + fr))))
    assert m.disk == pytest.approx(alpha, rel=2e-2)
    # gain crossover: 4 / (1 + w^2)^(3/2) = 1
    assert m.wc == pytest.approx(np.sqrt(4 ** (2 / 3) - 1), rel=1e-3)


@pytest.mark.parametrize("kind, controller", [("fsps", "governor"), ("vsps", "governor"),
                                              ("vsps", "vic")])
def test_a_loop_opened_at_one_actuator_closes_back_into_the_closed_loop(kind, controller):
    """Opening the loop at unit 1's gate command with every other controller closed (VIC's
    power command of the same unit too), then closing it with unit feedback, gives back the
    closed loop: the same eigenvalues."""
    case = ieee24(kind, controller)
    lin = linearize(case.plant)
    ctr = unit_controllers(case.plant, case.controllers)
    L = loop_transfer(lin, ctr, "G_ref[1]")
    assert L.ninputs == 1 and L.noutputs == 1
    closed = control.feedback(L, 1)
    cl = closed_loop(lin, ctr, ["P_load"], ["omega_pcc"])
    a = np.sort_complex(np.linalg.eigvals(closed.A))
    b = np.sort_complex(np.linalg.eigvals(cl.A))
    assert a.shape == b.shape
    assert np.allclose(a, b, rtol=1e-6, atol=1e-8)


def test_governor_loops_have_healthy_margins(stock):
    for kind, loop_pm in (("fsps", 60.0), ("vsps", 30.0)):
        case = ieee24(kind)
        plant = case.plant
        lin = linearize(plant)
        ctr = unit_controllers(plant, case.controllers)
        assert all(c.dt == 0 for c in ctr)  # continuous laws: dt = 0
        m = loop_margins(loop_transfer(lin, ctr, "G_ref[1]"))
        assert m.pm_deg > loop_pm and m.gm_db > 6.0 and 0.3 < m.disk < 2.0
        cl = closed_loop(lin, ctr, ["P_load"], ["omega_pcc"])
        assert max(control.poles(cl).real) < 0


def test_fsps_governor_object_holds_its_permanent_droop(stock):
    """The sampled governor on an ideal servo (G = G_ref) at a held speed 1 - dw: its gate
    settles dw / r_p above the dispatch (e = -dw - r_p dG = 0); the integral alone would
    wind up without end."""
    gov = FSPSGovernor(stock, 1, sample_time=0.01)
    g0, dw = 0.7, 0.004
    gov.reset({"omega_r[1]": 1.0, "G[1]": g0}, {"G_ref[1]": g0})
    g = g0
    for k in range(200_000):  # 2000 s, 10 time constants (1 + r_p k_p) / (r_p k_i) = 200 s
        g = gov.step(0.01 * k, {"omega_r[1]": 1.0 - dw, "G[1]": g})["G_ref[1]"]
    assert g - g0 == pytest.approx(dw / stock.fsps.r_p, rel=1e-4)  # e^-10 left
    # and the first sample is the proportional part with half a trapezoid of the integral
    gov.reset({"omega_r[1]": 1.0, "G[1]": g0}, {"G_ref[1]": g0})
    first = gov.step(0.0, {"omega_r[1]": 1.0 - dw, "G[1]": g0})["G_ref[1]"]
    p = stock.fsps
    assert first - g0 == pytest.approx((p.k_p + p.k_i * 0.01 / 2) * dw, rel=1e-12)


def test_vic_object_droop_and_inertia_terms(stock):
    """The VIC's two terms from the controller object: a held frequency deviation gives
    dP* = -k_d domega (the filter settled), a frequency ramp -a t gives dP* -> k_vi a + the
    droop's share; its linear equivalent has the droop as its DC gain."""
    from vsps_toolbox.controllers import VIC, VICSettings

    p_set, g0, w0 = 0.72, 0.74, 0.9115
    for k_vi, k_d in ((0.0, 4.0), (6.0, 0.0)):
        vic = VIC(stock, 1, p_set, VICSettings(k_vi=k_vi, k_d=k_d, t_f=0.03), sample_time=0.01)
        vic.reset({"omega_pcc": 1.0, "omega_r[1]": w0}, {"P_ref[1]": p_set, "G_ref[1]": g0})
        a, dw = 0.01, -0.002  # pu/s ramp, pu deviation
        for k in range(300):  # 3 s: 100 filter time constants
            t = 0.01 * k
            w = 1.0 + (dw if k_d else -a * t)
            out = vic.step(t, {"omega_pcc": w, "omega_r[1]": w0})
        dp = out["P_ref[1]"] - p_set
        if k_d:
            assert dp == pytest.approx(-k_d * dw, rel=1e-9)
        else:  # Tustin: the derivative of a sampled ramp is exact
            assert dp == pytest.approx(k_vi * a, rel=1e-9)
    lin = VIC(stock, 1, p_set, VICSettings(k_vi=6.0, k_d=4.0)).linear_equivalent()
    # omega_pcc -> P_ref[1] at low frequency (the speed governor's integrator makes the system's
    # DC gain infinite on its own channels)
    assert np.real(lin(1e-9j)[0, 0]) == pytest.approx(-4.0, rel=1e-6)
    assert lin.dt == 0 and list(lin.output_labels) == ["P_ref[1]", "G_ref[1]"]


@pytest.mark.slow
@pytest.mark.parallel
def test_sweep_serial_process_pool_and_dask_agree(stock):
    pts = grid_points([0.8, 0.9], [0.95, 1.1])
    serial = sweep(stock, pts, ieee24_grid(), analysis_controllers, progress=False)
    with ProcessPoolExecutor(2) as ex:
        pooled = sweep(stock, pts, ieee24_grid(), analysis_controllers, executor=ex,
                       progress=False)
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = sweep(stock, pts, ieee24_grid(), analysis_controllers, executor=client,
                     progress=False)
    for other in (pooled, dask):
        for a, b in zip(serial.results, other.results, strict=True):
            assert a["point"] == b["point"]
            assert a["margins"] == b["margins"]
    t = serial.table
    assert len(t) == 4 and {"G_ref[1].pm_deg", "min_damping"} <= set(t.columns)


def test_infeasible_points_are_reported_not_raised(stock):
    r = analyze_point(stock, AnalysisPoint(power=1.0, omega_r=0.85), ieee24_grid(),
                      analysis_controllers)
    assert r["ok"] is False and "no steady state" in r["error"] or "gate" in r["error"]


@pytest.mark.cli
def test_cli_analyze(tmp_path):
    f = tmp_path / "a.json"
    p = subprocess.run([sys.executable, "-m", "vsps_toolbox.cli", "analyze", "paper-250MW",
                        "--power", "0.8:0.9:2", "--speed", "0.95:1.05:2", "--json", str(f),
                        "--out", str(tmp_path / "rep"), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    doc = json.loads(f.read_text())
    assert len(doc) == 4
    pt = doc[0]
    assert {"power", "omega_r"} <= set(pt["point"])
    assert {"real", "imag", "frequency_hz", "damping", "dominant_states"} <= set(pt["modes"][0])
    assert {"gm_db", "pm_deg", "sm", "disk"} <= set(pt["margins"]["G_ref[1]"])
    for name in ("points.csv", "poles.png", "bode.png", "margins_G_ref1_pm_deg.png"):
        assert (tmp_path / "rep" / name).exists(), name
    bad = run_in_process("analyze", "paper-250MW", "--power", "0.8:x:2")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_unstable_points_strict_json_and_bad_points_are_rows(stock):
    grid = ieee24_grid()
    res = sweep(stock, [AnalysisPoint(power=1.0, omega_r=1.05), AnalysisPoint(power=0.8),
                        AnalysisPoint(power=0.8, head=0.0), AnalysisPoint(power=0.8,
                                                                          gains={"k_i": 1.0})],
                grid, analysis_controllers, progress=False)
    unstable, good, bad_head, bad_gain = res.results
    assert unstable["ok"] and not unstable["closed_loop_stable"]
    assert all(np.isnan(v) for v in unstable["margins"]["G_ref[1]"].values())
    assert good["closed_loop_stable"] and good["margins"]["G_ref[1]"]["pm_deg"] > 30
    assert not bad_head["ok"] and "h_0 = 0" in bad_head["error"]
    assert not bad_gain["ok"] and "takes no settings" in bad_gain["error"]
    doc = json.loads(res.to_json())  # strict JSON: NaN and inf are null
    assert doc[0]["margins"]["G_ref[1]"]["pm_deg"] is None
    coords, lam = sweep(stock, grid_points([0.8], [0.9, 0.95, 1.0]), grid,
                        analysis_controllers, progress=False).tracked_eigenvalues()
    assert lam.shape[0] == 3 and lam.shape[1] == len(linearize(ieee24("vsps").plant).A) + 2


def test_vic_acts_through_the_optimizers_feedforward(stock):
    grid = ieee24_grid()
    base = analyze_point(stock, AnalysisPoint(power=0.8), grid, analysis_controllers)
    with_vic = analyze_point(stock, AnalysisPoint(power=0.8, controller="vic",
                                                  gains={"k_vi": 2.0, "k_d": 5.0}),
                             grid, analysis_controllers)
    assert with_vic["point"]["controller"] == "vic"
    assert {"G_ref[1]", "P_ref[1]"} <= set(with_vic["margins"]) and "P_ref[1]" not in \
        base["margins"]
    # a power command that moves moves the gate and speed references too: the speed loop changes
    assert with_vic["margins"]["G_ref[1]"] != base["margins"]["G_ref[1]"]
    # VIC adds inertia-like response: the load-to-frequency gain at 1 rad/s drops
    k = np.argmin(np.abs(np.logspace(-3, 2, 120) - 1.0))
    assert with_vic["bode"]["mag"][k] < base["bode"]["mag"][k]
