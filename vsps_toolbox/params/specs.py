"""Parameter specifications: name, unit, bounds and meaning, declared once.

A parameter table is a frozen dataclass whose fields carry a :class:`Spec`
in their metadata (use :func:`param`). :func:`table_from_mapping` validates a
mapping (a TOML table) against it: unknown keys, missing keys, wrong types and
out-of-range values each raise :class:`~vsps_toolbox.errors.ParameterError`
naming the table, the key, the value and the valid range.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from ..errors import ParameterError

__all__ = ["Spec", "param", "specs_of", "table_from_mapping", "table_to_mapping"]

T = TypeVar("T")


@dataclass(frozen=True)
class Spec:
    """Declaration of one parameter.

    Parameters
    ----------
    unit : str
        Physical unit, ``"pu"`` for per unit on the stated base, ``""`` for none.
    meaning : str
        One-line description.
    low, high : float
        Bounds of the valid range.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    kind : type
        ``float``, ``int`` or ``str``.
    empty_ok : bool
        Whether an empty string is valid (``kind = str``).
    choices : tuple of str
        The valid values of a string option (empty: any string).
    """

    unit: str
    meaning: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = True
    high_open: bool = True
    kind: type = float
    empty_ok: bool = False
    choices: tuple[str, ...] = ()

    def range_text(self) -> str:
        """The valid range in interval notation, with the unit."""
        if self.kind is str:
            if self.choices:
                return "one of " + ", ".join(repr(c) for c in self.choices)
            return "a string" if self.empty_ok else "a non-empty string"
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"{lo}{_fmt(self.low)}, {_fmt(self.high)}{hi}{unit}"

    def check(self, table: str, key: str, value: Any) -> Any:
        """Return ``value`` converted to the declared kind, or raise."""
        where = f"[{table}] {key}"
        if self.kind is str:
            if not isinstance(value, str) or not (value.strip() or self.empty_ok) or (
                    self.choices and value not in self.choices):
                raise ParameterError(f"{where} = {value!r}: expected {self.range_text()}")
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(
                f"{where} = {value!r}: expected a number in {self.range_text()}"
            )
        if self.kind is int and (not float(value).is_integer()):
            raise ParameterError(f"{where} = {value!r}: expected an integer in {self.range_text()}")
        x = float(value)
        if not math.isfinite(x):
            raise ParameterError(f"{where} = {value!r}: expected a finite value in {self.range_text()}")
        below = x <= self.low if self.low_open else x < self.low
        above = x >= self.high if self.high_open else x > self.high
        if below or above:
            raise ParameterError(f"{where} = {value!r} is outside the valid range {self.range_text()}")
        return int(x) if self.kind is int else x


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:g}"


def param(spec: Spec, default: Any = dataclasses.MISSING) -> Any:
    """A dataclass field carrying ``spec`` in its metadata."""
    return dataclasses.field(default=default, metadata={"spec": spec})


def specs_of(cls: type) -> dict[str, Spec]:
    """The :class:`Spec` of every field of a parameter table class, in order."""
    return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls)}


def table_from_mapping(cls: type[T], table: str, data: Mapping[str, Any]) -> T:
    """Build the parameter table ``cls`` from ``data``, validating every key.

    Raises
    ------
    ParameterError
        On an unknown key, a missing key, or a value of the wrong type or out of range.
    """
    if not isinstance(data, Mapping):
        raise ParameterError(f"[{table}] must be a table of key = value pairs, got {data!r}")
    specs = specs_of(cls)
    unknown = sorted(set(data) - set(specs))
    if unknown:
        raise ParameterError(
            f"[{table}] has unknown key {unknown[0]!r}; valid keys are: {', '.join(specs)}"
        )
    missing = [k for k, f in zip(specs, dataclasses.fields(cls), strict=True)
               if k not in data and f.default is dataclasses.MISSING]
    if missing:
        spec = specs[missing[0]]
        raise ParameterError(
            f"[{table}] is missing key {missing[0]!r} ({spec.meaning}, {spec.range_text()})"
        )
    values = {k: spec.check(table, k, data[k]) for k, spec in specs.items() if k in data}
    return cls(**values)


def table_to_mapping(obj: Any) -> dict[str, Any]:
    """The fields of a parameter table as a plain ``dict`` (for TOML output)."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
