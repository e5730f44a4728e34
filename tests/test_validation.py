"""The validation set (vsps_toolbox.studies.validation): its quick set in the suite (the stock
scenario, whose runs and bounds are the case study's: the session's result cache serves both),
the bar's logic by hand, and the command line."""

import json

import numpy as np
import pytest

from tests.cli_run import run as run_cli
from vsps_toolbox.errors import ParameterError
from vsps_toolbox.studies.validation import (
    BAR,
    SCENARIOS,
    SETS,
    VERSION,
    Scenario,
    Validation,
    _row,
    first_extreme,
    validate,
)


@pytest.fixture(scope="module")
def quick():
    return validate("quick", progress=False)


def test_the_full_set_has_every_scenario_the_issue_names_and_unique_names():
    names = [s.name for s in SCENARIOS]
    assert len(set(names)) == len(names) == 24
    labels = " | ".join(s.label for s in SCENARIOS)
    for needed in ("stock", "calibrated", "150 MW", "175 MW", "225 MW", "250 MW",
                   "load step 150", "load step 450", "H_sys x 0.5", "H_sys x 2", "T_w x 0.5",
                   "T_w x 2", "gate rate x 0.5", "5 % droop", "nuclear", "0.88", "0.05 s",
                   "0.2 s", "1 unit", "3 units", "4 units", "detailed DFIM plant",
                   "another unit"):  # 3 and 4 units: of 190 and 145 MW (bus 13 holds 591 MW)
        assert needed in labels, needed
    assert SETS["quick"] == SCENARIOS[:1] and VERSION == "4"
    # every scenario's case can be built (an infeasible dispatch would fail here, not in a run)
    from vsps_toolbox.cases import ieee24

    for sc in SCENARIOS:
        kw = sc.case_kwargs()
        case = ieee24("vsps", plant="reduced", **kw)
        assert case.plant.n_units == sc.units_online
    other = [s for s in SCENARIOS if s.unit_file][0].case_kwargs()["unit"]
    assert other.name == "validation-280MW" and other.dfim.speed_min == 0.87


def test_scenarios_with_the_same_bound_problem_share_one_bound_task():
    """The detailed plant's scenarios are judged against the reduced plant's bound and the
    0.05 s sample time's causal bound is the free one: each such bound is solved once."""
    from vsps_toolbox.studies.validation import _tasks

    by = {s.name: s for s in SCENARIOS}
    picked = [by[n] for n in ("stock", "calibrated", "detailed", "detailed_cal", "ts005",
                              "ts02")]
    tasks, held, bounds = _tasks(picked, ["fsps", "vic", "ampc"], 30.0, 10.0)
    assert {t.args[2:] for t in tasks if " bound" in t.key} == {(10.0, 30.0)}  # up to 30 s
    unextended, _, _ = _tasks(picked, ["fsps"], 30.0, 10.0, 10.0)
    assert {t.args[2:] for t in unextended if " bound" in t.key} == {(10.0, 10.0)}
    keys = [t.key for t in tasks]
    assert len(set(keys)) == len(keys)
    assert held["ts005"]["ampc"] == 0 and held["ts02"]["ampc"] == 2
    assert held["stock"]["ampc"] == 1 and held["stock"]["vic"] == 0
    assert bounds["detailed", 1] == bounds["stock", 1] == "stock bound1"
    assert bounds["detailed_cal", 0] == bounds["calibrated", 0] == "calibrated bound0"
    assert bounds["ts005", 0] == bounds["ts02", 0] == "stock bound0"
    assert bounds["ts02", 2] == "ts02 bound2"
    n_bounds = sum(" bound" in k for k in keys)
    assert all(" bound" in k for k in keys[:n_bounds])  # the longest tasks first
    solved = [k for k in keys if " bound" in k]
    assert sorted(solved) == sorted({"stock bound0", "stock bound1", "calibrated bound0",
                                     "calibrated bound1", "ts02 bound2"})


