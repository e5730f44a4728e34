"""``vsps case-study`` and ``vsps tune``: the paper's comparison over any registered
controllers, and tuning."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ..errors import VSPSError
from ..params import OutputSet, load_unit
from .common import (
    FORCE_HINT,
    _as_option,
    _common_case_checks,
    _controller,
    _executor,
    _grid_argument,
    _grid_of,
    _Help,
    _jsonable,
    _settings_file,
    _system_argument,
)


def add_case_study(sub) -> None:
    cs = sub.add_parser("case-study", formatter_class=_Help,
                        help="the paper's comparison: FSPS, VSPS + VIC, VSPS + AMPC, the bound",
                        description="The paper's case study on the modified IEEE 24-bus "
                        "system: fixed-speed units, variable-speed units with virtual inertia "
                        "control and with the AMPC after +STEP MW at each of buses 5, 8 and 14, "
                        "and the performance bound (perfect-foresight optimal control under the "
                        "same limits). Prints the table next to the paper's figures; writes the "
                        "Fig. 8 and Fig. 9 analogues and the report all or nothing.")
    cs.add_argument("case", nargs="?", default="ieee24", choices=["ieee24"],
                    help="test system (with --grid: your grid instead)")
    _grid_argument(cs)
    _system_argument(cs)
    cs.add_argument("--unit", default="paper-250MW", metavar="UNIT",
                    help="unit parameter file or stock name, on every position of the plant")
    cs.add_argument("--step", type=float, default=100.0, metavar="MW",
                    help="load step at each of buses 5, 8 and 14, MW")
    cs.add_argument("--dispatch", type=float, default=200.0, metavar="MW",
                    help="each unit's output before the step, MW")
    cs.add_argument("--units-online", type=int, default=2, metavar="N",
                    help="pumped-storage units on the shared penstock at bus 13 (1-8; bus 13 "
                    "holds 591 MW)")
    cs.add_argument("--plant", choices=["reduced", "detailed"], default="reduced",
                    help="VSPS plant the controllers run on (the AMPC is designed on the "
                    "reduced model; the bound is over the reduced plant)")
    cs.add_argument("--duration", type=float, default=30.0, help="simulated time, s")
    cs.add_argument("--no-bound", action="store_true", help="skip the performance bound")
    cs.add_argument("--bound-horizon", type=float, default=10.0, metavar="S",
                    help="the bound's horizon, s (a lower bound for any longer run)")
    cs.add_argument("--bound-starts", metavar="START[,START...]", default=None,
                    help="solve every bound also from these starts (hold: the units' inputs "
                    "held; or registered VSPS controllers, e.g. vic,ampc) and report the "
                    "lowest peak found; default: from the baseline governors' run only")
    cs.add_argument("--controllers", metavar="NAME[,NAME...]", default=None,
                    help="the compared controllers, registered names (vsps controllers lists "
                    "them); the fixed-speed units are always the reference; default: the "
                    "paper's comparison (the registry's case-study entries)")
    cs.add_argument("--settings", metavar="FILE",
                    help="controller settings (TOML with one table per controller, [NAME], as "
                    "vsps tune writes); default: the settings shipped for the stock unit")
    cs.add_argument("--tune", action="store_true",
                    help="tune every compared controller that has a tuning space for this unit "
                    "first (pattern search; minutes)")
    cs.add_argument("--sensitivity", action="store_true",
                    help="also run the sensitivity study (dispatch, T_w, gate rate, grid "
                    "inertia and droop, speed floor, sample time)")
    cs.add_argument("--workers", type=int, default=2, help="processes (1: serial)")
    cs.add_argument("--out", metavar="DIR", help="write the figures and the report here")
    cs.add_argument("--json", metavar="FILE", help="write the report as JSON")
    cs.add_argument("--force", action="store_true", help="replace existing output files")
    cs.add_argument("--quiet", action="store_true", help="no progress on stderr")



def add_tune(sub) -> None:
    tu = sub.add_parser("tune", formatter_class=_Help,
                        help="tune a controller by pattern search",
                        description="Tune a registered controller on the case study by pattern "
                        "search (paper Sec. IV) over its tuning space (vsps controllers lists "
                        "each one's coordinates): the objective is the maximum frequency "
                        "deviation (Hz) with a penalty for every limit overrun and, in runs of "
                        "30 s or more, one for a rotor reserve not restored (half its speed "
                        "margin 30 s after the disturbance, as the validation set asks). "
                        "Writes the settings as TOML.")
    tu.add_argument("case", nargs="?", default="ieee24", choices=["ieee24"],
                    help="test system (with --grid: your grid instead)")
    _grid_argument(tu)
    _system_argument(tu)
    tu.add_argument("--controller", required=True, metavar="NAME",
                    help="the controller to tune: a registered controller with a tuning space "
                    "(vsps controllers lists them)")
    tu.add_argument("--unit", default="paper-250MW", metavar="UNIT",
                    help="unit parameter file or stock name")
    tu.add_argument("--out", metavar="FILE", required=True, help="the settings file (TOML)")
    tu.add_argument("--max-evaluations", type=int, default=120, metavar="N",
                    help="closed-loop runs at most")
    tu.add_argument("--epsilon", type=float, default=0.05,
                    help="stop when the mesh (1 at the start) falls below this")
    tu.add_argument("--duration", type=float, default=30.0, help="simulated time per run, s")
    tu.add_argument("--reserve-penalty", type=float, default=1.0, metavar="HZ",
                    help="Hz of objective per unit of reserve shortfall (0: none; read in "
                    "runs of 30 s or more)")
    tu.add_argument("--workers", type=int, default=2, help="processes (1: serial)")
    tu.add_argument("--history", metavar="FILE", help="write every evaluation as JSON lines")
    tu.add_argument("--json", metavar="FILE",
                    help="write the search's record as JSON: its start and best points and "
                    "values, runs, iterations, whether it converged, its wall time, the "
                    "settings written")
    tu.add_argument("--force", action="store_true", help="replace existing output files")
    tu.add_argument("--quiet", action="store_true", help="no progress bar")



def _names_list(text: str | None) -> list[str]:
    """A comma-separated option's names (empty without the option)."""
    return [] if text is None else [c.strip() for c in text.split(",") if c.strip()]


