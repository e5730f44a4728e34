"""The AMPC that holds (issue 19): the peak objective is the epigraph of the predicted
deviation, the moves are blocked where the settings say, the reserve term brings the rotor
back from its floor, and VIC's speed guard keeps the rotor out of its stall."""

import numpy as np
import pytest

from vsps_toolbox.cases import ieee24
from vsps_toolbox.controllers import AMPC, AMPCSettings, VICSettings
from vsps_toolbox.controllers.ampc.qp import MPCLayout, spread_moves
from vsps_toolbox.simulation import simulate
from vsps_toolbox.simulation.engine import SimulationError


@pytest.fixture(scope="module")
def stock():
    return ieee24("vsps", "ampc")


def _plan(case, settings, x=None, d=3.0, floor=None):
    a = AMPC(case.plant, settings)
    a.reset({}, {o: float(a.model_plant.u0[k]) for o, k in zip(a.outputs, a._iu_ctrl,
                                                             strict=True)})
    if floor is not None:
        a.peak_low = floor
    out = a.plan_for(a.model_plant.x0 if x is None else x, d)
    assert out["status"] == "solved"
    return a, out


def test_the_peak_variable_is_the_largest_predicted_deviation(stock):
    """One value over the horizon (t_m = t_{m+1}), equal to max_m (1 - omega_pcc,m) of the
    plan (the epigraph is tight: the peak is what the plan minimizes), and not below the
    floor of the deviation so far."""
    a, out = _plan(stock, AMPCSettings())
    L, z = a.layout, a._z
    t = z[L.it]
    assert np.ptp(t) < 1e-9
    w = out["plan"]["x"][:, a._ix_pcc]
    assert t[0] == pytest.approx(np.max(1.0 - w), abs=1e-7)
    a2, out2 = _plan(stock, AMPCSettings(), floor=2 * t[0])
    assert a2._z[a2.layout.it[0]] == pytest.approx(2 * t[0], rel=1e-6)  # floored
    # the floor frees the deviation below it: the plan then spends less of the rotor
    wr = a.model_plant.model.index("state", "omega_r[1]")
    assert out2["plan"]["x"][:, wr].min() > out["plan"]["x"][:, wr].min() + 1e-3


def test_the_moves_are_blocked_where_the_settings_say(stock):
    s = AMPCSettings(Nc=6)
    a, out = _plan(stock, s)
    moves = spread_moves(a.layout.N, 6)
    assert a.layout.moves == moves
    u = out["plan"]["u"]
    for m in range(1, a.layout.N):
        if m not in moves:
            np.testing.assert_allclose(u[m], u[m - 1], atol=1e-9)
    held = AMPC(stock.plant, AMPCSettings(Nc=6, blocking="hold")).layout
    assert held.moves == tuple(range(6))
    with pytest.raises(ValueError, match="increasing steps"):
        MPCLayout(10, 2, 22, 2, moves=(1, 3))


def test_the_horizon_is_in_seconds():
    assert AMPCSettings().steps == 60 and AMPCSettings(sample_time=0.05).steps == 120
    assert AMPCSettings(sample_time=0.2).steps == 30 and AMPCSettings(N=25).steps == 25


@pytest.fixture(scope="module")
def after_the_nadir(stock):
    """The stock AMPC's estimate 4 s after the step: the rotors near their floor."""
    case = ieee24("vsps", "ampc")
    simulate(case.plant, case.controllers, case.scenario, 4.0, progress=False)
    a = case.controllers[0]
    return a.estimator.z[:a.nx].copy(), float(a.estimator.z[a.nx]), a.peak_low


def test_the_reserve_term_brings_the_rotor_back_from_its_floor(stock, after_the_nadir):
    """From the state after the nadir, with the deviation so far as the floor, the plan with
    the rotor-speed weight p_i raises both rotors' speeds by the horizon's end; without it
    (p_i = 0) the plan leaves them where they are."""
    x, d, floor = after_the_nadir
    wr = [stock.plant.model.index("state", f"omega_r[{i}]") for i in (1, 2)]
    ends = {}
    for p_i in (10.0, 0.0):
        _, out = _plan(stock, AMPCSettings(p_i=p_i), x=x, d=d, floor=floor)
        ends[p_i] = out["plan"]["x"][-1, wr] - x[wr]
    assert np.all(ends[10.0] > 0.004)  # measured: +0.0062 pu over the 6 s horizon
    assert np.all(ends[0.0] < 0.0)  # measured: -0.0015 pu (down to the margin's floor)


