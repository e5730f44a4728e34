"""``vsps units`` and ``vsps controllers``: the stock unit sets and the registered controllers."""

from __future__ import annotations

import argparse

from ..params import OutputSet, load_unit, stock_unit_path, stock_units
from .common import (
    FORCE_HINT,
    _Help,
)


def add_controllers(sub) -> None:
    sub.add_parser("controllers", formatter_class=_Help,
                   help="the registered controllers (the toolbox's and installed packages')",
                   description="List every registered controller: its name (for --controller "
                   "and --controllers), the units it controls, whether it is one per unit or "
                   "one per plant, continuous or discrete, its settings class and tuning "
                   "coordinates, and what it does. Packages add controllers through the "
                   "entry-point group vsps_toolbox.controllers.")


def add_units(sub) -> None:
    un = sub.add_parser("units", formatter_class=_Help, help="the stock unit parameter sets",
                        description="List the stock unit parameter sets, show where one is, or "
                        "copy one to a file to edit as your own unit.")
    un.add_argument("--path", metavar="NAME", help="print the file of stock set NAME")
    un.add_argument("--export", nargs=2, metavar=("NAME", "FILE"),
                    help="copy stock set NAME to FILE (a template for your unit)")
    un.add_argument("--force", action="store_true", help="replace FILE if it exists")



def _controllers(args: argparse.Namespace) -> int:
    from ..controllers import registry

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
