"""Benchmark of the operating-range analysis a user runs, against python-control's own pipeline
in the same run, and the wall time of a 10,000-point sweep.

Per point, both sides start from the same steady state (``build_plant``, inside both timings)
and the same controller models (their python-control ``StateSpace`` linear equivalents):

* ours: :func:`vsps_toolbox.linear.analyze_point` as ``vsps analyze`` and large sweeps run it
  (``participation=False``: modes with their damping and dominant states, no per-eigenvalue
  participation tables): CasADi's exact Jacobians, the closed loop and every loop by signal
  name, the margins of every loop from exact frequency responses refined by root finding,
  Bode data of the closed loop;
* python-control: ``nlsys`` around the same model, ``linearize`` (finite differences),
  ``interconnect`` for the closed loop and for each loop, ``eig`` for the modes,
  ``stability_margins`` (its default method) and ``disk_margins`` (1000 frequencies) of every
  loop, ``frequency_response`` for the Bode data; on one BLAS thread, as ours runs a point.

Then a sweep of 10,000 points (power x held speed x head x units online) on 2 processes, and a
smaller one on 1 and 2 processes (fresh worker processes each time: their start-up, the
symbolic derivation and the model builds of each worker, is in the time).

Run: python benchmarks/analyze.py [--points N] [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from concurrent.futures import ProcessPoolExecutor

import control
import numpy as np
from threadpoolctl import threadpool_limits

from vsps_toolbox import load_unit
from vsps_toolbox.cases import ieee24_grid
from vsps_toolbox.controllers import analysis_controllers
from vsps_toolbox.linear import AnalysisPoint, analyze_point, sweep, unit_controllers
from vsps_toolbox.linear.sweep import BODE_OMEGA
from vsps_toolbox.models import build_plant
from vsps_toolbox.models.signals import split


def benchmark_points(n: int) -> list[AnalysisPoint]:
    """Points with a steady state (power and held speed inside the feasible region)."""
    powers = np.linspace(0.72, 0.84, max(2, int(np.ceil(n / 3))))
    pts = [AnalysisPoint(power=float(p), omega_r=w) for p in powers for w in (0.95, 1.0, 1.1)]
    return pts[:n]


def python_control_point(unit, point, grid) -> dict:
    """The same analysis with python-control's own tools."""
    plant = build_plant(grid, [unit] * point.units_online,
                        [point.power * unit.unit.rated_power_mw] * point.units_online,
                        point.kind, speeds=[point.omega_r] * point.units_online)
    m = plant.model
    nl = control.nlsys(lambda t, x, u, params: np.asarray(m.f(x, u, m.p0)).ravel(),
                       lambda t, x, u, params: np.asarray(m.h(x, u, m.p0)).ravel(),
                       states=list(m.states), inputs=list(m.inputs), outputs=list(m.outputs),
                       name="plant")
    lin = control.linearize(nl, plant.x0, plant.u0, copy_names=True)
    ctr = unit_controllers(plant, analysis_controllers(plant, point))
    cl = control.interconnect([lin, *ctr], inplist=["P_load"], outlist=["omega_pcc"],
                              inputs=["P_load"], outputs=["omega_pcc"], check_unused=False)
    eig = np.linalg.eigvals(cl.A)
    loops = [o for c in ctr for k, o in enumerate(c.output_labels)
             if split(o)[1] == "1" and (np.any(c.C[k]) or np.any(c.D[k]))]
    margins = {}
    for channel in loops:
        k = next(c for c in ctr if channel in c.output_labels)
        opened = f"{channel}_loop"
        k_open = control.ss(k.A, k.B, k.C, k.D, inputs=list(k.input_labels),
                            outputs=[opened if o == channel else o for o in k.output_labels],
                            name=f"{k.name}_open")
        others = [c for c in ctr if c is not k]
        t = control.interconnect([lin, *others, k_open], inplist=[channel], outlist=[opened],
                                 inputs=[channel], outputs=[channel], check_unused=False)
        L = -t
        gm, pm, sm, wpc, wgc, wsm = control.stability_margins(L)
        dm = control.disk_margins(L, np.logspace(-4, 3, 1000), skew=0.0)[0]
        margins[channel] = {"gm_db": 20 * np.log10(gm) if np.isfinite(gm) and gm > 0 else np.inf,
                            "pm_deg": pm, "sm": sm, "disk": float(np.min(dm))}
    control.frequency_response(cl, BODE_OMEGA)
    return {"eig": eig, "margins": margins}