def _case_study(args: argparse.Namespace) -> int:
    _common_case_checks(args)
    if not (math.isfinite(args.step) and 0 < args.step <= 1000):
        raise VSPSError(f"--step {args.step:g}: valid range (0, 1000] MW at each bus")
    if args.no_bound and args.bound_starts:
        raise VSPSError("--bound-starts: the starts of the bound; leave it out with --no-bound")
    if not (math.isfinite(args.bound_horizon) and 0 < args.bound_horizon <= args.duration):
        raise VSPSError(f"--bound-horizon {args.bound_horizon:g}: valid range (0, --duration "
                        f"= {args.duration:g}] s")
    unit = load_unit(args.unit)
    grid = _grid_of(args)
    if grid is not None and args.sensitivity:
        raise VSPSError("--sensitivity varies the IEEE 24-bus system's assumptions: leave it "
                        "out with --grid")
    from ..controllers import registry
    from ..studies.case_study import case_study, study_controllers

    try:
        names = study_controllers(None if args.controllers is None else
                                  [c.strip() for c in args.controllers.split(",") if c.strip()])
    except VSPSError as exc:
        raise _as_option(exc, args) from None
    specs = {n: registry.get(n) for n in names}
    settings = _settings_file(args.settings, [n for n in names if specs[n].settings]) \
        if args.settings else {}
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise VSPSError(f"--out {args.out}: not a directory")
    from ..studies.case_study import CaseStudy
    from ..studies.sensitivity import Sensitivity

    outputs = OutputSet(args.force, FORCE_HINT)  # every destination checked before the runs
    files = CaseStudy.files(any(s.plant_kind == "vsps" for s in specs.values()))
    files += list(Sensitivity.FILES) if args.sensitivity else []
    for name in files if args.out else ():
        outputs.add(Path(args.out) / name)
    if args.json:
        outputs.add(args.json)
    quiet = args.quiet
    with outputs:
        ex = _executor(args.workers)
        try:
            if args.tune:
                from ..studies.tuning import tune

                for k in names:
                    if k in settings or not specs[k].tuning_space:
                        continue
                    if not quiet:
                        print(f"tuning {k} for {unit.name} (pattern search)", file=sys.stderr)
                    settings[k], _ = tune(k, system=args.system, unit=unit,
                                          duration=args.duration, executor=ex,
                                          progress=not quiet, grid=grid)
            if not quiet:
                where = f"the {args.system} system" if grid is None else args.grid
                print(f"case study on {where}: " + ", ".join(specs[n].title for n in names)
                      + ("" if args.no_bound else ", bound"), file=sys.stderr)
            try:
                study = case_study(system=args.system, unit=unit, step_mw=args.step,
                                   dispatch_mw=args.dispatch, units_online=args.units_online,
                                   plant=args.plant, bound=not args.no_bound,
                                   duration=args.duration, bound_horizon=args.bound_horizon,
                                   settings=settings, executor=ex, progress=not quiet,
                                   grid=grid, controllers=names,
                                   bound_starts=_names_list(args.bound_starts))
            except VSPSError as exc:
                raise _as_option(exc, args) from None
            sens = None
            if args.sensitivity:
                from ..studies.sensitivity import sensitivity

                sens = sensitivity(system=args.system, unit=unit, executor=ex,
                                   progress=not quiet, controllers=names)
        finally:
            if ex is not None:
                ex.shutdown()
        if sens is not None:
            study.report["sensitivity"] = sens.rows
            if args.out:
                sens.write(args.out, outputs=outputs)
        study.write(args.out, json_file=args.json, outputs=outputs)
    report, table = study.report, study.table()
    print(table)
    if sens is not None:
        print(sens.table())
    print(f"run time {report['wall_time_s']:.1f} s" + (f"; results in {args.out}"
                                                        if args.out else ""))
    return 0


