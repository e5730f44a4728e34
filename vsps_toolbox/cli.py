"""The ``vsps`` command.

Errors the user can cause print one line on stderr and exit with status 2. Every command's
files are written all or nothing (:class:`~vsps_toolbox.params.OutputSet`): each destination
is checked before the work starts, the files are staged and moved into place at the end, and
nothing the user has is replaced without ``--force``. The numerical libraries are imported by
the commands that use them, so ``vsps --help`` and ``vsps units`` start at once.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .errors import VSPSError
from .params import OutputSet, load_unit, stock_unit_path, stock_units

__all__ = ["main"]

EXIT_USAGE = 2
FORCE_HINT = "pass --force to replace it"
#: Options whose value may start with a minus sign (a range of numbers).
_RANGE_OPTIONS = ("--power", "--speed")
_NUMBERS = re.compile(r"^-?(\d+\.?\d*|\.\d+)(e-?\d+)?(:-?(\d+\.?\d*|\.\d+)(e-?\d+)?){0,2}$")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


class _Help(argparse.HelpFormatter):
    """Help that shows every default an option has (an unset option's help says what
    happens without it)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if (not action.option_strings or "%(default)" in text or d is argparse.SUPPRESS
                or d is None or d is False or d == "" or d == []):
            return text
        return text + " (default: %(default)s)"


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="vsps", formatter_class=_Help,
                description="vsps-toolbox: variable-speed pumped storage in primary frequency "
                "control. Everything inside is per unit on the machine base; powers given to "
                "the commands say their base.")
    p.add_argument("--version", action="version", version=f"vsps-toolbox {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    d = sub.add_parser("derive", formatter_class=_Help,
                       help="equivalent constraints of a unit at an operating point",
                       description="Derive the linearized equivalent constraints (paper eqs. "
                       "(6), (9), (11), (14)) of a unit at an operating point. All numbers are "
                       "per unit on the machine base (rated apparent power).")
    d.add_argument("unit", metavar="UNIT", help="unit parameter file (TOML) or stock name ("
                   + ", ".join(stock_units()) + ")")
    d.add_argument("--at", default="", metavar="P_e=..,omega_r=..,omega_pcc=..",
                   help="operating point, pu of the machine base: P_e in pu of the rated "
                   "apparent power (the stock unit's P_e = 0.9 of 277.8 MVA is its rated 250 MW; "
                   "vsps analyze --power is in pu of rated active power instead); also U_s=, "
                   "and Q= with zero_reactive_power off; empty: rated power at the lowest "
                   "speed, omega_pcc = 1")
    fmt = d.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print the rows as JSON")
    fmt.add_argument("--latex", action="store_true",
                     help="print the LaTeX of the derivation and of the rows")
    d.add_argument("--r-ur", default="range", metavar="range|pointwise|VALUE",
                   help="correction factor of eq. (10): over the rated range, pointwise at the "
                   "operating point, or a number")
    d.add_argument("--assume", action="append", default=[], metavar="NAME=on|off",
                   help="switch an assumption (repeatable): " + ", ".join(
                       ("stator_voltage_orientation", "zero_stator_resistance",
                        "steady_stator_flux", "zero_reactive_power", "lossless_rotor_power")))
    d.add_argument("--plot-r-ur", metavar="PNG", help="write the paper's Fig. 4 analogue")
    d.add_argument("--plot-region", metavar="PNG",
                   help="write the feasible region, exact versus linearized limits")
    d.add_argument("--force", action="store_true", help="replace existing figure files")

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
    sim.add_argument("--out", metavar="DIR", help="write the result (.npz + .json) and a plot")
    sim.add_argument("--json", metavar="FILE", help="write the report (metrics, limits, "
                     "diagnostics) as JSON; its schema: vsps_toolbox.simulation.metrics."
                     "report_schema()")
    sim.add_argument("--force", action="store_true", help="replace existing output files")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")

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
    cs.add_argument("--controllers", metavar="NAME[,NAME...]", default=None,
                    help="the compared controllers, registered names (vsps controllers lists "
                    "them); the fixed-speed units are always the reference; default: the "
                    "paper's comparison, " + "fsps,vic,ampc".replace(",", ", "))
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

    tu = sub.add_parser("tune", formatter_class=_Help,
                        help="tune the AMPC or VIC by pattern search",
                        description="Tune a controller on the case study by pattern search "
                        "(paper Sec. IV): the objective is the maximum frequency deviation (Hz) "
                        "with a penalty for every limit overrun. The AMPC's coordinates are N, "
                        "Nc, p_pcc, p_i; VIC's k_vi, k_d. Writes the settings as TOML.")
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
    tu.add_argument("--max-evaluations", type=int, default=60, metavar="N",
                    help="closed-loop runs at most")
    tu.add_argument("--epsilon", type=float, default=0.05,
                    help="stop when the mesh (1 at the start) falls below this")
    tu.add_argument("--duration", type=float, default=30.0, help="simulated time per run, s")
    tu.add_argument("--workers", type=int, default=2, help="processes (1: serial)")
    tu.add_argument("--history", metavar="FILE", help="write every evaluation as JSON lines")
    tu.add_argument("--force", action="store_true", help="replace existing output files")
    tu.add_argument("--quiet", action="store_true", help="no progress bar")

    sub.add_parser("controllers", formatter_class=_Help,
                   help="the registered controllers (the toolbox's and installed packages')",
                   description="List every registered controller: its name (for --controller "
                   "and --controllers), the units it controls, whether it is one per unit or "
                   "one per plant, continuous or discrete, its settings class and tuning "
                   "coordinates, and what it does. Packages add controllers through the "
                   "entry-point group vsps_toolbox.controllers.")
    un = sub.add_parser("units", formatter_class=_Help, help="the stock unit parameter sets",
                        description="List the stock unit parameter sets, show where one is, or "
                        "copy one to a file to edit as your own unit.")
    un.add_argument("--path", metavar="NAME", help="print the file of stock set NAME")
    un.add_argument("--export", nargs=2, metavar=("NAME", "FILE"),
                    help="copy stock set NAME to FILE (a template for your unit)")
    un.add_argument("--force", action="store_true", help="replace FILE if it exists")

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
    return p


