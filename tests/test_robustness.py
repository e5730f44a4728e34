"""The robustness Monte Carlo: sampling, the perturbed plant against the nominal model, noise,
paired runs, resume and replay, the report's statistics."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vsps_toolbox.errors import ParameterError
from vsps_toolbox.studies.robustness import (
    EXAMPLE,
    PARAMETERS,
    Distribution,
    Robustness,
    RobustnessStudy,
    perturbed_case_kwargs,
    read_sample,
    robustness,
    run_sample,
    sample_scenario,
)

ROOT = Path(__file__).resolve().parents[1]
SMALL = RobustnessStudy({"t_w": Distribution("uniform", low=0.8, high=1.2),
                         "step_mw": Distribution("uniform", low=80.0, high=120.0),
                         "noise_omega_hz": Distribution("fixed", value=1e-3)},
                        name="small", duration_s=2.0)


def test_the_same_seed_gives_the_same_samples_and_each_lies_in_its_distribution():
    a, b = EXAMPLE.samples(64, seed=7), EXAMPLE.samples(64, seed=7)
    assert a == b
    assert EXAMPLE.samples(64, seed=8) != a
    for k, d in EXAMPLE.uncertainty.items():
        v = np.array([s[k] for s in a])
        if d.kind == "uniform":
            assert v.min() >= d.low and v.max() <= d.high
            # a Latin hypercube puts exactly one sample in each of the 64 strata
            strata = np.floor((v - d.low) / (d.high - d.low) * 64).astype(int)
            assert sorted(strata) == list(range(64))
        else:
            assert np.all(v == d.value)
    trips = np.array([s["trip"] for s in EXAMPLE.samples(2000, seed=1)])
    assert set(trips) <= {0.0, 1.0}
    assert abs(trips.mean() - 0.2) < 0.03  # the trip's probability
    sob = RobustnessStudy(dict(EXAMPLE.uncertainty), sampling="sobol").samples(64, seed=2)
    assert sob == RobustnessStudy(dict(EXAMPLE.uncertainty), sampling="sobol").samples(64, 2)


def test_a_truncated_normal_keeps_its_bounds_and_its_median():
    d = Distribution("normal", mean=1.0, std=0.1, low=0.9, high=1.3)
    q = np.linspace(0.0, 1.0, 101)
    v = d.ppf(q)
    assert v.min() >= 0.9 - 1e-9 and v.max() <= 1.3 + 1e-9
    assert np.all(np.diff(v) > 0)
    from scipy.stats import truncnorm

    ref = truncnorm.ppf(q[1:-1], (0.9 - 1.0) / 0.1, (1.3 - 1.0) / 0.1, loc=1.0, scale=0.1)
    assert np.allclose(v[1:-1], ref, rtol=0, atol=1e-9)


def test_the_perturbation_reaches_the_plant_and_not_the_controllers_model():
    s = {**SMALL.nominal(), "second": 0.0, "trip": 0.0, "t_w": 1.2, "inertia": 0.8,
         "rate_max": 0.9, "d_sys": 0.1}
    kw = perturbed_case_kwargs(s)
    d0 = EXAMPLE.nominal()
    assert kw["unit"].hydraulics.t_w == pytest.approx(1.29 * 1.2)
    assert kw["unit"].servo.rate_max == pytest.approx(0.1 * 0.9)
    assert kw["grid_change"].inertia_factor == 0.8 and kw["grid_change"].d_sys == 0.1
    assert d0["t_w"] == 1.0
    keep: dict = {}
    res = run_sample(s, ["ampc"], duration_s=2.0, keep=keep)
    assert "error" not in res["ampc"], res
    true, ctrl, _ = keep["ampc"]
    ampc = ctrl[0]
    # the plant runs the perturbed water column and grid; the AMPC predicts with the nominal
    mp, tp = ampc.model_plant, true.plant
    i = tp.model.params.index("t_w")
    assert tp.model.p0[i] == pytest.approx(mp.model.p0[i] * 1.2)
    j = tp.model.params.index("t_wc")  # the shared conduit's is not the unit's
    assert tp.model.p0[j] == pytest.approx(mp.model.p0[j])
    assert tp.grid.h_sys == pytest.approx(mp.grid.h_sys * 0.8)


def test_noise_of_a_given_deviation_reaches_the_measurements():
    """What the controllers read is the plant's signal plus noise of the sample's standard
    deviation (1 mHz on the frequency, 2 MW on the power); the recorded signals are true."""
    s = {**SMALL.nominal(), "second": 0.0, "trip": 0.0, "noise_omega_hz": 1e-3,
         "noise_p_mw": 2.0}
    from vsps_toolbox.cases import ieee24
    from vsps_toolbox.studies.robustness import _noise

    plant = ieee24("vsps", "vic").plant
    noise = _noise(s, plant, seed=3)
    y = {"omega_pcc": 1.0, "P_e[1]": 0.7, "P_e[2]": 0.7}
    draws = np.array([[v["omega_pcc"], v["P_e[1]"]] for v in (noise(y) for _ in range(4000))])
    std = draws.std(axis=0)
    assert std[0] * plant.frequency_hz == pytest.approx(1e-3, rel=0.05)
    mva = plant.units[0].unit.rated_apparent_power_mva
    assert std[1] * mva == pytest.approx(2.0, rel=0.05)
    assert abs(draws[:, 0].mean() - 1.0) < 4 * 1e-3 / 60 / math.sqrt(4000)


def test_events_follow_the_sample():
    s = {**SMALL.nominal(), "second": 1.0, "trip": 1.0, "step_mw": 90.0, "step_time_s": 0.5,
         "second_mw": 40.0, "second_time_s": 4.0, "trip_mw": 120.0, "trip_time_s": 2.0}
    ev = sample_scenario(s).events
    assert [(e.t, e.mw, e.bus) for e in ev] == [(0.5, 90.0, 5), (0.5, 90.0, 8), (0.5, 90.0, 14),
                                                 (4.0, 40.0, 5), (2.0, 120.0, 14)]
    assert len(sample_scenario({**s, "second": 0.0, "trip": 0.0}).events) == 3


def test_a_study_is_paired_reproducible_and_its_report_is_its_rows_statistics():
    r1 = robustness(SMALL, 4, seed=5, controllers=("fsps", "vic"), progress=False)
    r2 = robustness(SMALL, 4, seed=5, controllers=("fsps", "vic"), progress=False)
    assert r1.rows == r2.rows
    rep = r1.report()
    dev = {c: np.array([r["runs"][c]["max_deviation_hz"] for r in r1.rows]) for c in
           ("fsps", "vic")}
    m = rep["controllers"]["vic"]["max_deviation_hz"]
    assert m["median"] == pytest.approx(np.median(dev["vic"]))
    assert m["worst"] == pytest.approx(dev["vic"].max())
    imp = 100 * (dev["fsps"] - dev["vic"]) / dev["fsps"]
    io = rep["controllers"]["vic"]["improvement_over"]["fsps"]
    assert io["median"] == pytest.approx(np.median(imp))
    assert io["better_share"] == pytest.approx((imp > 0).mean())
    assert rep["controllers"]["vic"]["success_rate"] == 1.0
    # a larger step deviates more: the rank correlation sees it
    assert rep["controllers"]["fsps"]["sensitivity"]["step_mw"]["deviation"] > 0.5
    assert "fsps" not in rep["controllers"]["fsps"]["improvement_over"]
    # the record is JSON with the published schema's required keys
    schema = json.loads((ROOT / "vsps_toolbox/studies/robustness.schema.json").read_text())
    import jsonschema

    jsonschema.validate(json.loads(json.dumps(r1.to_dict(), default=float)), schema)


def test_a_failing_run_is_a_row_with_its_error_and_bad_input_is_a_clear_error():
    s = {**SMALL.nominal(), "second": 0.0, "trip": 0.0}
    res = run_sample(s, ["fsps", "vic"], duration_s=2.0, dispatch_mw=400.0)  # > 250 MW rated
    assert res["fsps"]["success"] is False and "rating" in res["fsps"]["error"]
    assert res["vic"]["success"] is False
    with pytest.raises(ParameterError, match="t_w = -0.5"):
        perturbed_case_kwargs({**s, "t_w": -0.5})
    with pytest.raises(ParameterError, match="unknown quantity bogus"):
        RobustnessStudy({"bogus": Distribution("fixed", value=1.0)})
    with pytest.raises(ParameterError, match="low = 2"):
        Distribution("uniform", low=2.0, high=1.0)
    with pytest.raises(ParameterError, match="kind = 'beta'"):
        Distribution("beta")
    with pytest.raises(ParameterError, match="trip_probability"):
        RobustnessStudy({"trip_probability": Distribution("fixed", value=1.5)})
    with pytest.raises(ParameterError, match="samples = 0"):
        SMALL.samples(0)
    assert set(PARAMETERS) >= set(EXAMPLE.uncertainty)


def test_a_study_file_round_trips_and_names_its_errors(tmp_path):
    import tomli_w

    f = tmp_path / "study.toml"
    f.write_text(tomli_w.dumps(EXAMPLE.to_dict()))
    st = RobustnessStudy.from_toml(f)
    assert st == EXAMPLE
    bad = tmp_path / "bad.toml"
    bad.write_text('[uncertainty.t_w]\ndist = "uniform"\nlow = 0.8\nhihg = 1.2\n')
    with pytest.raises(ParameterError, match=r"uncertainty.t_w: unknown key\(s\) \['hihg'\]"):
        RobustnessStudy.from_toml(bad)


@pytest.mark.slow
@pytest.mark.parallel
def test_a_process_pool_and_a_dask_cluster_give_the_serial_results():
    from concurrent.futures import ProcessPoolExecutor

    serial = robustness(SMALL, 3, seed=2, controllers=("fsps", "vic"), progress=False)
    with ProcessPoolExecutor(2) as ex:
        pool = robustness(SMALL, 3, seed=2, controllers=("fsps", "vic"), executor=ex,
                          progress=False)
    assert pool.rows == serial.rows
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cl, distributed.Client(cl) as cli:
        dask = robustness(SMALL, 3, seed=2, controllers=("fsps", "vic"), executor=cli,
                          progress=False)
    assert dask.rows == serial.rows


@pytest.mark.slow
@pytest.mark.cli
def test_a_killed_study_resumes_to_the_uninterrupted_result_and_a_sample_replays(tmp_path):
    """SIGKILL mid-study, then --resume: the record equals an uninterrupted run's; the worst
    sample's file replays to its stored deviation."""
    study = tmp_path / "small.toml"
    import tomli_w

    study.write_text(tomli_w.dumps(SMALL.to_dict()))
    cmd = [sys.executable, "-m", "vsps_toolbox.cli", "robustness", str(study), "--samples", "6",
           "--seed", "4", "--controllers", "fsps", "--quiet"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = tmp_path / "killed"
    p = subprocess.Popen([*cmd, "--out", str(out), "--store", str(out / "store")], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = out / "store" / "results"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(results.glob("*.json"))
                                         if results.exists() else []) < 2:
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    done = len(list(results.glob("*.json")))
    assert 2 <= done < 6, done
    from tests.cli_run import run as vsps  # the rest in this process (no start-up cost)

    args = cmd[3:]  # "robustness", the study file and its options
    r = vsps(*args, "--out", str(out), "--resume")
    assert r.returncode == 0, r.stderr
    ref = tmp_path / "ref"
    r = vsps(*args, "--out", str(ref))
    assert r.returncode == 0, r.stderr
    a = json.loads((out / "robustness.json").read_text())
    b = json.loads((ref / "robustness.json").read_text())
    assert a["rows"] == b["rows"] and a["report"] == b["report"]
    worst = sorted(ref.glob("sample-*.toml"))
    assert worst
    spec = read_sample(worst[0])
    again = run_sample(spec["sample"], spec["controllers"], **spec["options"])
    for c, rec in spec["result"].items():
        assert again[c]["max_deviation_hz"] == pytest.approx(rec["max_deviation_hz"], abs=1e-12)
    for command in ("robustness", "simulate"):
        r = vsps(command, "--replay", str(worst[0]))
        assert r.returncode == 0 and "is reproduced" in r.stdout, r.stdout + r.stderr
    # existing files are kept without --force; a bad option is one line, exit 2
    r = vsps(*args, "--out", str(ref))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = vsps(*args, "--samples", "0")
    assert r.returncode == 2 and "--samples 0: valid range" in r.stderr


def test_the_record_holds_what_the_table_and_figure_show(tmp_path):
    r = robustness(SMALL, 3, seed=1, controllers=("fsps", "vic"), progress=False)
    paths = r.write(tmp_path / "out")
    assert sorted(p.name for p in paths) == sorted(Robustness.FILES)
    rec = json.loads((tmp_path / "out" / "robustness.json").read_text())
    assert rec["seed"] == 1 and rec["controllers"] == ["fsps", "vic"]
    assert rec["study"] == json.loads(json.dumps(SMALL.to_dict()))
    txt = (tmp_path / "out" / "robustness.txt").read_text()
    med = rec["report"]["controllers"]["vic"]["max_deviation_hz"]["median"]
    assert f"{med:.4f}" in txt
    with pytest.raises(Exception, match="exists"):
        r.write(tmp_path / "out")


def test_dropped_samples_hold_the_command_and_injected_failures_trigger_the_fallback():
    """A dropped sample holds the controller's last command (the run differs from the
    undisturbed one only there); an injected failure of the AMPC's solve is a fallback the
    record attributes to the fault (success stays the design's)."""
    nom = {**SMALL.nominal(), "second": 0.0, "trip": 0.0}
    keep0, keep1 = {}, {}
    base = run_sample(nom, ["vic"], duration_s=2.0, keep=keep0)["vic"]
    hit = run_sample({**nom, "dropout_probability": 0.3}, ["vic"], duration_s=2.0, seed=4,
                     keep=keep1)["vic"]
    # two VIC controllers (one per unit), 200 samples each in 2 s
    assert base["dropped"] == 0 and 0.2 * 400 < hit["dropped"] < 0.4 * 400
    r0, r1 = keep0["vic"][2], keep1["vic"][2]
    assert hit["max_deviation_hz"] != base["max_deviation_hz"]
    # while a sample is dropped the command does not move: more steps hold still
    held0 = np.mean(np.diff(np.asarray(r0["P_ref[1]"])) == 0)
    held1 = np.mean(np.diff(np.asarray(r1["P_ref[1]"])) == 0)
    assert held1 > held0 + 0.1
    f = run_sample({**nom, "solver_failure_probability": 0.1}, ["ampc"], duration_s=3.0,
                   seed=2)["ampc"]
    assert f["injected_failures"] >= 1
    assert f["fallbacks"] >= f["injected_failures"] and f["own_fallbacks"] == 0
    assert f["success"] is True


def test_a_measurement_delay_postpones_the_controllers_first_reaction():
    """With 0.1 s of measurement delay VIC's power command first moves 0.1 s after the step
    (ten of its 10 ms samples), without delay within one sample."""
    nom = {**SMALL.nominal(), "second": 0.0, "trip": 0.0, "step_time_s": 0.5}

    def first_move(sample):
        keep: dict = {}
        run_sample(sample, ["vic"], duration_s=2.0, keep=keep)
        res = keep["vic"][2]
        t, p = np.asarray(res.t), np.asarray(res["P_ref[1]"])
        return float(t[np.argmax(np.abs(p - p[0]) > 1e-9)])

    t0 = first_move(nom)
    t1 = first_move({**nom, "delay_s": 0.1})
    assert 0.5 <= t0 <= 0.5 + 0.011
    assert t1 - t0 == pytest.approx(0.1, abs=0.011)


def test_a_record_older_than_a_quantity_replays_with_it_nominal():
    """A sample stored before ``delay_s`` existed (the shipped record's) lacks it: its replay
    file takes the nominal value (the docs' notebook replays the shipped record's worst)."""
    rows = [{"index": 0, "sample": {k: v for k, v in {**SMALL.nominal(), "second": 0.0,
                                                       "trip": 0.0}.items() if k != "delay_s"},
             "runs": {"fsps": {"max_deviation_hz": 0.9, "success": True}}}]
    spec = Robustness(SMALL, ["fsps"], 0, rows).sample_file(0)
    assert spec["sample"]["delay_s"] == 0.0
    perturbed_case_kwargs({k: v for k, v in rows[0]["sample"].items()})  # no KeyError
