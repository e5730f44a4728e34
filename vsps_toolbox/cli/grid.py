"""``vsps grid``: import PSS/E or ANDES dynamic data, check the single-bus equivalent."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import VSPSError
from ..params import OutputSet
from .common import (
    FORCE_HINT,
    _Help,
)


def add_grid(sub) -> None:
    gr = sub.add_parser("grid", formatter_class=_Help,
                        help="your own grid: import PSS/E or ANDES dynamic data, check the "
                        "single-bus equivalent",
                        description="Import a PSS/E .raw + .dyr pair (or an ANDES .xlsx/.json "
                        "case) into the single-bus grid equivalent the other commands take with "
                        "--grid, or compare that equivalent with ANDES's full time-domain "
                        "simulation of the network. Needs ANDES: pip install "
                        "'vsps-toolbox[grid]'.")
    gsub = gr.add_subparsers(dest="grid_command", required=True, metavar="ACTION")
    for name, helptext in (("import", "write the single-bus equivalent as TOML"),
                           ("check", "compare the equivalent with ANDES's network simulation "
                            "after a load step")):
        g = gsub.add_parser(name, formatter_class=_Help, help=helptext, description=helptext)
        g.add_argument("case", metavar="CASE", help="PSS/E .raw (with DYR) or ANDES .xlsx/.json")
        g.add_argument("dyr", metavar="DYR", nargs="?", default=None,
                       help="PSS/E .dyr dynamic data of a .raw case")
        g.add_argument("--aggregate", choices=["model", "machine"], default="model",
                       help="one group per governor model and parameter set (capacity-"
                       "weighted), or one group per machine")
        g.add_argument("--unsupported", choices=["fixed", "error"], default="fixed",
                       help="machines whose governor model the toolbox lacks: fixed output "
                       "(their inertia kept), or an error naming them")
        g.add_argument("--load-damping", type=float, default=0.0, metavar="D",
                       help="load damping to add, pu power per pu frequency on 100 MVA (the "
                       "machines' own damping D is always included)")
        if name == "import":
            g.add_argument("--out", metavar="FILE", required=True, help="the grid file (TOML)")
            g.add_argument("--force", action="store_true", help="replace FILE if it exists")
        else:
            g.add_argument("--step", type=float, required=True, metavar="MW",
                           help="load step at t = 1 s, MW (positive: more load)")
            g.add_argument("--bus", type=int, default=None, metavar="N",
                           help="the bus of the step's load (default: spread over every load in "
                           "proportion)")
            g.add_argument("--duration", type=float, default=20.0, metavar="S",
                           help="simulated time, s")
            g.add_argument("--plot", metavar="PNG", help="write the overlaid frequency traces")
            g.add_argument("--force", action="store_true", help="replace PNG if it exists")


def _grid(args: argparse.Namespace) -> int:
    for path in (args.case, args.dyr):
        if path is not None and not Path(path).is_file():
            raise VSPSError(f"{path}: no such file")
    if not (math.isfinite(args.load_damping) and args.load_damping >= 0):
        raise VSPSError(f"--load-damping {args.load_damping:g}: valid range [0, inf) pu")
    outputs = OutputSet(args.force, FORCE_HINT)
    if args.grid_command == "import":
        out = outputs.add(args.out)
        from ..network.importer import import_grid

        with outputs:  # a failed import leaves nothing behind
            imported = import_grid(args.case, args.dyr, aggregate=args.aggregate,
                                   unsupported=args.unsupported, load_damping=args.load_damping)
            imported.grid.to_toml(out, overwrite=True)
        print(imported.summary())
        print(f"written: {args.out} (use it as vsps simulate --grid {args.out})")
        return 0
    if not (math.isfinite(args.step) and args.step != 0 and abs(args.step) <= 1e5):
        raise VSPSError(f"--step {args.step:g}: valid range [-100000, 100000] MW, not 0")
    if not (math.isfinite(args.duration) and 2.0 < args.duration <= 600.0):
        raise VSPSError(f"--duration {args.duration:g}: valid range (2, 600] s")
    png = outputs.add(args.plot) if args.plot else None
    from ..network.reference import compare

    with outputs:
        result = compare(args.case, args.dyr, step_mw=args.step, bus=args.bus,
                         aggregate=args.aggregate, unsupported=args.unsupported,
                         t_end=args.duration, load_damping=args.load_damping)
        if png is not None:
            from ..plotting import save_figure

            save_figure(result.plot(), png, overwrite=True)
    print(result.summary())
    return 0
