"""Validated settings dataclasses of the controllers.

A settings class is a frozen dataclass whose fields carry a :class:`~vsps_toolbox.params.specs.Spec`
(unit, meaning, valid range) like the parameter tables; creation validates every field and
any relation between fields, and :meth:`Settings.from_mapping` refuses unknown keys with a
:class:`~vsps_toolbox.errors.ParameterError` (a TOML table or a CLI option becomes settings
through it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

from ..errors import ParameterError

__all__ = ["Settings"]

S = TypeVar("S", bound="Settings")


class Settings:
    """Base class: validation on creation, construction from a mapping, ``replace``."""

    def __post_init__(self) -> None:
        table = type(self).__name__
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            spec = f.metadata.get("spec")
            if spec is not None:
                object.__setattr__(self, f.name, spec.check(table, f.name, getattr(self, f.name)))
        self.validate()

    def validate(self) -> None:
        """Relations between fields (subclasses raise :class:`ParameterError`)."""

    @classmethod
    def from_mapping(cls: type[S], data: Mapping[str, Any]) -> S:
        """Settings from a mapping; unknown keys, bad types and values raise ``ParameterError``."""
        if not isinstance(data, Mapping):
            raise ParameterError(f"{cls.__name__}: expected a mapping of settings, got {data!r}")
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - names)
        if unknown:
            raise ParameterError(f"{cls.__name__}: unknown setting {unknown[0]!r}; valid: "
                                 + ", ".join(sorted(names)))
        return cls(**data)

    def replace(self: S, **changes: Any) -> S:
        """A copy with some fields changed, validated again."""
        names = {f.name for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ParameterError(f"{type(self).__name__}: unknown setting {unknown[0]!r}; valid: "
                                 + ", ".join(sorted(names)))
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data (for reports)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore
