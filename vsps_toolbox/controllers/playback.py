"""Open-loop playback of an input schedule (a precomputed trajectory, e.g. the bound's).

The schedule's value ``k`` is written at ``t = k * sample_time`` and held (zero-order hold)
until the next; after its end the last value stays.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import control
import numpy as np

from ..errors import ParameterError
from .base import Controller

__all__ = ["Playback"]


class Playback(Controller):
    """Write a schedule of plant inputs, reading nothing.

    Parameters
    ----------
    schedule : mapping of str to sequence of float
        Per plant input, its values on consecutive sample intervals (all of one length).
    sample_time : float
        Seconds per value.
    name : str
    """

    def __init__(self, schedule: Mapping[str, Sequence[float]], sample_time: float,
                 name: str = "playback") -> None:
        super().__init__(sample_time)
        if not schedule:
            raise ParameterError("schedule: at least one input is needed")
        arrays = {k: np.asarray(v, float) for k, v in schedule.items()}
        lengths = {a.shape for a in arrays.values()}
        if len(lengths) != 1 or len(next(iter(lengths))) != 1 or next(iter(lengths))[0] == 0:
            raise ParameterError("schedule: every input needs a 1-D sequence of one common, "
                                 "non-zero length")
        bad = [k for k, a in arrays.items() if not np.all(np.isfinite(a))]
        if bad:
            raise ParameterError(f"schedule[{bad[0]!r}] holds a non-finite value")
        self.schedule = arrays
        self.name = name
        self.outputs = tuple(arrays)
        self.measurements = ()
        self._k = 0

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        self._k = 0
        self.diagnostics = {}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        n = len(next(iter(self.schedule.values())))
        k = min(int(np.floor(t / self.sample_time + 1e-6)), n - 1)
        return {name: float(a[k]) for name, a in self.schedule.items()}

    def linear_equivalent(self, plant=None, x=None, u=None) -> control.StateSpace:
        """An open-loop schedule does not respond to the plant: a zero static gain
        (``dt = sample_time``). python-control has no system without inputs, so the gain is
        from ``omega_pcc``, the signal a frequency controller would read."""
        n = len(self.outputs)
        return control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((n, 0)),
                          np.zeros((n, 1)), self.sample_time, inputs=["omega_pcc"],
                          outputs=list(self.outputs), name=self.name)