def _tune(args: argparse.Namespace) -> int:
    _common_case_checks(args)
    if not 1 <= args.max_evaluations <= 10000:
        raise VSPSError(f"--max-evaluations {args.max_evaluations}: valid range [1, 10000]")
    if not 0 < args.epsilon < 1:
        raise VSPSError(f"--epsilon {args.epsilon:g}: valid range (0, 1)")
    if not (math.isfinite(args.reserve_penalty) and args.reserve_penalty >= 0):
        raise VSPSError(f"--reserve-penalty {args.reserve_penalty:g}: valid range [0, inf) Hz")
    unit = load_unit(args.unit)
    grid = _grid_of(args)
    from ..studies.tuning import scalar_settings, settings_toml, tune, tuning_space

    _controller(args.controller)
    try:
        tuning_space(args.controller)
    except VSPSError as exc:
        raise _as_option(exc, args) from None
    outputs = OutputSet(args.force, FORCE_HINT)
    out = outputs.add(args.out)
    hist = outputs.add(args.history) if args.history else None
    record = outputs.add(args.json) if args.json else None

    with outputs:
        ex = _executor(args.workers)
        try:
            best, search = tune(args.controller, system=args.system, unit=unit,
                                duration=args.duration, max_evaluations=args.max_evaluations,
                                epsilon=args.epsilon, executor=ex, progress=not args.quiet,
                                grid=grid, reserve_penalty=args.reserve_penalty)
        finally:
            if ex is not None:
                ex.shutdown()
        where = f"system {args.system}" if grid is None else f"grid {args.grid}"
        again = f"--system {args.system}" if grid is None else f"--grid {args.grid}"
        note = (f"unit {unit.name}, {where}, {args.duration:g} s runs, reserve penalty "
                f"{args.reserve_penalty:g} Hz; "
                f"regenerate: vsps tune {again} --controller "
                f"{args.controller} --unit {args.unit} --out FILE")
        out.write_text(settings_toml(args.controller, best, search, note), encoding="utf-8")
        if hist is not None:
            hist.write_text("".join(json.dumps(h, default=_jsonable) + "\n"
                                    for h in search.history), encoding="utf-8")
        if record is not None:
            first = search.history[0] if search.history else {}
            rec = {"controller": args.controller, "system": args.system, "grid": args.grid,
                   "unit": args.unit, "duration_s": args.duration,
                   "reserve_penalty_hz": args.reserve_penalty,
                   "max_evaluations": args.max_evaluations, "epsilon": args.epsilon,
                   "start": {"x": first.get("x"), "value_hz": first.get("value")},
                   "x": search.x, "value_hz": search.value, "info": search.info,
                   "evaluations": search.evaluations, "iterations": search.iterations,
                   "converged": search.converged, "delta": search.delta,
                   "wall_time_s": search.wall_time_s,
                   "settings": scalar_settings(best)}
            record.write_text(json.dumps(rec, indent=1, default=_jsonable) + "\n",
                              encoding="utf-8")
    coords = ", ".join(f"{k} = {search.x[k]:.6g}" for k in search.x)
    print(f"{args.controller}: {coords}: {search.value:.4f} Hz "
          f"({search.evaluations} runs, {search.iterations} iterations, "
          f"{'converged' if search.converged else 'budget spent'}, "
          f"{search.wall_time_s:.0f} s); written to {args.out}")
    return 0