def test_vic_speed_guard_keeps_the_rotor_out_of_its_stall():
    """T_w x 2: VIC's droop draws the rotor below its floor until it stalls (the integrator
    fails, or the speed leaves its range) without the guard; with it the rotor stays above
    its floor and the run completes."""
    from vsps_toolbox.params import load_unit

    stock = load_unit("paper-250MW")
    unit = stock.replace(t_w=2 * stock.hydraulics.t_w)
    outcome = {}
    for band in (0.0, 0.02):
        case = ieee24("vsps", "vic", unit=unit, settings=VICSettings(k_vi=7.5, k_d=3.0,
                                                                     guard_band=band))
        try:
            res = simulate(case.plant, case.controllers, case.scenario, 30.0, progress=False)
            outcome[band] = min(res["omega_r[1]"].min(), res["omega_r[2]"].min())
        except SimulationError:
            outcome[band] = None
    assert outcome[0.02] is not None and outcome[0.02] >= unit.dfim.speed_min - 1e-4
    assert outcome[0.0] is None or outcome[0.0] < unit.dfim.speed_min - 1e-3


@pytest.mark.slow
def test_the_gate_does_not_close_against_the_imbalance():
    """T_w x 2, 30 s: without the gate's no-reverse bound, once the frequency is held at its
    extreme the plan closes the gate for the water column's inverse response (a closing gate
    first raises the turbine's power), the mechanical power is lost for good, the frequency
    creeps below its first extreme until the run's end and the rotors stay parked at their
    floor (measured: 0.786 Hz at 30 s, the gate at 0.65 against 0.74 before the step). With
    it the gate stays at or above its pre-disturbance opening, the deviation's largest value
    is its first extreme and the reserve is back (measured: 0.741 Hz at 0.76 s). Both runs
    without the terminal speed rows, which end this creep by themselves (their own test
    below)."""
    from vsps_toolbox.params import load_unit
    from vsps_toolbox.studies.validation import BAR, assess_run

    stock = load_unit("paper-250MW")
    unit = stock.replace(t_w=2 * stock.hydraulics.t_w)
    got = {}
    for on in (True, False):
        case = ieee24("vsps", "ampc", unit=unit,
                      settings=AMPCSettings(gate_no_reverse=on, terminal_speed=False))
        res = simulate(case.plant, case.controllers, case.scenario, 30.0, progress=False)
        g_set = case.plant.u0[case.plant.model.index("input", "G_ref[1]")]
        got[on] = (assess_run(res, case), float(res["G_ref[1]"].min()) - g_set,
                   float(np.argmax(1.0 - res["omega_pcc"]) / len(res.t)))
    (a_on, g_on, at_on), (a_off, g_off, at_off) = got[True], got[False]
    assert g_on >= -1e-6 and g_off < -0.05  # PIQP keeps a bound to its tolerance
    assert a_on["reserve_restored"] and not a_off["reserve_restored"]
    assert at_on < 0.1 and at_off > 0.95  # the peak early, against the peak at the end
    assert a_on["max_deviation_hz"] < a_off["max_deviation_hz"] - 0.02
    assert a_on["later_max_hz"] <= a_on["first_extreme_hz"] + BAR["dip_tolerance_hz"]


@pytest.mark.parametrize("dispatch_mw", [150.0, 200.0, 250.0])
def test_at_rest_the_ampc_holds_the_dispatch_even_at_a_speed_limit(dispatch_mw):
    """Nothing disturbs the plant: the AMPC keeps its commands and the grid frequency where
    they are, also where the dispatch puts the rotor at its speed floor (150 MW: 0.85 pu) or
    ceiling (250 MW: 1.15 pu), outside the rows' range narrowed by the margin. (Narrowed
    there, the QP spent the converter's whole power range at t = 0 on pulling the rotor
    inside the margin: +0.15 pu at 250 MW, 33 mHz on the grid with no disturbance.)"""
    from vsps_toolbox.simulation.events import Scenario

    case = ieee24("vsps", "ampc", dispatch_mw=dispatch_mw)
    plant, m = case.plant, case.plant.model
    res = simulate(plant, case.controllers, Scenario("at rest", ()), 2.0, progress=False)
    for name in ("P_ref[1]", "G_ref[1]", "P_ref[2]", "G_ref[2]"):
        assert np.max(np.abs(res[name] - plant.u0[m.index("input", name)])) < 1e-4, name
    assert np.max(np.abs(res["omega_pcc"] - 1.0)) < 1e-6
    # the widening reaches the rows only where the dispatch is outside the narrowed range,
    # and the run narrows it back only as far as the estimated speed moved
    a = case.controllers[0]
    w0 = plant.x0[m.index("state", "omega_r[1]")]
    lim, narrowed = a.problem.limits[0], a.limits[0]
    assert min(narrowed.speed_min, w0) <= lim.speed_min <= min(narrowed.speed_min, w0) + 1e-5
    assert max(narrowed.speed_max, w0) - 1e-5 <= lim.speed_max <= max(narrowed.speed_max, w0)
    a.reset({}, {})
    lim = a.problem.limits[0]
    assert (lim.speed_min, lim.speed_max) == (min(narrowed.speed_min, w0),
                                              max(narrowed.speed_max, w0))


