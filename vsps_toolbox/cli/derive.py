"""``vsps derive``: the equivalent constraints of a unit at an operating point."""

from __future__ import annotations

import argparse

from ..errors import VSPSError
from ..params import OutputSet, load_unit, stock_units
from .common import (
    FORCE_HINT,
    _Help,
)


def add_derive(sub) -> None:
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



def _assumptions(items: list[str]):
    from ..symbolic import Assumptions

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
    from ..plotting import plot_correction_factor, plot_feasible_region, save_figure
    from ..symbolic import (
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
