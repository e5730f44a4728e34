"""Scenario events as data."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import ParameterError
from ..models.signals import signal
from ..params.bases import SYSTEM_BASE_MVA

__all__ = ["LoadStep", "InputStep", "UnitTrip", "RenewableRamp", "Scenario"]


@dataclass(frozen=True)
class LoadStep:
    """A step of load at a bus at time ``t`` (s), ``mw`` MW (positive: more load)."""

    t: float
    mw: float
    bus: int | None = None

    def apply(self, inputs: dict[str, float]) -> None:
        inputs["P_load"] = inputs.get("P_load", 0.0) + self.mw / SYSTEM_BASE_MVA

    def targets(self) -> list[str]:
        """The plant inputs this event sets."""
        return ["P_load"]


@dataclass(frozen=True)
class InputStep:
    """Set a named plant input to ``value`` at time ``t`` (for open-loop tests)."""

    t: float
    name: str
    value: float

    def apply(self, inputs: dict[str, float]) -> None:
        inputs[self.name] = self.value

    def targets(self) -> list[str]:
        """The plant inputs this event sets."""
        return [self.name]


@dataclass(frozen=True)
class UnitTrip:
    """Unit ``unit`` (1-based) trips at ``t``: its breaker opens, its electrical power is lost
    to the grid and to its own shaft (input ``online[unit]`` goes to 0)."""

    t: float
    unit: int

    def apply(self, inputs: dict[str, float]) -> None:
        key = signal("online", self.unit)
        if key not in inputs:
            raise ParameterError(f"UnitTrip: no unit {self.unit} in the plant")
        inputs[key] = 0.0

    def targets(self) -> list[str]:
        """The plant inputs this event sets."""
        return [signal("online", self.unit)]


@dataclass(frozen=True)
class RenewableRamp:
    """Renewable output changes by ``mw`` MW linearly from ``t`` to ``t_end`` (a drop is
    negative), applied as a staircase of ``steps`` load changes (the simulator holds inputs
    between breakpoints)."""

    t: float
    t_end: float
    mw: float
    steps: int = 50

    def __post_init__(self) -> None:
        if not self.t_end > self.t:
            raise ParameterError(f"RenewableRamp: t_end = {self.t_end:g} must exceed t = "
                                 f"{self.t:g} s")
        if self.steps < 1:
            raise ParameterError(f"RenewableRamp: steps = {self.steps} must be >= 1")

    def expand(self) -> list[LoadStep]:
        """The staircase as load steps (less renewable output is more net load)."""
        dt = (self.t_end - self.t) / self.steps
        return [LoadStep(self.t + (k + 1) * dt, -self.mw / self.steps)
                for k in range(self.steps)]


@dataclass(frozen=True)
class Scenario:
    """A named list of events, applied in time order."""

    name: str
    events: tuple = field(default_factory=tuple)

    def __post_init__(self) -> None:
        flat = []
        for e in self.events:
            if e.t < 0:
                raise ParameterError(f"event {e!r}: t = {e.t:g} s must be >= 0")
            flat += e.expand() if isinstance(e, RenewableRamp) else [e]
        object.__setattr__(self, "events", tuple(flat))

    @property
    def times(self) -> list[float]:
        """Event times, sorted."""
        return sorted({e.t for e in self.events})
