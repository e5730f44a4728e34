"""The paper's case study: the test system's variants, the grid-strength study."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from vsps_toolbox.cases import ieee24, ieee24_grid
from vsps_toolbox.cases.ieee24 import CALIBRATED_BATTERY_DROOP, CALIBRATED_BATTERY_LAG_S, SYSTEMS
from vsps_toolbox.errors import ParameterError
from vsps_toolbox.models.grid import GenerationGroup, GridChange, GridParameters, apply_change
from vsps_toolbox.simulation import simulate
from vsps_toolbox.simulation.metrics import frequency_metrics
from vsps_toolbox.studies.strength import GRID_CHANGES, grid_strength


def _nadir(case, duration=30.0):
    res = simulate(case.plant, case.controllers, case.scenario, duration, progress=False)
    return frequency_metrics(res)


def test_calibrated_system_meets_the_papers_fixed_speed_nadir():
    """The paper: the fixed-speed units' speed (the grid frequency) falls by about 0.05 pu
    before the nadir. The calibrated variant's one fitted number gives 0.050 pu; the RTS
    variant is about three times stiffer."""
    cal = _nadir(ieee24("fsps", system="calibrated"))
    rts = _nadir(ieee24("fsps", system="rts"))
    assert cal["max_deviation_pu"] == pytest.approx(0.05, abs=5e-4)
    assert cal["max_deviation_hz"] == pytest.approx(3.0, abs=0.03)
    assert 2.5 < cal["max_deviation_hz"] / rts["max_deviation_hz"] < 4.0
    # a nadir, not a drift: the frequency recovers after it
    assert cal["max_deviation_time_s"] < 10.0
    assert abs(cal["end_deviation_hz"]) < 0.5 * cal["max_deviation_hz"]


def test_calibrated_grid_differs_only_in_the_battery():
    rts, cal = ieee24_grid(system="rts"), ieee24_grid(system="calibrated")
    assert SYSTEMS == ("rts", "calibrated")
    for a, b in zip(rts.groups, cal.groups, strict=True):
        if a.kind == "battery":
            assert b.value("r") == CALIBRATED_BATTERY_DROOP and a.value("r") == 0.02
            assert b.value("t_b") == CALIBRATED_BATTERY_LAG_S
        else:
            assert a == b
    assert rts.h_sys == cal.h_sys and rts.d_sys == cal.d_sys
    # the battery's share of the grid's droop falls from 300/100/0.02 to 300/100/0.05
    assert rts.droop_sum - cal.droop_sum == pytest.approx(150.0 - 60.0)
    with pytest.raises(ParameterError, match="system = 'weak'"):
        ieee24_grid(system="weak")
    with pytest.raises(ParameterError, match="system"):
        ieee24("fsps", system="weak")
    case = ieee24("vsps", "vic", system="calibrated")
    assert case.name == "ieee24-calibrated-vsps-vic-reduced" and "(calibrated)" in case.title


def test_a_group_without_frequency_response_keeps_its_inertia_and_has_no_states(tmp_path):
    g = GenerationGroup("nuc", "steam_reheat", 800.0, 700.0, 5.0)
    off = dataclasses.replace(g, frequency_response=False)
    assert off.responds is False and off.synchronous and off.power_droop == np.inf
    assert off.droop_share == 0.0 and g.droop_share == pytest.approx(8.0 / 0.05)
    grid = GridParameters((off, GenerationGroup("b", "battery", 100.0, 0.0)), d_sys=1.0)
    assert grid.h_sys == pytest.approx(40.0)
    path = grid.to_toml(tmp_path / "g.toml")
    assert GridParameters.from_toml(path) == grid
    text = path.read_text().replace("frequency_response = false", 'frequency_response = "no"')
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ParameterError, match=r"\[\[group\]\] 1: frequency_response = 'no' "
                                             "must be true or false"):
        GridParameters.from_toml(tmp_path / "bad.toml")
    # the plant has no governor states for the blocked group, and its power stays
    base = ieee24("fsps")
    blocked = apply_change(base.plant.grid, GridChange("x", "x", {"nuclear": {
        "frequency_response": False}}))
    from vsps_toolbox.models.plant import build_plant

    plant = build_plant(blocked, base.plant.units, base.plant.dispatch_mw, "fsps")
    assert not any("nuclear" in s for s in plant.model.states)
    assert any("nuclear" in s for s in base.plant.model.states)


def test_apply_change_is_a_copy_and_checks_its_input():
    grid = ieee24_grid()
    before = dataclasses.replace(grid)
    ch = GridChange("t", "t", {"battery": {"params": {"t_b": 1.0}}}, d_sys=3.0,
                    inertia_factor=0.5)
    new = apply_change(grid, ch)
    assert grid == before
    bat = next(g for g in new.groups if g.kind == "battery")
    assert bat.value("t_b") == 1.0 and bat.value("r") == 0.02  # params merged, not replaced
    assert new.d_sys == 3.0 and new.h_sys == pytest.approx(0.5 * grid.h_sys)
    with pytest.raises(ParameterError, match="no group 'coal'"):
        apply_change(grid, GridChange("c", "c", {"coal": {}}))
    with pytest.raises(ParameterError, match="inertia_factor"):
        apply_change(grid, GridChange("c", "c", inertia_factor=0.0))


def test_grid_strength_names_the_battery_as_what_makes_the_rts_grid_stiff():
    keys = ("rts", "battery_droop_5", "battery_primary", "nuclear_blocked", "inertia_half")
    rows = {r["key"]: r for r in grid_strength([c for c in GRID_CHANGES if c.key in keys],
                                               duration=20.0, progress=False)}
    rts = rows["rts"]["nadir_hz"]
    assert rts == pytest.approx(0.913, abs=0.005)
    assert rows["battery_primary"]["nadir_pu"] == pytest.approx(0.05, abs=5e-4)
    # the battery's droop alone doubles the nadir; the nuclear governors and the inertia
    # move it by less than 20 %
    assert rows["battery_droop_5"]["nadir_hz"] > 1.8 * rts
    assert abs(rows["nuclear_blocked"]["nadir_hz"] / rts - 1) < 0.2
    assert abs(rows["inertia_half"]["nadir_hz"] / rts - 1) < 0.2
    assert rows["inertia_half"]["h_sys_s"] == pytest.approx(54.39 / 2)
    assert rows["rts"]["headroom_mw"] == pytest.approx(455.0)
    assert rows["rts"]["plant_headroom_mw"] == pytest.approx(100.0)


@pytest.fixture(scope="module")
def study():
    """The stock case study (computed once per session: the docs pages and the build read the
    same runs from the session's result cache)."""
    from concurrent.futures import ProcessPoolExecutor

    from vsps_toolbox.studies.case_study import case_study

    with ProcessPoolExecutor(2) as ex:  # the bound's solve beside the three closed loops
        return case_study(progress=False, executor=ex)


@pytest.fixture(scope="module")
def bound_case(study):
    """The stock case study's bound (10 s horizon, inputs held over 0.1 s), on its case."""
    b = study.bound
    assert (b.settings.horizon_s, b.settings.interval_s) == (10.0, 0.1)
    return ieee24("vsps", "governor"), b


def test_the_bound_replayed_open_loop_reproduces_its_trajectory_within_every_limit(bound_case):
    """The bound's inputs, played back in the simulator on the exact (unsmoothed) plant,
    give the bound's own trajectory, and every limit the controllers have holds."""
    from vsps_toolbox.controllers import Playback

    case, b = bound_case
    assert b.status == "Solve_Succeeded"
    res = simulate(case.plant, [b.playback()], case.scenario, 10.0, progress=False)
    # (what is left is the error of Radau collocation of degree 3 on 0.1 s intervals, largest
    # in P_e, whose 50 ms lag follows each step of P_ref within the interval)
    for name, tol in (("omega_pcc", 1e-5), ("omega_r[1]", 1e-4), ("G[1]", 5e-4),
                      ("P_e[2]", 2e-3)):
        err = np.max(np.abs(np.interp(b.t, res.t, res[name]) - b[name]))
        assert err < tol, (name, err)
    peak = np.max(np.abs(res["omega_pcc"] - 1.0))
    assert peak == pytest.approx(b.max_deviation_pu, rel=2e-3)
    assert b.max_deviation_hz == pytest.approx(60.0 * b.max_deviation_pu)
    for i, u in enumerate(case.plant.units, start=1):
        d, sv, cv = u.dfim, u.servo, u.converter
        assert np.max(res[f"I_r[{i}]"]) <= d.i_r_max * (1 + 1e-3)
        assert np.max(res[f"I_s[{i}]"]) <= d.i_s_max * (1 + 1e-3)
        assert np.max(res[f"U_r[{i}]"]) <= d.u_r_max * (1 + 1e-3)
        assert np.min(res[f"omega_r[{i}]"]) >= d.speed_min - 1e-4
        assert sv.g_min - 1e-6 <= np.min(res[f"G[{i}]"]) <= np.max(res[f"G[{i}]"]) <= sv.g_max
        assert np.max(np.abs(res[f"G_rate[{i}]"])) <= sv.rate_max * (1 + 1e-6)
        p = b.inputs[f"P_ref[{i}]"]
        assert cv.p_min - 1e-9 <= p.min() and p.max() <= cv.p_max + 1e-9
    # the schedule is held per interval: the playback writes value k on [k h, (k+1) h)
    pb = b.playback()
    assert isinstance(pb, Playback) and pb.sample_time == 0.1
    assert pb.step(0.2, {})["P_ref[1]"] == b.inputs["P_ref[1]"][2]


def test_the_bound_beats_the_constant_power_units_and_the_fixed_speed_units(bound_case):
    case, b = bound_case
    const = _nadir(case, 10.0)
    fsps = _nadir(ieee24("fsps"), 10.0)
    assert b.max_deviation_hz < 0.8 * fsps["max_deviation_hz"]
    assert b.max_deviation_hz < const["max_deviation_hz"]


def test_bound_settings_and_inputs_are_checked():
    from vsps_toolbox.optimal.bound import BoundSettings, performance_bound

    with pytest.raises(ParameterError, match="whole number of intervals"):
        BoundSettings(horizon_s=1.05, interval_s=0.1)
    with pytest.raises(ParameterError, match="degree"):
        BoundSettings(degree=0)
    with pytest.raises(ParameterError, match="reduced VSPS plant"):
        performance_bound(ieee24("fsps"), progress=False)


def test_the_stock_case_study_equals_the_landed_numbers(study):
    """Every number of the stock case study's report equals what the toolbox printed before
    the registry and the study runner (tests/data/landed, 1e-9 relative; the wall times
    excepted; the runs are deterministic: CVODES, IPOPT and PIQP on fixed inputs)."""
    from tests.landed import differences, jsonable, load

    diff = differences(load("case-study-rts.json"), jsonable(study.report), 1e-9)
    assert not diff, "\n".join(diff)


def test_case_study_orders_fsps_vic_ampc_bound_and_keeps_every_limit(study):
    """The paper's ordering on the stock case (maximum deviation FSPS > VIC > AMPC >= the
    causal bound >= the perfect-foresight bound, each a lower bound for the controllers it is
    for), with every DFIM, speed and gate limit kept by VIC and the AMPC."""
    c = study.report["controllers"]
    d = {k: c[k]["max_deviation_hz"] for k in ("fsps", "vic", "ampc", "causal_bound", "bound")}
    assert d["fsps"] > d["vic"] > d["ampc"] >= d["causal_bound"] >= d["bound"] > 0
    assert d["fsps"] == pytest.approx(0.913, abs=0.005)
    lim = study.report["limit_values"]
    for key in ("vic", "ampc"):
        for unit, v in study.report["limits"][key].items():
            assert max(v["i_r"], v["i_s"], v["u_r"]) <= 1.0, (key, unit)
            assert v["omega_r_min"] >= lim["omega_r_min"] - 1e-3, (key, unit)
            assert v["g_max"] <= lim["G"] and v["g_rate"] <= 1.0 + 1e-6
    # the AMPC moves at least one unit close to one of its limits (the paper's Fig. 9)
    a = study.report["limits"]["ampc"]["unit1"]
    assert max(a["i_r"], a["i_s"], a["u_r"], lim["omega_r_min"] / a["omega_r_min"]) > 0.89


def test_case_study_report_has_the_published_shape_and_recomputable_numbers(study):
    import json

    r = json.loads(json.dumps(study.report))
    assert set(r["controllers"]) == {"fsps", "vic", "ampc", "bound", "causal_bound"}
    for k, v in r["controllers"].items():
        assert {"max_deviation_hz", "max_deviation_pu", "time_s", "rocof_hz_s"} <= set(v), k
        assert v["max_deviation_hz"] == pytest.approx(60.0 * v["max_deviation_pu"])
    dev = {k: v["max_deviation_hz"] for k, v in r["controllers"].items()}
    imp = r["improvement_pct"]
    assert imp["vic_vs_fsps"] == pytest.approx(100 * (dev["fsps"] - dev["vic"]) / dev["fsps"])
    assert imp["ampc_vs_fsps"] == pytest.approx(100 * (dev["fsps"] - dev["ampc"]) / dev["fsps"])
    assert imp["ampc_vs_vic"] == pytest.approx(100 * (dev["vic"] - dev["ampc"]) / dev["vic"])
    assert imp["bound_vs_fsps"] == pytest.approx(100 * (dev["fsps"] - dev["bound"])
                                                 / dev["fsps"])
    assert r["paper_pct"] == {"vic_vs_fsps": 35.28, "ampc_vs_fsps": 49.07, "ampc_vs_vic": 21.30}
    # each controller against the causal bound of its own first action: the AMPC's at its
    # 0.1 s sample (one interval held), VIC's at its 10 ms sample (none: the free bound)
    assert r["causal_hold_s"] == {"vic": 0.01, "ampc": 0.1}
    assert r["controllers"]["causal_bound"]["hold_s"] == pytest.approx(0.1)
    assert r["controllers"]["bound"]["hold_s"] == 0.0
    own = {"vic": "bound", "ampc": "causal_bound"}
    for k in ("vic", "ampc"):
        assert r["share_of_bound"][k] == pytest.approx((dev["fsps"] - dev[k])
                                                       / (dev["fsps"] - dev[own[k]]))
        assert r["share_of_free_bound"][k] == pytest.approx((dev["fsps"] - dev[k])
                                                            / (dev["fsps"] - dev["bound"]))
        assert 0 < r["share_of_bound"][k] <= 1
        assert set(r["limits"][k]) == {"unit1", "unit2"}
        assert {"i_r", "i_s", "u_r", "omega_r_min", "g_max"} <= set(r["limits"][k]["unit1"])
    assert set(r["settings"]) == {"ampc", "vic"} and r["settings"]["ampc"]["horizon_s"] > 0
    assert r["plant"] == "reduced" and r["system"] == "rts"
    text = study.table()
    assert "35.28" in text and "share of bound" in text and "(free)" in text
    assert any(line.startswith("causal ") for line in text.splitlines())
    figs = study.figures()
    ax = figs["fig8"].axes[0]
    assert ax.get_ylabel() == "grid frequency (Hz)"
    assert any("bound" in t.get_text() for t in ax.get_legend().get_texts())
    assert len(figs["fig9"].axes) == 8  # I_r, I_s, U_r, G for each of two units


def test_improvements_and_shares_of_bound_by_hand():
    from vsps_toolbox.studies.case_study import improvements, shares_of_bound

    dev = {"fsps": 2.0, "vic": 1.5, "ampc": 1.0, "bound": 0.5}
    assert improvements(dev) == {"vic_vs_fsps": 25.0, "ampc_vs_fsps": 50.0,
                                 "ampc_vs_vic": pytest.approx(100 / 3), "bound_vs_fsps": 75.0}
    assert shares_of_bound(dev) == {"vic": pytest.approx(1 / 3), "ampc": pytest.approx(2 / 3)}
    dev["causal_bound"] = 1.0
    assert improvements(dev)["causal_bound_vs_fsps"] == 50.0
    assert shares_of_bound(dev, "causal_bound") == {"vic": 0.5, "ampc": 1.0}


@pytest.mark.cli
@pytest.mark.parametrize("args, message", [
    (["--dispatch", "260"], "--dispatch 260"),
    (["--units-online", "9"], "--units-online 9"),
    (["--units-online", "3"], "--units-online 3: bus 13 holds 591 MW"),
    (["--step", "-5"], "--step -5"),
    (["--bound-horizon", "40"], "--bound-horizon 40"),
    (["--workers", "0"], "--workers 0"),
    (["--unit", "nope.toml"], "nope.toml"),
    (["--bound-starts", "hold,nope"], "--bound-starts nope: not a start; valid: hold, baseline"),
    (["--no-bound", "--bound-starts", "hold"], "--bound-starts: the starts of the bound"),
])
def test_cli_case_study_errors_are_one_line_and_write_nothing(tmp_path, args, message):
    from vsps_toolbox.cli import main

    out = tmp_path / "out"
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["case-study", "--out", str(out), "--json", str(tmp_path / "r.json"),
                     "--quiet", *args])
    assert code == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "r.json").exists() and not any(out.glob("*")) if out.exists() \
        else not (tmp_path / "r.json").exists()