def _controller_arguments(parser: argparse.ArgumentParser, default: str,
                          note: str = "") -> None:
    parser.add_argument("--controller", default=default, metavar="NAME",
                        help="controller of the VSPS units: a registered controller (vsps "
                        "controllers lists them)" + note)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a setting of the controller (repeatable), typed and checked by "
                        "its settings class, e.g. --set N=30 --set prediction=lti")


def _kind_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--kind", "--units", dest="kind", choices=["fsps", "vsps"],
                        default="vsps", help="kind of pumped-storage unit: fixed-speed "
                        "(synchronous machine, with its governor) or variable-speed (doubly-"
                        "fed); --units is the same option")


def _grid_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--grid", metavar="FILE", default=None,
                        help="your grid (TOML: GridParameters.to_toml, vsps grid import) in "
                        "place of the modified IEEE 24-bus system; the pumped-storage plant is "
                        "connected to it")


def _grid_of(args: argparse.Namespace):
    """The grid of ``--grid FILE`` (None without it), read and validated."""
    if getattr(args, "grid", None) is None:
        return None
    from .models.grid import GridParameters

    if getattr(args, "system", "rts") != "rts":
        raise VSPSError(f"--system {args.system} is a variant of the IEEE 24-bus system: leave "
                        "it out with --grid")
    if not Path(args.grid).is_file():
        raise VSPSError(f"--grid {args.grid}: no such file")
    return GridParameters.from_toml(args.grid)


def _system_argument(parser: argparse.ArgumentParser, default: str = "rts") -> None:
    parser.add_argument("--system", choices=["rts", "calibrated"], default=default,
                        help="variant of the test system: rts (the RTS data as modified, its "
                        "battery in fast frequency response at 2 %% droop) or calibrated (the "
                        "battery in primary control, 5 %% droop and a 3.67 s lag, so that "
                        "fixed-speed units see the paper's 0.05 pu nadir)")


def _with_negative_ranges(argv: list[str]) -> list[str]:
    """``--power -0.2:0.5:3`` as ``--power=-0.2:0.5:3`` (argparse reads a leading minus as
    an option)."""
    out: list[str] = []
    k = 0
    while k < len(argv):
        a = argv[k]
        if a in _RANGE_OPTIONS and k + 1 < len(argv) and _NUMBERS.match(argv[k + 1]):
            out.append(f"{a}={argv[k + 1]}")
            k += 2
            continue
        out.append(a)
        k += 1
    return out