def test_the_quick_set_is_the_stock_case_study_and_the_ampc_meets_its_bar(quick):
    """The stock scenario's runs are the case study's (the same tasks) and its bounds the case
    study's problems over 10 s (the quick set does not extend them), solved with METIS's
    ordering (the case study's records keep MUMPS's automatic one: the same optima within
    1e-4 relative, IPOPT's paths); the AMPC meets every criterion there: no fallback, every
    exact limit kept, ahead of FSPS and VIC, at least 0.85 of the causal bound's improvement,
    its reserve restored, no second dip."""
    from tests.landed import load

    (row,) = quick.rows
    landed = load("case-study-rts.json")
    for k in ("fsps", "vic", "ampc"):
        assert row[k]["max_deviation_hz"] == pytest.approx(
            landed["controllers"][k]["max_deviation_hz"], rel=1e-9), k
    for k in ("bound", "causal_bound"):
        assert row[k]["horizon_s"] == 10.0 and list(row[k]["horizons"]) == ["10"]
        assert row[k]["max_deviation_hz"] == pytest.approx(
            landed["controllers"][k]["max_deviation_hz"], rel=1e-4), k
    assert row["share_ampc"] == pytest.approx(landed["share_of_bound"]["ampc"], rel=1e-3)
    assert row["causal_bound"]["hold_s"] == pytest.approx(0.1)
    assert row["causal_bound"]["max_deviation_hz"] > row["bound"]["max_deviation_hz"]
    assert all(v is True for v in row["bar"].values()), row["bar"]
    assert row["controllers"] == ["fsps", "vic", "ampc"] and row["judged"] == "ampc"
    a = row["ampc"]
    assert a["fallbacks"] == 0 and a["limits_kept"]
    assert min(a["reserve"].values()) >= BAR["reserve_fraction"]
    assert a["later_max_hz"] <= a["first_extreme_hz"] + BAR["dip_tolerance_hz"]
    s = quick.summary()
    assert s["passed"] == 1 and not s["failed"] and s["judged"] == "ampc"
    assert s["median_share"] == pytest.approx(row["share_ampc"])
    text = quick.table()
    assert "the stock case" in text and "1 of 1 scenarios meet the bar" in text
    fig = quick.plot()
    assert "share of the causal bound" in fig.axes[0].get_xlabel()


def test_first_extreme_and_the_bar_by_hand():
    assert first_extreme([0, 1, 2, 1.9, 1.95, 2.5]) == (2.0, 2)
    ext, k = first_extreme(np.sin(np.linspace(0, 3, 301)) + 0.001)  # turns at pi/2
    assert k == 157 and ext == pytest.approx(1.001, abs=1e-4)
    run = {"max_deviation_hz": 0.7, "fallbacks": 0, "limits_kept": True,
           "reserve_restored": True, "no_second_dip": True}
    got = {"fsps": {"max_deviation_hz": 1.0}, "vic": {"max_deviation_hz": 0.9},
           "ampc": run, "bound": {"max_deviation_hz": 0.6},
           "causal_bound": {"max_deviation_hz": 0.65}}
    names = ["fsps", "vic", "ampc"]
    row = _row(Scenario("x", "x"), got, names, "ampc")
    assert row["share_ampc"] == pytest.approx(0.3 / 0.35)
    assert row["share_vic"] == pytest.approx(0.1 / 0.4)  # VIC's own bound: the free one
    assert row["causal_gain_pct"] == pytest.approx(35.0)
    assert row["bar"] == {"no_failure": True, "limits_kept": True, "beats_the_others": True,
                          "share": True, "reserve_restored": True, "no_second_dip": True}
    worse = _row(Scenario("y", "y"), {**got, "ampc": {**run, "max_deviation_hz": 0.92,
                                                         "fallbacks": 2}}, names, "ampc")
    assert worse["bar"]["no_failure"] is False and worse["bar"]["share"] is False
    assert worse["bar"]["beats_the_others"] is False
    # a reference design (the NMPC) has its row and share, but need not be beaten
    ref = _row(Scenario("z", "z"), {**got, "nmpc": {**run, "max_deviation_hz": 0.66}},
               [*names, "nmpc"], "ampc")
    assert ref["bar"]["beats_the_others"] is True
    assert ref["share_nmpc"] == pytest.approx(0.34 / 0.4)  # against its own (free) bound
    # where the causal bound gains 2 % or less, the comparison criteria do not apply
    flat = _row(Scenario("z", "z"), {**got, "causal_bound": {"max_deviation_hz": 0.99}},
                names, "ampc")
    assert flat["bar"]["share"] is None and flat["bar"]["beats_the_others"] is None
    failed = _row(Scenario("f", "f"), {**got, "ampc": {"error": "SimulationError: stall"}},
                  names, "ampc")
    assert failed["bar"]["no_failure"] is False and failed["share_ampc"] is None
    v = Validation([row, worse], "mine")
    assert v.summary()["failed"] == {"y": ["no_failure", "beats_the_others", "share"]}
    assert "VIC sh" in v.table() and len(v.plot().axes) == 1