@pytest.mark.cli
def test_cli_case_study_settings_file_errors(tmp_path):
    from vsps_toolbox.cli import main

    bad = tmp_path / "s.toml"
    bad.write_text("[mpc]\nN = 3\n")
    assert main(["case-study", "--settings", str(bad), "--quiet"]) == 2
    bad.write_text("[ampc]\nN = 3\nNc = 5\n")
    assert main(["case-study", "--settings", str(bad), "--quiet"]) == 2


def test_tuned_settings_round_trip_through_toml():
    from vsps_toolbox.controllers import AMPCSettings, VICSettings
    from vsps_toolbox.studies.tuning import read_settings, settings_toml, tuned_settings

    for k, cls in (("ampc", AMPCSettings), ("vic", VICSettings)):
        s = tuned_settings(k, "rts")
        assert isinstance(s, cls)
        changed = s.replace(**({"N": 33} if k == "ampc" else {"k_vi": 4.5}))
        back = read_settings(k, settings_toml(k, changed))
        assert back.to_dict() == changed.to_dict()
    with pytest.raises(ParameterError, match=r"no \[vic\] table"):
        read_settings("vic", "[ampc]\nN = 3\n")


@pytest.mark.slow
def test_case_study_on_the_detailed_plant_keeps_the_dfim_limits():
    """The AMPC, designed on the reduced model, keeps I_r, I_s and U_r of the detailed dq
    DFIM within their limits, and the ordering holds there too."""
    from vsps_toolbox.studies.case_study import case_study

    s = case_study(plant="detailed", bound=False, duration=10.0, progress=False)
    assert s.report["plant"] == "detailed" and "bound" not in s.report["controllers"]
    d = {k: v["max_deviation_hz"] for k, v in s.report["controllers"].items()}
    assert d["fsps"] > d["vic"] > d["ampc"]
    for key in ("vic", "ampc"):
        for v in s.report["limits"][key].values():
            assert max(v["i_r"], v["i_s"], v["u_r"]) <= 1.0
            assert v["omega_r_min"] >= s.report["limit_values"]["omega_r_min"] - 1e-3
    assert s.report["share_of_bound"] == {}


