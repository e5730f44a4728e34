"""The governors' linear laws integrated with the plant (``simulate(..., laws="continuous")``):
against an independent integration, against the 100 Hz sampled laws, and their errors."""

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vsps_toolbox.cases import ieee24
from vsps_toolbox.controllers import ContinuousLaw, SampledLTI
from vsps_toolbox.errors import ParameterError
from vsps_toolbox.linear import vsps_speed_governor
from vsps_toolbox.simulation import InputStep, Noise, Scenario, simulate


def test_the_fsps_governors_in_continuous_time_equal_an_independent_integration():
    """The case study's FSPS closed loop with the governors integrated with the plant equals
    SciPy's Radau (2 s) on the same loop written from the governor's block diagram
    (``e = -(omega_r - 1) - r_p (G - G_0)``, ``G_ref = G_0 + k_p e + k_i int e``), not from
    the law the controller hands over."""
    case = ieee24("fsps", "fsps")
    plant, m = case.plant, case.plant.model
    T = 2.0
    res = simulate(plant, case.controllers, case.scenario, T, progress=False,
                   laws="continuous", rtol=1e-9, atol=1e-11)
    assert res.meta["continuous_laws"] == ["fsps_governor[1]", "fsps_governor[2]"]

    u = dict(zip(m.inputs, plant.u0.tolist(), strict=True))
    for e in case.scenario.events:
        e.apply(u)
    u0 = np.array([u[n] for n in m.inputs])
    idx = [(m.index("input", f"G_ref[{i}]"), m.index("state", f"omega_r[{i}]"),
            m.outputs.index(f"G[{i}]"), plant.u0[m.index("input", f"G_ref[{i}]")], unit.fsps)
           for i, unit in enumerate(plant.units, start=1)]
    n = len(m.states)

    def rhs(_t, z):
        x, ints = z[:n], z[n:]
        y = np.asarray(m.h(x, u0, m.p0)).ravel()
        uu, de = u0.copy(), []
        for k, (iu, iw, ig, g0, p) in enumerate(idx):
            e = -(x[iw] - 1.0) - p.r_p * (y[ig] - g0)
            uu[iu] = g0 + p.k_p * e + p.k_i * ints[k]
            de.append(e)
        return np.concatenate([np.asarray(m.f(x, uu, m.p0)).ravel(), de])

    sol = solve_ivp(rhs, (0.0, T), np.concatenate([plant.x0, np.zeros(len(idx))]),
                    method="Radau", rtol=1e-10, atol=1e-12)
    x_ref = sol.y[:n, -1]
    x_ours = np.array([res[s][-1] for s in m.states])
    assert np.max(np.abs(x_ours - x_ref)) < 1e-7
    # the recorded gate commands are the laws' outputs, not the held steady values
    for iu, iw, ig, g0, p in idx:
        name = m.inputs[iu]
        e = -(x_ref[iw] - 1.0) - p.r_p * (np.asarray(m.h(x_ref, u0, m.p0)).ravel()[ig] - g0)
        k = idx.index((iu, iw, ig, g0, p))
        assert res[name][-1] == pytest.approx(g0 + p.k_p * e + p.k_i * sol.y[n + k, -1],
                                              abs=1e-7)
        assert abs(res[name][-1] - g0) > 1e-3


@pytest.mark.parametrize(("kind", "controller"), [("fsps", "fsps"), ("vsps", "governor")])
def test_continuous_governors_give_the_sampled_run_within_the_sampling_effect(kind, controller):
    """The 100 Hz Tustin laws and their continuous originals give the same run to within the
    sampling's effect: on the FSPS case's load step the grid frequency within 2e-5 pu
    (measured 3.5e-6 pu, while the dip is 1.5e-2 pu); on the VSPS units, whose speed the grid
    does not reach at constant power, after a 0.01 pu power-command step of unit 1, its speed
    within 2e-5 pu (measured 8.3e-6 pu; the dip 1.1e-2 pu). No event, no motion: the steady
    state holds."""
    def scenario(case):
        if kind == "fsps":
            return case.scenario
        k = case.plant.model.index("input", "P_ref[1]")
        return Scenario("P_ref step", (InputStep(0.0, "P_ref[1]", case.plant.u0[k] + 0.01),))
    runs = {}
    for laws in ("sampled", "continuous"):
        case = ieee24(kind, controller)
        runs[laws] = simulate(case.plant, case.controllers, scenario(case), 10.0,
                              progress=False, laws=laws)
    a, b = runs["sampled"], runs["continuous"]
    assert a.meta["continuous_laws"] == []
    assert len(b.meta["continuous_laws"]) == 2
    np.testing.assert_array_equal(a.t, b.t)
    signal = "omega_pcc" if kind == "fsps" else "omega_r[1]"
    assert np.max(np.abs(a[signal] - b[signal])) < 2e-5
    assert np.ptp(a[signal]) > 1e-2
    assert np.max(np.abs(a["G_ref[1]"] - b["G_ref[1]"])) < 1e-3
    assert np.ptp(b["G_ref[1]"]) > 5e-3  # the gate command moves in the continuous run

    case = ieee24(kind, controller)
    quiet = simulate(case.plant, case.controllers, Scenario("none", ()), 2.0, progress=False,
                     laws="continuous")
    x0 = case.plant.x0
    assert max(np.max(np.abs(quiet[s] - x0[k]))
               for k, s in enumerate(case.plant.model.states)) < 1e-8