def _assumptions(items: list[str]):
    from .symbolic import Assumptions

    switches: dict[str, bool] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or value.strip().lower() not in ("on", "off", "true", "false"):
            raise VSPSError(f"--assume {item!r}: expected NAME=on or NAME=off")
        switches[name.strip()] = value.strip().lower() in ("on", "true")
    return Assumptions.from_switches(switches)


def _r_ur(text: str) -> str | float:
    if text in ("range", "pointwise"):
        return text
    try:
        return float(text)
    except ValueError:
        raise VSPSError(f"--r-ur {text!r}: expected 'range', 'pointwise' or a number "
                        "in [0.5, 2]") from None


def _derive(args: argparse.Namespace) -> int:
    from .plotting import plot_correction_factor, plot_feasible_region, save_figure
    from .symbolic import (
        EquivalentConstraints,
        OperatingPoint,
        correction_factor,
        derive,
        parse_operating_point,
    )

    unit = load_unit(args.unit)
    assumptions = _assumptions(args.assume)
    given = parse_operating_point(args.at)
    outputs = OutputSet(args.force, FORCE_HINT)
    figures = {k: outputs.add(v) for k, v in (("r_ur", args.plot_r_ur),
                                               ("region", args.plot_region)) if v}
    defaults = {"P_e": round(unit.rated_power_pu, 6), "omega_r": unit.dfim.speed_min,
                "omega_pcc": 1.0, "U_s": 1.0, "Q": 0.0}
    op = OperatingPoint(**{**defaults, **given})
    with outputs:
        ec = EquivalentConstraints(unit, assumptions, r_ur=_r_ur(args.r_ur))
        cs = ec.at(op)
        if "r_ur" in figures:
            cf = ec.correction or correction_factor(unit, assumptions)
            save_figure(plot_correction_factor(cf), figures["r_ur"], overwrite=True)
        if "region" in figures:
            save_figure(plot_feasible_region(ec, op), figures["region"], overwrite=True)
    if args.json:
        print(cs.to_json())
    elif args.latex:
        print(f"% {unit.name}: derivation under the assumptions {', '.join(assumptions.names_on())}")
        for label, tex in derive(assumptions).latex().items():
            print(f"% {label}\n{tex}")
        print(f"% rows at {op.as_dict()}, r_Ur = {cs.r_ur:.6g}")
        print(cs.latex())
    else:
        used = [k for k in ("P_e", "omega_r", "omega_pcc") if k not in given]
        if used:
            print("defaults used: " + ", ".join(f"{k} = {defaults[k]:g}" for k in used))
        print("assumptions: " + (", ".join(assumptions.names_on()) or "none"))
        print(cs.table())
        if ec.correction is not None:
            c = ec.correction
            print(f"r_Ur over the rated range: {c.value:.4f} (|C_rd|/U_r = "
                  f"{c.characterization[0]:.3f}-{c.characterization[1]:.3f} where U_r >= "
                  f"{c.threshold:g} u_r_max; worst at P_e = {c.worst['P_e']:.3f}, "
                  f"omega_r = {c.worst['omega_r']:.3f})")
    return 0


