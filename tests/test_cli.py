"""The vsps command: JSON shape, LaTeX, figures and one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest

from tests.cli_run import run
from vsps_toolbox.cli import main

pytestmark = pytest.mark.cli


def run_installed(*args):
    """Run the installed entry point in a subprocess, as a user would."""
    return subprocess.run([sys.executable, "-m", "vsps_toolbox.cli", *args],
                          capture_output=True, text=True, timeout=120)


def test_json_has_the_documented_shape():
    p = run_installed("derive", "paper-250MW", "--at", "P_e=0.8,omega_r=0.9,omega_pcc=1.0", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["unit"] == "paper-250MW"
    assert {k: out["operating_point"][k] for k in ("P_e", "omega_pcc", "omega_r")} == \
        {"P_e": 0.8, "omega_pcc": 1.0, "omega_r": 0.9}
    assert out["variables"] == ["dP_e", "domega_pcc", "domega_r", "dP_ref"]
    assert 1.0 < out["r_ur"] < 1.1
    names = [c["name"] for c in out["constraints"]]
    assert names[:4] == ["rotor_current", "stator_current", "rotor_voltage_steady",
                         "rotor_voltage_dynamic"]
    for c in out["constraints"]:
        assert set(c) >= {"name", "coefficients", "rhs", "value", "limit"}
        assert set(c["coefficients"]) == set(out["variables"])
        assert c["rhs"] == pytest.approx(c["limit"] - c["value"])
    dyn = out["constraints"][3]
    assert dyn["coefficients"]["dP_ref"] > 0
    assert all(dyn["coefficients"][v] == 0 for v in ("dP_e", "domega_pcc", "domega_r"))
    # stator current at (0.8, 1, 0.9): I_s = P_e omega_pcc / (U_s omega_r)
    assert out["constraints"][1]["value"] == pytest.approx(0.8 / 0.9)


def test_user_unit_file_super_synchronous(tmp_path, stock):
    from vsps_toolbox import save_unit

    path = save_unit(stock.replace(name="my-unit", l_m=3.5, u_r_max=0.2), tmp_path / "my.toml")
    p = run("derive", str(path), "--at", "P_e=0.7,omega_r=1.12", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["unit"] == "my-unit"
    steady = out["constraints"][2]
    # super-synchronous branch: raising omega_r raises |C_rd|
    assert steady["coefficients"]["domega_r"] > 0
    assert out["constraints"][3]["coefficients"]["dP_ref"] < 0  # the down direction binds


def test_table_latex_and_figures(tmp_path, capsys):
    assert main(["derive", "paper-250MW"]) == 0
    out = capsys.readouterr().out
    assert "defaults used: P_e = 0.899928, omega_r = 0.85, omega_pcc = 1" in out
    assert "rotor_voltage_dynamic_down" in out and "r_Ur over the rated range" in out
    assert main(["derive", "paper-250MW", "--latex", "--at", "P_e=0.8,omega_r=0.9"]) == 0
    tex = capsys.readouterr().out
    assert r"i_{sd} = - \frac{P_{e} \omega_{PCC}}{U_{s} \omega_{r}}" in tex
    assert r"\Delta P_e" in tex
    fig4, reg = tmp_path / "fig4.png", tmp_path / "region.png"
    assert main(["derive", "paper-250MW", "--at", "P_e=0.8,omega_r=0.9",
                 "--plot-r-ur", str(fig4), "--plot-region", str(reg)]) == 0
    assert fig4.read_bytes()[:4] == b"\x89PNG" and reg.stat().st_size > 10_000
    capsys.readouterr()
    # an existing file is not overwritten without --force
    before = fig4.read_bytes()
    assert main(["derive", "paper-250MW", "--plot-r-ur", str(fig4)]) == 2
    assert "exists" in capsys.readouterr().err
    assert fig4.read_bytes() == before


def test_assumption_switches(capsys):
    assert main(["derive", "paper-250MW", "--assume", "zero_reactive_power=off",
                 "--at", "P_e=0.8,omega_r=0.9,Q=0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["assumptions"]["zero_reactive_power"] is False
    assert out["operating_point"]["Q"] == 0.2
    assert main(["derive", "paper-250MW", "--assume", "steady_stator_flux=off", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "rotor_voltage_dynamic" not in [c["name"] for c in out["constraints"]]
    assert "steady_stator_flux" in out["notes"][0]


@pytest.mark.parametrize(("args", "message"), [
    (["derive", "missing.toml"], "missing.toml: no such file"),
    (["derive", "paper-250MW", "--at", "P_e=0.8,omega_r=0.7"],
     "omega_r = 0.7 is outside the speed range"),
    (["derive", "paper-250MW", "--at", "P_e=abc"], "P_e = 'abc' is not a number"),
    (["derive", "paper-250MW", "--at", "P_e0.8"], "expected NAME=VALUE"),
    (["derive", "paper-250MW", "--at", "speed=0.9"], "unknown operating-point name 'speed'"),
    (["derive", "paper-250MW", "--assume", "flat_earth=on"], "unknown assumption 'flat_earth'"),
    (["derive", "paper-250MW", "--r-ur", "big"], "--r-ur 'big'"),
    (["derive", "paper-250MW", "--json", "--latex"], "not allowed with argument"),
    (["derive"], "the following arguments are required: UNIT"),
])
def test_errors_are_one_line_exit_2_no_traceback(args, message):
    p = run(*args)
    assert p.returncode == 2
    assert message in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "Traceback" not in p.stderr and p.stdout == ""


def test_bad_unit_file_is_one_line(tmp_path, stock):
    from vsps_toolbox import save_unit

    d = stock.to_dict()
    d["dfim"]["speed_max"] = 1.0
    import tomli_w

    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(d))
    p = run("derive", str(f))
    assert p.returncode == 2 and "speed_max = 1.0 is outside the valid range (1, 2] pu" in p.stderr
    f2 = save_unit(stock.replace(i_s_max=1.0), tmp_path / "weak.toml")
    p = run("derive", str(f2))
    assert p.returncode == 2 and "i_s_max = 1 makes the rated operating range infeasible" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_units_lists_stock_sets(capsys):
    assert main(["units"]) == 0
    assert "paper-250MW: 250 MW" in capsys.readouterr().out


@pytest.mark.parametrize("workers, preset, expected", [
    (2, None, "1"),      # worker processes: one BLAS thread each
    (1, None, None),     # serial: the libraries' own default
    (4, "3", "3"),       # the user's setting stands
])
def test_worker_processes_run_single_threaded_blas(monkeypatch, workers, preset, expected):
    import argparse

    from vsps_toolbox.cli import BLAS_THREADS, _single_threaded_workers

    for name in BLAS_THREADS:
        if preset is None:
            monkeypatch.delenv(name, raising=False)
        else:
            monkeypatch.setenv(name, preset)
    _single_threaded_workers(argparse.Namespace(workers=workers))
    import os

    assert [os.environ.get(name) for name in BLAS_THREADS] == [expected] * len(BLAS_THREADS)


def test_the_parser_imports_no_numeric_library():
    """The BLAS threads are set after parsing: parsing must not load NumPy or CasADi."""
    code = ("import sys; from vsps_toolbox.cli import _parser; "
            "_parser().parse_args(['validate', '--workers', '2']); "
            "print(sorted(m for m in ('numpy', 'casadi', 'scipy') if m in sys.modules))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"
