"""SymPy derivation of the DFIM relations and the equivalent constraints (paper section III)."""

from .constraints import (
    ROW_NAMES,
    VARIABLES,
    ConstraintRow,
    ConstraintSet,
    EquivalentConstraints,
    check_rated_range,
)
from .correction import CorrectionFactor, correction_factor, evaluate_grid
from .derivation import LIMITS, Derivation, derive
from .dfim import ASSUMPTION_TEXT, Assumptions, dq_model
from .numeric import NumericFunctions, numeric_functions
from .operating_point import OperatingPoint, parse_operating_point
from .symbols import latex

__all__ = [
    "ROW_NAMES",
    "VARIABLES",
    "ConstraintRow",
    "ConstraintSet",
    "EquivalentConstraints",
    "check_rated_range",
    "CorrectionFactor",
    "correction_factor",
    "evaluate_grid",
    "LIMITS",
    "Derivation",
    "derive",
    "ASSUMPTION_TEXT",
    "Assumptions",
    "dq_model",
    "NumericFunctions",
    "numeric_functions",
    "OperatingPoint",
    "parse_operating_point",
    "latex",
]