def _simulate(args: argparse.Namespace) -> int:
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
    stem = Path(args.out) / f"{case_tag}-{tag}-{args.plant}" if args.out else None
    staged = {e: outputs.add(stem.with_name(stem.name + e)) for e in (".npz", ".json", ".png")} \
        if stem is not None else {}
    json_path = outputs.add(args.json) if args.json else None

    from .cases import ieee24
    from .plotting import save_figure
    from .simulation import simulate
    from .simulation.metrics import controller_summary, frequency_metrics, limit_utilization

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
        limited = [op.speed_limited for op in case.plant.unit_ops]
        if any(limited):
            print(f"part load: the optimizer's speed for {args.dispatch:g} MW lies outside the "
                  "speed range; the units run at its end, with the hill chart's efficiency there")
        res = simulate(case.plant, case.controllers, case.scenario, args.duration,
                       progress=False if args.quiet else None, record_dt=args.record_dt)
        res.meta["title"] = case.title
        fm = frequency_metrics(res)
        summary = controller_summary(res)
        report = {"schema": "vsps-simulate-report/1", "case": args.case, "system": args.system,
                  "case_name": case.name, "title": case.title, "kind": args.kind, "units": args.kind,
                  "units_online": case.plant.n_units, "unit": unit.name,
                  "unit_parameters": unit.name, "plant": args.plant,
                  "controller": args.controller if args.kind == "vsps" else "governor",
                  "controllers": res.meta["controllers"], "duration_s": args.duration,
                  "dispatch_mw": args.dispatch, "speed_limited": limited,
                  "scenario": case.scenario.name,
                  "load_step_mw": sum(getattr(e, "mw", 0.0) for e in case.scenario.events),
                  "metrics": fm, "limits": limit_utilization(res, case.plant.units, args.kind),
                  "diagnostics": summary, "wall_time_s": res.meta["wall_time_s"],
                  "realtime_factor": res.meta["realtime_factor"]}
        if settings is not None:
            report["settings"] = settings.to_dict()
        if staged:
            res.save(staged[".npz"], overwrite=True)  # writes the .npz and its .json sidecar
            os.replace(staged[".npz"].with_suffix(".json"), staged[".json"])
            save_figure(res.plot(), staged[".png"], overwrite=True)
        if json_path is not None:
            json_path.write_text(json.dumps(report, indent=2, default=_jsonable),
                                 encoding="utf-8")
    print(f"{case.name}: {case.scenario.name}, {args.duration:g} s simulated in "
          f"{res.meta['wall_time_s']:.2f} s (real-time factor {res.meta['realtime_factor']:.1f})")
    end = (f"settled at {fm['settled_deviation_hz']:+.4f} Hz" if fm["settled"] else
           f"at the end of the run {fm['end_deviation_hz']:+.4f} Hz, still moving "
           f"{fm['drift_hz_s']:+.4f} Hz/s (not settled)")
    print(f"max frequency deviation {fm['max_deviation_hz']:.4f} Hz "
          f"({fm['max_deviation_pu']:.5f} pu) at t = {fm['max_deviation_time_s']:.2f} s; RoCoF "
          f"{fm['rocof_hz_s']:.3f} Hz/s ({fm['rocof_window_s']:g} s window); {end}")
    for name, lim in report["limits"].items():
        use = ", ".join(f"{k} {lim[k]:.3f}" for k in ("i_r", "i_s", "u_r", "speed_range",
                                                       "G_position", "G_rate")
                        if lim.get(k) is not None)
        print(f"{name}: use of limits {use}; omega_r {lim['omega_r_min_pu']:.4f}-"
              f"{lim['omega_r_max_pu']:.4f} pu, G {lim['G_min_pu']:.3f}-{lim['G_max_pu']:.3f} pu")
    for name, d in summary.items():
        if "solve_time_median_ms" in d:
            top = ", ".join(f"{a['constraint']} ({100 * a['share']:.0f} %)"
                            for a in d["most_active"][:3]) or "none"
            print(f"{name}: {d['steps']} steps, solve time median "
                  f"{d['solve_time_median_ms']:.2f} ms, p99 {d['solve_time_p99_ms']:.2f} ms; "
                  f"fallbacks {d['fallbacks']}; most often active: {top}")
    return 0


def _jsonable(v):
    """numpy scalars and tuples in the report as JSON."""
    if hasattr(v, "item"):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"{type(v).__name__} is not JSON serializable")


def _settings(controller: str, items: list[str]):
    """Controller settings from ``--set KEY=VALUE`` items, typed and checked by the
    settings' :class:`~vsps_toolbox.params.Spec` (:meth:`Settings.from_text`)."""
    from .controllers import registry

    spec = registry.get(controller)
    if spec.settings is None:
        if items:
            raise VSPSError(f"--set: the {controller} controller takes no settings")
        return None
    text: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise VSPSError(f"--set {item!r}: expected KEY=VALUE with KEY one of "
                            + ", ".join(spec.settings.field_names()))
        text[key.strip()] = value
    try:
        return spec.settings.from_text(text)
    except VSPSError as exc:
        raise VSPSError(f"--set {exc.parameter}={text.get(exc.parameter, '')}: {exc}"
                        if exc.parameter in text else f"--set: {exc}") from None


