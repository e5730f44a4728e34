"""The ``vsps`` command.

Errors the user can cause print one line on stderr and exit with status 2;
nothing the user gave is overwritten without ``--force``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from . import __version__
from .cases import ieee24, ieee24_grid
from .controllers import CONTROLLERS, AMPCSettings, VICSettings, analysis_controllers
from .errors import VSPSError
from .linear import grid_points, sweep
from .params import load_unit, stock_units, write_atomic
from .plotting import (
    plot_bode_family,
    plot_correction_factor,
    plot_feasible_region,
    plot_margin_map,
    plot_pole_migration,
    save_figure,
)
from .simulation import simulate
from .simulation.metrics import controller_summary, frequency_metrics, limit_utilization
from .symbolic import (
    ASSUMPTION_TEXT,
    Assumptions,
    EquivalentConstraints,
    OperatingPoint,
    correction_factor,
    derive,
    parse_operating_point,
)

__all__ = ["main"]

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="vsps", description="vsps-toolbox: variable-speed pumped storage in "
                "primary frequency control")
    p.add_argument("--version", action="version", version=f"vsps-toolbox {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    d = sub.add_parser("derive", help="equivalent constraints of a unit at an operating point",
                       description="Derive the linearized equivalent constraints (paper eqs. "
                       "(6), (9), (11), (14)) of a unit at an operating point. All numbers are "
                       "per unit on the machine base.")
    d.add_argument("unit", metavar="UNIT", help="unit parameter file (TOML) or stock name ("
                   + ", ".join(stock_units()) + ")")
    d.add_argument("--at", default="", metavar="P_e=..,omega_r=..,omega_pcc=..",
                   help="operating point, pu (also U_s=, and Q= with zero_reactive_power off); "
                   "default: rated power at the lowest speed, omega_pcc = 1")
    fmt = d.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print the rows as JSON")
    fmt.add_argument("--latex", action="store_true",
                     help="print the LaTeX of the derivation and of the rows")
    d.add_argument("--r-ur", default="range", metavar="range|pointwise|VALUE",
                   help="correction factor of eq. (10): over the rated range (default), "
                   "pointwise at the operating point, or a number")
    d.add_argument("--assume", action="append", default=[], metavar="NAME=on|off",
                   help="switch an assumption (repeatable): " + ", ".join(ASSUMPTION_TEXT))
    d.add_argument("--plot-r-ur", metavar="PNG", help="write the paper's Fig. 4 analogue")
    d.add_argument("--plot-region", metavar="PNG",
                   help="write the feasible region, exact versus linearized limits")
    d.add_argument("--force", action="store_true", help="overwrite existing figure files")

    sim = sub.add_parser("simulate", help="simulate a test system in closed loop",
                         description="Simulate the modified IEEE 24-bus system with two 250 MW "
                         "pumped-storage units at bus 13 after +100 MW at each of buses 5, 8, 14.")
    sim.add_argument("case", choices=["ieee24"], help="test system")
    sim.add_argument("--units", choices=["fsps", "vsps"], default="vsps",
                     help="fixed-speed units (with their governors) or variable-speed units")
    sim.add_argument("--controller", choices=list(CONTROLLERS), default="governor",
                     help="controller of the VSPS units: " + "; ".join(
                         f"{k}: {v}" for k, v in CONTROLLERS.items()))
    sim.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                     help="a setting of the controller (repeatable), e.g. --set N=30 --set "
                     "prediction=ltv (AMPCSettings), --set k_vi=6 (VICSettings)")
    sim.add_argument("--plant", choices=["reduced", "detailed"], default="reduced",
                     help="VSPS unit model: reduced power loop, or the detailed dq DFIM with "
                     "rotor-side vector control (the verification plant)")
    sim.add_argument("--unit", default="paper-250MW", metavar="UNIT",
                     help="unit parameter file or stock name (default paper-250MW)")
    sim.add_argument("--duration", type=float, default=20.0, help="simulated time, s")
    sim.add_argument("--dispatch", type=float, default=200.0,
                     help="each unit's output before the step, MW")
    sim.add_argument("--out", metavar="DIR", help="write results (.npz + .json) and plots here")
    sim.add_argument("--json", metavar="FILE", help="write the metrics as JSON")
    sim.add_argument("--force", action="store_true", help="overwrite existing output files")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")

    an = sub.add_parser("analyze", help="linear analysis over a grid of operating points",
                        description="Linearize the plant (two units on the shared penstock of "
                        "the modified IEEE 24-bus system) over a grid of operating points and "
                        "report modes and loop margins: tables (CSV, markdown), figures (PNG).")
    an.add_argument("unit", metavar="UNIT", help="unit parameter file or stock name")
    an.add_argument("--power", default="0.7:1.0:4", metavar="START:STOP:N",
                    help="each unit's power, pu of rated active power (default 0.7:1.0:4)")
    an.add_argument("--speed", default=None, metavar="START:STOP:N",
                    help="rotor speeds to hold, pu (VSPS; default: the optimizer's speed)")
    an.add_argument("--units", choices=["fsps", "vsps"], default="vsps")
    an.add_argument("--controller", choices=list(CONTROLLERS), default=None,
                    help="controller of the VSPS units (default governor, or vic with --vic); "
                    "the AMPC's loops are analysed in discrete time")
    an.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a setting of the controller (repeatable)")
    an.add_argument("--head", type=float, default=1.0, help="static head, pu")
    an.add_argument("--units-online", type=int, default=2, help="units on the penstock, 1-8")
    an.add_argument("--vic", metavar="K_VI[,K_D]", help="add a VIC loop on unit 1 (VSPS)")
    an.add_argument("--workers", type=int, default=1, help="processes (default 1: serial)")
    an.add_argument("--out", metavar="DIR", help="write the report here")
    an.add_argument("--json", metavar="FILE", help="write every point's modes and margins")
    an.add_argument("--force", action="store_true", help="overwrite existing output files")
    an.add_argument("--quiet", action="store_true", help="no progress bar")

    sub.add_parser("units", help="list the stock unit parameter sets")
    return p


def _assumptions(items: list[str]) -> Assumptions:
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
    unit = load_unit(args.unit)
    assumptions = _assumptions(args.assume)
    given = parse_operating_point(args.at)
    defaults = {"P_e": round(unit.rated_power_pu, 6), "omega_r": unit.dfim.speed_min,
                "omega_pcc": 1.0, "U_s": 1.0, "Q": 0.0}
    op = OperatingPoint(**{**defaults, **given})
    ec = EquivalentConstraints(unit, assumptions, r_ur=_r_ur(args.r_ur))
    cs = ec.at(op)
    if args.plot_r_ur:
        cf = ec.correction or correction_factor(unit, assumptions)
        save_figure(plot_correction_factor(cf), args.plot_r_ur, overwrite=args.force)
    if args.plot_region:
        save_figure(plot_feasible_region(ec, op), args.plot_region, overwrite=args.force)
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
    if not (math.isfinite(args.duration) and 0.5 <= args.duration <= 3600):
        raise VSPSError(f"--duration {args.duration:g}: valid range [0.5, 3600] s")
    unit = load_unit(args.unit)
    if args.plant == "detailed" and args.units != "vsps":
        raise VSPSError("--plant detailed is the doubly-fed machine: it needs --units vsps")
    if args.units == "fsps" and (args.controller != "governor" or args.set):
        raise VSPSError("--controller and --set apply to variable-speed units: use --units vsps")
    settings = _settings(args.controller, args.set)
    targets = []
    stem = None
    if args.out:
        tag = args.units if args.units == "fsps" else f"{args.units}-{args.controller}"
        stem = Path(args.out) / f"{args.case}-{tag}-{args.plant}"
        targets += [stem.with_name(stem.name + e) for e in (".npz", ".json", ".png")]
        if Path(args.out).exists() and not Path(args.out).is_dir():
            raise VSPSError(f"--out {args.out}: not a directory")
    if args.json:
        targets.append(Path(args.json))
    _check_targets(targets, args.force)
    try:
        case = ieee24(args.units, args.controller, unit=unit, dispatch_mw=args.dispatch,
                      plant=args.plant, settings=settings)
    except VSPSError as exc:
        if "dispatch" in str(exc) or "steady state" in str(exc):
            raise VSPSError(f"--dispatch {args.dispatch:g}: {exc}") from None
        raise
    if settings is not None:
        print(f"{type(settings).__name__}: " + ", ".join(
            f"{k} = {v}" for k, v in settings.to_dict().items()))
    res = simulate(case.plant, case.controllers, case.scenario, args.duration,
                   progress=False if args.quiet else None)
    fm = frequency_metrics(res)
    summary = controller_summary(res)
    report = {"case": args.case, "units": args.units, "plant": args.plant,
              "controller": args.controller if args.units == "vsps" else "governor",
              "controllers": res.meta["controllers"],
              "duration_s": args.duration,
              "metrics": fm, "limits": limit_utilization(res, case.plant.units, args.units),
              "diagnostics": summary,
              "wall_time_s": res.meta["wall_time_s"],
              "realtime_factor": res.meta["realtime_factor"],
              "scenario": case.scenario.name, "unit": unit.name,
              "dispatch_mw": args.dispatch}
    if settings is not None:
        report["settings"] = settings.to_dict()
    if stem is not None:
        res.save(stem, overwrite=True)  # the targets were checked before the run
        save_figure(res.plot(), stem.with_name(stem.name + ".png"), overwrite=True)
    if args.json:
        write_atomic(args.json, json.dumps(report, indent=2).encode(), overwrite=True)
    print(f"{case.name}: {case.scenario.name}, {args.duration:g} s simulated in "
          f"{res.meta['wall_time_s']:.2f} s (real-time factor {res.meta['realtime_factor']:.1f})")
    print(f"max frequency deviation {fm['max_deviation_hz']:.4f} Hz "
          f"({fm['max_deviation_pu']:.5f} pu) at t = {fm['time_s']:.2f} s; RoCoF "
          f"{fm['rocof_hz_s']:.3f} Hz/s ({fm['rocof_window_s']:g} s window); quasi-steady "
          f"{fm['quasi_steady_deviation_hz']:+.4f} Hz")
    for name, lim in report["limits"].items():
        print(f"{name}: " + ", ".join(f"{k} {v:.3f}" for k, v in lim.items() if v is not None))
    for name, d in summary.items():
        if "solve_time_median_ms" in d:
            top = ", ".join(f"{a['constraint']} ({100 * a['share']:.0f} %)"
                            for a in d["most_active"][:3]) or "none"
            print(f"{name}: {d['steps']} steps, solve time median "
                  f"{d['solve_time_median_ms']:.2f} ms, p99 {d['solve_time_p99_ms']:.2f} ms; "
                  f"fallbacks {d['fallbacks']}; most often active: {top}")
    return 0


_SETTINGS = {"vic": VICSettings, "ampc": AMPCSettings}


def _settings(controller: str, items: list[str]):
    """Controller settings from ``--set KEY=VALUE`` items (typed by the settings class)."""
    cls = _SETTINGS.get(controller)
    if cls is None:
        if items:
            raise VSPSError(f"--set: the {controller} controller takes no settings")
        return None
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values: dict = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or key not in fields:
            raise VSPSError(f"--set {item!r}: expected KEY=VALUE with KEY one of "
                            + ", ".join(fields))
        default = getattr(cls(), key)
        try:
            if isinstance(default, bool):
                values[key] = text.strip().lower() in ("1", "true", "on", "yes")
            elif isinstance(default, int):
                values[key] = int(text)
            elif isinstance(default, float):
                values[key] = float(text)
            elif isinstance(default, tuple):
                values[key] = tuple(v.strip() for v in text.split(",") if v.strip())
            elif isinstance(default, str):
                values[key] = text.strip()
            else:
                raise VSPSError(f"--set {key}: set it from Python ({type(default).__name__})")
        except ValueError:
            raise VSPSError(f"--set {item!r}: {text!r} is not a valid "
                            f"{type(default).__name__}") from None
    return cls.from_mapping(values)


def _check_targets(paths: list[Path], force: bool) -> None:
    """Refuse, before any work, to replace existing files without ``--force``."""
    for p in paths:
        if p.exists() and not force:
            raise VSPSError(f"{p}: exists; pass --force to replace it")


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
    return [float(v) for v in np.linspace(a, b, n)]


def _analyze(args: argparse.Namespace) -> int:
    unit = load_unit(args.unit)
    power = _range(args.power, "--power")
    speeds = [None] if args.speed is None else _range(args.speed, "--speed")
    if args.units == "fsps" and args.speed is not None:
        raise VSPSError("--speed holds a VSPS rotor speed; fixed-speed units run at 1 pu")
    if not 1 <= args.units_online <= 8:
        raise VSPSError(f"--units-online {args.units_online}: valid range [1, 8]")
    if not args.workers >= 1:
        raise VSPSError(f"--workers {args.workers}: must be >= 1")
    if not (math.isfinite(args.head) and 0.3 < args.head <= 1.5):
        raise VSPSError(f"--head {args.head:g}: valid range (0.3, 1.5] pu")
    gains = {}
    if args.vic:
        vals = args.vic.split(",")
        try:
            if len(vals) > 2:
                raise ValueError
            gains["k_vi"] = float(vals[0])
            gains["k_d"] = float(vals[1]) if len(vals) > 1 else 0.0
        except ValueError:
            raise VSPSError(f"--vic {args.vic!r}: expected K_VI or K_VI,K_D") from None
        if not all(math.isfinite(v) and v >= 0 for v in gains.values()):
            raise VSPSError(f"--vic {args.vic!r}: gains must be finite and >= 0")
        if args.units != "vsps":
            raise VSPSError("--vic acts on the power command of a VSPS unit: use --units vsps")
    controller = args.controller or ("vic" if args.vic else "governor")
    if args.vic and controller != "vic":
        raise VSPSError(f"--vic sets VIC gains: it needs --controller vic, not {controller}")
    if args.units == "fsps" and (controller != "governor" or args.set):
        raise VSPSError("--controller and --set apply to variable-speed units: use --units vsps")
    extra = _settings(controller, args.set)
    if extra is not None:
        changed = {k: v for k, v in extra.to_dict().items()
                   if v != getattr(type(extra)(), k)}
        gains.update(changed)
    targets = []
    if args.out:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise VSPSError(f"--out {args.out}: not a directory")
        targets += [out / n for n in ("points.csv", "points.md", "poles.png", "bode.png")]
        targets += list(out.glob("margins_*.png")) if out.is_dir() else []
    if args.json:
        targets.append(Path(args.json))
    _check_targets(targets, args.force)
    points = grid_points(power, speeds, head=args.head, units_online=args.units_online,
                         kind=args.units, gains=gains, controller=controller)
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as ex:
            res = sweep(unit, points, ieee24_grid(), analysis_controllers, executor=ex,
                        progress=False if args.quiet else None)
    else:
        res = sweep(unit, points, ieee24_grid(), analysis_controllers,
                    progress=False if args.quiet else None)
    table = res.table
    if not table["ok"].any():
        raise VSPSError("no operating point of the grid has a steady state: "
                        + str(table["error"].iloc[0]))
    if args.out:  # the targets were checked before the sweep
        write_atomic(out / "points.csv", table.to_csv(index=False).encode(), overwrite=True)
        write_atomic(out / "points.md", table.to_markdown(index=False).encode()
                     if _has_tabulate() else table.to_string(index=False).encode(),
                     overwrite=True)
        save_figure(plot_pole_migration(res), out / "poles.png", overwrite=True)
        save_figure(plot_bode_family(res), out / "bode.png", overwrite=True)
        if args.speed is not None:
            loops = next(r["margins"] for r in res.results if r["ok"])
            for loop in loops:
                for metric in ("pm_deg", "gm_db", "disk"):
                    stem = loop.replace("[", "").replace("]", "")
                    save_figure(plot_margin_map(res, loop, metric),
                                out / f"margins_{stem}_{metric}.png", overwrite=True)
    if args.json:
        write_atomic(args.json, res.to_json().encode(), overwrite=True)
    ok = int(table["ok"].sum())
    print(f"{unit.name}: {len(points)} operating points ({ok} with a steady state), "
          f"{args.units}, controller {controller}, head {args.head:g} pu, "
          f"{args.units_online} units online; margins by the channel where each loop is opened"
          + (" (discrete time)" if controller == "ampc" else ""))
    cols = [c for c in table.columns if c in ("power", "omega_r", "closed_loop_stable",
                                              "min_damping", "min_damping_hz", "max_real")
            or c.endswith((".pm_deg", ".gm_db", ".disk"))]
    print(table[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401, PLC0415
    except ImportError:
        return False
    return True


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vsps`` command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "derive":
            return _derive(args)
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "analyze":
            return _analyze(args)
        if args.command == "units":
            for name in stock_units():
                u = load_unit(name)
                print(f"{name}: {u.unit.rated_power_mw:g} MW, {u.unit.rated_apparent_power_mva:g}"
                      f" MVA, {u.unit.frequency_hz:g} Hz, speed {u.dfim.speed_min:g}-"
                      f"{u.dfim.speed_max:g} pu")
            return 0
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
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