def test_sensitivity_variations_change_what_they_name_and_report_the_improvements():
    from vsps_toolbox.params import load_unit
    from vsps_toolbox.studies.sensitivity import VARIATIONS, Variation, _unit_for, sensitivity

    stock = load_unit("paper-250MW")
    by = {v.label: v for v in VARIATIONS}
    assert _unit_for(stock, by["T_w x 2"]).hydraulics.t_w == pytest.approx(
        2 * stock.hydraulics.t_w)
    assert _unit_for(stock, by["gate rate x 0.5"]).servo.rate_max == pytest.approx(
        0.5 * stock.servo.rate_max)
    assert _unit_for(stock, by["speed_min 0.80 pu"]).dfim.speed_min == 0.80
    assert {v.group for v in VARIATIONS} >= {"dispatch", "T_w", "gate rate", "grid inertia",
                                             "droop mix", "speed floor", "sample time"}
    s = sensitivity([Variation("x", "gate rate x 2", unit={"rate_max": 2.0}),
                     Variation("x", "infeasible", dispatch_mw=400.0)],
                    duration=8.0, bound=False, progress=False)
    ok, bad = s.rows
    assert ok["fsps_hz"] > ok["vic_hz"] > 0
    assert ok["vic_vs_fsps_pct"] == pytest.approx(100 * (ok["fsps_hz"] - ok["vic_hz"])
                                                  / ok["fsps_hz"])
    assert "error" in bad and "dispatch" in bad["error"]
    assert "failed" in s.table() and len(s.plot().axes) == 1


