"""vsps-toolbox: control design for variable-speed pumped-storage plants in primary frequency control.

The public API is re-exported here; see the documentation for a tour.
"""

from .errors import (
    AssumptionError,
    InfeasibleUnitError,
    OperatingPointError,
    ParameterError,
    ParameterFileError,
    VSPSError,
)
from .params import PerUnitBase, UnitParameters, load_unit, save_unit, stock_units
from .symbolic import (
    Assumptions,
    ConstraintRow,
    ConstraintSet,
    Derivation,
    EquivalentConstraints,
    OperatingPoint,
    correction_factor,
    derive,
)

__version__ = "0.1.0"

__all__ = [
    "AssumptionError",
    "InfeasibleUnitError",
    "OperatingPointError",
    "ParameterError",
    "ParameterFileError",
    "VSPSError",
    "PerUnitBase",
    "UnitParameters",
    "load_unit",
    "save_unit",
    "stock_units",
    "Assumptions",
    "ConstraintRow",
    "ConstraintSet",
    "Derivation",
    "EquivalentConstraints",
    "OperatingPoint",
    "correction_factor",
    "derive",
    "__version__",
]
