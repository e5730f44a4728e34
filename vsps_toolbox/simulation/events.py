"""Scenario events as data."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import ParameterError
from ..params.bases import SYSTEM_BASE_MVA

__all__ = ["LoadStep", "InputStep", "Scenario"]


@dataclass(frozen=True)
class LoadStep:
    """A step of load at a bus at time ``t`` (s), ``mw`` MW (positive: more load)."""

    t: float
    mw: float
    bus: int | None = None

    def apply(self, inputs: dict[str, float]) -> None:
        inputs["P_load"] = inputs.get("P_load", 0.0) + self.mw / SYSTEM_BASE_MVA


@dataclass(frozen=True)
class InputStep:
    """Set a named plant input to ``value`` at time ``t`` (for open-loop tests)."""

    t: float
    name: str
    value: float

    def apply(self, inputs: dict[str, float]) -> None:
        inputs[self.name] = self.value


@dataclass(frozen=True)
class Scenario:
    """A named list of events, applied in time order."""

    name: str
    events: tuple = field(default_factory=tuple)

    def __post_init__(self) -> None:
        for e in self.events:
            if e.t < 0:
                raise ParameterError(f"event {e!r}: t = {e.t:g} s must be >= 0")

    @property
    def times(self) -> list[float]:
        """Event times, sorted."""
        return sorted({e.t for e in self.events})
