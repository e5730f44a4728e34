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
:meth:`continuous_law` ``() -> ContinuousLaw | None``
    Optional: the law as continuous-time dynamics from the state :meth:`reset` left, which
    :func:`vsps_toolbox.simulation.simulate` integrates with the plant when asked
    (``laws="continuous"``) instead of sampling it; ``None`` (the default) keeps it sampled.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import casadi as ca
import control
import numpy as np

from ..errors import ParameterError

__all__ = ["Controller", "ContinuousLaw", "NonlinearLaw", "SampledLTI", "steady_input"]


class Controller(ABC):
    """Base class of sampled controllers (see the module docstring for the contract).

    A subclass sets ``name``, ``outputs`` and ``measurements`` and implements :meth:`reset`,
    :meth:`step` and :meth:`linear_equivalent`; this base class validates and stores the
    timing.

    Parameters
    ----------
    sample_time : float
        Seconds between samples, s (finite, > 0).
    delay : float, optional
        Computation delay, s, in ``[0, sample_time]``: the output computed at ``t_k`` reaches
        the plant at ``t_k + delay``. Default 0.

    Attributes
    ----------
    sample_time, delay : float
        As given, s.
    diagnostics : dict
        The record of the last :meth:`step` (empty before the first).

    Raises
    ------
    ParameterError
        If ``sample_time`` is not a finite number > 0, or ``delay`` is not a number in
        ``[0, sample_time]``.

    Examples
    --------
    A controller that holds its gate command at the steady state:

    >>> import control
    >>> from vsps_toolbox.controllers import Controller
    >>> class Hold(Controller):
    ...     name, outputs, measurements = "hold", ("G_ref[1]",), ()
    ...     def reset(self, y0, u0):
    ...         self.g0 = u0["G_ref[1]"]
    ...     def step(self, t, y):
    ...         return {"G_ref[1]": self.g0}
    ...     def linear_equivalent(self, plant=None, x=None, u=None):
    ...         return control.ss([], [], [], [[0.0]], self.sample_time)
    >>> hold = Hold(sample_time=0.05)
    >>> hold.reset({}, {"G_ref[1]": 0.74})
    >>> hold.step(0.0, {})
    {'G_ref[1]': 0.74}
    >>> hold
    Hold(name='hold', sample_time=0.05, delay=0)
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
        """Initialize at the plant's steady state.

        Parameters
        ----------
        y0 : mapping of str to float
            The steady-state values of the controller's ``measurements``, pu.
        u0 : mapping of str to float
            The steady-state values of the controller's ``outputs`` (the plant inputs that
            hold the steady state), pu.
        """

    @abstractmethod
    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        """Compute the plant inputs from the measurements at sample time ``t``.

        Parameters
        ----------
        t : float
            The sample instant, s.
        y : mapping of str to float
            The values of the controller's ``measurements`` at ``t``, pu.

        Returns
        -------
        dict of str to float
            The values of the controller's ``outputs`` (plant inputs, pu), held until the
            next sample.
        """

    @abstractmethod
    def linear_equivalent(self, plant, x: np.ndarray | None = None,
                          u: np.ndarray | None = None) -> control.StateSpace:
        """The controller linearized at a plant operating point, with its timebase.

        Parameters
        ----------
        plant : Plant
            The plant (:class:`vsps_toolbox.models.Plant`) the controller acts on.
        x, u : ndarray, optional
            The plant's state and inputs at the operating point (default the plant's steady
            state ``plant.x0``, ``plant.u0``).

        Returns
        -------
        control.StateSpace
            The law in deviations: inputs named as ``measurements``, outputs as ``outputs``;
            ``dt = 0`` for a continuous law, ``dt = sample_time`` for a discrete one.
        """

    def continuous_law(self) -> ContinuousLaw | NonlinearLaw | None:
        """The law as continuous-time dynamics, from the state :meth:`reset` (and any steps
        since) left; ``None`` if it has no continuous form (the default).

        :func:`vsps_toolbox.simulation.simulate` with ``laws="continuous"`` integrates the
        returned law together with the plant instead of sampling the controller: a linear
        law sampled at 100 Hz by Tustin's rule and its continuous original give the same
        run to within the sampling's own effect (measured in ``benchmarks/simulate.py``),
        and the integrator no longer restarts at every sample.

        Returns
        -------
        ContinuousLaw or NonlinearLaw or None
            The law (linear around its operating point, or as CasADi expressions), or
            ``None``: the controller stays sampled.
        """
        return None

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(name={self.name!r}, sample_time={self.sample_time:g}, "
                f"delay={self.delay:g})")


def steady_input(plant, name: str) -> float:
    """The value of plant input ``name`` at the plant's steady state (``plant.u0``), pu.

    What a per-unit controller is set up at, e.g. the dispatched power command
    ``P_ref[i]`` (pu of the machine base).

    Parameters
    ----------
    plant : Plant
        A built plant (:class:`vsps_toolbox.models.Plant`).
    name : str
        A plant input (``"P_ref[1]"``).

    Returns
    -------
    float
        The input's steady value, in the input's own per-unit base.

    Raises
    ------
    ParameterError
        If the plant has no input ``name``.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.controllers.base import steady_input
    >>> plant = ieee24("vsps").plant
    >>> round(steady_input(plant, "P_ref[1]") * plant.units[0].unit.rated_apparent_power_mva, 6)
    200.0
    """
    try:
        k = plant.model.index("input", name)
    except (KeyError, ValueError):
        raise ParameterError(f"input = {name!r}: the plant has no such input",
                             parameter="input", value=name) from None
    return float(plant.u0[k])


@dataclass(frozen=True)
class ContinuousLaw:
    """A controller's linear law in continuous time, around its operating point.

    ``dxi/dt = A xi + B (y - y_ref)``, ``u = u_ref + C xi + D (y - y_ref)``, with ``y`` the
    controller's ``measurements`` and ``u`` its ``outputs`` (in their order) and
    ``A, B, C, D`` those of ``sys``.

    Parameters
    ----------
    sys : control.StateSpace
        The continuous law (``dt = 0``) in deviations: one input per measurement, one output
        per written input.
    y_ref : ndarray
        The measurements' operating point, pu (the origin of the law's inputs).
    u_ref : ndarray
        The outputs' operating point, pu.
    x0 : ndarray
        The law's state at the start of the integration.

    Raises
    ------
    ParameterError
        If ``sys`` is discrete, or a size does not match it.

    Examples
    --------
    >>> import control, numpy as np
    >>> from vsps_toolbox.controllers import ContinuousLaw
    >>> pi = control.ss([[0.0]], [[1.0]], [[2.0]], [[0.5]])  # 0.5 + 2/s
    >>> law = ContinuousLaw(pi, np.array([1.0]), np.array([0.7]), np.zeros(1))
    >>> law.output(np.zeros(1), np.array([0.9]))  # 0.7 + 0.5 (0.9 - 1.0)
    array([0.65])
    """

    sys: control.StateSpace
    y_ref: np.ndarray
    u_ref: np.ndarray
    x0: np.ndarray

    def __post_init__(self) -> None:
        s = self.sys
        if control.isdtime(s, strict=True):
            raise ParameterError(f"ContinuousLaw: sys has dt = {s.dt!r}; a continuous law "
                                 "(dt = 0) is needed")
        for name, v, n in (("y_ref", self.y_ref, s.ninputs), ("u_ref", self.u_ref, s.noutputs),
                           ("x0", self.x0, s.nstates)):
            if np.shape(v) != (n,):
                raise ParameterError(f"ContinuousLaw: {name} has shape {np.shape(v)}, "
                                     f"expected ({n},)")

    @property
    def nstates(self) -> int:
        """The number of the law's states."""
        return int(self.sys.nstates)

    def output(self, xi: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The law's outputs ``u_ref + C xi + D (y - y_ref)`` (works on CasADi symbols too).

        Parameters
        ----------
        xi : array_like or casadi.SX
            The law's state.
        y : array_like or casadi.SX
            The measurements, pu.

        Returns
        -------
        ndarray or casadi.SX
            The outputs, pu.
        """
        return self._affine(self.sys.C, self.sys.D, xi, y, self.u_ref)

    def derivative(self, xi: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The law's state derivative ``A xi + B (y - y_ref)`` (works on CasADi symbols too).

        Parameters
        ----------
        xi : array_like or casadi.SX
            The law's state.
        y : array_like or casadi.SX
            The measurements, pu.

        Returns
        -------
        ndarray or casadi.SX
            ``d xi / dt``.
        """
        return self._affine(self.sys.A, self.sys.B, xi, y)

    def _affine(self, M, N, xi, y, offset=0.0):
        """``offset + M xi + N (y - y_ref)`` on numpy arrays or CasADi symbols."""
        M, N = np.asarray(M, float), np.asarray(N, float)
        if isinstance(xi, ca.SX | ca.MX) or isinstance(y, ca.SX | ca.MX):
            return (ca.DM(offset) + ca.mtimes(ca.DM(M), xi)
                    + ca.mtimes(ca.DM(N), y - ca.DM(self.y_ref)))
        return offset + M @ np.asarray(xi, float) + N @ (np.asarray(y, float) - self.y_ref)


@dataclass(frozen=True)
class NonlinearLaw:
    """A controller's law in continuous time as CasADi expressions (clips, guards, tables).

    Parameters
    ----------
    nstates : int
        The number of the law's states (>= 0).
    x0 : ndarray
        The law's state at the start of the integration, ``(nstates,)``.
    equations : callable
        ``equations(xi, y) -> (xi_dot, u)``: for CasADi column vectors of the law's states
        and of the controller's ``measurements`` (in their order), the states' derivatives
        and the controller's ``outputs`` (in their order), as CasADi expressions.

    Raises
    ------
    ParameterError
        If ``nstates`` is negative or ``x0`` does not have ``nstates`` entries.

    Examples
    --------
    A proportional law with a clip, ``u = clip(0.5 + 2 (1 - y), 0, 1)``, no state:

    >>> import casadi as ca, numpy as np
    >>> from vsps_toolbox.controllers import NonlinearLaw
    >>> law = NonlinearLaw(0, np.zeros(0), lambda xi, y: (
    ...     ca.SX(0, 1), ca.fmin(ca.fmax(0.5 + 2 * (1 - y[0]), 0), 1)))
    >>> y = ca.SX.sym("y", 1)
    >>> float(ca.Function("u", [y], [law.output(ca.SX(0, 1), y)])(0.9))
    0.7
    """

    nstates: int
    x0: np.ndarray
    equations: Callable

    def __post_init__(self) -> None:
        if not (isinstance(self.nstates, int) and self.nstates >= 0):
            raise ParameterError(f"NonlinearLaw: nstates = {self.nstates!r} must be an int >= 0")
        if np.shape(self.x0) != (self.nstates,):
            raise ParameterError(f"NonlinearLaw: x0 has shape {np.shape(self.x0)}, expected "
                                 f"({self.nstates},)")

    def derivative(self, xi, y):
        """The states' derivatives (CasADi).

        Parameters
        ----------
        xi, y : casadi.SX
            The law's states and the measurements.

        Returns
        -------
        casadi.SX
            ``d xi / dt``.
        """
        return self.equations(xi, y)[0]

    def output(self, xi, y):
        """The controller's outputs (CasADi).

        Parameters
        ----------
        xi, y : casadi.SX
            The law's states and the measurements.

        Returns
        -------
        casadi.SX
            The outputs, pu.
        """
        return self.equations(xi, y)[1]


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
        Continuous law in deviations (e.g. :func:`vsps_toolbox.linear.fsps_governor`).
    sample_time : float
        Sample time, s.

    Attributes
    ----------
    sys : control.StateSpace
        The continuous law, as given (the linear equivalent of a controller built on it).
    A, B, C, D : ndarray
        The Tustin discretization's matrices.
    x : ndarray
        The discrete state (zero after creation and :meth:`reset`).

    Examples
    --------
    The FSPS governor's law for a speed 0.01 pu below synchronous speed:

    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.controllers import SampledLTI
    >>> from vsps_toolbox.linear import fsps_governor
    >>> law = SampledLTI(fsps_governor(load_unit("paper-250MW"), 1), 0.01)
    >>> law.sys.input_labels, law.sys.output_labels
    (['omega_r[1]', 'G[1]'], ['G_ref[1]'])
    >>> [round(float(law.step([-0.01, 0.0])[0]), 5) for _ in range(3)]
    [0.01164, 0.01165, 0.01166]
    """

    def __init__(self, sys: control.StateSpace, sample_time: float) -> None:
        self.sys = sys
        self.sample_time = float(sample_time)
        self._discrete: tuple[np.ndarray, ...] | None = None  # made on first use
        self.x = np.zeros(sys.nstates)

    def _matrices(self) -> tuple[np.ndarray, ...]:
        # discretized when first stepped (an analysis that only reads ``sys`` never is)
        if self._discrete is None:
            d = control.c2d(self.sys, self.sample_time, "tustin")
            self._discrete = tuple(np.asarray(M, float) for M in (d.A, d.B, d.C, d.D))
        return self._discrete

    @property
    def A(self) -> np.ndarray:
        """The Tustin discretization's state matrix."""
        return self._matrices()[0]

    @property
    def B(self) -> np.ndarray:
        """The Tustin discretization's input matrix."""
        return self._matrices()[1]

    @property
    def C(self) -> np.ndarray:
        """The Tustin discretization's output matrix."""
        return self._matrices()[2]

    @property
    def D(self) -> np.ndarray:
        """The Tustin discretization's feedthrough matrix."""
        return self._matrices()[3]

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Set the discrete state.

        Parameters
        ----------
        x0 : ndarray, optional
            The new state (default zero).
        """
        self.x = np.zeros(self.sys.nstates) if x0 is None else np.asarray(x0, float).copy()

    def continuous_state(self) -> np.ndarray:
        """The continuous law's state that gives the discrete state's output at zero input.

        Tustin's rule gives ``C_d = C (I - A T/2)^-1``: the continuous state
        ``(I - A T/2)^-1 x`` has the output ``C_d x`` of the discrete state ``x``. What a
        run that integrates the continuous law (:class:`ContinuousLaw`) starts from after a
        :meth:`reset`.

        Returns
        -------
        ndarray
            The continuous state.
        """
        A = np.asarray(self.sys.A, float)
        if A.size == 0:
            return np.zeros(0)
        return np.linalg.solve(np.eye(A.shape[0]) - 0.5 * self.sample_time * A, self.x)

    def step(self, u: np.ndarray) -> np.ndarray:
        """Output for the input ``u`` at this sample, then advance the state one sample.

        Parameters
        ----------
        u : ndarray
            The input at this sample, in deviations (the law's input order).

        Returns
        -------
        ndarray
            The output ``C x + D u``, in deviations (the law's output order).
        """
        A, B, C, D = self._matrices()
        u = np.asarray(u, float)
        y = C @ self.x + D @ u
        self.x = A @ self.x + B @ u
        return y
