"""``vsps validate``: the validation set (FSPS, VIC, the AMPC and both bounds per scenario)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import VSPSError
from ..params import OutputSet
from .common import FORCE_HINT, _as_option, _executor, _Help


def add_validate(sub) -> None:
    va = sub.add_parser("validate", formatter_class=_Help,
                        help="the validation set: the AMPC against FSPS, VIC and the causal "
                        "bound on every scenario",
                        description="Runs the named, versioned validation set (the stock "
                        "case, the calibrated variant, dispatches, disturbances, grids, units, "
                        "sample times, the detailed plant): FSPS, VIC and the AMPC for 30 s and "
                        "the perfect-foresight and causal bounds per scenario; prints the table "
                        "and whether the AMPC meets its bar (no failure, every limit kept, at "
                        "least 0.85 of the causal bound's improvement, its reserve restored); "
                        "writes validation.json, validation.txt and validation.png all or "
                        "nothing. Exit status 1 when the AMPC misses the bar on a scenario (or, "
                        "with the full set, the median share).")
    va.add_argument("--set", dest="set_name", choices=["quick", "full"], default="quick",
                    help="quick: the stock case (minutes); full: every scenario")
    va.add_argument("--controllers", metavar="NAME[,NAME...]", default=None,
                    help="the compared controllers, registered names (vsps controllers lists "
                    "them; nmpc adds the nonlinear MPC reference); the fixed-speed units are "
                    "always the reference; default: the paper's comparison")
    va.add_argument("--judged", metavar="NAME", default=None,
                    help="the controller held to the bar (default: the last compared one "
                    "that is not a reference design, the AMPC)")
    va.add_argument("--workers", type=int, default=2, help="processes (1: serial)")
    va.add_argument("--store", metavar="DIR",
                    help="keep each task's result here as it comes: run again with the same "
                    "folder and a killed run computes only what it lacks")
    va.add_argument("--out", metavar="DIR", help="write the record, the table and the figure")
    va.add_argument("--json", metavar="FILE", help="write the record as JSON")
    va.add_argument("--force", action="store_true", help="replace existing output files")
    va.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _validate(args: argparse.Namespace) -> int:
    from ..studies.validation import SETS, Validation, validate

    if args.workers < 1:
        raise VSPSError(f"--workers {args.workers}: expected 1 or more")
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise VSPSError(f"--out {args.out}: not a directory")
    outputs = OutputSet(args.force, FORCE_HINT)  # every destination checked before the runs
    for name in Validation.FILES if args.out else ():
        outputs.add(Path(args.out) / name)
    if args.json:
        outputs.add(args.json)
    from ..controllers import registry
    from ..studies.case_study import study_controllers

    try:
        names = study_controllers(None if args.controllers is None else
                                  [c.strip() for c in args.controllers.split(",") if c.strip()])
    except VSPSError as exc:
        raise _as_option(exc, args) from None
    if args.judged is not None and args.judged not in names[1:]:
        raise VSPSError(f"--judged {args.judged}: expected one of the compared controllers "
                        f"({', '.join(names[1:])})")
    with outputs:
        if not args.quiet:
            titles = ", ".join(registry.get(n).title for n in names)
            print(f"validation set {args.set_name!r}: {len(SETS[args.set_name])} scenarios, "
                  f"{titles} and both bounds each", file=sys.stderr)
        ex = _executor(args.workers)
        try:
            result = validate(args.set_name, executor=ex, progress=not args.quiet,
                              store=args.store, controllers=names, judged=args.judged)
        finally:
            if ex is not None:
                ex.shutdown()
        result.write(args.out, json_file=args.json, outputs=outputs)
    print(result.table())
    s = result.summary()
    # the median's bar is the whole set's (one scenario's share is not a median)
    median_missed = args.set_name == "full" and s["median_ok"] is False
    return 1 if s["failed"] or median_missed else 0
