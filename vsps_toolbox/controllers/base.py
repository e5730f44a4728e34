"""The controller contract: what the simulator, the linear analysis and the case study rely on.

A controller reads the plant signals it declares (``measurements``) at its own sample instants
and writes the plant inputs it declares (``outputs``), held (zero-order hold) until its next
sample, optionally after a computation delay. It offers a linear equivalent at an operating
point with its timebase, for :mod:`vsps_toolbox.linear`, and a per-step record of what it did
(``diagnostics``), which :func:`vsps_toolbox.simulation.simulate` collects.

Contract
--------
``name`` : str
    Unique within a run (``"speed_governor[1]"``, ``"ampc"``); keys the diagnostics.
``outputs`` : tuple of str
    Plant inputs it writes (no two controllers of a run write the same input).
``measurements`` : tuple of str
    Plant outputs it reads; :meth:`step` receives exactly these, with measurement noise drawn
    once per sample instant and signal (two controllers reading one sensor at one instant see
    one value).
``sample_time``, ``delay`` : float
    Seconds between samples; computation delay in ``[0, sample_time]``.
:meth:`reset` ``(y0, u0)``
    Initialize at the plant's steady state: ``y0`` holds the measurements, ``u0`` the values
    of the controller's outputs that hold the steady state.
:meth:`step` ``(t, y) -> dict``
    The outputs at sample time ``t`` from the measurements ``y``.
:meth:`linear_equivalent` ``(plant, x=None, u=None) -> control.StateSpace``
    The controller linearized at a plant operating point (default the plant's steady state),
    in deviations, inputs named as ``measurements`` and outputs as ``outputs``, with its
    timebase: ``dt = 0`` for a continuous law, ``dt = sample_time`` for a discrete one.
``diagnostics`` : dict
    The record of the last :meth:`step` (flat: numbers, strings, booleans), empty if the
    controller has nothing to report.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping

import control
import numpy as np

from ..errors import ParameterError

__all__ = ["Controller", "SampledLTI"]


class Controller(ABC):
    """Base class of sampled controllers (see the module docstring for the contract).

    Parameters
    ----------
    sample_time : float
        Seconds between samples (> 0).
    delay : float
        Computation delay, seconds, in [0, sample_time]: the output computed at ``t_k``
        reaches the plant at ``t_k + delay``.
    """

    #: Unique name within a run (instances set it).
    name: str = "controller"
    #: Plant inputs this controller writes.
    outputs: tuple[str, ...] = ()
    #: Plant signals it reads.
    measurements: tuple[str, ...] = ()

    def __init__(self, sample_time: float, delay: float = 0.0) -> None:
        if not (isinstance(sample_time, int | float) and np.isfinite(sample_time)
                and sample_time > 0):
            raise ParameterError(f"sample_time = {sample_time!r} must be a finite number > 0 s")
        if not (isinstance(delay, int | float) and 0.0 <= delay <= sample_time):
            raise ParameterError(f"delay = {delay!r} outside [0, sample_time = {sample_time:g}] s")
        self.sample_time = float(sample_time)
        self.delay = float(delay)
        #: The record of the last step (see the module docstring).
        self.diagnostics: dict = {}

    @abstractmethod
    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        """Initialize at the plant's steady state (measurements ``y0``, own outputs ``u0``)."""

    @abstractmethod
    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        """Compute the plant inputs from the measurements at sample time ``t``."""

    @abstractmethod
    def linear_equivalent(self, plant, x: np.ndarray | None = None,
                          u: np.ndarray | None = None) -> control.StateSpace:
        """The controller linearized at a plant operating point, with its timebase."""

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(name={self.name!r}, sample_time={self.sample_time:g}, "
                f"delay={self.delay:g})")


class SampledLTI:
    """A continuous linear law run at a sample time: its Tustin (bilinear) discretization.

    The sampled controller and its linear equivalent are then one definition: ``step`` is the
    discrete-time system ``c2d(sys, sample_time, 'tustin')``, the usual discretization of a
    controller (trapezoidal integrators, derivatives of ramps exact; the step-invariant ZOH
    equivalent would read a filtered derivative at the peak of each sample's sawtooth, 18 %
    high for a 30 ms filter at 10 ms).

    Parameters
    ----------
    sys : control.StateSpace
        Continuous law in deviations (from :mod:`vsps_toolbox.linear.loops`).
    sample_time : float
        Seconds.
    """

    def __init__(self, sys: control.StateSpace, sample_time: float) -> None:
        self.sys = sys
        d = control.c2d(sys, sample_time, "tustin")
        self.A, self.B, self.C, self.D = (np.asarray(M, float) for M in (d.A, d.B, d.C, d.D))
        self.x = np.zeros(self.A.shape[0])

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Set the state (default zero)."""
        self.x = np.zeros(self.A.shape[0]) if x0 is None else np.asarray(x0, float).copy()

    def step(self, u: np.ndarray) -> np.ndarray:
        """Output for the input ``u`` at this sample, then advance the state one sample."""
        u = np.asarray(u, float)
        y = self.C @ self.x + self.D @ u
        self.x = self.A @ self.x + self.B @ u
        return y