@pytest.mark.cli
def test_cli_tune_writes_settings_that_case_study_reads(tmp_path):
    from vsps_toolbox.cli import main
    from vsps_toolbox.studies.tuning import read_settings

    out, hist, rec = tmp_path / "vic.toml", tmp_path / "h.jsonl", tmp_path / "tune.json"
    assert main(["tune", "ieee24", "--controller", "vic", "--out", str(out), "--history",
                 str(hist), "--json", str(rec), "--max-evaluations", "3", "--duration", "6",
                 "--workers", "1", "--quiet"]) == 0
    s = read_settings("vic", out.read_text())
    assert s.k_vi >= 0 and "regenerate: vsps tune" in out.read_text()
    lines = [json.loads(x) for x in hist.read_text().splitlines()]
    assert len(lines) == 3
    # the record: the best of the evaluations, the start the first, the settings written
    r = json.loads(rec.read_text())
    assert r["evaluations"] == 3 and r["converged"] is False and r["wall_time_s"] > 0
    assert r["value_hz"] == min(h["value"] for h in lines)
    assert r["start"]["x"] == lines[0]["x"] and r["start"]["value_hz"] == lines[0]["value"]
    assert r["settings"]["k_vi"] == pytest.approx(s.k_vi) and r["reserve_penalty_hz"] == 1.0
    # nothing replaced without --force; bad budgets are one-line errors
    assert main(["tune", "ieee24", "--controller", "vic", "--out", str(out), "--quiet"]) == 2
    assert main(["tune", "ieee24", "--controller", "vic", "--out", str(tmp_path / "x.toml"),
                 "--max-evaluations", "0"]) == 2
    assert not (tmp_path / "x.toml").exists()


