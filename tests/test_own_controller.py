"""A controller from outside the package (tests/droop_controller.py), registered and run
through every command: simulate, the linear analysis and its margins, the case study,
tuning, and the CLI. No file of vsps_toolbox/ names it.

Also, for every registered controller (so a new one gets it too): its linear equivalent
against a small-signal run of its nonlinear closed loop.
"""

import importlib
import json

import control
import numpy as np
import pytest

from vsps_toolbox.cases import ieee24, ieee24_grid
from vsps_toolbox.cli import main
from vsps_toolbox.controllers import analysis_controllers, registry
from vsps_toolbox.linear import AnalysisPoint, analyze_point, load_to_frequency
from vsps_toolbox.simulation import simulate
from vsps_toolbox.simulation.metrics import frequency_metrics
from vsps_toolbox.studies.case_study import case_study
from vsps_toolbox.studies.tuning import tune


@pytest.fixture(scope="module")
def droop():
    """The test's own controller, registered for this module's tests, removed after."""
    module = importlib.import_module("tests.droop_controller")
    registry.register(module.SPEC)
    yield module
    registry.unregister("droop")


def test_the_registry_has_it_after_an_import_and_nothing_else(droop):
    assert registry.names()[-1] == "droop"
    assert registry.names()[:4] == ["fsps", "governor", "vic", "ampc"]
    spec = registry.get("droop")
    assert spec.settings is droop.DroopSettings and spec.scope == "unit"
    assert spec.make_settings({"k_f": 4.0}).k_f == 4.0
    with pytest.raises(registry.ParameterError, match="k_f"):
        spec.make_settings({"k_f": -1.0})


def test_simulate_the_droop_acts_as_declared(droop):
    """P_ref[i] = P_set - k_f (omega_pcc - 1) at every sample (clip inactive for 300 MW at
    200 MW dispatch), and the nadir lies between the constant-power and VIC runs."""
    case = ieee24("vsps", "droop", settings={"k_f": 2.0})
    assert [c.name for c in case.controllers] == ["droop[1]", "droop[2]"]
    res = simulate(case.plant, case.controllers, case.scenario, 6.0, progress=False)
    p_set = case.controllers[0].governor.p_set
    # recorded at the sample instants (10 ms): the command computed from the frequency
    # recorded at the same instant, an algebraic relation (to rounding)
    dp = res["P_ref[1]"] - p_set
    np.testing.assert_allclose(dp, -2.0 * (res["omega_pcc"] - 1.0), rtol=0, atol=1e-12)
    assert dp.max() > 0.02  # the droop did act (about 0.029 pu at the nadir)
    base = ieee24("vsps")
    dev_gov = frequency_metrics(simulate(base.plant, base.controllers, base.scenario, 6.0,
                                         progress=False))["max_deviation_hz"]
    assert frequency_metrics(res)["max_deviation_hz"] < dev_gov


def test_analysis_margins_of_its_loops(droop):
    """Both loops of unit 1 broken at the droop's outputs: the speed governor's G_ref loop as
    without the droop, the droop's P_ref loop with its gain below 1 (no crossover: infinite
    gain and phase margins) and a stability margin that shrinks as k_f grows."""
    unit, grid = ieee24("vsps").plant.units[0], ieee24_grid()

    def margins(k_f):
        r = analyze_point(unit, AnalysisPoint(power=0.8, controller="droop",
                                              gains={"k_f": k_f}), grid, analysis_controllers)
        assert r["ok"] and r["point"]["controller"] == "droop" and r["closed_loop_stable"]
        return r["margins"]

    base = analyze_point(unit, AnalysisPoint(power=0.8), grid, analysis_controllers)["margins"]
    low, high = margins(2.0), margins(8.0)
    assert low["G_ref[1]"]["pm_deg"] == pytest.approx(base["G_ref[1]"]["pm_deg"], rel=1e-6)
    assert low["P_ref[1]"]["gm_db"] == np.inf and low["P_ref[1]"]["pm_deg"] == np.inf
    assert 0 < high["P_ref[1]"]["sm"] < low["P_ref[1]"]["sm"] <= 1.0


