"""Benchmark of the performance bound's solve: the epigraph's formulation and the ordering of
IPOPT's linear solver.

The causal bound of the stock case (the paper's 300 MW step, a 0.1 s hold) over a 10 s
horizon, as the case study and the validation set solve it, from the same closed-loop initial
guess, three ways in the same run:

- ``shared``: the shared peak variable (one dense column of IPOPT's KKT matrix), MUMPS's
  automatic ordering: the baseline of the epigraph's ratio;
- ``chained``: one peak variable per interval chained equal (``BoundSettings.epigraph``),
  the automatic ordering: ``speedup`` = shared / chained isolates the formulation;
- ``chained_metis``: the chained epigraph with METIS's ordering (``BoundSettings.ordering``,
  the default): ``ordering_speedup`` = chained / chained_metis isolates the ordering.

Every optimum is recorded: they must agree to the local optimum IPOPT finds (different paths
may end in different local optima of the non-convex problem; their differences are recorded,
not hidden). ``--horizon 30`` measures the validation set's extended bounds.

``parallel`` measures what the studies' worker processes pay for BLAS threads: the same
``chained_metis`` solve run twice side by side in two fresh interpreters (as two workers of
``vsps validate --workers 2`` do), once with the libraries' default threads and once with one
BLAS thread per process (``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` at 1, what the
``vsps`` command sets for its workers, :func:`vsps_toolbox.cli._single_threaded_workers`);
``threads_speedup`` = the default's slower wall time / the single-threaded one's, the median
over ``--pairs`` (3) pairs of each, alternated.

Run: python benchmarks/bound.py [--horizon 10] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

from vsps_toolbox.cases import ieee24
from vsps_toolbox.optimal.bound import BoundSettings, performance_bound
from vsps_toolbox.simulation import simulate


#: One solve of the ``chained_metis`` problem in a fresh interpreter; prints its wall time.
_ONE = """
import sys
from vsps_toolbox.cases import ieee24
from vsps_toolbox.optimal.bound import BoundSettings, performance_bound
b = performance_bound(ieee24("vsps"), BoundSettings(horizon_s=float(sys.argv[1]),
                      hold_s=float(sys.argv[2]), ordering="metis"), progress=False)
print(b.wall_time_s, b.iterations, b.max_deviation_hz)
"""


def side_by_side(horizon: float, hold: float, single: bool) -> dict:
    """Two solves at once in two fresh interpreters; their wall times, s, and optima."""
    env = dict(os.environ)
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env.pop(name, None)
        if single:
            env[name] = "1"
    procs = [subprocess.Popen([sys.executable, "-c", _ONE, str(horizon), str(hold)], env=env,
                              stdout=subprocess.PIPE, text=True) for _ in range(2)]
    got = []
    for p in procs:
        out, _ = p.communicate()
        if p.returncode:
            raise SystemExit(f"a side-by-side solve failed (exit {p.returncode})")
        wall, it, dev = out.split()[-3:]
        got.append((float(wall), int(it), float(dev)))
    return {"wall_s": [g[0] for g in got], "iterations": [g[1] for g in got],
            "max_deviation_hz": [g[2] for g in got]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--hold", type=float, default=0.1)
    ap.add_argument("--pairs", type=int, default=3,
                    help="side-by-side pairs of each kind (the parallel record)")
    ap.add_argument("--json")
    args = ap.parse_args()
    case = ieee24("vsps")
    initial = simulate(case.plant, case.controllers, case.scenario, args.horizon,
                       progress=False)
    out = {"horizon_s": args.horizon, "hold_s": args.hold}
    for key, epigraph, ordering in (("shared", "shared", "auto"),
                                    ("chained", "chained", "auto"),
                                    ("chained_metis", "chained", "metis")):
        b = performance_bound(case, BoundSettings(horizon_s=args.horizon, hold_s=args.hold,
                                                  epigraph=epigraph, ordering=ordering),
                              initial=initial, progress=False)
        out[key] = {"wall_s": b.wall_time_s, "iterations": b.iterations,
                         "s_per_iteration": b.wall_time_s / b.iterations,
                         "max_deviation_hz": b.max_deviation_hz, "status": b.status}
        print(f"{key:14s} {b.wall_time_s:7.1f} s  {b.iterations:5d} iterations  "
              f"{1e3 * b.wall_time_s / b.iterations:6.1f} ms each  "
              f"bound {b.max_deviation_hz:.6f} Hz", flush=True)
    out["speedup"] = out["shared"]["wall_s"] / out["chained"]["wall_s"]
    out["optimum_difference_hz"] = (out["chained"]["max_deviation_hz"]
                                    - out["shared"]["max_deviation_hz"])
    out["ordering_speedup"] = out["chained"]["wall_s"] / out["chained_metis"]["wall_s"]
    out["ordering_optimum_difference_hz"] = (out["chained_metis"]["max_deviation_hz"]
                                             - out["chained"]["max_deviation_hz"])
    print(f"chained / shared: {out['speedup']:.2f} x faster; optima differ by "
          f"{out['optimum_difference_hz']:+.2e} Hz")
    print(f"METIS / automatic ordering: {out['ordering_speedup']:.2f} x faster; optima differ "
          f"by {out['ordering_optimum_difference_hz']:+.2e} Hz")
    par = {"threads": [], "single": []}
    for _ in range(args.pairs):  # alternated, so a drift of the machine's speed hits both
        par["threads"].append(side_by_side(args.horizon, args.hold, False))
        par["single"].append(side_by_side(args.horizon, args.hold, True))
    slowest = {k: statistics.median(max(r["wall_s"]) for r in par[k])
               for k in ("threads", "single")}
    par["median_slower_wall_s"] = slowest
    par["threads_speedup"] = slowest["threads"] / slowest["single"]
    out["parallel"] = par
    print(f"two solves side by side (median of {args.pairs}): {slowest['threads']:.1f} s with "
          f"BLAS threads, {slowest['single']:.1f} s with one each "
          f"({par['threads_speedup']:.2f} x)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