@pytest.mark.slow
def test_the_causal_bound_waits_for_the_first_informed_sample_and_is_above_the_bound():
    """hold_s = 0.25 s on a 2 s horizon of 0.1 s intervals: the first two intervals keep the
    steady state's inputs exactly, the peak deviation is not below the perfect-foresight
    bound's (IPOPT's tolerance, 1e-8, on the epigraph variable), and the replay of its inputs
    gives its trajectory."""
    from vsps_toolbox.controllers import Playback
    from vsps_toolbox.optimal.bound import BoundSettings, performance_bound

    case = ieee24("vsps", "governor")
    free = performance_bound(case, BoundSettings(horizon_s=2.0), progress=False)
    causal = performance_bound(case, BoundSettings(horizon_s=2.0, hold_s=0.25), progress=False)
    m = case.plant.model
    for name, values in causal.inputs.items():
        u0 = case.plant.u0[m.index("input", name)]
        assert np.all(values[:2] == u0), name
        assert np.any(np.abs(values[2:] - u0) > 1e-4), name  # it acts once it may
    assert causal.max_deviation_pu >= free.max_deviation_pu - 1e-8
    assert causal.max_deviation_pu > free.max_deviation_pu * 1.001  # waiting costs something
    replay = simulate(case.plant, [Playback(causal.inputs, 0.1, name="bound")], case.scenario,
                      2.0, progress=False)
    err = np.max(np.abs(np.interp(causal.t, replay.t, replay["omega_pcc"])
                        - causal["omega_pcc"]))
    assert err < 1e-4  # the collocation's accuracy at 3 Radau points per 0.1 s