def test_case_study_and_every_pair(droop):
    study = case_study(controllers=["vic", "droop"], bound=False, duration=3.0,
                       bound_horizon=1.0, progress=False)
    r = study.report
    assert list(r["controllers"]) == ["fsps", "vic", "droop"]
    assert set(r["improvement_pct"]) == {"vic_vs_fsps", "droop_vs_fsps", "droop_vs_vic"}
    dev = {k: v["max_deviation_hz"] for k, v in r["controllers"].items()}
    assert r["improvement_pct"]["droop_vs_vic"] == pytest.approx(
        100 * (dev["vic"] - dev["droop"]) / dev["vic"], rel=1e-12)
    assert set(r["limits"]) == {"vic", "droop"} and r["settings"]["droop"] == {"k_f": 2.0}
    assert "droop vs VIC" in study.table()
    figs = study.figures()
    labels = [t.get_text() for t in figs["fig9"].axes[0].get_legend().get_texts()]
    assert "VSPS + droop" in labels


def test_tune_searches_its_space(droop):
    best, search = tune("droop", duration=3.0, max_evaluations=3, progress=False)
    assert isinstance(best, droop.DroopSettings)
    assert search.evaluations <= 3 and set(search.x) == {"k_f"}
    assert search.value == pytest.approx(min(h["value"] for h in search.history))


def test_the_cli_runs_it(droop, tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["simulate", "--controller", "droop", "--set", "k_f=3", "--duration", "3",
                 "--quiet", "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["controller"] == "droop" and rep["settings"] == {"k_f": 3.0}
    assert main(["simulate", "--controller", "droop", "--set", "k_f=-1", "--duration", "3"]) == 2
    assert "--set k_f=-1" in capsys.readouterr().err
    cs = tmp_path / "cs.json"
    assert main(["case-study", "--controllers", "fsps,droop", "--no-bound", "--duration", "3",
                 "--bound-horizon", "1", "--workers", "1", "--quiet", "--json", str(cs)]) == 0
    assert list(json.loads(cs.read_text())["controllers"]) == ["fsps", "droop"]
    assert main(["controllers"]) == 0
    assert "droop: proportional frequency droop" in capsys.readouterr().out


def _registered():
    """Every registered controller, the test's own included (imported here so that the
    parametrization sees it)."""
    module = importlib.import_module("tests.droop_controller")
    registry.register(module.SPEC)
    names = registry.names()
    registry.unregister("droop")
    return names


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "nmpc" else n
                                  for n in _registered()])  # the NMPC's 8 s run: a minute
def test_linear_equivalent_matches_a_small_signal_run(name, droop):
    """P_load -> omega_pcc of the plant closed with the controllers' linear equivalents
    against the nonlinear simulation of a 3 MW step (1 MW at each of three buses), at the
    controllers' sample instants, within 5 % of the peak deviation (measured for the
    toolbox's controllers: 1-3 %; the linear model leaves out the sampling of continuous
    laws at 10 ms and the plant's second-order terms)."""
    spec = registry.get(name)
    settings = spec.make_settings(spec.small_signal) if spec.settings else None
    case = ieee24(spec.plant_kind, name, settings=settings, load_step_mw=1.0)
    lin = load_to_frequency(case.plant, case.controllers)
    dt = lin.dt if lin.dt else None
    res = simulate(case.plant, case.controllers, case.scenario, 8.0, progress=False,
                   record_dt=dt)
    y = control.forced_response(lin * 0.03, T=res.t, U=np.ones(len(res.t))).outputs.ravel()
    dw = res["omega_pcc"] - 1.0
    err = np.max(np.abs(y - dw)) / np.max(np.abs(dw))
    assert err < 0.05, err


def test_an_installed_package_adds_its_controller_through_the_entry_point(tmp_path, monkeypatch):
    """A distribution on sys.path whose entry_points.txt names the controller in the group
    vsps_toolbox.controllers (what ``pip install`` of a package declaring it leaves): the
    registry finds it on first use; a broken entry point is a warning, not a failure."""
    dist = tmp_path / "my_droop-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-droop\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[vsps_toolbox.controllers]\ndroop = tests.droop_controller:SPEC\n"
        "broken = no_such_module_here:SPEC\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    saved = (dict(registry._REGISTRY), dict(registry._SEQUENCE), registry._loaded)
    registry._REGISTRY.clear()
    registry._SEQUENCE.clear()
    registry._loaded = False
    try:
        with pytest.warns(RuntimeWarning, match="entry point 'broken'"):
            names = registry.names()
        assert names == ["fsps", "governor", "vic", "ampc", "nmpc", "droop"]
        assert registry.get("droop").description.startswith("proportional frequency droop")
    finally:
        registry._REGISTRY.clear()
        registry._REGISTRY.update(saved[0])
        registry._SEQUENCE.clear()
        registry._SEQUENCE.update(saved[1])
        registry._loaded = saved[2]
