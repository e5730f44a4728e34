"""The toolbox's exceptions.

Every error a user can cause is a subclass of :class:`VSPSError` *and* of
:class:`ValueError`, so ``except ValueError`` keeps working, and its message
names the offending parameter, its value and the valid range.
"""

from __future__ import annotations

__all__ = [
    "VSPSError",
    "ParameterError",
    "ParameterFileError",
    "OperatingPointError",
    "AssumptionError",
    "InfeasibleUnitError",
]


class VSPSError(ValueError):
    """Base class of all errors raised on bad user input."""


class ParameterError(VSPSError):
    """A parameter is missing, unknown, of the wrong type or out of range."""


class ParameterFileError(VSPSError):
    """A parameter file cannot be read, parsed or written."""


class OperatingPointError(VSPSError):
    """An operating point is malformed or outside the unit's range."""


class AssumptionError(VSPSError):
    """A derivation was asked for under assumptions that do not support it."""


class InfeasibleUnitError(ParameterError):
    """The unit's limits make its rated operating range infeasible."""