@pytest.mark.slow
def test_the_chained_and_the_shared_epigraph_are_the_same_problem():
    """The peak as one variable per interval chained equal, or as one shared variable: the
    same problem on a 2 s horizon: optima within 0.1 % (the solver's paths end in different
    local optima of the non-convex problem: measured 2.3e-6 pu of 7.8e-3 pu apart)."""
    from vsps_toolbox.errors import ParameterError
    from vsps_toolbox.optimal.bound import BoundSettings, performance_bound

    case = ieee24("vsps", "governor")
    got = {e: performance_bound(case, BoundSettings(horizon_s=2.0, epigraph=e), progress=False)
           for e in ("chained", "shared")}
    assert got["chained"].max_deviation_pu == pytest.approx(got["shared"].max_deviation_pu,
                                                            rel=1e-3)
    assert got["chained"].status == got["shared"].status == "Solve_Succeeded"
    with pytest.raises(ParameterError, match="epigraph"):
        BoundSettings(epigraph="dense")


@pytest.mark.slow
def test_the_metis_and_the_automatic_ordering_solve_the_same_bound():
    """MUMPS's fill-reducing ordering changes IPOPT's linear algebra, not the problem: the
    same causal bound on a 2 s horizon from both, optima within 0.1 % (their paths may end in
    different local optima within IPOPT's tolerance)."""
    from vsps_toolbox.optimal.bound import BoundSettings, performance_bound

    case = ieee24("vsps", "governor")
    got = {o: performance_bound(case, BoundSettings(horizon_s=2.0, hold_s=0.1, ordering=o),
                                progress=False) for o in ("metis", "auto")}
    assert got["metis"].max_deviation_pu == pytest.approx(got["auto"].max_deviation_pu,
                                                          rel=1e-3)
    assert got["metis"].status == got["auto"].status == "Solve_Succeeded"