def test_bad_sets_are_one_line_errors(tmp_path):
    with pytest.raises(ParameterError, match="set = 'medium': expected one of quick, full"):
        validate("medium")
    with pytest.raises(ParameterError, match="unique"):
        validate("mine", scenarios=[Scenario("a", "a"), Scenario("a", "b")])
    p = run_cli("validate", "--set", "medium")
    assert p.returncode == 2 and "invalid choice" in p.stderr
    p = run_cli("validate", "--workers", "0")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--workers 0" in p.stderr
    with pytest.raises(ParameterError, match="judged = 'fsps'"):
        validate("quick", judged="fsps")
    p = run_cli("validate", "--controllers", "fsps,vic,ampc", "--judged", "nmpc")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--judged nmpc" in p.stderr
    p = run_cli("validate", "--controllers", "fsps,lqr")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "lqr" in p.stderr


@pytest.mark.cli
def test_vsps_validate_quick_writes_its_record_all_or_nothing(tmp_path, quick):
    out, js = tmp_path / "v", tmp_path / "v.json"
    p = run_cli("validate", "--set", "quick", "--out", str(out), "--json", str(js),
                "--workers", "1", "--quiet")
    assert p.returncode == 0, p.stderr
    assert "the stock case" in p.stdout and "meet the bar" in p.stdout  # exit 0: the bar met
    doc = json.loads(js.read_text())
    assert doc["set"] == "quick" and doc["version"] == VERSION and doc["bar"] == BAR
    assert doc["wall_time_s"] > 0
    # every configuration and bound of every row a task, none read from a store (none given)
    assert doc["tasks"] >= 4 * len(doc["rows"]) and doc["resumed"] == 0
    assert doc["rows"][0]["ampc"]["max_deviation_hz"] == pytest.approx(
        quick.rows[0]["ampc"]["max_deviation_hz"])
    assert sorted(f.name for f in out.iterdir()) == sorted(Validation.FILES)
    again = run_cli("validate", "--set", "quick", "--json", str(js), "--quiet")
    assert again.returncode == 2 and "--force" in again.stderr


class _FakeBound:
    """A solved bound's stand-in: its peak ``d`` Hz at ``t`` s, ``end`` Hz at its end."""

    def __init__(self, d, t, end, horizon):
        from types import SimpleNamespace as R

        self.max_deviation_hz, self.max_deviation_time_s = d, t
        self.max_deviation_pu, self._end = d / 60.0, 1.0 - end / 60.0
        self.settings = R(horizon_s=horizon)

    def __getitem__(self, name):
        assert name == "omega_pcc"
        return np.array([1.0, self._end])


