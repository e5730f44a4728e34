"""A grid of the user's own: the standard model names and their aliases, the parameters'
checks, the grid file on every command, and the grid alone (no pumped-storage unit)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from vsps_toolbox import GenerationGroup, GridParameters, ParameterError
from vsps_toolbox.cases import ieee24, ieee24_grid
from vsps_toolbox.cli import main
from vsps_toolbox.models import build_plant
from vsps_toolbox.models.grid import ALIASES, MODELS
from vsps_toolbox.simulation import LoadStep, Scenario, simulate


def _group(kind, **params):
    return GenerationGroup("g", kind, 500.0, 350.0, h_s=4.0, params=params)


@pytest.mark.parametrize("alias", sorted(ALIASES))
def test_every_alias_is_its_standard_model_with_its_defaults(alias):
    """An alias (the toolbox's earlier kind) builds exactly the model of its standard name
    with the translated parameters: the same states, the same linearization."""
    old = _group(alias)
    new = GenerationGroup("g", old.model, 500.0, 350.0 if old.model != "DROOP" else 0.0,
                          h_s=4.0, params=old.standard_params())
    old = GenerationGroup("g", alias, 500.0, new.dispatch_mw, h_s=4.0)
    a, b = (build_plant(GridParameters((g,), h_extra=5.0), [], []).model for g in (old, new))
    assert a.states == b.states
    for m in (a, b):
        assert np.max(np.abs(np.asarray(m.f(m.x0, m.u0, m.p0)))) < 1e-12
    la, lb = (np.asarray(m.taylor(m.x0, m.u0, m.p0)[2]) for m in (a, b))
    np.testing.assert_array_equal(la, lb)
    assert old.power_droop == pytest.approx(new.power_droop, rel=1e-14)


def test_alias_parameters_translate_to_the_standard_names():
    assert _group("hydro", r=0.04, r_t=0.5, d_turb=0.0).standard_params() == {
        **MODELS["HYGOV"], "R": 0.04, "r": 0.5, "Dt": 0.0}
    battery = GenerationGroup("b", "battery", 100.0, 0.0, params={"r": 0.04, "t_b": 0.5})
    assert battery.standard_params() == {**MODELS["DROOP"], **ALIASES["battery"][2],
                                         "Dup": 25.0, "Ddn": 25.0, "Tlag": 0.5}
    assert not battery.synchronous and battery.power_droop == pytest.approx(0.04)


@pytest.mark.slow
def test_power_droop_of_each_model_is_its_steady_state_gain():
    """The droop each model reports equals its simulated steady state after a small step
    (an independent computation: the nonlinear model integrated to rest)."""
    for kind, params in (("TGOV1", {"Dt": 0.5}), ("IEEEG1", {"K": 25.0, "K7": 0.2, "T7": 1.0}),
                         ("HYGOV", {}), ("GAST", {"Dt": 0.2}), ("DROOP", {"Tlag": 0.2})):
        g = GenerationGroup("g", kind, 1000.0, 600.0 if kind != "DROOP" else 0.0, h_s=5.0,
                            params=params)
        grid = GridParameters((g,), d_sys=0.0, h_extra=5.0)
        res = simulate(build_plant(grid, [], []), [], Scenario("s", (LoadStep(0.0, 10.0),)),
                       400.0, progress=False)
        dw = res["omega_pcc"][-1] - 1.0
        assert dw == pytest.approx(-0.1 / g.droop_share, rel=2e-4), kind


@pytest.mark.parametrize("kind,params,words", [
    ("TGOV1", {"R": 0.0}, "R = 0: valid range (0, inf)"),
    ("TGOV1", {"T3": 0.0}, "T3 = 0 s: valid range (0, inf)"),
    ("TGOV1", {"VMAX": 0.5}, "outside VMIN..VMAX = [0, 0.5]"),
    ("IEEEG1", {"T2": 1.0}, "T2 = 1 with T1 = 0: a lead needs T1 > 0"),
    ("IEEEG1", {"UC": 0.1}, "need UC < 0 < UO"),
    ("HYGOV", {"GMAX": 0.4}, "outside GMIN..GMAX"),
    ("GAST", {"AT": 0.5}, "above the load limit AT = 0.5"),
    ("hydro", {"r_t": -0.3}, "r_t = -0.3: valid range (0, inf)"),
    ("steam_reheat", {"r": float("nan")}, "r = nan must be a finite number"),
    ("TGOV1", {"Xyz": 1.0}, "unknown parameter 'Xyz' for kind TGOV1"),
])
def test_bad_parameters_are_named_with_their_range(kind, params, words):
    with pytest.raises(ParameterError, match="group 'g'") as err:
        _group(kind, **params)
    assert words in str(err.value)


def test_grid_file_round_trip_with_standard_kinds_and_frequency(tmp_path):
    grid = GridParameters((GenerationGroup("coal", "IEEEG1", 800.0, 600.0, 4.0, (1, 2),
                                           {"T1": 0.2, "T2": 1.0, "K7": 0.1, "T7": 2.0}),
                           GenerationGroup("hydro", "hydro", 300.0, 200.0, 3.0),
                           GenerationGroup("wind", "DROOP", 400.0, 300.0, 0.0, (),
                                           {"Pmax": 0.9, "fdbd1": -0.0006})),
                          d_sys=1.5, frequency_hz=50.0)
    path = grid.to_toml(tmp_path / "g.toml")
    assert GridParameters.from_toml(path) == grid
    text = path.read_text()
    assert 'kind = "IEEEG1"' in text and "frequency_hz = 50.0" in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("frequency_hz = 50.0", "frequency_hz = -1"))
    with pytest.raises(ParameterError, match="frequency_hz = -1: valid range"):
        GridParameters.from_toml(bad)


def test_a_unit_rated_for_another_frequency_is_refused(stock):
    grid = GridParameters(ieee24_grid().groups, frequency_hz=50.0)
    with pytest.raises(ParameterError, match="rated for 60 Hz, the grid for 50 Hz"):
        build_plant(grid, [stock], [200.0])


def test_the_grid_alone_has_no_unit_and_its_frequency_is_the_grids():
    case = ieee24("vsps", units_online=0)
    assert case.controllers == [] and case.plant.n_units == 0
    assert case.name == "ieee24-alone" and "without pumped storage" in case.title
    assert not any("[1]" in s for s in case.plant.model.states)
    res = simulate(case.plant, [], case.scenario, 20.0, progress=False)
    assert res.meta["frequency_hz"] == 60.0
    # the initial RoCoF is the load step over the inertia, with no plant
    grid = case.plant.grid
    f = case.plant.model.f(case.plant.x0, [3.0], case.plant.model.p0)
    assert float(f[0]) == pytest.approx(-3.0 / (2 * grid.h_sys), rel=1e-12)


def test_a_grid_file_gives_the_built_in_systems_results(tmp_path, capsys):
    """The modified RTS-24 written as a grid file and read back by --grid simulates to the
    built-in system's numbers; --units-online 0 simulates it alone (a deeper nadir)."""
    path = ieee24_grid().to_toml(tmp_path / "rts.toml")
    reports = {}
    for name, extra in (("built-in", []), ("file", ["--grid", str(path)]),
                        ("alone", ["--grid", str(path), "--units-online", "0"])):
        js = tmp_path / f"{name}.json"
        assert main(["simulate", *extra, "--controller", "vic", "--quiet", "--json",
                     str(js)]) == 0
        reports[name] = json.loads(js.read_text())
    capsys.readouterr()
    a, b, c = (reports[k]["metrics"] for k in ("built-in", "file", "alone"))
    assert a["max_deviation_hz"] == pytest.approx(b["max_deviation_hz"], rel=1e-9)
    assert c["max_deviation_hz"] > a["max_deviation_hz"] * 1.05
    assert reports["alone"]["units_online"] == 0


@pytest.mark.parametrize("args,words", [
    (["simulate", "--grid", "nope.toml"], "--grid nope.toml: no such file"),
    (["analyze", "paper-250MW", "--power", "0.8", "--grid", "nope.toml"], "no such file"),
    (["simulate", "--units-online", "9"], "--units-online 9: valid range [0, 8]"),
    (["analyze", "paper-250MW", "--power", "0.8", "--units-online", "0"],
     "vsps simulate --units-online 0 studies the grid alone"),
    (["case-study", "--grid", "nope.toml", "--no-bound"], "no such file"),
    (["tune", "--grid", "nope.toml", "--controller", "vic", "--out", "x.toml"],
     "no such file"),
])
def test_grid_errors_are_one_line_and_write_nothing(tmp_path, monkeypatch, capsys, args, words):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []


def test_a_grid_file_with_a_system_variant_is_refused(tmp_path, capsys):
    path = ieee24_grid().to_toml(tmp_path / "g.toml")
    assert main(["simulate", "--grid", str(path), "--system", "calibrated", "--quiet"]) == 2
    assert "leave it out with --grid" in capsys.readouterr().err


def test_analyze_on_a_grid_file(tmp_path, capsys):
    path = ieee24_grid().to_toml(tmp_path / "g.toml")
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["analyze", "paper-250MW", "--power", "0.8", "--json", str(a), "--quiet"]) == 0
    assert main(["analyze", "paper-250MW", "--power", "0.8", "--grid", str(path), "--json",
                 str(b), "--quiet"]) == 0
    capsys.readouterr()
    assert json.loads(a.read_text()) == json.loads(b.read_text())


