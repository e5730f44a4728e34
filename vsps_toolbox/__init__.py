"""vsps-toolbox: control design for variable-speed pumped-storage plants in primary frequency control.

The public API is re-exported here (loaded on first use, so that ``import vsps_toolbox`` and the
``vsps`` command start fast); see the documentation for a tour.
"""

import importlib

from .errors import (
    AssumptionError,
    InfeasibleUnitError,
    OperatingPointError,
    ParameterError,
    ParameterFileError,
    VSPSError,
)

__version__ = "0.1.0"

#: Public names and the modules they come from (imported on first access).
_EXPORTS = {
    **dict.fromkeys(("PerUnitBase", "UnitParameters", "load_unit", "save_unit", "stock_units",
                     "stock_unit_path"), ".params"),
    **dict.fromkeys(("Assumptions", "ConstraintRow", "ConstraintSet", "Derivation",
                     "EquivalentConstraints", "OperatingPoint", "correction_factor", "derive"),
                    ".symbolic"),
    **dict.fromkeys(("GenerationGroup", "GridParameters"), ".models"),
}

__all__ = ["AssumptionError", "InfeasibleUnitError", "OperatingPointError", "ParameterError",
           "ParameterFileError", "VSPSError", *_EXPORTS, "__version__"]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
