"""What a user sees and keeps: all-or-nothing result sets, file modes, the CLI's help, ranges,
aliases and start-up imports, the stock unit's export, the metrics' definitions and the figure."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.cli_run import run
from vsps_toolbox.cli import main
from vsps_toolbox.params import OutputSet, load_unit, write_atomic
from vsps_toolbox.simulation import SimulationResult
from vsps_toolbox.simulation.metrics import frequency_metrics

pytestmark = pytest.mark.cli




def tree(folder):
    """Every path under ``folder`` with its bytes (files) or None (folders)."""
    return {p.relative_to(folder): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


# --- all or nothing -----------------------------------------------------------------------

def test_an_unwritable_destination_fails_before_the_run(tmp_path):
    for args in (["--json", "/proc/vsps-x.json", "--out", str(tmp_path / "o")],
                 ["--out", "/proc/vsps-x"]):
        p = run("simulate", "ieee24", "--kind", "fsps", "--duration", "2", "--quiet", *args,
                cwd=tmp_path)
        assert p.returncode == 2 and "/proc/vsps-x" in p.stderr, p.stderr
        assert len(p.stderr.strip().splitlines()) == 1
        assert "simulated in" not in p.stdout  # refused before the simulation started
        assert list(tmp_path.iterdir()) == []  # nothing created, no staging left behind
    p = run("analyze", "paper-250MW", "--power", "0.8", "--out", "/proc/vsps-y", "--quiet")
    assert p.returncode == 2 and "operating points" not in p.stdout


def _failing_figure(*args, **kwargs):
    raise OSError(28, "No space left on device")


def test_a_failure_after_the_run_leaves_nothing(tmp_path, monkeypatch, capsys):
    import vsps_toolbox.plotting as plotting

    monkeypatch.setattr(plotting, "save_figure", _failing_figure)
    out, js = tmp_path / "new" / "o", tmp_path / "m.json"
    rc = main(["simulate", "ieee24", "--kind", "fsps", "--duration", "2", "--quiet",
               "--out", str(out), "--json", str(js)])
    assert rc == 2 and "No space left" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # not even the folders --out would have made
    rc = main(["analyze", "paper-250MW", "--power", "0.8", "--quiet", "--out", str(out),
               "--json", str(js)])
    # the report is all or nothing; the sweep's own store keeps its computed points (written
    # as they came), so that --resume finishes the report without computing them again
    assert rc == 2 and not js.exists()
    assert {p.relative_to(out).as_posix() for p in out.rglob("*")} == {
        "sweep", "sweep/sweep.json", "sweep/chunk-000000.jsonl"}
    monkeypatch.undo()
    capsys.readouterr()
    assert main(["analyze", "paper-250MW", "--power", "0.8", "--quiet", "--out", str(out),
                 "--json", str(js)]) == 2  # the store is there: resume or replace, not silently
    assert "--resume continues it" in capsys.readouterr().err
    import vsps_toolbox.cli.analyze as cli_analyze

    def no_workers(*a, **k):  # the store holds every point: no worker need start
        raise AssertionError("workers started for a complete store")

    monkeypatch.setattr(cli_analyze, "_local_workers", no_workers)
    assert main(["analyze", "paper-250MW", "--power", "0.8", "--out", str(out), "--workers",
                 "2", "--json", str(js), "--resume"]) == 0
    assert "resuming: 1 of 1 points are in" in capsys.readouterr().out
    assert js.exists() and (out / "points.csv").exists()


def test_an_existing_result_set_is_untouched_by_a_failed_replacement(tmp_path, monkeypatch,
                                                                     capsys):
    out, js = tmp_path / "o", tmp_path / "m.json"
    args = ["simulate", "ieee24", "--kind", "fsps", "--duration", "2", "--quiet",
            "--out", str(out), "--json", str(js)]
    assert main(args) == 0
    before = tree(tmp_path)
    assert {p.name for p in out.iterdir()} == {"ieee24-fsps-reduced.npz",
                                              "ieee24-fsps-reduced.json",
                                              "ieee24-fsps-reduced.png"}
    capsys.readouterr()
    assert main(args) == 2  # exists: refused, before the run, with the flag to pass
    err = capsys.readouterr().err
    assert "pass --force to replace it" in err and "overwrite" not in err
    import vsps_toolbox.plotting as plotting

    monkeypatch.setattr(plotting, "save_figure", _failing_figure)
    assert main([*args, "--force", "--dispatch", "180"]) == 2
    assert tree(tmp_path) == before  # neither the old files changed nor new ones added
    monkeypatch.undo()
    assert main([*args, "--force", "--dispatch", "180"]) == 0
    after = tree(tmp_path)
    assert set(after) == set(before) and after != before
    assert json.loads(js.read_text())["dispatch_mw"] == 180.0


def test_output_set_puts_back_what_it_replaced_when_a_move_fails(tmp_path, monkeypatch):
    import vsps_toolbox.params.io as pio

    a, b = tmp_path / "a.txt", tmp_path / "sub" / "b.txt"
    a.write_text("old")
    outputs = OutputSet(force=True, hint="pass --force")
    outputs.add(a).write_text("new")
    outputs.add(b).write_text("b")
    real = os.replace

    def replace(src, dst):  # the second file's move fails after the first's succeeded
        if os.fspath(dst) == os.fspath(b):
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(pio.os, "replace", replace)
    with pytest.raises(ValueError, match="nothing was changed"):
        outputs.commit()
    monkeypatch.undo()
    assert a.read_text() == "old" and not b.parent.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]  # no staging left


def test_output_set_never_moves_a_folder_aside(tmp_path):
    b = tmp_path / "b.txt"
    with pytest.raises(ValueError, match="not a regular file"), OutputSet(force=True) as outputs:
        outputs.add(b).write_text("b")
        b.mkdir()  # a folder appears where the file goes
        (b / "keep").write_text("mine")
    assert (b / "keep").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.txt"]


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_get_the_mode_the_umask_gives(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        f = write_atomic(tmp_path / "x.bin", b"1")
        assert f.stat().st_mode & 0o777 == mode
        with OutputSet() as outputs:
            outputs.add(tmp_path / "set" / "y.txt").write_text("2")
        assert (tmp_path / "set" / "y.txt").stat().st_mode & 0o777 == mode
    finally:
        os.umask(old)


# --- the CLI -----------------------------------------------------------------------------

def test_help_shows_every_default(capsys):
    from vsps_toolbox.cli import _parser

    parser = _parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, sp in sub.choices.items():
        text = sp.format_help()
        assert sp.description, name
        for action in sp._actions:
            if action.option_strings and action.default not in (None, False, [], "",
                                                                 "==SUPPRESS=="):
                assert action.help and "%(default)s" not in action.help
                assert f"(default: {action.default})" in " ".join(text.split()), \
                    (name, action.dest)
    units_help = sub.choices["units"].format_help()
    assert "--export NAME FILE" in units_help and "--path NAME" in units_help


def test_kind_and_its_alias_and_units_online(tmp_path):
    js1, js2 = tmp_path / "a.json", tmp_path / "b.json"
    p = run("simulate", "ieee24", "--units", "fsps", "--duration", "2", "--quiet", "--json",
            str(js1))
    assert p.returncode == 0, p.stderr
    p = run("simulate", "ieee24", "--kind", "fsps", "--units-online", "1", "--dispatch", "150",
            "--duration", "2", "--quiet", "--json", str(js2))
    assert p.returncode == 0, p.stderr
    a, b = json.loads(js1.read_text()), json.loads(js2.read_text())
    assert a["kind"] == b["kind"] == "fsps" and a["units_online"] == 2
    assert b["units_online"] == 1 and set(b["limits"]) == {"unit1"}
    p = run("simulate", "ieee24", "--units-online", "3")
    assert p.returncode == 2 and "--units-online 3: bus 13 holds 591 MW" in p.stderr
    p = run("analyze", "paper-250MW", "--units", "fsps", "--power", "0.9", "--quiet")
    assert p.returncode == 0 and "fsps" in p.stdout


@pytest.mark.parametrize(("args", "message"), [
    (["analyze", "paper-250MW", "--power", "-0.2:0.5:3"],
     "--power -0.2:0.5:3: -0.2 is outside (0, 1] pu of the rated active power"),
    (["analyze", "paper-250MW", "--speed", "-1"], "--speed"),
    (["analyze", "paper-250MW", "--power", "1.2"], "--power 1.2: 1.2 is outside (0, 1]"),
    (["simulate", "ieee24", "--duration", "1"], "--duration 1: valid range [2, 3600] s"),
    (["simulate", "ieee24", "--record-dt", "0"], "--record-dt 0: valid range"),
    (["units", "--export", "nope", "x.toml"], "nope"),
])
def test_range_errors_are_one_line(args, message, tmp_path):
    p = run(*args, cwd=tmp_path)
    assert p.returncode == 2 and message in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_light_commands_do_not_import_the_numerical_stack():
    """``vsps --help`` and ``vsps units`` start at once (timed in benchmarks/startup.py): they
    import none of casadi, control, sympy, scipy, matplotlib, pandas, piqp."""
    heavy = ("casadi", "control", "sympy", "scipy", "matplotlib", "pandas", "piqp")
    code = ("import sys, contextlib, io\nfrom vsps_toolbox.cli import main\n"
            "for argv in (['units'], ['units', '--path', 'paper-250MW']):\n"
            "    with contextlib.redirect_stdout(io.StringIO()): main(argv)\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            f"print('heavy:' + ','.join(m for m in {heavy!r} if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "heavy:"


def test_units_path_and_export(tmp_path, stock):
    p = run("units", "--path", "paper-250MW")
    assert p.returncode == 0 and p.stdout.strip().endswith("paper-250MW.toml")
    f = tmp_path / "mine.toml"
    p = run("units", "--export", "paper-250MW", str(f))
    assert p.returncode == 0, p.stderr
    mine = load_unit(f)
    assert mine.to_dict() == stock.to_dict()
    text = f.read_text()
    assert "MODELS.md" not in text and "docs/" in text  # cites pages the repository has
    f.write_text(text.replace("paper-250MW", "mine", 1))
    p = run("units", "--export", "paper-250MW", str(f))
    assert p.returncode == 2 and "pass --force" in p.stderr
    assert "mine" in f.read_text()  # kept


# --- metrics -------------------------------------------------------------------------------

def _result(t, dw, f0=60.0):
    return SimulationResult(t, {"omega_pcc": 1.0 + dw}, {"frequency_hz": f0})


def test_metrics_of_a_known_trajectory():
    """A dip to a nadir that then settles exponentially: every metric against its formula."""
    t = np.arange(0.0, 60.0 + 1e-9, 0.01)
    nadir_t, a, end, tau = 2.0, -0.012, -0.006, 1.5
    dw = np.where(t < nadir_t, a * t / nadir_t,
                  end + (a - end) * np.exp(-(t - nadir_t) / tau))
    m = frequency_metrics(_result(t, dw))
    assert m["max_deviation_pu"] == pytest.approx(0.012)
    assert m["max_deviation_hz"] == pytest.approx(0.72) and m["nadir_hz"] == pytest.approx(-0.72)
    assert m["max_deviation_time_s"] == m["time_s"] == pytest.approx(nadir_t)
    assert m["rocof_hz_s"] == pytest.approx(60 * 0.012 / nadir_t, rel=1e-6)  # the ramp's slope
    assert m["settled"] and m["settled_deviation_hz"] == pytest.approx(60 * end, abs=1e-9)
    # the deviation leaves the band |f - end| <= 5 % of 0.72 Hz at t = nadir + tau ln(10/0.5)
    band = 0.05 * 0.72
    assert m["settling_band_hz"] == pytest.approx(band)
    t_settle = nadir_t + tau * np.log(60 * (end - a) / band)
    assert m["settling_time_s"] == pytest.approx(t_settle, abs=0.011)


def test_metrics_of_a_drifting_run_are_not_called_settled():
    t = np.arange(0.0, 20.0 + 1e-9, 0.01)
    dw = -0.01 + 1e-4 * t  # still recovering: +0.006 Hz/s
    m = frequency_metrics(_result(t, dw))
    assert not m["settled"] and m["settled_deviation_hz"] is None and m["settling_time_s"] is None
    assert m["drift_hz_s"] == pytest.approx(0.006, rel=1e-6)
    assert m["end_deviation_hz"] == pytest.approx(60 * (-0.01 + 1e-4 * 19.0), rel=1e-3)
    with pytest.raises(ValueError, match="shorter than"):
        frequency_metrics(_result(t[:100], dw[:100]))


def test_the_schema_documents_every_key_the_metrics_give():
    from vsps_toolbox.simulation.metrics import report_schema

    schema = report_schema()
    t = np.arange(0.0, 5.0, 0.01)
    keys = set(frequency_metrics(_result(t, -0.01 * np.ones_like(t))))
    props = schema["properties"]["metrics"]["properties"]
    assert keys == set(props) == set(schema["properties"]["metrics"]["required"])
    assert all(p.get("description") for p in props.values())
    for k in ("max_deviation_hz", "max_deviation_pu", "rocof_hz_s", "realtime_factor"):
        assert k in props or k in schema["properties"]  # keys scripts read stay


# --- the figure ----------------------------------------------------------------------------

def test_the_figure_reads_in_hz_with_the_nadir_marked():
    from vsps_toolbox.cases import ieee24
    from vsps_toolbox.simulation import simulate

    case = ieee24("vsps", "governor")
    res = simulate(case.plant, case.controllers, case.scenario, 3.0, progress=False)
    fig = res.plot(title=case.title)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "frequency (Hz)"
    f = ax.lines[0].get_ydata()
    assert f[0] == pytest.approx(60.0) and f.min() < 59.5  # Hz, not pu
    m = frequency_metrics(res)
    marker = ax.lines[1]
    assert marker.get_xdata()[0] == pytest.approx(m["max_deviation_time_s"])
    assert marker.get_ydata()[0] == pytest.approx(60.0 - m["max_deviation_hz"])
    assert f"{m['nadir_hz']:+.3f} Hz" in marker.get_label()
    assert "+300 MW: 100 MW at each of buses 5, 8, 14" in fig._suptitle.get_text().replace(
        "\n", " ")
    labels = [line.get_label() for a in fig.axes[1:] for line in a.lines]
    assert "units 1-2" in labels  # identical units drawn as one labelled line
    for a in fig.axes[1:]:
        a.figure.canvas.draw() if hasattr(a.figure.canvas, "draw") else None
        assert a.yaxis.get_major_formatter().get_offset() == ""  # no offset notation
    mw = fig.axes[1].lines[0].get_ydata()
    assert mw[0] == pytest.approx(200.0, rel=1e-3)  # the dispatch in MW


def test_unknown_kind_and_system_are_errors_not_silent_defaults():
    from vsps_toolbox.errors import ParameterError
    from vsps_toolbox.simulation.metrics import limit_utilization
    from vsps_toolbox.studies.tuning import tuned_settings

    with pytest.raises(ParameterError, match="kind = 'vssp'"):
        limit_utilization(None, [], "vssp")
    with pytest.raises(ParameterError, match="system = 'rst'.*rts, calibrated"):
        tuned_settings("vic", "rst")
    from vsps_toolbox.controllers import AMPCSettings

    # the shipped set: the defaults with three QPs per sample
    assert tuned_settings("ampc", "calibrated") == AMPCSettings(sqp_iterations=3)


def test_a_killed_runs_staging_folder_is_removed_by_the_next_run_into_the_same_place(tmp_path):
    """A process killed (SIGKILL) between staging and commit leaves its hidden staging
    folders beside the JSON file and inside --out; the next run that stages there removes
    them (their lock died with the process), and keeps a running command's."""
    import signal
    import time

    from vsps_toolbox.params import io

    out, js = tmp_path / "out", tmp_path / "report.json"
    out.mkdir()
    code = ("import os, signal, sys\n"
            "from vsps_toolbox.params import OutputSet\n"
            "o = OutputSet()\n"
            f"o.add({str(out / 'fig.png')!r}).write_text('x')\n"
            f"o.add({str(js)!r}).write_text('{{}}')\n"
            "print('staged', flush=True)\n"
            "os.kill(os.getpid(), signal.SIGKILL)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL and "staged" in proc.stdout
    left = sorted(tmp_path.glob(".vsps-staging-*")) + sorted(out.glob(".vsps-staging-*"))
    assert len(left) == 2
    # a command that is running now: its folder is locked
    running = OutputSet()
    running.add(out / "other.txt").write_text("y")
    old = time.time() - 2 * io.STALE_AFTER_S
    for p in [*left, *out.glob(".vsps-staging-*")]:
        os.utime(p, (old, old))
    with OutputSet() as o:  # the next run into the same places
        o.add(out / "fig.png").write_text("new")
        o.add(js).write_text("{}")
    assert not any(p.exists() for p in left)
    kept = list(out.glob(".vsps-staging-*"))
    assert len(kept) == 1 and (kept[0] / ".lock").exists()  # the running command's
    running.commit()
    assert not list(out.glob(".vsps-staging-*")) and not list(tmp_path.glob(".vsps-staging-*"))
    assert (out / "fig.png").read_text() == "new" and (out / "other.txt").read_text() == "y"
