"""Parameter specifications, unit parameter sets, per-unit bases, TOML I/O."""

from .bases import SYSTEM_BASE_MVA, PerUnitBase
from .io import OutputSet, load_unit, save_unit, stock_unit_path, stock_units, write_atomic
from .specs import Spec, specs_of
from .unit import DFIMParameters, UnitInfo, UnitParameters

__all__ = [
    "SYSTEM_BASE_MVA",
    "PerUnitBase",
    "load_unit",
    "save_unit",
    "stock_units",
    "stock_unit_path",
    "write_atomic",
    "OutputSet",
    "Spec",
    "specs_of",
    "DFIMParameters",
    "UnitInfo",
    "UnitParameters",
]