def test_the_speed_range_widens_to_the_dispatch_never_past_the_machine():
    from vsps_toolbox.controllers.ampc.qp import UnitLimits

    lim = UnitLimits(0.8515, 1.1485, 0.0, 1.2, 0.1, 0.2, 1.05, 0.85, 1.15)
    assert lim.widened(1.0) is lim
    assert (lim.widened(1.15).speed_min, lim.widened(1.15).speed_max) == (0.8515, 1.15)
    assert lim.widened(0.85).speed_min == 0.85
    assert lim.widened(1.3).speed_max == 1.15 and lim.widened(0.7).speed_min == 0.85
    # narrowed back as the rotor moves inside, never past the narrowed range, never wider
    wide = lim.widened(0.85)
    assert wide.restored(lim, 0.851).speed_min == 0.851
    assert wide.restored(lim, 0.9).speed_min == 0.8515
    assert wide.restored(lim, 0.9).restored(lim, 0.85).speed_min == 0.8515
    assert lim.restored(lim, 0.85) is lim


def test_each_step_narrows_the_widened_speed_range_as_the_rotor_moves_inside():
    """At 150 MW per unit both rotors rest on the floor (the range widened to 0.85 pu); once a
    rotor's estimated speed is inside the narrowed range, its margin is whole again at the
    next QP, the other unit's range stays widened."""
    case = ieee24("vsps", "ampc", dispatch_mw=150.0)
    a = AMPC(case.plant, AMPCSettings())
    a.reset({}, {o: float(a.model_plant.u0[k]) for o, k in zip(a.outputs, a._iu_ctrl,
                                                             strict=True)})
    m = a.model_plant.model
    assert a.problem.limits[0].speed_min == a.problem.limits[1].speed_min == 0.85
    x = a.model_plant.x0.copy()
    x[m.index("state", "omega_r[1]")] = 0.87
    a.plan_for(x, 0.0)
    assert a.problem.limits[0].speed_min == a.limits[0].speed_min  # the narrowed floor
    assert a.problem.limits[1].speed_min == 0.85


def test_the_gate_holds_from_gate_hold_seconds_after_the_event(stock):
    """Before ``gate_hold`` s after the imbalance is first seen, the gate's floor is the lower
    of its pre-disturbance opening and its last command; from then on, the last command
    (a ceiling at it for a load decrease), over the whole plan; 0 turns the hold off."""
    for d in (3.0, -3.0):
        a = AMPC(stock.plant, AMPCSettings())  # gate_hold = 10 s
        a.reset({}, {o: float(a.model_plant.u0[k]) for o, k in zip(a.outputs, a._iu_ctrl,
                                                                 strict=True)})
        g0 = a.g_set.copy()
        band = np.array([lim.band for lim in a.limits])  # within the hard rate rows' reach
        last = g0 + np.sign(d) * 0.5 * band
        u_prev = a.u_prev.copy()
        u_prev[1::2] = last
        x0 = a.model_plant.x0
        floors = {}
        for t in (2.0, 11.9, 12.0, 30.0):  # the event seen at 2 s
            out = a.plan_for(x0, d, u_prev=u_prev, t=t)
            assert out["status"] == "solved"
            lo, hi = a._gate_bounds(d)
            assert lo.shape == hi.shape == (a.layout.N, a.n)
            floors[t] = (lo if d > 0 else hi)
            g_plan = out["plan"]["u"][:, 1::2]
            if t >= 12.0:  # PIQP keeps a bound to its tolerance
                assert (np.sign(d) * (g_plan - last) >= -1e-6).all()
        np.testing.assert_allclose(floors[2.0], np.tile(g0, (a.layout.N, 1)))
        np.testing.assert_allclose(floors[11.9], np.tile(g0, (a.layout.N, 1)))
        np.testing.assert_allclose(floors[12.0], np.tile(last, (a.layout.N, 1)))
        np.testing.assert_allclose(floors[30.0], np.tile(last, (a.layout.N, 1)))
        # the imbalance back below the threshold ends the event: the next one's clock starts
        a.plan_for(x0, 0.0, u_prev=u_prev, t=31.0)
        assert a._gate_bounds(0.0) is None
        a.plan_for(x0, d, u_prev=u_prev, t=32.0)
        np.testing.assert_allclose(a._gate_bounds(d)[0 if d > 0 else 1],
                                   np.tile(g0, (a.layout.N, 1)))
        a.plan_for(x0, d, u_prev=u_prev, t=42.0)
        np.testing.assert_allclose(a._gate_bounds(d)[0 if d > 0 else 1],
                                   np.tile(last, (a.layout.N, 1)))
        off = AMPC(stock.plant, AMPCSettings(gate_hold=0.0))
        off.plan_for(x0, d, u_prev=u_prev, t=0.0)
        off.plan_for(x0, d, u_prev=u_prev, t=30.0)
        np.testing.assert_allclose((off._gate_bounds(d)[0] if d > 0 else
                                    off._gate_bounds(d)[1]), np.tile(g0, (off.layout.N, 1)))