#: The library's parameter names and the options that set them.
_OPTIONS = {"units_online": "--units-online", "dispatch_mw": "--dispatch",
            "load_step_mw": "--step", "step_mw": "--step", "system": "--system",
            "controllers": "--controllers", "controller": "--controller",
            "bound_horizon": "--bound-horizon", "plant": "--plant"}


def _as_option(exc: VSPSError, args: argparse.Namespace) -> VSPSError:
    """A library error as the option that caused it, by the error's type and ``parameter``
    (never by its text)."""
    from .models.plant import InfeasibleDispatchError

    if isinstance(exc, InfeasibleDispatchError):
        return VSPSError(f"--dispatch {args.dispatch:g}: {exc}")
    option = _OPTIONS.get(exc.parameter or "")
    if option is None:
        return exc
    return VSPSError(f"{option} {exc.value}: {exc.reason()}")


def _controller(name: str, kind: str = "vsps") -> str:
    """``--controller NAME`` checked against the registry (one line if not registered)."""
    from .controllers import registry

    try:
        spec = registry.get(name)
    except VSPSError:
        raise VSPSError(f"--controller {name}: not registered; registered: "
                        + ", ".join(registry.names())) from None
    if spec.plant_kind != kind and not spec.baseline:
        raise VSPSError(f"--controller {name} controls {spec.plant_kind.upper()} units: use "
                        f"--kind {spec.plant_kind}")
    return name


def _range(text: str, name: str) -> list[float]:
    parts = text.split(":")
    try:
        if len(parts) == 1:
            a, b, n = float(parts[0]), float(parts[0]), 1
        elif len(parts) == 3:
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        else:
            raise ValueError
    except ValueError:
        raise VSPSError(f"{name} {text!r}: expected START:STOP:N or one value") from None
    if not 1 <= n <= 200 or not all(map(math.isfinite, (a, b))):
        raise VSPSError(f"{name} {text!r}: N must be in [1, 200] and the ends finite")
    return [a + (b - a) * k / (n - 1) for k in range(n)] if n > 1 else [a]


def _analyze(args: argparse.Namespace) -> int:
    from .controllers import registry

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

    from .cases import ieee24_grid

    grid = own_grid if own_grid is not None else ieee24_grid()
    from .controllers.catalog import analysis_controllers
    from .linear import grid_points, sweep
    from .plotting import plot_bode_family, plot_margin_map, plot_pole_migration, save_figure

    points = grid_points(power, speeds, head=args.head, units_online=args.units_online,
                         kind=args.kind, gains=gains, controller=controller)
    progress = False if args.quiet else None
    with outputs:
        if args.scheduler:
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
        elif args.workers > 1:
            with _local_workers(args.workers, args.quiet) as ex:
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
            staged["points.md"].write_text(table.to_markdown(index=False) if _has_tabulate()
                                           else table.to_string(index=False), encoding="utf-8")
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


def _has_tabulate() -> bool:
    import importlib.util

    return importlib.util.find_spec("tabulate") is not None


def _grid(args: argparse.Namespace) -> int:
    for path in (args.case, args.dyr):
        if path is not None and not Path(path).is_file():
            raise VSPSError(f"{path}: no such file")
    if not (math.isfinite(args.load_damping) and args.load_damping >= 0):
        raise VSPSError(f"--load-damping {args.load_damping:g}: valid range [0, inf) pu")
    outputs = OutputSet(args.force, FORCE_HINT)
    if args.grid_command == "import":
        out = outputs.add(args.out)
        from .models.grid_import import import_grid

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
    from .cases.network import compare

    with outputs:
        result = compare(args.case, args.dyr, step_mw=args.step, bus=args.bus,
                         aggregate=args.aggregate, unsupported=args.unsupported,
                         t_end=args.duration, load_damping=args.load_damping)
        if png is not None:
            from .plotting import save_figure

            save_figure(result.plot(), png, overwrite=True)
    print(result.summary())
    return 0


def _controllers(args: argparse.Namespace) -> int:
    from .controllers import registry

    for spec in registry.specs():
        settings = spec.settings.__name__ if spec.settings else "no settings"
        tune = ", ".join(d.name for d in spec.tuning_space) or "not tunable"
        print(f"{spec.name}: {spec.description}\n    {spec.plant_kind.upper()} units, one per "
              f"{spec.scope}, {'discrete' if spec.discrete else 'continuous'}; {settings}; "
              f"tuning: {tune}; shipped for: {', '.join(spec.tuned) or 'none'}")
    return 0


