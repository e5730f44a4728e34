"""Parameter specifications: name, unit, bounds and meaning, declared once.

A parameter table is a frozen dataclass whose fields carry a :class:`Spec`
in their metadata (use :func:`param`). :func:`table_from_mapping` validates a
mapping (a TOML table) against it: unknown keys, missing keys, wrong types and
out-of-range values each raise :class:`~vsps_toolbox.ParameterError`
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
    low, high : float, optional
        Bounds of the valid range, in ``unit`` (default ``-inf`` and ``inf``).
    low_open, high_open : bool, optional
        Whether the bound itself is excluded (default ``True``: an open interval).
    kind : type, optional
        ``float`` (default), ``int`` or ``str``.
    empty_ok : bool, optional
        Whether an empty string is valid (``kind = str``); default ``False``.
    choices : tuple of str, optional
        The valid values of a string option (default empty: any string).

    Examples
    --------
    >>> from vsps_toolbox.params import Spec
    >>> spec = Spec("pu", "rotor voltage amplitude limit", 0.0, 2.0, high_open=False)
    >>> spec.range_text(), spec.check("dfim", "u_r_max", 1)
    ('(0, 2] pu', 1.0)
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
        """The valid range in interval notation, with the unit.

        Returns
        -------
        str
            ``"(0, 2] pu"`` for a number; for a string option its choices, or ``"a string"``
            / ``"a non-empty string"``.
        """
        if self.kind is str:
            if self.choices:
                return "one of " + ", ".join(repr(c) for c in self.choices)
            return "a string" if self.empty_ok else "a non-empty string"
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"{lo}{_fmt(self.low)}, {_fmt(self.high)}{hi}{unit}"

    def check(self, table: str, key: str, value: Any) -> Any:
        """Return ``value`` converted to the declared kind, or raise.

        Parameters
        ----------
        table : str
            Name of the table the value comes from, for the message (``"dfim"``).
        key : str
            Name of the parameter, for the message (``"u_r_max"``).
        value : Any
            The value read from the file.

        Returns
        -------
        float, int or str
            ``value`` as a ``float`` (``kind = float``), an ``int`` (``kind = int``) or the
            string itself (``kind = str``).

        Raises
        ------
        ParameterError
            If ``value`` is of the wrong type (a ``bool`` is not a number), not an integer
            for ``kind = int``, not finite, outside the valid range, or an empty string or
            not one of ``choices`` for a string option.
        """
        where = f"[{table}] {key}"
        if self.kind is str:
            if not isinstance(value, str) or not (value.strip() or self.empty_ok) or (
                    self.choices and value not in self.choices):
                raise ParameterError(f"{where} = {value!r}: expected {self.range_text()}",
                                     parameter=key, value=value)
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(f"{where} = {value!r}: expected a number in {self.range_text()}",
                                 parameter=key, value=value)
        if self.kind is int and (not float(value).is_integer()):
            raise ParameterError(f"{where} = {value!r}: expected an integer in "
                                 f"{self.range_text()}", parameter=key, value=value)
        x = float(value)
        if not math.isfinite(x):
            raise ParameterError(f"{where} = {value!r}: expected a finite value in "
                                 f"{self.range_text()}", parameter=key, value=value)
        below = x <= self.low if self.low_open else x < self.low
        above = x >= self.high if self.high_open else x > self.high
        if below or above:
            raise ParameterError(f"{where} = {value!r} is outside the valid range "
                                 f"{self.range_text()}", parameter=key, value=value)
        return int(x) if self.kind is int else x


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:g}"


def param(spec: Spec, default: Any = dataclasses.MISSING) -> Any:
    """A dataclass field carrying ``spec`` in its metadata.

    Parameters
    ----------
    spec : Spec
        The parameter's declaration, stored as ``metadata["spec"]``.
    default : Any, optional
        The field's default; none (a required key) if not given.

    Returns
    -------
    dataclasses.Field
        The field, to assign to a class attribute of a frozen dataclass.

    Examples
    --------
    >>> import dataclasses
    >>> from vsps_toolbox.params import Spec
    >>> from vsps_toolbox.params.specs import param
    >>> @dataclasses.dataclass(frozen=True)
    ... class Governor:
    ...     k_p: float = param(Spec("pu/pu", "proportional gain", 0.0, 10.0), 1.0)
    >>> Governor(), dataclasses.fields(Governor)[0].metadata["spec"].unit
    (Governor(k_p=1.0), 'pu/pu')
    """
    return dataclasses.field(default=default, metadata={"spec": spec})


def specs_of(cls: type) -> dict[str, Spec]:
    """The :class:`Spec` of every field of a parameter table class, in order.

    The one argument, ``cls`` (a type), is a parameter table class: a dataclass whose
    fields were declared with :func:`vsps_toolbox.params.specs.param` (or an instance of
    one).

    Returns
    -------
    dict of str to Spec
        Field name -> its declaration, in field order.

    Examples
    --------
    >>> from vsps_toolbox.params import DFIMParameters, specs_of
    >>> spec = specs_of(DFIMParameters)["u_r_max"]
    >>> spec.unit, spec.range_text()
    ('pu', '(0, 2] pu')
    """
    return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls)}


def table_from_mapping(cls: type[T], table: str, data: Mapping[str, Any]) -> T:
    """Build the parameter table ``cls`` from ``data``, validating every key.

    A key that is absent takes the field's default; a field without a default is required.
    The first argument, ``cls`` (a type), is the parameter table class to build (a dataclass
    of :func:`vsps_toolbox.params.specs.param` fields).

    Parameters
    ----------
    table : str
        Name of the table, for the messages (``"dfim"``).
    data : Mapping of str to Any
        The table as read from the file, key -> value.

    Returns
    -------
    cls
        The validated table, each value converted to its declared kind.

    Raises
    ------
    ParameterError
        If ``data`` is not a mapping, on an unknown key, a missing key, or a value of the
        wrong type or out of range (see :meth:`vsps_toolbox.params.Spec.check`), and on
        what the class's own checks refuse (e.g. ``g_min >= g_max`` of the servo).

    Examples
    --------
    >>> from vsps_toolbox.params.plant import ShaftParameters
    >>> from vsps_toolbox.params.specs import table_from_mapping
    >>> table_from_mapping(ShaftParameters, "shaft", {"h": 3.0})
    ShaftParameters(h=3.0, d_f=0.01)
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
    """The fields of a parameter table as a plain ``dict`` (for TOML output).

    Parameters
    ----------
    obj : Any
        A parameter table (an instance of a dataclass of :class:`vsps_toolbox.params.Spec`
        fields).

    Returns
    -------
    dict of str to Any
        Field name -> value, in field order (not validated again).

    Examples
    --------
    >>> from vsps_toolbox.params.plant import ShaftParameters
    >>> from vsps_toolbox.params.specs import table_to_mapping
    >>> table_to_mapping(ShaftParameters())
    {'h': 2.7, 'd_f': 0.01}
    """
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