def test_the_continuous_state_gives_the_tustin_output():
    """After the discrete law has run, the continuous state handed over has the same output at
    zero input (Tustin: C_d = C (I - A T/2)^-1), on a one- and a two-state law."""
    two = control.ss([[-2.0, 1.0], [0.0, -0.5]], [[1.0], [0.3]], [[1.0, -2.0]], [[0.1]])
    for sys in (vsps_speed_governor(ieee24().plant.units[0], 1), two):
        law = SampledLTI(sys, 0.01)
        for v in (0.02, -0.01, 0.005):
            law.step(np.array([v] * sys.ninputs))
        xc = law.continuous_state()
        assert np.asarray(sys.C) @ xc == pytest.approx(law.C @ law.x, abs=1e-14)
        assert np.abs(law.C @ law.x).max() > 1e-6
    assert not np.allclose(xc, law.x)  # a state matrix: not the discrete state itself


def test_folded_laws_keep_what_cannot_be_folded_sampled_and_reject_what_is_wrong():
    case = ieee24("vsps", "ampc")
    a = simulate(case.plant, case.controllers, case.scenario, 0.5, progress=False)
    case = ieee24("vsps", "ampc")
    b = simulate(case.plant, case.controllers, case.scenario, 0.5, progress=False,
                 laws="continuous")
    assert b.meta["continuous_laws"] == []  # the AMPC has no continuous form: sampled
    np.testing.assert_array_equal(a["omega_pcc"], b["omega_pcc"])

    case = ieee24("fsps", "fsps")
    with pytest.raises(ParameterError, match="laws = 'fast'"):
        simulate(case.plant, case.controllers, case.scenario, 1.0, progress=False, laws="fast")
    with pytest.raises(ParameterError, match="noise"):
        simulate(case.plant, case.controllers, case.scenario, 1.0, progress=False,
                 laws="continuous", noise=Noise({"omega_r[1]": 1e-4}))
    with pytest.raises(ParameterError, match="dt = 0.01"):
        ContinuousLaw(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.01),
                      np.zeros(1), np.zeros(1), np.zeros(1))
    with pytest.raises(ParameterError, match="y_ref has shape"):
        ContinuousLaw(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]]),
                      np.zeros(2), np.zeros(1), np.zeros(1))


def test_cli_simulate_with_continuous_laws(tmp_path):
    """`vsps simulate --laws continuous` runs the folded governors and says so in its report;
    a bad value is a one-line error."""
    import json

    from tests.cli_run import run as run_in_process

    f = tmp_path / "r.json"
    p = run_in_process("simulate", "ieee24", "--kind", "fsps", "--duration", "3", "--laws",
                       "continuous", "--json", str(f), "--quiet")
    assert p.returncode == 0, p.stderr
    assert "integrated in continuous time: fsps_governor[1], fsps_governor[2]" in p.stdout
    doc = json.loads(f.read_text())
    assert doc["continuous_laws"] == ["fsps_governor[1]", "fsps_governor[2]"]
    import jsonschema

    from vsps_toolbox.simulation.metrics import report_schema

    jsonschema.validate(doc, report_schema())
    bad = run_in_process("simulate", "ieee24", "--laws", "smooth")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def _vic_blocks(vic, xi, y):
    """The VIC's outputs and state derivatives from its sampled blocks in Python (the guard,
    the clip, the optimizer itself, the continuous matrices): what its continuous law must
    equal, up to the optimizer's table."""
    sv, sg = vic.law.sys, vic.governor.law.sys
    nv = sv.nstates
    xv, xg = xi[:nv], xi[nv:]
    dw = np.array([y[0] - 1.0])
    dp = float((np.asarray(sv.C) @ xv + np.asarray(sv.D) @ dw)[0])
    dp *= vic.guard(y[1], dp)
    p_cmd = vic.governor.power_command(dp)
    w_opt, g_ff = vic.governor.optimum(p_cmd)
    e = np.array([y[1] - w_opt])
    g_ref = float(g_ff + (np.asarray(sg.C) @ xg + np.asarray(sg.D) @ e)[0])
    rates = np.concatenate([np.asarray(sv.A) @ xv + np.asarray(sv.B) @ dw,
                            np.asarray(sg.A) @ xg + np.asarray(sg.B) @ e])
    return rates, np.array([p_cmd, g_ref])