def test_the_bound_ordering_reaches_ipopt(monkeypatch):
    """``BoundSettings.ordering`` is MUMPS's pivot order in IPOPT's options (5: METIS, 7:
    MUMPS's automatic choice); any other name is refused, naming the field."""
    import casadi as ca

    from vsps_toolbox.errors import ParameterError
    from vsps_toolbox.optimal import bound as B

    seen = []

    class Stop(Exception):
        pass

    def spy(name, plugin, nlp, opts):
        seen.append(opts["ipopt.mumps_pivot_order"])
        raise Stop

    monkeypatch.setattr(ca, "nlpsol", spy)
    case = ieee24("vsps", "governor")
    initial = simulate(case.plant, case.controllers, case.scenario, 2.0, progress=False)
    for o in ("metis", "auto"):
        with pytest.raises(Stop):
            B.performance_bound(case, B.BoundSettings(horizon_s=2.0, ordering=o),
                                initial=initial, progress=False)
    assert seen == [5, 7]
    with pytest.raises(ParameterError, match="ordering"):
        B.BoundSettings(ordering="amd")


def test_the_bound_held_to_the_reserve_raises_each_rotors_floor_30_s_after_the_event(
        monkeypatch):
    """``reserve_fraction`` f: the NLP's lower bound on each rotor's speed at the interval
    boundary 30 s after the first event is its floor plus f of its margin at the steady
    state, at no other boundary; a horizon that ends before then is refused."""
    import casadi as ca

    from vsps_toolbox.errors import ParameterError
    from vsps_toolbox.models.signals import signal
    from vsps_toolbox.optimal import bound as B

    seen = {}

    class Stop(Exception):
        pass

    def spy(name, plugin, nlp, opts):
        def solve(**kw):
            seen["lbx"] = np.asarray(kw["lbx"]).ravel()
            raise Stop
        return solve

    monkeypatch.setattr(ca, "nlpsol", spy)
    case = ieee24("vsps", "governor")
    initial = simulate(case.plant, case.controllers, case.scenario, 31.0, progress=False)
    t_ev = min(e.t for e in case.scenario.events)
    got = {}
    for f in (0.0, 0.5):
        with pytest.raises(Stop):
            B.performance_bound(case, B.BoundSettings(horizon_s=31.0, reserve_fraction=f),
                                initial=initial, progress=False)
        got[f] = seen["lbx"].copy()
    from vsps_toolbox.models.plant import build_plant

    p = case.plant
    m = build_plant(p.grid, p.units, p.dispatch_mw, "vsps", "reduced").model
    nx = len(m.states)
    k = int(round((t_ev + 30.0) / 0.1))
    changed = np.flatnonzero(got[0.5] != got[0.0])
    expect = []
    for i, u in enumerate(p.units):
        j = m.index("state", signal("omega_r", i + 1))
        floor = u.dfim.speed_min
        assert got[0.0][k * nx + j] == pytest.approx(floor)
        assert got[0.5][k * nx + j] == pytest.approx(floor + 0.5 * (p.x0[j] - floor))
        assert p.x0[j] - floor > 0.05  # the stock dispatch has a margin to keep
        expect.append(k * nx + j)
    assert sorted(changed.tolist()) == sorted(expect)
    with pytest.raises(ParameterError, match="needs a horizon of at least"):
        B.performance_bound(case, B.BoundSettings(horizon_s=10.0, reserve_fraction=0.5),
                            initial=initial, progress=False)


