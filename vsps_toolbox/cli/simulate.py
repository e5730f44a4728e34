"""``vsps simulate``: a closed-loop run of the test system or your grid."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import VSPSError
from ..params import OutputSet, load_unit
from .common import (
    FORCE_HINT,
    _as_option,
    _controller,
    _controller_arguments,
    _grid_argument,
    _grid_of,
    _Help,
    _kind_argument,
    _settings,
    _system_argument,
)


def add_simulate(sub) -> None:
    sim = sub.add_parser("simulate", formatter_class=_Help,
                         help="simulate a test system in closed loop",
                         description="Simulate the modified IEEE 24-bus system with "
                         "pumped-storage units at bus 13 after +100 MW at each of buses 5, 8, "
                         "14. Results, a figure and the metrics are written all or nothing.")
    sim.add_argument("case", nargs="?", default="ieee24", choices=["ieee24"],
                     help="test system (with --grid: your grid instead)")
    _grid_argument(sim)
    _system_argument(sim)
    _kind_argument(sim)
    _controller_arguments(sim, "governor")
    sim.add_argument("--plant", choices=["reduced", "detailed"], default="reduced",
                     help="VSPS unit model: reduced power loop, or the detailed dq DFIM with "
                     "rotor-side vector control (the verification plant)")
    sim.add_argument("--unit", default="paper-250MW", metavar="UNIT",
                     help="unit parameter file or stock name")
    sim.add_argument("--units-online", type=int, default=2, metavar="N",
                     help="pumped-storage units at bus 13 (bus 13 holds 591 MW; 0: the grid "
                     "alone)")
    sim.add_argument("--step", type=float, default=100.0, metavar="MW",
                     help="load step at each of buses 5, 8 and 14 at t = 0, MW (with --grid: "
                     "three such steps, one step of 3 x MW)")
    sim.add_argument("--duration", type=float, default=20.0, help="simulated time, s")
    sim.add_argument("--dispatch", type=float, default=200.0,
                     help="each unit's output before the step, MW")
    sim.add_argument("--record-dt", type=float, default=None, metavar="S",
                     help="recording interval, s (default: the smallest controller sample "
                     "time, at most 0.01 s; 0.001 s with --plant detailed, whose 59 Hz "
                     "stator-flux mode aliases into chatter at 0.01 s)")
    sim.add_argument("--laws", choices=["sampled", "continuous"], default="sampled",
                     help="sampled: every controller at its sample time; continuous: the "
                     "governors' and VIC's laws integrated with the plant (faster; the AMPC "
                     "stays sampled)")
    sim.add_argument("--out", metavar="DIR", help="write the result (.npz + .json) and a plot")
    sim.add_argument("--json", metavar="FILE", help="write the report (metrics, limits, "
                     "diagnostics) as JSON; its schema: vsps_toolbox.simulation.metrics."
                     "report_schema()")
    sim.add_argument("--force", action="store_true", help="replace existing output files")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.add_argument("--replay", metavar="FILE",
                     help="run a robustness study's sample again (DIR/sample-17.toml, written by "
                     "vsps robustness --out) with its controllers and print their records; "
                     "the other options do not apply")



def _simulate(args: argparse.Namespace) -> int:
    if args.replay:
        from .robustness import _replay

        return _replay(args.replay)
    if not (math.isfinite(args.duration) and 2.0 <= args.duration <= 3600):
        raise VSPSError(f"--duration {args.duration:g}: valid range [2, 3600] s (the metrics "
                        "average the last 2 s)")
    if not 0 <= args.units_online <= 8:
        raise VSPSError(f"--units-online {args.units_online}: valid range [0, 8] (0: the grid "
                        "alone)")
    if not (math.isfinite(args.step) and abs(args.step) <= 1e5):
        raise VSPSError(f"--step {args.step:g}: valid range [-100000, 100000] MW")
    if args.record_dt is not None and not (math.isfinite(args.record_dt)
                                           and 1e-4 <= args.record_dt <= 1.0):
        raise VSPSError(f"--record-dt {args.record_dt:g}: valid range [0.0001, 1] s")
    unit = load_unit(args.unit)
    if args.plant == "detailed" and args.kind != "vsps":
        raise VSPSError("--plant detailed is the doubly-fed machine: it needs --kind vsps")
    _controller(args.controller, args.kind)
    if args.kind == "fsps" and args.set:
        raise VSPSError("--set applies to the controllers of variable-speed units: use --kind "
                        "vsps")
    settings = _settings(args.controller, args.set) if args.kind == "vsps" else None
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise VSPSError(f"--out {args.out}: not a directory")
    outputs = OutputSet(args.force, FORCE_HINT)
    grid = _grid_of(args)
    tag = ("alone" if args.units_online == 0 else args.kind if args.kind == "fsps"
           else f"{args.kind}-{args.controller}")
    case_tag = (Path(args.grid).stem if grid is not None else
                args.case if args.system == "rts" else f"{args.case}-{args.system}")
    stem = f"{case_tag}-{tag}-{args.plant}"
    from ..cases import ieee24
    from ..cases.run import CaseRun, run_case

    for name in CaseRun.files(stem) if args.out else ():  # checked before the run
        outputs.add(Path(args.out) / name)
    if args.json:
        outputs.add(args.json)
    with outputs:
        try:
            case = ieee24(args.kind, args.controller, unit=unit, dispatch_mw=args.dispatch,
                          plant=args.plant, settings=settings, units_online=args.units_online,
                          system=args.system, grid=grid, load_step_mw=args.step)
        except VSPSError as exc:
            raise _as_option(exc, args) from None
        if settings is not None:
            print(f"{type(settings).__name__}: " + ", ".join(
                f"{k} = {v}" for k, v in settings.to_dict().items()))
        if any(op.speed_limited for op in case.plant.unit_ops):
            print(f"part load: the optimizer's speed for {args.dispatch:g} MW lies outside the "
                  "speed range; the units run at its end, with the hill chart's efficiency there")
        run = run_case(case, args.duration, record_dt=args.record_dt, laws=args.laws,
                       progress=False if args.quiet else None,
                       info={"case": args.case, "system": args.system, "kind": args.kind,
                             "unit": unit.name, "plant": args.plant,
                             "controller": args.controller, "dispatch_mw": args.dispatch,
                             "laws": args.laws,
                             "settings": settings.to_dict() if settings is not None else None})
        run.write(args.out, stem, json_file=args.json, outputs=outputs)
    if args.laws == "continuous":
        names = run.result.meta.get("continuous_laws", [])
        print("integrated in continuous time: " + (", ".join(names) if names else
              "none (no controller of this run has a continuous form; all sampled)"))
    print(run.table())
    return 0