# --- vsps grid import / check ---------------------------------------------------------------

def _vsps(tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "vsps_toolbox.cli", *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_grid_import_then_simulate_in_two_commands(tmp_path):
    andes = pytest.importorskip("andes")
    raw, dyr = andes.get_case("ieee14/ieee14.raw"), andes.get_case("ieee14/ieee14.dyr")
    p = _vsps(tmp_path, "grid", "import", raw, dyr, "--out", "ieee14.toml")
    assert p.returncode == 0, p.stderr
    assert "5 synchronous machines" in p.stdout and "inertia 2550 MW s" in p.stdout
    grid = GridParameters.from_toml(tmp_path / "ieee14.toml")
    assert grid.h_sys == pytest.approx(25.5) and grid.frequency_hz == 60.0
    assert sorted(g.kind for g in grid.groups) == ["IEEEG1", "TGOV1"]
    p = _vsps(tmp_path, "simulate", "--grid", "ieee14.toml", "--units-online", "1",
              "--dispatch", "60", "--step", "5", "--controller", "vic", "--quiet", "--json",
              "r.json")
    assert p.returncode == 0, p.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["load_step_mw"] == 15.0 and 0.05 < report["metrics"]["max_deviation_hz"] < 0.5
    # the grid file exists: refused without --force, the file untouched
    before = (tmp_path / "ieee14.toml").read_bytes()
    p = _vsps(tmp_path, "grid", "import", raw, dyr, "--out", "ieee14.toml")
    assert p.returncode == 2 and "pass --force" in p.stderr
    assert (tmp_path / "ieee14.toml").read_bytes() == before


@pytest.mark.slow
def test_grid_check_prints_the_comparison_and_writes_the_figure(tmp_path):
    andes = pytest.importorskip("andes")
    p = _vsps(tmp_path, "grid", "check", andes.get_case("ieee14/ieee14.raw"),
              andes.get_case("ieee14/ieee14.dyr"), "--step", "11.185", "--bus", "3", "--plot",
              "check.png")
    assert p.returncode == 0, p.stderr
    assert "nadir: network 59.8826 Hz" in p.stdout and "relative error: nadir +1.3%" in p.stdout
    assert (tmp_path / "check.png").stat().st_size > 10_000


@pytest.mark.parametrize("setup,args,words", [
    (None, ["import", "missing.raw", "missing.dyr", "--out", "g.toml"], "missing.raw: no such file"),
    ("bad-dyr", ["import", "{raw}", "bad.dyr", "--out", "g.toml"], "bad.dyr"),
    ("ieesgo", ["import", "{ieesgo}", "--unsupported", "error", "--out", "g.toml"], "IEESGO"),
    (None, ["check", "missing.raw", "--step", "10"], "missing.raw: no such file"),
    ("bad-dyr", ["check", "{raw}", "{dyr}", "--step", "0"], "--step 0: valid range"),
    ("bad-dyr", ["import", "{raw}", "{dyr}", "--load-damping", "-1", "--out", "g.toml"],
     "--load-damping -1: valid range"),
])
def test_grid_errors_are_one_line_exit_2_and_write_nothing(tmp_path, monkeypatch, capsys, setup,
                                                           args, words):
    andes = pytest.importorskip("andes")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    names = {"raw": andes.get_case("ieee14/ieee14.raw"), "dyr": andes.get_case("ieee14/ieee14.dyr"),
             "ieesgo": andes.get_case("ieee14/ieee14_ieesgo.xlsx")}
    if setup == "bad-dyr":
        (work / "bad.dyr").write_text("this is not a dynamic data file /\n")
    before = sorted(p.name for p in work.iterdir())
    assert main(["grid", *[a.format(**names) for a in args]]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1, err
    assert sorted(q.name for q in work.iterdir()) == before
