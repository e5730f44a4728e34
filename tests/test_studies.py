"""The study runner: the same results in order on any executor, a store that a killed study
resumes from without recomputing, and the studies on it."""

import subprocess
import sys
import textwrap
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from tests.landed import differences
from tests.study_tasks import fail_at, square
from vsps_toolbox.errors import ParameterError
from vsps_toolbox.studies import StudyStore, Task, run

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _no_session_cache(monkeypatch):
    """The runner's own tests count computations: without the session's result cache (the
    tests of the cache give theirs explicitly)."""
    monkeypatch.delenv("VSPS_STUDY_CACHE", raising=False)


def _tasks(n=6, log=None, pause=0.0):
    return [Task(f"x={x}", square, (float(x), log, pause)) for x in range(n)]


def test_the_same_results_in_order_serial_on_processes_and_on_dask():
    serial = run(_tasks(), progress=False)
    assert list(serial) == [f"x={x}" for x in range(6)]
    assert serial["x=4"] == {"x": 4.0, "y": 16.0, "half": 4.0 / 3.0}
    with ProcessPoolExecutor(2) as ex:
        pooled = run(_tasks(pause=0.05), executor=ex, progress=False)
    assert list(pooled.items()) == list(serial.items())
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = run(_tasks(pause=0.05), executor=client, progress=False)
    assert list(dask.items()) == list(serial.items())
    assert serial.rows()[0] == {"key": "x=0", "x": 0.0, "y": 0.0, "half": 0.0}
    assert '"key": "x=5"' in serial.to_json()


def test_a_store_keeps_results_and_a_rerun_computes_none(tmp_path):
    log = tmp_path / "calls"
    store = StudyStore(tmp_path / "s", {"study": "squares", "n": 6})
    first = run(_tasks(log=str(log)), progress=False, store=store)
    assert len(list(log.iterdir())) == 6
    again = run(_tasks(log=str(log)), progress=False,
                store=StudyStore(tmp_path / "s", {"study": "squares", "n": 6}))
    assert len(list(log.iterdir())) == 6 and again.resumed == 6
    assert list(again.items()) == list(first.items())
    # floats exactly as computed through the store
    assert again["x=1"]["half"] == 1.0 / 3.0
    with pytest.raises(ParameterError, match="another study"):
        StudyStore(tmp_path / "s", {"study": "squares", "n": 7})


def test_a_killed_study_resumes_without_recomputing_its_finished_runs(tmp_path):
    """SIGKILL while tasks run on two processes; the rerun computes only the missing ones,
    and its results equal an uninterrupted run's."""
    log, folder = tmp_path / "calls", tmp_path / "store"
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        from concurrent.futures import ProcessPoolExecutor
        from tests.test_studies import _tasks
        from vsps_toolbox.studies import StudyStore, run
        with ProcessPoolExecutor(2) as ex:
            run(_tasks(12, {str(log)!r}, 0.4), executor=ex, progress=False,
                store=StudyStore({str(folder)!r}, {{"study": "squares"}}))
    """)
    p = subprocess.Popen([sys.executable, "-c", script])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        done = list((folder / "results").glob("*.json")) if folder.exists() else []
        if len(done) >= 3:
            break
        time.sleep(0.05)
    p.kill()
    p.wait()
    subprocess.run(["pkill", "-9", "-f", str(log)], check=False)  # the pool's workers too
    kept = len(list((folder / "results").glob("*.json")))
    assert 3 <= kept < 12
    calls_before = len(list(log.iterdir()))
    resumed = run(_tasks(12, str(log)), progress=False,
                  store=StudyStore(folder, {"study": "squares"}))
    assert resumed.resumed == kept
    assert len(list(log.iterdir())) - calls_before == 12 - kept
    assert list(resumed.items()) == list(run(_tasks(12), progress=False).items())


def test_keys_are_unique_and_a_failing_task_raises_with_the_finished_ones_kept(tmp_path):
    with pytest.raises(ParameterError, match="appears twice"):
        run([Task("a", square, (1.0,)), Task("a", square, (2.0,))], progress=False)
    store = StudyStore(tmp_path / "f", {"study": "fail"})
    tasks = [Task(str(x), fail_at, (float(x), 2.0)) for x in range(4)]
    with pytest.raises(ValueError, match="task 2.0 failed"):
        run(tasks, progress=False, store=store)
    assert set(store.done()) == {0, 1}


def test_grid_strength_rows_through_the_store_equal_the_direct_ones(tmp_path):
    from vsps_toolbox.studies.strength import GRID_CHANGES, grid_strength

    changes = GRID_CHANGES[:2]
    direct = grid_strength(changes, duration=3.0, progress=False)
    stored = grid_strength(changes, duration=3.0, progress=False, store=tmp_path / "g")
    resumed = grid_strength(changes, duration=3.0, progress=False, store=tmp_path / "g")
    assert not differences(direct, stored, rtol=0.0)
    assert not differences(direct, resumed, rtol=0.0)


def test_a_result_cache_computes_identical_work_once(tmp_path):
    from vsps_toolbox.studies import ResultCache

    log, cache = tmp_path / "calls", ResultCache(tmp_path / "cache")
    first = run(_tasks(log=str(log)), progress=False, cache=cache)
    assert len(list(log.iterdir())) == 6 and first.cached == 0
    # the same work under other labels: all six from the cache, the numbers exactly
    relabelled = [Task(f"again {t.key}", t.fn, t.args) for t in _tasks(log=str(log))]
    again = run(relabelled, progress=False, cache=cache)
    assert len(list(log.iterdir())) == 6 and again.cached == 6
    assert list(again.values()) == list(first.values())
    assert again["again x=1"]["half"] == 1.0 / 3.0
    # other arguments are other work; cache=False uses none
    run(_tasks(7, log=str(log)), progress=False, cache=cache)
    assert len(list(log.iterdir())) == 7
    run(_tasks(log=str(log)), progress=False, cache=False)
    assert len(list(log.iterdir())) == 13


def test_the_cache_key_holds_the_toolbox_code_and_the_environment_names_the_folder(
        tmp_path, monkeypatch):
    from vsps_toolbox.studies import ResultCache
    from vsps_toolbox.studies import cache as cache_module

    c = ResultCache(tmp_path / "c")
    task = _tasks(1)[0]
    key = c.key(task)
    monkeypatch.setattr(cache_module, "source_hash", lambda: "another version of the code")
    assert c.key(task) != key  # edited code: a miss, never a stale hit
    monkeypatch.undo()
    assert c.key(Task("lambda", lambda: 1)) is None  # not picklable: never cached
    log = tmp_path / "calls"
    monkeypatch.setenv("VSPS_STUDY_CACHE", str(tmp_path / "env"))
    run(_tasks(3, log=str(log)), progress=False)
    assert run(_tasks(3, log=str(log)), progress=False).cached == 3
    assert len(list(log.iterdir())) == 3 and len(list((tmp_path / "env").glob("*.pkl"))) == 3


@pytest.mark.parallel
def test_two_processes_running_the_same_study_compute_it_once(tmp_path):
    """Two processes start the same study on one cache: the second waits on the lock and
    takes the first's results (what the suite's workers and the docs build do)."""
    log, folder = tmp_path / "calls", tmp_path / "cache"
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        from tests.test_studies import _tasks
        from vsps_toolbox.studies import ResultCache, run
        r = run(_tasks(4, {str(log)!r}, 0.3), progress=False, cache=ResultCache({str(folder)!r}))
        print(r.cached, r["x=3"]["y"])
    """)
    procs = [subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = sorted(p.communicate(timeout=120)[0].split() for p in procs)
    assert all(p.returncode == 0 for p in procs)
    assert outs == [["0", "9.0"], ["4", "9.0"]]
    assert len(list(log.iterdir())) == 4
