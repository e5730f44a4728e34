"""Pattern search (the paper's tuning method) and the smoothed limits the bound uses."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np
import pytest

from vsps_toolbox.errors import ParameterError
from vsps_toolbox.models.blocks import T_STOP, clip, smoothed, stop
from vsps_toolbox.search import Dimension, pattern_search

SPACE = (Dimension("N", 5, 80, step=8, integer=True),
         Dimension("a", -2.0, 2.0, step=0.5),
         Dimension("w", 1e-2, 1e6, step=1.0, log=True))


def bowl(x):
    """Known minimum at N = 37, a = 0.3, w = 1e3, value 1."""
    return ((x["N"] - 37) ** 2 / 10 + 50 * (x["a"] - 0.3) ** 2
            + (math.log10(x["w"]) - 3.0) ** 2 + 1.0), {"N": x["N"]}


def test_pattern_search_finds_the_known_minimum_with_integer_real_and_log_coordinates():
    res = pattern_search(bowl, {"N": 10, "a": -1.5, "w": 1.0}, SPACE, epsilon=1e-3,
                         max_evaluations=600, progress=False)
    assert res.converged and res.delta < 1e-3
    assert res.x["N"] == 37 and isinstance(res.x["N"], int)
    assert res.x["a"] == pytest.approx(0.3, abs=2e-3)
    assert math.log10(res.x["w"]) == pytest.approx(3.0, abs=5e-3)
    assert res.value == pytest.approx(1.0, abs=1e-3)
    assert res.info == {"N": 37}
    # every evaluation is in the history, none twice, the accepted ones improve
    keys = [tuple(h["x"].values()) for h in res.history]
    assert len(keys) == len(set(keys)) == res.evaluations
    acc = [h["value"] for h in res.history if h["accepted"]]
    assert acc == sorted(acc, reverse=True) and acc[-1] == res.value
    assert all(5 <= h["x"]["N"] <= 80 and -2 <= h["x"]["a"] <= 2 for h in res.history)


def test_pattern_search_in_parallel_gives_the_serial_answer_and_respects_its_budget():
    serial = pattern_search(bowl, {"N": 70, "a": 1.0, "w": 1e5}, SPACE, progress=False)
    with ThreadPoolExecutor(2) as ex:
        par = pattern_search(bowl, {"N": 70, "a": 1.0, "w": 1e5}, SPACE, executor=ex,
                             progress=False)
    assert par.x == serial.x and par.evaluations == serial.evaluations
    small = pattern_search(bowl, {"N": 70, "a": 1.0, "w": 1e5}, SPACE, max_evaluations=9,
                           progress=False)
    assert small.evaluations == 9 and not small.converged


def test_pattern_search_mesh_rules():
    """Expansion after a success, contraction after a failure: on a function minimal at the
    start every iteration contracts, so the iterations are log(epsilon)/log(m2)."""
    res = pattern_search(lambda x: (x["a"] - 0.0) ** 2, {"a": 0.0},
                         [Dimension("a", -1, 1, step=0.1)], m2=0.5, epsilon=0.01,
                         progress=False)
    assert res.iterations == math.ceil(math.log(0.01) / math.log(0.5))
    assert res.x == {"a": 0.0}
    # NaN is infinitely bad, never accepted
    res = pattern_search(lambda x: math.nan if x["a"] > 0 else -x["a"], {"a": -0.5},
                         [Dimension("a", -1, 1, step=0.25)], progress=False)
    assert res.x["a"] == pytest.approx(0.0, abs=0.05)
    for kw, msg in (({"m1": 1.0}, "m1"), ({"m2": 1.0}, "m2"), ({"epsilon": 0}, "epsilon"),
                    ({"max_evaluations": 0}, "max_evaluations")):
        with pytest.raises(ParameterError, match=msg):
            pattern_search(bowl, {"N": 10, "a": 0, "w": 1}, SPACE, **kw)
    with pytest.raises(ParameterError, match="x0 has no value for 'w'"):
        pattern_search(bowl, {"N": 10, "a": 0}, SPACE)
    with pytest.raises(ParameterError, match="log coordinate"):
        Dimension("w", 0.0, 1.0, 1.0, log=True)
    with pytest.raises(ParameterError, match="low"):
        Dimension("w", 1.0, 1.0, 1.0)


def test_smoothed_limits_are_exact_away_from_the_corner_and_close_at_it():
    x = ca.SX.sym("x")
    exact = ca.Function("e", [x], [clip(x, -1.0, 1.0)])
    with smoothed(1e-2):
        smooth = ca.Function("s", [x], [clip(x, -1.0, 1.0)])
    with smoothed(1e-4):
        rate = ca.Function("r", [x], [stop(1.0, x, hi=0.5)])
    for v in (-3.0, -0.5, 0.0, 0.7, 4.0):
        assert float(smooth(v)) == pytest.approx(float(exact(v)), abs=1e-4)
    assert abs(float(smooth(1.0)) - 1.0) == pytest.approx(5e-3, rel=2e-3)  # w/2 at the corner
    # the derivative is continuous through the corner (0 .. 1 over a few widths)
    d = ca.Function("d", [x], [ca.jacobian(smooth(x), x)])
    assert float(d(1.0)) == pytest.approx(0.5, abs=1e-3) and float(d(1.05)) < 0.01
    # stop: the smoothing width is in the state (the corner is width wide in x)
    assert float(rate(0.5)) == pytest.approx(0.5 * (1.0 - math.sqrt(1.0 + (1e-4 / T_STOP) ** 2)),
                                             rel=1e-9)
    assert float(rate(0.5 - 0.2)) == pytest.approx(1.0, abs=2e-5)
    with pytest.raises(ValueError, match="width"):
        with smoothed(-1.0):
            pass
    assert float(ca.Function("e2", [x], [clip(x, -1.0, 1.0)])(1.0)) == 1.0  # reset after
    assert np.isfinite(float(smooth(1e6)))


@pytest.mark.parallel
def test_pattern_search_on_a_process_pool_and_a_dask_cluster_gives_the_serial_answer():
    from concurrent.futures import ProcessPoolExecutor

    import distributed

    start = {"N": 70, "a": 1.0, "w": 1e5}
    serial = pattern_search(bowl, start, SPACE, max_evaluations=40, progress=False)
    with ProcessPoolExecutor(2) as ex:
        pooled = pattern_search(bowl, start, SPACE, max_evaluations=40, executor=ex,
                                progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = pattern_search(bowl, start, SPACE, max_evaluations=40, executor=client,
                              progress=False)
    for other in (pooled, dask):
        assert other.x == serial.x and other.value == serial.value
        assert [h["x"] for h in other.history] == [h["x"] for h in serial.history]
