"""Benchmark of the performance bound's solve: the chained epigraph against the shared one.

The causal bound of the stock case (the paper's 300 MW step, a 0.1 s hold) over a 10 s
horizon, as the case study and the validation set solve it, once per epigraph formulation
(``BoundSettings.epigraph``) from the same closed-loop initial guess. Baseline: the shared peak
variable (one dense column of IPOPT's KKT matrix), in the same run; the ratio isolates the
formulation (same model, solver, options and start). Both optima are recorded: they must agree
to the local optimum IPOPT finds (different paths may end in different local optima of the
non-convex problem; their difference is recorded, not hidden).

Run: python benchmarks/bound.py [--horizon 10] [--json FILE]
"""

from __future__ import annotations

import argparse
import json

from vsps_toolbox.cases import ieee24
from vsps_toolbox.optimal.bound import BoundSettings, performance_bound
from vsps_toolbox.simulation import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--hold", type=float, default=0.1)
    ap.add_argument("--json")
    args = ap.parse_args()
    case = ieee24("vsps")
    initial = simulate(case.plant, case.controllers, case.scenario, args.horizon,
                       progress=False)
    out = {"horizon_s": args.horizon, "hold_s": args.hold}
    for epigraph in ("shared", "chained"):
        b = performance_bound(case, BoundSettings(horizon_s=args.horizon, hold_s=args.hold,
                                                  epigraph=epigraph),
                              initial=initial, progress=False)
        out[epigraph] = {"wall_s": b.wall_time_s, "iterations": b.iterations,
                         "s_per_iteration": b.wall_time_s / b.iterations,
                         "max_deviation_hz": b.max_deviation_hz, "status": b.status}
        print(f"{epigraph:8s} {b.wall_time_s:7.1f} s  {b.iterations:5d} iterations  "
              f"{1e3 * b.wall_time_s / b.iterations:6.1f} ms each  "
              f"bound {b.max_deviation_hz:.6f} Hz", flush=True)
    out["speedup"] = out["shared"]["wall_s"] / out["chained"]["wall_s"]
    out["optimum_difference_hz"] = (out["chained"]["max_deviation_hz"]
                                    - out["shared"]["max_deviation_hz"])
    print(f"chained / shared: {out['speedup']:.2f} x faster; optima differ by "
          f"{out['optimum_difference_hz']:+.2e} Hz")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
