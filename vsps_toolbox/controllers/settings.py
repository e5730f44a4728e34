"""Validated settings dataclasses of the controllers.

A settings class is a frozen dataclass whose fields carry a :class:`~vsps_toolbox.params.Spec`
(unit, meaning, valid range) like the parameter tables; creation validates every field and
any relation between fields, and :meth:`~vsps_toolbox.controllers.Settings.from_mapping`
refuses unknown keys with a :class:`~vsps_toolbox.ParameterError` (a TOML table or a CLI
option becomes settings through it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

from ..errors import ParameterError

__all__ = ["Settings"]

S = TypeVar("S", bound="Settings")


class Settings:
    """Base class of the controllers' settings: validation on creation, construction from a
    mapping, ``replace``.

    A subclass is a frozen dataclass whose fields are declared with
    :func:`vsps_toolbox.params.specs.param`; on creation every field is checked against its
    :class:`~vsps_toolbox.params.Spec` (and converted to its kind), then :meth:`validate`
    checks the relations between fields.

    Raises
    ------
    ParameterError
        On creation, if a field has a bad type or a value outside its valid range, or the
        fields break a relation checked by :meth:`validate`.

    See Also
    --------
    vsps_toolbox.controllers.VICSettings : The virtual inertia control's gains.
    vsps_toolbox.controllers.AMPCSettings : The adaptive MPC's settings.

    Examples
    --------
    >>> from vsps_toolbox.controllers import VICSettings
    >>> s = VICSettings.from_mapping({"k_vi": 4.0})
    >>> s
    VICSettings(k_vi=4.0, k_d=3.0, t_f=0.03, guard_band=0.02)
    >>> s.replace(k_d=2.0).to_dict()
    {'k_vi': 4.0, 'k_d': 2.0, 't_f': 0.03, 'guard_band': 0.02}
    >>> VICSettings.from_mapping({"kvi": 4.0})
    Traceback (most recent call last):
    ...
    vsps_toolbox.errors.ParameterError: VICSettings: unknown setting 'kvi'; valid: guard_band, k_d, k_vi, t_f
    """

    def __post_init__(self) -> None:
        table = type(self).__name__
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            spec = f.metadata.get("spec")
            if spec is not None:
                object.__setattr__(self, f.name, spec.check(table, f.name, getattr(self, f.name)))
        self.validate()

    def validate(self) -> None:
        """Check the relations between fields (none in the base class).

        Called on creation after every field passed its own check; subclasses override it.

        Raises
        ------
        ParameterError
            In subclasses, if the fields break a relation.
        """

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The settings' field names, in declaration order.

        Returns
        -------
        tuple of str
        """
        return tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]

    @classmethod
    def from_mapping(cls: type[S], data: Mapping[str, Any]) -> S:
        """Settings from a mapping (a TOML table, CLI options), validated.

        Parameters
        ----------
        data : mapping of str to object
            Field names and values; the fields not given keep their defaults.

        Returns
        -------
        Settings
            An instance of the class it is called on.

        Raises
        ------
        ParameterError
            If ``data`` is not a mapping, holds a key that is not a field, or a value is
            invalid.
        """
        if not isinstance(data, Mapping):
            raise ParameterError(f"{cls.__name__}: expected a mapping of settings, got {data!r}")
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - names)
        if unknown:
            raise ParameterError(f"{cls.__name__}: unknown setting {unknown[0]!r}; valid: "
                                 + ", ".join(sorted(names)))
        return cls(**data)

    @classmethod
    def from_text(cls: type[S], items: Mapping[str, str]) -> S:
        """Settings from text values (``--set KEY=VALUE`` on the command line), each typed and
        checked by its field's :class:`~vsps_toolbox.params.Spec`.

        A field with a Spec takes its kind (``int``, ``float``, ``str``); a ``bool`` field
        ``on``/``off`` (``true``/``false``, ``yes``/``no``, ``1``/``0``); a ``tuple`` field a
        comma-separated list. A ``dict`` field is set from Python only.

        Parameters
        ----------
        items : mapping of str to str
            Field names and their values as text.

        Returns
        -------
        Settings
            Validated; the fields not given keep their defaults.

        Raises
        ------
        ParameterError
            If a key is not a field, a value is not of the field's kind or outside its
            range, or the field cannot be set from text (its ``parameter`` is the key).

        Examples
        --------
        >>> from vsps_toolbox.controllers import AMPCSettings
        >>> s = AMPCSettings.from_text({"N": "30", "prediction": "lti", "no_reverse": "off"})
        >>> s.N, s.prediction, s.no_reverse
        (30, 'lti', False)
        >>> AMPCSettings.from_text({"N": "thirty"})
        Traceback (most recent call last):
        ...
        vsps_toolbox.errors.ParameterError: [AMPCSettings] N = 'thirty': expected an integer in [0, 2000]
        """
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        values: dict[str, Any] = {}
        for key, text in items.items():
            f = fields.get(key)
            if f is None:
                raise ParameterError(f"{cls.__name__}: unknown setting {key!r}; valid: "
                                     + ", ".join(fields), parameter=key, value=text)
            values[key] = _typed(cls.__name__, f, str(text).strip())
        return cls.from_mapping(values)

    def replace(self: S, **changes: Any) -> S:
        """A copy with some fields changed, validated again.

        Parameters
        ----------
        **changes : object
            New values of fields, by name.

        Returns
        -------
        Settings
            The copy (same class).

        Raises
        ------
        ParameterError
            If a key is not a field or a new value is invalid.
        """
        names = {f.name for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ParameterError(f"{type(self).__name__}: unknown setting {unknown[0]!r}; valid: "
                                 + ", ".join(sorted(names)))
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data (for reports).

        Returns
        -------
        dict of str to object
            Every field's value, by name, in declaration order.
        """
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore


_TRUE, _FALSE = ("on", "true", "yes", "1"), ("off", "false", "no", "0")


def _typed(table: str, f: dataclasses.Field, text: str) -> Any:
    """One setting's text as its field's kind (see :meth:`Settings.from_text`)."""
    spec = f.metadata.get("spec")
    where = f"[{table}] {f.name} = {text!r}"
    kind = spec.kind if spec is not None else None
    declared = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
    if kind is None and declared == "bool":
        if text.lower() in _TRUE + _FALSE:
            return text.lower() in _TRUE
        raise ParameterError(f"{where}: expected on or off", parameter=f.name, value=text)
    if kind is None and declared == "tuple":
        return tuple(v.strip() for v in text.split(",") if v.strip())
    if kind is str:
        return text
    if kind in (int, float):
        try:
            x = float(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise ParameterError(f"{where}: expected {what} in {spec.range_text()}",
                                 parameter=f.name, value=text) from None
        return x if kind is float else (int(x) if x.is_integer() else x)
    raise ParameterError(f"{where}: a {declared or 'structured'} setting is set from Python, "
                         "not as text", parameter=f.name, value=text)
