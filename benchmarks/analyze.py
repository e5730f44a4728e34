"""Benchmark of the linear analysis: operating points analysed per second, against a baseline in
the same run.

Ours: CasADi's exact Jacobians (generated once) -> StateSpace -> eigenvalues.
Baseline: python-control's finite-difference ``linearize`` of the same model (wrapped as a
``NonlinearIOSystem``) -> eigenvalues, on the same points. The plant's steady state at each point
is built beforehand for both (its time is reported apart). The ratio is points per second, ours
over the baseline.

Run: python benchmarks/analyze.py [--points N] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time

import control
import numpy as np

from vsps_toolbox import load_unit
from vsps_toolbox.cases import ieee24_grid
from vsps_toolbox.linear import linearize
from vsps_toolbox.models import build_plant


def plants(unit, n):
    grid = ieee24_grid()
    powers = np.linspace(0.78, 0.98, n)  # the optimal speed stays within 0.85-1.15 pu
    return [build_plant(grid, [unit, unit], [p * 250.0] * 2, "vsps") for p in powers]


def ours(ps) -> tuple[float, list]:
    t0 = time.perf_counter()
    eig = [np.linalg.eigvals(linearize(p).A) for p in ps]
    return time.perf_counter() - t0, eig


def baseline(ps) -> tuple[float, list]:
    t0 = time.perf_counter()
    eig = []
    for p in ps:
        m = p.model
        nl = control.nlsys(lambda t, x, u, params, m=m: np.asarray(m.f(x, u, m.p0)).ravel(),
                           lambda t, x, u, params, m=m: np.asarray(m.h(x, u, m.p0)).ravel(),
                           states=len(m.states), inputs=len(m.inputs), outputs=len(m.outputs))
        eig.append(np.linalg.eigvals(control.linearize(nl, p.x0, p.u0).A))
    return time.perf_counter() - t0, eig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20)
    ap.add_argument("--json")
    args = ap.parse_args()
    unit = load_unit("paper-250MW")
    t_build = time.perf_counter()
    ps = plants(unit, args.points)
    t_build = time.perf_counter() - t_build
    linearize(ps[0])  # generate the Jacobian function once, as any session does
    t_ours, e1 = ours(ps)
    t_base, e2 = baseline(ps)
    diff = max(float(np.max(np.abs(np.sort_complex(a) - np.sort_complex(b)))) for a, b in
               zip(e1, e2, strict=True))
    res = {"points": args.points, "plant_build_s_per_point": t_build / args.points,
           "ours_points_per_s": args.points / t_ours,
           "baseline_points_per_s": args.points / t_base, "ratio": t_base / t_ours,
           "max_eigenvalue_difference": diff}
    print(f"plant build        {1e3 * t_build / args.points:8.2f} ms per point (not in either)")
    print(f"exact Jacobians    {args.points / t_ours:8.1f} points/s")
    print(f"finite differences {args.points / t_base:8.1f} points/s (control.linearize)")
    print(f"ratio              {t_base / t_ours:8.1f} x   (eigenvalues agree to {diff:.1e})")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()