@pytest.mark.slow
def test_the_gate_hold_restores_the_reserve_where_the_grid_needs_the_plant():
    """Nuclear governors blocked, 30 s: without the hold, once the frequency is held at its
    extreme the plan closes the gate a little at every sample, the mechanical power falls
    and the frequency creeps past its extreme with the rotors at their floor (measured: the
    largest deviation at 30 s, the reserve 0.02 of its margin, the gate closed by 0.04 from
    its largest opening). With it (10 s) the gate stops closing at 10 s and the reserve is
    back (measured: 1.2 of the margin). Both runs without the terminal speed rows, which end
    this creep by themselves (their own test below)."""
    from vsps_toolbox.studies.validation import SCENARIOS, _settings, _study_kwargs, assess_run

    sc = next(s for s in SCENARIOS if s.name == "nuc")
    got = {}
    for hold in (10.0, 0.0):
        st = _settings("ampc", sc).replace(gate_hold=hold, terminal_speed=False)
        case = ieee24("vsps", "ampc", **{**_study_kwargs(sc), "settings": st})
        res = simulate(case.plant, case.controllers, case.scenario, 30.0, progress=False)
        t = np.asarray(res.t)
        g = np.asarray(res["G_ref[1]"])
        after = t >= 10.5  # the event at 0 s, seen at the first sample
        got[hold] = (assess_run(res, case), float(np.min(np.diff(g[after]))),
                     float(g[after].max() - g[-1]))
    (a_on, dmin_on, _), (a_off, _, closed_off) = got[10.0], got[0.0]
    assert dmin_on >= -1e-6  # never closes once held (PIQP's tolerance)
    assert closed_off > 0.02  # without it the gate closes from its largest opening
    assert a_on["reserve_restored"] and not a_off["reserve_restored"]
    assert a_on["max_deviation_hz"] < a_off["max_deviation_hz"]
    assert a_on["limits_kept"] and a_on["fallbacks"] == 0


@pytest.mark.slow
def test_the_terminal_rows_end_the_receding_horizons_creep():
    """The 450 MW load step, 30 s: without the terminal speed rows every plan spends the
    rotors to their floor at its horizon's end and the frequency creeps past its first
    extreme at every sample (measured: 1.5723 Hz, its share of the causal bound 0.825); with
    the shipped rows (settled, decaying at 0.4/s) the largest deviation is lower (measured:
    1.5334 Hz, 0.872), every limit kept and the reserve back."""
    from vsps_toolbox.studies.validation import SCENARIOS, _settings, _study_kwargs, assess_run

    sc = next(s for s in SCENARIOS if s.name == "step450")
    got = {}
    for on in (True, False):
        st = _settings("ampc", sc).replace(terminal_speed=on)
        case = ieee24("vsps", "ampc", **{**_study_kwargs(sc), "settings": st})
        res = simulate(case.plant, case.controllers, case.scenario, 30.0, progress=False)
        got[on] = assess_run(res, case)
    assert got[True]["max_deviation_hz"] < got[False]["max_deviation_hz"] - 0.02
    assert got[True]["limits_kept"] and got[True]["fallbacks"] == 0
    assert got[True]["reserve_restored"]