def _units(args: argparse.Namespace) -> int:
    if args.path:
        print(stock_unit_path(args.path))
        return 0
    if args.export:
        name, dest = args.export
        text = stock_unit_path(name).read_text(encoding="utf-8")
        with OutputSet(args.force, FORCE_HINT) as outputs:
            outputs.add(dest).write_text(text, encoding="utf-8")
        print(f"{name} copied to {dest}: edit it and pass the file as UNIT")
        return 0
    for name in stock_units():
        u = load_unit(name)
        print(f"{name}: {u.unit.rated_power_mw:g} MW, {u.unit.rated_apparent_power_mva:g} MVA, "
              f"{u.unit.frequency_hz:g} Hz, speed {u.dfim.speed_min:g}-{u.dfim.speed_max:g} pu "
              f"({stock_unit_path(name)})")
    return 0


@contextlib.contextmanager
def _local_workers(workers: int, quiet: bool = False):
    """``workers`` single-threaded worker processes on this machine: a Dask LocalCluster if
    Dask is installed (the ``[cluster]`` extra; its dashboard off), else a process pool."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        from concurrent.futures import ProcessPoolExecutor

        if not quiet:
            print(f"workers: {workers} processes (a process pool; with "
                  "'vsps-toolbox[cluster]' installed, a Dask LocalCluster)")
        with ProcessPoolExecutor(workers) as ex:
            yield ex
        return
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)
    if not quiet:
        print(f"workers: a Dask LocalCluster of {workers} single-threaded processes")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        yield client


def _executor(workers: int):
    if not 1 <= workers <= 64:
        raise VSPSError(f"--workers {workers}: valid range [1, 64]")
    if workers == 1:
        return None
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(workers)


def _common_case_checks(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.duration) and 2.0 <= args.duration <= 3600):
        raise VSPSError(f"--duration {args.duration:g}: valid range [2, 3600] s")
    if not 1 <= getattr(args, "units_online", 1) <= 8:
        raise VSPSError(f"--units-online {args.units_online}: valid range [1, 8]")


def _case_study(args: argparse.Namespace) -> int:
    _common_case_checks(args)
    if not (math.isfinite(args.step) and 0 < args.step <= 1000):
        raise VSPSError(f"--step {args.step:g}: valid range (0, 1000] MW at each bus")
    if not (math.isfinite(args.bound_horizon) and 0 < args.bound_horizon <= args.duration):
        raise VSPSError(f"--bound-horizon {args.bound_horizon:g}: valid range (0, --duration "
                        f"= {args.duration:g}] s")
    unit = load_unit(args.unit)
    grid = _grid_of(args)
    if grid is not None and args.sensitivity:
        raise VSPSError("--sensitivity varies the IEEE 24-bus system's assumptions: leave it "
                        "out with --grid")
    from .cases.study import case_study, study_controllers
    from .controllers import registry
    from .plotting import save_figure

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
    outputs = OutputSet(args.force, FORCE_HINT)
    files = ["case-study.json", "fig8.png", "table.txt"]
    if any(s.plant_kind == "vsps" for s in specs.values()):
        files.append("fig9.png")
    if args.sensitivity:
        files += ["sensitivity.json", "sensitivity.png"]
    staged = {n: outputs.add(Path(args.out) / n) for n in files} if args.out else {}
    json_path = outputs.add(args.json) if args.json else None
    quiet = args.quiet
    with outputs:
        ex = _executor(args.workers)
        try:
            if args.tune:
                from .cases.tuning import tune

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
                                   grid=grid, controllers=names)
            except VSPSError as exc:
                raise _as_option(exc, args) from None
            sens = None
            if args.sensitivity:
                from .cases.sensitivity import sensitivity

                sens = sensitivity(system=args.system, unit=unit, executor=ex,
                                   progress=not quiet, controllers=names)
        finally:
            if ex is not None:
                ex.shutdown()
        report = study.report
        if sens is not None:
            report["sensitivity"] = sens.rows
        table = study.table()
        if staged:
            figs = study.figures()
            for name, fig in figs.items():
                save_figure(fig, staged[f"{name}.png"], overwrite=True)
            staged["case-study.json"].write_text(json.dumps(report, indent=2,
                                                            default=_jsonable), encoding="utf-8")
            staged["table.txt"].write_text(table + "\n", encoding="utf-8")
            if sens is not None:
                staged["sensitivity.json"].write_text(json.dumps(sens.rows, indent=2,
                                                                 default=_jsonable),
                                                      encoding="utf-8")
                save_figure(sens.plot(), staged["sensitivity.png"], overwrite=True)
        if json_path is not None:
            json_path.write_text(json.dumps(report, indent=2, default=_jsonable),
                                 encoding="utf-8")
    print(table)
    if sens is not None:
        print(sens.table())
    print(f"run time {report['wall_time_s']:.1f} s" + (f"; results in {args.out}"
                                                        if args.out else ""))
    return 0


def _settings_file(path: str, allowed: list[str]) -> dict:
    """``--settings FILE``: one settings table per compared controller."""
    import tomllib

    from .cases.tuning import read_settings

    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise VSPSError(f"--settings {path}: cannot read ({exc.strerror})") from None
    try:
        tables = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VSPSError(f"--settings {path}: not TOML ({exc})") from None
    unknown = sorted(set(tables) - set(allowed))
    if unknown:
        raise VSPSError(f"--settings {path}: unknown table [{unknown[0]}]; valid: "
                        + ", ".join(f"[{k}]" for k in allowed))
    return {k: read_settings(k, text) for k in tables}


def _tune(args: argparse.Namespace) -> int:
    _common_case_checks(args)
    if not 1 <= args.max_evaluations <= 10000:
        raise VSPSError(f"--max-evaluations {args.max_evaluations}: valid range [1, 10000]")
    if not 0 < args.epsilon < 1:
        raise VSPSError(f"--epsilon {args.epsilon:g}: valid range (0, 1)")
    unit = load_unit(args.unit)
    grid = _grid_of(args)
    from .cases.tuning import settings_toml, tune, tuning_space

    _controller(args.controller)
    try:
        tuning_space(args.controller)
    except VSPSError as exc:
        raise _as_option(exc, args) from None
    outputs = OutputSet(args.force, FORCE_HINT)
    out = outputs.add(args.out)
    hist = outputs.add(args.history) if args.history else None

    with outputs:
        ex = _executor(args.workers)
        try:
            best, search = tune(args.controller, system=args.system, unit=unit,
                                duration=args.duration, max_evaluations=args.max_evaluations,
                                epsilon=args.epsilon, executor=ex, progress=not args.quiet,
                                grid=grid)
        finally:
            if ex is not None:
                ex.shutdown()
        where = f"system {args.system}" if grid is None else f"grid {args.grid}"
        again = f"--system {args.system}" if grid is None else f"--grid {args.grid}"
        note = (f"unit {unit.name}, {where}, {args.duration:g} s runs; "
                f"regenerate: vsps tune {again} --controller "
                f"{args.controller} --unit {args.unit} --out FILE")
        out.write_text(settings_toml(args.controller, best, search, note), encoding="utf-8")
        if hist is not None:
            hist.write_text("".join(json.dumps(h, default=_jsonable) + "\n"
                                    for h in search.history), encoding="utf-8")
    coords = ", ".join(f"{k} = {search.x[k]:.6g}" for k in search.x)
    print(f"{args.controller}: {coords}: {search.value:.4f} Hz "
          f"({search.evaluations} runs, {search.iterations} iterations, "
          f"{'converged' if search.converged else 'budget spent'}, "
          f"{search.wall_time_s:.0f} s); written to {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vsps`` command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(_with_negative_ranges(list(sys.argv[1:] if argv is None
                                                        else argv)))
    commands = {"derive": _derive, "simulate": _simulate, "analyze": _analyze, "units": _units,
                "controllers": _controllers,
                "case-study": _case_study, "tune": _tune, "grid": _grid}
    try:
        return commands[args.command](args)
    except VSPSError as exc:
        print(f"vsps {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into a command that stopped reading (head)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return 0
    except (OSError, ValueError, ArithmeticError) as exc:
        # not a VSPSError: a case our validation did not foresee; still one line, exit 2
        print(f"vsps {args.command}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
