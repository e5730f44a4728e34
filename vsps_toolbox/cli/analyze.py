"""``vsps analyze``: the linear analysis over a grid of operating points."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import VSPSError
from ..params import OutputSet, load_unit
from .common import (
    FORCE_HINT,
    _controller,
    _controller_arguments,
    _grid_argument,
    _grid_of,
    _has_tabulate,
    _Help,
    _kind_argument,
    _local_workers,
    _range,
    _settings,
)


def add_analyze(sub) -> None:
    an = sub.add_parser("analyze", formatter_class=_Help,
                        help="linear analysis over a grid of operating points",
                        description="Linearize the plant (units on the shared penstock of the "
                        "modified IEEE 24-bus system) over a grid of operating points and "
                        "report modes and loop margins: tables (CSV, markdown), figures (PNG).")
    an.add_argument("unit", metavar="UNIT", help="unit parameter file or stock name")
    an.add_argument("--power", default="0.7:1.0:4", metavar="START:STOP:N",
                    help="each unit's power, pu of its rated active power (not of the machine "
                    "base), or one value")
    an.add_argument("--speed", default=None, metavar="START:STOP:N",
                    help="rotor speeds to hold, pu of synchronous speed (VSPS); default: the "
                    "optimizer's speed for each power")
    _kind_argument(an)
    _controller_arguments(an, "governor", " (a discrete controller's loops are analysed in "
                          "discrete time)")
    _grid_argument(an)
    an.add_argument("--head", type=float, default=1.0, help="static head, pu")
    an.add_argument("--units-online", type=int, default=2, metavar="N",
                    help="units on the penstock, 1-8")
    an.add_argument("--workers", type=int, default=1,
                    help="worker processes on this machine (1: serial): a Dask LocalCluster "
                    "with 'vsps-toolbox[cluster]' installed, else a process pool")
    an.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="run on an existing Dask distributed scheduler (tcp://host:8786; "
                    "pip install 'vsps-toolbox[cluster]')")
    an.add_argument("--resume", action="store_true",
                    help="continue the sweep in --out DIR/sweep/ (killed or interrupted) without "
                    "recomputing its finished points")
    an.add_argument("--out", metavar="DIR", help="write the report here (and the sweep's results "
                    "as they come, under DIR/sweep/)")
    an.add_argument("--json", metavar="FILE", help="write every point's modes and margins")
    an.add_argument("--force", action="store_true", help="replace existing output files")
    an.add_argument("--quiet", action="store_true", help="no progress bar")



#: Above this many rows points.md is written unaligned (tabulate's alignment of a
#: 10,000-point sweep took longer than reading its store).
ALIGNED_ROWS = 2000


def _markdown(table) -> str:
    """The points as a markdown table: aligned by tabulate when it is installed and the
    table is small, else one plain row per point (the same cells)."""
    if len(table) <= ALIGNED_ROWS and _has_tabulate():
        return table.to_markdown(index=False)
    lines = ["| " + " | ".join(str(c) for c in table.columns) + " |",
             "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(str(v) for v in row) + " |"
              for row in table.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def _analyze(args: argparse.Namespace) -> int:
    from ..controllers import registry

    unit = load_unit(args.unit)
    power = _range(args.power, "--power")
    bad = [p for p in power if not 0.0 < p <= 1.0]
    if bad:
        raise VSPSError(f"--power {args.power}: {bad[0]:g} is outside (0, 1] pu of the rated "
                        "active power")
    speeds = [None] if args.speed is None else _range(args.speed, "--speed")
    lo, hi = unit.dfim.speed_min, unit.dfim.speed_max
    bad = [w for w in speeds if w is not None and not lo <= w <= hi]
    if bad:
        raise VSPSError(f"--speed {args.speed}: {bad[0]:g} is outside the speed range "
                        f"[{lo:g}, {hi:g}] pu of {unit.name}")
    if args.kind == "fsps" and args.speed is not None:
        raise VSPSError("--speed holds a VSPS rotor speed; fixed-speed units run at 1 pu")
    if not 1 <= args.units_online <= 8:
        raise VSPSError(f"--units-online {args.units_online}: valid range [1, 8] (the analysis "
                        "is of the units' loops; vsps simulate --units-online 0 studies the grid "
                        "alone)")
    own_grid = _grid_of(args)
    if not args.workers >= 1:
        raise VSPSError(f"--workers {args.workers}: must be >= 1")
    if args.resume and not args.out:
        raise VSPSError("--resume continues the sweep kept in --out DIR/sweep/: give --out")
    if args.scheduler and args.workers > 1:
        raise VSPSError("--scheduler runs on the cluster's workers: leave out --workers")
    if not (math.isfinite(args.head) and 0.3 < args.head <= 1.5):
        raise VSPSError(f"--head {args.head:g}: valid range (0.3, 1.5] pu")
    gains = {}
    controller = _controller(args.controller, args.kind)
    if args.kind == "fsps" and args.set:
        raise VSPSError("--set applies to the controllers of variable-speed units: use --kind "
                        "vsps")
    extra = _settings(controller, args.set)
    if extra is not None:
        gains.update({k: v for k, v in extra.to_dict().items()
                      if v != getattr(type(extra)(), k)})
    outputs = OutputSet(args.force or args.resume, FORCE_HINT)
    staged: dict[str, Path] = {}
    out = Path(args.out) if args.out else None
    store = None
    if out is not None:
        if out.exists() and not out.is_dir():
            raise VSPSError(f"--out {args.out}: not a directory")
        store = out / "sweep"
        if store.exists() and not args.resume:
            if not args.force:
                raise VSPSError(f"{store} holds a sweep's results: --resume continues it, --force "
                                "replaces it")
            import shutil

            shutil.rmtree(store)
        names = ["points.csv", "points.md", "poles.png", "bode.png"]
        names += [p.name for p in out.glob("margins_*.png")] if out.is_dir() else []
        staged = {n: outputs.add(out / n) for n in names}
    json_path = outputs.add(args.json) if args.json else None

    from ..cases import ieee24_grid

    grid = own_grid if own_grid is not None else ieee24_grid()
    from ..controllers.catalog import analysis_controllers
    from ..linear import grid_points, sweep
    from ..plotting import plot_bode_family, plot_margin_map, plot_pole_migration, save_figure

    points = grid_points(power, speeds, head=args.head, units_online=args.units_online,
                         kind=args.kind, gains=gains, controller=controller)
    progress = False if args.quiet else None
    workers, scheduler = args.workers, args.scheduler
    if store is not None and args.resume and (store / "sweep.json").exists():
        from ..linear.store import stored_indices

        kept = len(stored_indices(store) & set(range(len(points))))
        if not args.quiet:
            print(f"resuming: {kept} of {len(points)} points are in {store}")
        if kept >= len(points):  # nothing left to compute: no workers to start
            workers, scheduler = 1, None
    with outputs:
        if scheduler:
            try:
                from distributed import Client
            except ImportError:
                raise VSPSError("--scheduler needs Dask: pip install 'vsps-toolbox[cluster]'") from None
            try:
                client = Client(args.scheduler, timeout=30)
            except OSError as exc:
                raise VSPSError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
            with client:
                res = sweep(unit, points, grid, analysis_controllers, executor=client,
                            progress=progress, store=store, participation=False)
        elif workers > 1:
            with _local_workers(workers, args.quiet) as ex:
                res = sweep(unit, points, grid, analysis_controllers, executor=ex,
                            progress=progress, store=store, participation=False)
        else:
            res = sweep(unit, points, grid, analysis_controllers, progress=progress,
                        store=store, participation=False)
        table = res.table
        if not table["ok"].any():
            raise VSPSError("no operating point of the grid has a steady state: "
                            + str(table["error"].iloc[0]))
        if out is not None:
            staged["points.csv"].write_text(table.to_csv(index=False), encoding="utf-8")
            staged["points.md"].write_text(_markdown(table), encoding="utf-8")
            save_figure(plot_pole_migration(res), staged["poles.png"], overwrite=True)
            save_figure(plot_bode_family(res), staged["bode.png"], overwrite=True)
            if args.speed is not None:
                loops = next(r["margins"] for r in res.results if r["ok"])
                for loop in loops:
                    for metric in ("pm_deg", "gm_db", "disk"):
                        name = f"margins_{loop.replace('[', '').replace(']', '')}_{metric}.png"
                        path = staged.get(name) or outputs.add(out / name)
                        save_figure(plot_margin_map(res, loop, metric), path, overwrite=True)
        if json_path is not None:
            json_path.write_text(res.to_json(), encoding="utf-8")
    ok = int(table["ok"].sum())
    print(f"{unit.name}: {len(points)} operating points ({ok} with a steady state), "
          f"{args.kind}, controller {controller}, head {args.head:g} pu, "
          f"{args.units_online} units online; power in pu of rated active power; margins by "
          "the channel where each loop is opened"
          + (" (discrete time)" if registry.get(controller).discrete else ""))
    good = table[table["ok"]]
    cols = [c for c in good.columns if c in ("power", "omega_r_used", "speed_limited",
                                             "closed_loop_stable", "min_damping",
                                             "min_damping_hz", "max_real")
            or c.endswith((".pm_deg", ".gm_db", ".disk"))]
    failed = [r for r in res.results if not r["ok"]]
    if len(points) <= 60:
        print(good[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        for r in failed:
            print(f"no steady state: {r['error']}")
        return 0
    # a large sweep: ranges on the console, every point in the files
    stable = int(good["closed_loop_stable"].sum())
    print(f"{ok} points with a steady state, {stable} of them with a stable closed loop")
    summary = good[cols].describe().loc[["min", "50%", "max"]].rename(index={"50%": "median"})
    print(summary.to_string(float_format=lambda v: f"{v:.4g}"))
    if failed:
        print(f"{len(failed)} points without a steady state, e.g. {failed[0]['error']}")
    print("every point: " + (f"{out / 'points.csv'}" if out is not None else "--out DIR")
          + (f", {args.json}" if args.json else ""))
    return 0