def sweep_points(quick: bool) -> list[AnalysisPoint]:
    if quick:
        grid = itertools.product(np.linspace(0.72, 1.0, 10), np.linspace(0.85, 1.15, 10), (1.0,),
                                 (1, 2, 3, 4))
    else:
        grid = itertools.product(np.linspace(0.72, 1.0, 25), np.linspace(0.85, 1.15, 25),
                                 (0.9, 0.95, 1.0, 1.05), (1, 2, 3, 4))
    return [AnalysisPoint(power=float(p), omega_r=float(w), head=h, units_online=n)
            for p, w, h, n in grid]


def timed_sweep(unit, pts, workers: int) -> float:
    """Wall time of a sweep on a fresh pool of ``workers`` processes (each builds its models:
    the start-up is in the time, the same for 1 and 2 workers)."""
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as ex:
        sweep(unit, pts, ieee24_grid(), analysis_controllers, executor=ex, progress=False,
              participation=False)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=15, help="points of the per-point comparison")
    ap.add_argument("--quick", action="store_true", help="400-point sweep, 6 comparison points")
    ap.add_argument("--json")
    args = ap.parse_args()
    unit, grid = load_unit("paper-250MW"), ieee24_grid()
    n = 6 if args.quick else args.points
    pts = benchmark_points(n)
    analyze_point(unit, pts[0], grid, analysis_controllers)  # generated code, once a session
    python_control_point(unit, pts[0], grid)
    t0 = time.perf_counter()
    ours = [analyze_point(unit, p, grid, analysis_controllers, participation=False) for p in pts]
    t_ours = time.perf_counter() - t0
    # python-control on one BLAS thread too, as ours runs a point (its own default threads
    # measured within 3 % of this)
    with threadpool_limits(1, user_api="blas"):
        t0 = time.perf_counter()
        theirs = [python_control_point(unit, p, grid) if r["ok"] else None
                  for p, r in zip(pts, ours, strict=True)]
        t_pc = time.perf_counter() - t0
    rel = {"gm_db": 0.0, "pm_deg": 0.0, "disk": 0.0}
    eig_diff = 0.0
    for a, b in zip(ours, theirs, strict=True):
        if b is None:
            continue
        lam = np.array([complex(e["real"], e["imag"]) for e in a["eigen"]])
        eig_diff = max(eig_diff, float(np.max(np.abs(np.sort_complex(lam) - np.sort_complex(b["eig"])))))
        for loop, m in a["margins"].items():
            for key in rel:
                x, y = m[key], b["margins"][loop][key]
                if np.isfinite(x) and np.isfinite(y):
                    rel[key] = max(rel[key], abs(x - y) / max(abs(x), 1e-12))
    print(f"per point ({n} points, 2 units): ours {1e3 * t_ours / n:.1f} ms, python-control "
          f"{1e3 * t_pc / n:.1f} ms: ratio {t_pc / t_ours:.1f} x")
    print(f"agreement: eigenvalues {eig_diff:.1e} (finite differences); largest relative "
          f"difference of python-control's margins from ours: " +
          ", ".join(f"{k} {v:.1e}" for k, v in rel.items()))
    spts = sweep_points(args.quick)
    small = spts[: min(len(spts), 400)] if not args.quick else spts
    t1 = timed_sweep(unit, small, 1)
    t2 = timed_sweep(unit, small, 2)
    print(f"{len(small)}-point sweep: 1 process {t1:.1f} s ({len(small) / t1:.1f} points/s), "
          f"2 processes {t2:.1f} s ({len(small) / t2:.1f} points/s): {t1 / t2:.2f} x")
    t_big = t2 if args.quick else timed_sweep(unit, spts, 2)
    print(f"{len(spts)}-point sweep on 2 processes: {t_big:.1f} s "
          f"({len(spts) / t_big:.1f} points/s; requirement: 10,000 points in at most 300 s)")
    res = {"ours_points_per_s": n / t_ours, "python_control_points_per_s": n / t_pc,
           "ratio": t_pc / t_ours, "comparison_points": n,
           "max_eigenvalue_difference": eig_diff, "max_relative_margin_difference": rel,
           "sweep_points": len(spts), "sweep_wall_s": t_big, "workers": 2,
           "small_sweep_points": len(small), "small_sweep_1_worker_s": t1,
           "small_sweep_2_workers_s": t2}
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()