def test_the_causal_bound_holds_the_whole_intervals_before_the_first_informed_sample():
    """floor((t_event + hold_s) / interval_s) intervals are held: a controller sampled every
    0.1 s with a 10 ms computation delay acts at 0.11 s, so the bound holds one interval of
    0.1 s (holding two would make it no bound for that controller)."""
    from vsps_toolbox.errors import ParameterError
    from vsps_toolbox.optimal.bound import BoundSettings, _held_intervals
    from vsps_toolbox.simulation import LoadStep, Scenario

    case = ieee24("vsps", "governor")
    assert _held_intervals(case, BoundSettings(horizon_s=10.0), 100) == 0
    assert _held_intervals(case, BoundSettings(horizon_s=10.0, hold_s=0.11), 100) == 1
    assert _held_intervals(case, BoundSettings(horizon_s=10.0, hold_s=0.2), 100) == 2
    late = dataclasses.replace(case, scenario=Scenario("late", (LoadStep(1.0, 100.0, 5),)))
    assert _held_intervals(late, BoundSettings(horizon_s=10.0, hold_s=0.11), 100) == 11
    assert _held_intervals(late, BoundSettings(horizon_s=2.0, hold_s=5.0), 20) == 20
    with pytest.raises(ParameterError, match="hold_s"):
        BoundSettings(hold_s=-0.1)


def test_best_of_starts_keeps_the_lowest_peak_and_records_each_start():
    from types import SimpleNamespace

    from vsps_toolbox.studies.case_study import best_of_starts

    found = {"baseline": SimpleNamespace(max_deviation_hz=0.62),
             "hold": SimpleNamespace(max_deviation_hz=0.64),
             "vic": SimpleNamespace(max_deviation_hz=0.61), "ampc": "BoundError: diverged"}
    best, start, peaks = best_of_starts(found)
    assert (start, best) == ("vic", found["vic"])
    assert peaks == {"baseline": 0.62, "hold": 0.64, "vic": 0.61, "ampc": "BoundError: diverged"}
    with pytest.raises(ParameterError, match="no start solved the bound: a: x; b: y"):
        best_of_starts({"a": "x", "b": "y"})


def test_bound_starts_are_checked_before_any_run():
    from vsps_toolbox.studies.case_study import case_study

    with pytest.raises(ParameterError, match=r"bound_starts = 'fsps': not a start; valid: "
                                             r"hold, baseline, .*vic") as exc:
        case_study(bound_starts=["hold", "fsps"], progress=False)  # fsps: not a VSPS controller
    assert exc.value.parameter == "bound_starts"


def test_the_hold_start_runs_the_plant_with_its_inputs_held():
    """The bound's "hold" start: no controller, the units' commands at their steady state."""
    case = ieee24("vsps")
    res = simulate(case.plant, [], case.scenario, 2.0, progress=False)
    m = case.plant.model
    for name in ("P_ref[1]", "G_ref[1]", "P_ref[2]", "G_ref[2]"):
        assert np.all(res[name] == case.plant.u0[m.index("input", name)]), name
    assert np.min(res["omega_pcc"]) < 1 - 1e-4  # the step is there


@pytest.mark.slow
def test_case_study_bound_starts_report_every_start_and_keep_the_lowest():
    """Every bound solved from the baseline governors' run and from each start (a 2 s
    horizon): the report keeps each start's peak, the bound reported is the lowest of them,
    and the local optima of different starts agree to a few per cent on this case."""
    from concurrent.futures import ProcessPoolExecutor

    from vsps_toolbox.studies.case_study import case_study

    with ProcessPoolExecutor(2) as ex:
        st = case_study(controllers=["fsps", "vic", "ampc"], duration=2.0, bound_horizon=2.0,
                        bound_starts=["hold", "ampc"], progress=False, executor=ex)
    r = st.report
    for key in ("bound", "causal_bound"):
        peaks = r["bound_starts"][key]
        assert set(peaks) == {"baseline", "hold", "ampc"}
        solved = {k: v for k, v in peaks.items() if not isinstance(v, str)}
        assert "baseline" in solved
        assert r["controllers"][key]["max_deviation_hz"] == min(solved.values())
        assert peaks[r["bound_start"][key]] == min(solved.values())
        assert max(solved.values()) < 1.05 * min(solved.values())
    assert st.bound.max_deviation_hz == r["controllers"]["bound"]["max_deviation_hz"]
    assert r["controllers"]["causal_bound"]["max_deviation_hz"] >= \
        r["controllers"]["bound"]["max_deviation_hz"] - 1e-8 * 50
    assert "bound by start (Hz): baseline " in st.table()