def test_the_vic_law_in_continuous_time_is_its_sampled_blocks():
    """At random states and measurements, among them a rotor inside the speed guard's band
    and commands the converter's range clips, the continuous VIC's CasADi expressions equal
    its Python blocks (1e-6 pu: the optimizer's table)."""
    import casadi as ca

    case = ieee24("vsps", "vic")
    vic = case.controllers[0]
    plant, m = case.plant, case.plant.model
    y0 = plant.outputs_at(plant.x0, plant.u0)
    u0 = dict(zip(m.inputs, plant.u0.tolist(), strict=True))
    vic.reset({k: y0[k] for k in vic.measurements}, {k: u0[k] for k in vic.outputs})
    law = vic.continuous_law()
    assert law.nstates == 2 and law.x0.shape == (2,)
    xi, y = ca.SX.sym("xi", 2), ca.SX.sym("y", 2)
    F = ca.Function("law", [xi, y], [law.derivative(xi, y), law.output(xi, y)])
    rng = np.random.default_rng(5)
    floor = vic.unit.dfim.speed_min
    points = [(rng.normal(0, 0.02, 2), [1.0 + rng.normal(0, 0.004), rng.uniform(0.85, 1.0)])
              for _ in range(40)]
    points += [(np.array([0.0, 0.0]), [0.99, floor + 0.005]),   # inside the guard band
               (np.array([0.0, 0.0]), [0.97, 0.95]),            # the clip at p_max
               (np.array([0.0, 0.0]), [1.03, 0.95])]            # the clip at p_min
    hits = {"guard": 0, "clip": 0}
    for x_, y_ in points:
        rates, out = (np.asarray(v).ravel() for v in F(x_, y_))
        ref_rates, ref_out = _vic_blocks(vic, x_, y_)
        np.testing.assert_allclose(out, ref_out, rtol=0, atol=1e-6)
        np.testing.assert_allclose(rates, ref_rates, rtol=0, atol=1e-6)
        c = vic.unit.converter
        hits["clip"] += ref_out[0] in (c.p_min, c.p_max)
        hits["guard"] += 0.0 < vic.guard(y_[1], 1.0) < 1.0
    assert hits["clip"] >= 2 and hits["guard"] >= 1


def test_the_optimizer_table_interpolates_the_optimizer_with_its_kinks():
    case = ieee24("vsps", "vic")
    gov = case.controllers[0].governor
    p, w, g = gov.optimum_table()
    assert np.all(np.diff(p) > 0)
    q = np.random.default_rng(2).uniform(p[0], p[-1], 400)
    for x in q:
        wo, go = gov.optimum(float(x))
        assert np.interp(x, p, w) == pytest.approx(wo, abs=2e-6)
        assert np.interp(x, p, g) == pytest.approx(go, abs=2e-6)


def test_continuous_vic_gives_the_sampled_run_and_an_independent_integration():
    """The VIC loop with its continuous law: within the sampling's effect of the 100 Hz run
    (the frequency within 5e-5 pu, measured 2.3e-5, of a 1.4e-2 pu dip), and equal to
    SciPy's Radau on the loop built from the VIC's Python blocks and the exact optimizer
    (1e-5 pu after 2 s)."""
    runs = {}
    for laws in ("sampled", "continuous"):
        case = ieee24("vsps", "vic")
        runs[laws] = simulate(case.plant, case.controllers, case.scenario, 5.0,
                              progress=False, laws=laws)
    a, b = runs["sampled"], runs["continuous"]
    assert b.meta["continuous_laws"] == ["vic[1]", "vic[2]"]
    assert np.max(np.abs(a["omega_pcc"] - b["omega_pcc"])) < 5e-5
    assert np.ptp(a["omega_pcc"]) > 1e-2

    case = ieee24("vsps", "vic")
    plant, m = case.plant, case.plant.model
    T = 2.0
    res = simulate(plant, case.controllers, case.scenario, T, progress=False,
                   laws="continuous", rtol=1e-9, atol=1e-11)
    u = dict(zip(m.inputs, plant.u0.tolist(), strict=True))
    for e in case.scenario.events:
        e.apply(u)
    u_held = np.array([u[n] for n in m.inputs])
    vics = case.controllers
    n = len(m.states)
    idx = [[m.outputs.index(s) for s in c.measurements] for c in vics]
    iu = [[m.index("input", s) for s in c.outputs] for c in vics]

    def rhs(_t, z):
        x = z[:n]
        y = np.asarray(m.h(x, u_held, m.p0)).ravel()
        uu, dz = u_held.copy(), []
        for k, c in enumerate(vics):
            rates, out = _vic_blocks(c, z[n + 2 * k:n + 2 * k + 2], y[idx[k]])
            uu[iu[k]] = out
            dz.append(rates)
        return np.concatenate([np.asarray(m.f(x, uu, m.p0)).ravel(), *dz])

    z0 = np.concatenate([plant.x0] + [c.continuous_law().x0 for c in vics])
    sol = solve_ivp(rhs, (0.0, T), z0, method="Radau", rtol=1e-9, atol=1e-11)
    x_ours = np.array([res[s][-1] for s in m.states])
    assert np.max(np.abs(x_ours - sol.y[:n, -1])) < 1e-5
