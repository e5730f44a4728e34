"""The controller interface of the sampled-data simulator.

A controller reads named measurements at its own sample instants and writes named plant
inputs, held (zero-order hold) until its next sample, optionally after a computation delay.
VIC and AMPC (later issues) implement the same interface.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping

from ..errors import ParameterError

__all__ = ["Controller"]


class Controller(ABC):
    """Base class of sampled controllers.

    Parameters
    ----------
    sample_time : float
        Seconds between samples (> 0).
    delay : float
        Computation delay, seconds, in [0, sample_time]: the output computed at ``t_k``
        reaches the plant at ``t_k + delay``.
    """

    #: Plant inputs this controller writes.
    outputs: tuple[str, ...] = ()
    #: Plant signals it reads.
    measurements: tuple[str, ...] = ()

    def __init__(self, sample_time: float, delay: float = 0.0) -> None:
        if not sample_time > 0:
            raise ParameterError(f"sample_time = {sample_time!r} must be > 0 s")
        if not 0.0 <= delay <= sample_time:
            raise ParameterError(f"delay = {delay!r} outside [0, sample_time = {sample_time:g}] s")
        self.sample_time = float(sample_time)
        self.delay = float(delay)
        self.diagnostics: list[dict] = []

    @abstractmethod
    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        """Initialize at the plant's steady state (measurements ``y0``, inputs ``u0``)."""

    @abstractmethod
    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        """Compute the plant inputs from the measurements at sample time ``t``."""