def test_a_bound_that_holds_its_peak_to_its_window_end_is_solved_over_the_runs_length(
        monkeypatch):
    """A bound whose deviation at its window's end is still its peak (a plateau, the rotors'
    energy spent by then) is solved again over the runs' length at once; one that recovers
    (end below 0.99 of the peak) is not; the record keeps the last one's end share."""
    from vsps_toolbox.studies import validation as V

    ends = {10.0: 1.39, 30.0: 1.0}  # the 10 s window ends on its plateau; 30 s recovers
    calls = []

    def fake(key, fn, kw, horizon, *hold):
        calls.append(horizon)
        d = {10.0: 1.39, 30.0: 1.45}[horizon]
        return _FakeBound(d, 0.6, ends[horizon], horizon)

    monkeypatch.setattr(V, "_cached", fake)
    got = V._bound_task(SCENARIOS[0], 0.1, 10.0, 30.0)
    assert calls == [10.0, 30.0]
    assert got["horizon_s"] == 30.0 and got["max_deviation_hz"] == 1.45
    assert got["horizons"] == {"10": 1.39, "30": 1.45}
    assert got["end_share"] == pytest.approx(1.0 / 1.45)
    ends[10.0] = 0.98 * 1.39  # recovering by 2 % at the window's end: no extension
    calls.clear()
    got = V._bound_task(SCENARIOS[0], 0.1, 10.0, 30.0)
    assert calls == [10.0] and got["horizon_s"] == 10.0
    assert got["end_share"] == pytest.approx(0.98)
    assert V.extended_horizon(0.6, 10.0, 0.1, 30.0, V.PLATEAU) == 30.0
    assert V.extended_horizon(0.6, 10.0, 0.1, 30.0, V.PLATEAU - 1e-3) is None
    assert V.extended_horizon(0.6, 30.0, 0.1, 30.0, 1.0) is None  # already the run's length


def test_a_bound_with_its_peak_in_its_last_interval_is_solved_again_over_a_longer_horizon(
        monkeypatch):
    """The bound's horizon grows by 1.5 while its peak lies in its last interval (the window
    traded for what comes after), never past the runs' length; the record keeps each
    horizon's peak and the last one's is the bound; a failed extension leaves the last
    solved horizon's bound standing."""
    from types import SimpleNamespace as R

    from vsps_toolbox.studies import validation as V

    peaks = {10.0: (1.39, 10.0), 15.0: (1.43, 7.3), 22.5: (1.44, 22.5)}
    calls = []

    def fake(key, fn, kw, horizon, *hold):
        calls.append(horizon)
        if horizon not in peaks:
            raise RuntimeError("not solved")
        d, t = peaks[horizon]
        return _FakeBound(d, t, 0.5 * d, horizon)

    monkeypatch.setattr(V, "_cached", fake)
    sc = SCENARIOS[0]
    got = V._bound_task(sc, 0.1, 10.0, 30.0)
    assert calls == [10.0, 15.0]
    assert got["max_deviation_hz"] == 1.43 and got["horizon_s"] == 15.0
    assert got["horizons"] == {"10": 1.39, "15": 1.43}
    peaks[15.0] = (1.43, 15.0)  # the peak at the end again: 22.5, then 30 fails
    calls.clear()
    got = V._bound_task(sc, 0.1, 10.0, 30.0)
    assert calls == [10.0, 15.0, 22.5, 30.0]
    assert got["horizon_s"] == 22.5 and got["horizons"]["30"] == "RuntimeError: not solved"
    calls.clear()
    assert V._bound_task(sc, 0.0, 10.0, 10.0)["horizon_s"] == 10.0  # no longer run
    assert calls == [10.0]
    assert V.extended_horizon(9.95, 10.0, 0.1, 30.0) == 15.0
    assert V.extended_horizon(9.8, 10.0, 0.1, 30.0) is None
