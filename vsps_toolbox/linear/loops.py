"""Linear controller models, closed loops and loop margins.

The baseline controllers of :mod:`vsps_toolbox.controllers` are linear laws defined here once
(in deviations from the operating point, named inputs = measurements, named outputs = plant
inputs): the sampled controllers run their Tustin discretization
(:class:`vsps_toolbox.controllers.SampledLTI`) and return these continuous laws as their
``linear_equivalent``, so that ``control.interconnect`` joins them to
:func:`vsps_toolbox.linear.linearize` by signal name. A discrete controller (the AMPC's
unconstrained law) makes the loop discrete: the plant is sampled with a zero-order hold.

Signals are in the plant's units (:func:`vsps_toolbox.linear.linearize`): ``omega_r[i]`` in pu
of synchronous speed, ``omega_pcc`` in pu of the rated frequency, gate ``G[i]``/``G_ref[i]`` in
pu of the gate opening, power commands ``P_ref[i]`` in pu of the machine base (the unit's rated
apparent power).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import control
import numpy as np

from ..errors import ParameterError
from ..models.signals import tag
from ..models.turbine import unit_optimum
from ..params import UnitParameters

__all__ = ["fsps_governor", "vsps_speed_governor", "LinearEquivalent", "closed_loop",
           "LoopMargins", "loop_margins", "loop_transfer", "timebase", "sampled"]


@dataclass(frozen=True)
class _Arrays:
    """A named state-space system as bare arrays (what the analysis computes on; a
    ``control.StateSpace`` is made only for what a user receives). Reads like one:
    ``A``, ``B``, ``C``, ``D``, ``dt``, ``*_labels``, ``n*``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    state_labels: list
    input_labels: list
    output_labels: list
    name: str

    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        return self.B.shape[1]

    @property
    def noutputs(self) -> int:
        return self.C.shape[0]

    def to_ss(self) -> control.StateSpace:
        return control.ss(self.A, self.B, self.C, self.D, self.dt, states=list(self.state_labels),
                          inputs=list(self.input_labels), outputs=list(self.output_labels),
                          name=self.name)


def _arrays(sys) -> _Arrays:
    if isinstance(sys, _Arrays):
        return sys
    n, m, p = sys.nstates, sys.ninputs, sys.noutputs
    return _Arrays(np.asarray(sys.A, float).reshape(n, n), np.asarray(sys.B, float).reshape(n, m),
                   np.asarray(sys.C, float).reshape(p, n), np.asarray(sys.D, float).reshape(p, m),
                   sys.dt, list(sys.state_labels), list(sys.input_labels),
                   list(sys.output_labels), sys.name)


def _block_diag(blocks: list[np.ndarray]) -> np.ndarray:
    rows, cols = sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r:r + b.shape[0], c:c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    return out


@runtime_checkable
class LinearEquivalent(Protocol):
    """What a controller offers for linear analysis: its linear equivalent at a point.

    A structural (``runtime_checkable``) protocol: any object with a ``name`` and a
    ``linear_equivalent(plant, x, u)`` method qualifies, so ``isinstance(c, LinearEquivalent)``
    tells whether :func:`vsps_toolbox.linear.unit_controllers` can use ``c``;
    :class:`vsps_toolbox.controllers.Controller` implements it.

    Parameters
    ----------
    *args, **kwargs
        None: a protocol is not instantiated (``TypeError``); a controller class implements it.

    Attributes
    ----------
    name : str
        The controller's name (``"vic[1]"``, ``"speed_governor[2]"``, ...).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.linear.loops import LinearEquivalent
    >>> case = ieee24("vsps", "vic")
    >>> vic1 = case.controllers[0]
    >>> isinstance(vic1, LinearEquivalent), vic1.name
    (True, 'vic[1]')
    >>> vic1.linear_equivalent(case.plant).output_labels
    ['P_ref[1]', 'G_ref[1]']
    """

    name: str

    def linear_equivalent(self, plant, x=None, u=None) -> control.StateSpace:
        """The controller's linear law at an operating point of ``plant``.

        Parameters
        ----------
        plant : Plant
            The built plant the controller acts on (:class:`vsps_toolbox.models.Plant`).
        x, u : ndarray, optional
            The operating point's state and input vectors (default the plant's steady state).

        Returns
        -------
        control.StateSpace
            Continuous (``dt = 0``) or discrete (``dt = sample_time``, s), in deviations, from
            measurements to plant inputs, by name.
        """
        ...


def fsps_governor(unit: UnitParameters, index: int) -> control.StateSpace:
    """PI governor with permanent droop on the gate of a fixed-speed unit (continuous, deviations).

    The MATLAB hydraulic-governor form with its derivative gain zero: there is no derivative
    term. Block diagram::

        e = -d omega_r - r_p dG ;  dG_ref = (k_p + k_i / s) e

    In steady state ``e = 0``: the gate moves by ``-d omega_r / r_p`` (permanent droop ``r_p``).
    The gains are the unit's ``[fsps]`` table: ``k_p`` (pu gate per pu speed), ``k_i`` (1/s),
    ``r_p`` (pu speed per pu gate).

    Parameters
    ----------
    unit : UnitParameters
        The unit; its ``fsps`` table gives ``k_p``, ``k_i`` and ``r_p``.
    index : int
        The unit's number on the penstock (1-based): the ``[i]`` of the signal names.

    Returns
    -------
    control.StateSpace
        One state ``gov_int[i]`` (the integrator); inputs ``omega_r[i]`` (pu of synchronous
        speed) and ``G[i]`` (pu gate opening); output ``G_ref[i]`` (pu gate opening).

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.linear import fsps_governor
    >>> gov = fsps_governor(load_unit("paper-250MW"), 1)
    >>> gov.input_labels, gov.output_labels
    (['omega_r[1]', 'G[1]'], ['G_ref[1]'])
    >>> gov.D.round(5)  # -k_p, -k_p r_p
    array([[-1.163  , -0.05815]])
    """
    p = unit.fsps
    t = tag(index)
    return control.ss([[0.0]], [[-p.k_i, -p.k_i * p.r_p]], [[1.0]], [[-p.k_p, -p.k_p * p.r_p]],
                      inputs=[f"omega_r{t}", f"G{t}"], outputs=[f"G_ref{t}"],
                      states=[f"gov_int{t}"], name=f"fsps_governor{t}")


def vsps_speed_governor(unit: UnitParameters, index: int, p0: float | None = None,
                        head: float | None = None) -> control.StateSpace:
    """Speed governor of a VSPS unit: a PI on the speed error (continuous, deviations).

    Block diagram::

        dG_ref = -k_p (1 + 1/(t_i s)) (d omega_r - dw*/dP dP_ref) + dG*/dP dP_ref

    With ``p0`` (the operating point's power command) the optimizer's feedforward is kept:
    ``P_ref[i]`` is an input, and the slopes ``dw*/dP``, ``dG*/dP`` of the optimal speed and gate
    (central differences of :func:`vsps_toolbox.models.turbine.unit_optimum` at ``p0`` and the
    head) carry a power-command change (VIC) into the gate and the speed reference. Without it
    the power command is constant and the law is the PI alone.

    Parameters
    ----------
    unit : UnitParameters
        The unit; its ``speed_governor`` table gives ``k_p`` (pu gate per pu speed) and
        ``t_i`` (s).
    index : int
        The unit's number on the penstock (1-based): the ``[i]`` of the signal names.
    p0 : float, optional
        Power command at the operating point, pu of the machine base (the unit's rated
        apparent power, as ``P_ref[i]``); default None: no feedforward, no ``P_ref[i]`` input.
    head : float, optional
        Head at which the optimizer is evaluated, pu; default the unit's static head
        ``hydraulics.h_0``. Used only with ``p0``.

    Returns
    -------
    control.StateSpace
        One state ``spd_int[i]``; inputs ``omega_r[i]`` (pu of synchronous speed) and, with
        ``p0``, ``P_ref[i]`` (pu of the machine base); output ``G_ref[i]`` (pu gate opening).

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.linear import vsps_speed_governor
    >>> unit = load_unit("paper-250MW")
    >>> vsps_speed_governor(unit, 1).D  # -k_p
    array([[-0.8]])
    >>> gov = vsps_speed_governor(unit, 1, p0=0.72)  # 200 MW of 277.8 MVA
    >>> gov.input_labels
    ['omega_r[1]', 'P_ref[1]']
    """
    g = unit.speed_governor
    t = tag(index)
    if p0 is None:
        return control.ss([[0.0]], [[-g.k_p / g.t_i]], [[1.0]], [[-g.k_p]],
                          inputs=[f"omega_r{t}"], outputs=[f"G_ref{t}"], states=[f"spd_int{t}"],
                          name=f"speed_governor{t}")
    h = unit.hydraulics.h_0 if head is None else head
    step = 1e-6

    def opt(p):
        o = unit_optimum(unit, p, h)
        return o.omega_r, o.gate, o.p_m

    (w1, g1, _), (w0, g0, _) = opt(p0 + step), opt(p0 - step)
    dw, dg = (w1 - w0) / (2 * step), (g1 - g0) / (2 * step)
    return control.ss([[0.0]], [[-g.k_p / g.t_i, g.k_p / g.t_i * dw]], [[1.0]],
                      [[-g.k_p, g.k_p * dw + dg]], inputs=[f"omega_r{t}", f"P_ref{t}"],
                      outputs=[f"G_ref{t}"], states=[f"spd_int{t}"], name=f"speed_governor{t}")


def timebase(systems) -> float:
    """The common timebase of a set of systems.

    0 if all are continuous, else the one sample time of the discrete ones (continuous
    systems are then sampled at it, see :func:`vsps_toolbox.linear.loops.sampled`).

    Parameters
    ----------
    systems : iterable of control.StateSpace
        The systems of one loop (anything with a ``dt``: 0 or None continuous, else the sample
        time in s).

    Returns
    -------
    float
        The sample time, s; 0.0 if every system is continuous.

    Raises
    ------
    ParameterError
        If discrete systems with different sample times are mixed.

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.linear.loops import timebase
    >>> law = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])  # a continuous filter
    >>> discrete = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.05)
    >>> timebase([law]), timebase([law, discrete])
    (0.0, 0.05)
    """
    dts = {float(s.dt) for s in systems if s.dt not in (0, None)}
    if len(dts) > 1:
        raise ParameterError(f"discrete systems with different sample times {sorted(dts)} s "
                             "cannot share one loop; resample them to one sample time")
    return dts.pop() if dts else 0.0


def sampled(sys: control.StateSpace, dt: float) -> control.StateSpace:
    """``sys`` on the timebase ``dt``: unchanged if it already is, else its ZOH sampling.

    The zero-order-hold sampling is the continuous plant seen by a discrete controller
    through its hold and its sampler.

    Parameters
    ----------
    sys : control.StateSpace
        A continuous system, or a discrete one already at ``dt``.
    dt : float
        The timebase, s; 0.0 leaves ``sys`` unchanged.

    Returns
    -------
    control.StateSpace
        ``sys`` itself if ``dt`` is 0 or its own sample time, else ``control.c2d(sys, dt,
        "zoh")`` (with the same signal names).

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.linear.loops import sampled
    >>> law = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], outputs=["P_ref[1]"])
    >>> d = sampled(law, 0.01)
    >>> d.dt, d.output_labels
    (0.01, ['P_ref[1]'])
    """
    if dt == 0.0 or sys.dt == dt:
        return sys
    if isinstance(sys, _Arrays):
        return _arrays(control.c2d(sys.to_ss(), dt, "zoh"))
    return control.c2d(sys, dt, "zoh")


def connect(systems: list[control.StateSpace], inputs: list[str], outputs: list[str],
            name: str = "connected") -> control.StateSpace:
    """Join linear systems by signal name, exactly (matrix algebra, no numerical linearization).

    Every system input named like another system's output reads that output; an input named
    in ``inputs`` is driven from outside (every system input of that name); any other input
    stays at zero. With all systems' matrices stacked block-diagonally, ``u = K y + E r``
    (the connections ``K``, the external inputs ``E``) and ``y = C x + D u`` give
    ``y = F (C x + D E r)`` with ``F = (I - D K)^-1``, so ``A_cl = A + B K F C``,
    ``B_cl = B (K F D E + E)``, ``C_cl = S F C``, ``D_cl = S F D E`` (``S`` picks ``outputs``).
    The same result as python-control's ``interconnect`` with signals connected by name, which
    gets its matrices by linearizing the interconnection numerically.

    Parameters
    ----------
    systems : list of control.StateSpace
        On one timebase; state names unique across them (they are kept as they are).
    inputs : list of str
        External inputs, by name.
    outputs : list of str
        Outputs of the result, by name (each the output of exactly one system).
    name : str, optional
        The result's name.

    Returns
    -------
    control.StateSpace
        States of every system in order, ``inputs`` in, ``outputs`` out.

    Raises
    ------
    ParameterError
        If two systems write the same output, an output asked for does not exist, an external
        input also has an internal source, the timebases differ, or the algebraic loop
        ``I - D K`` is singular.

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.linear.loops import connect
    >>> plant = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], inputs=["u", "d"],
    ...                    outputs=["y"], states=["x"])
    >>> gain = control.ss([], [], [], [[-3.0]], inputs=["y"], outputs=["u"])
    >>> cl = connect([plant, gain], ["d"], ["y"])
    >>> cl.A, cl.state_labels   # d/dt x = -x - 3 x + d
    (array([[-4.]]), ['x'])
    """
    return _connect(systems, inputs, outputs, name).to_ss()


def _connect(systems, inputs: list[str], outputs: list[str], name: str) -> _Arrays:
    """:func:`connect` on arrays (systems: StateSpace or _Arrays)."""
    dts = {float(s.dt or 0.0) for s in systems}
    if len(dts) > 1:
        raise ParameterError(f"systems on different timebases: {sorted(dts)}")
    systems = [_arrays(s) for s in systems]
    out_names = [o for s in systems for o in s.output_labels]
    in_names = [i for s in systems for i in s.input_labels]
    where = {}
    for k, o in enumerate(out_names):
        if o in where:
            raise ParameterError(f"output {o!r} is written by two systems")
        where[o] = k
    A = _block_diag([s.A for s in systems])
    B = _block_diag([s.B for s in systems])
    C = _block_diag([s.C for s in systems])
    D = _block_diag([s.D for s in systems])
    nu, ny = len(in_names), len(out_names)
    K, E = np.zeros((nu, ny)), np.zeros((nu, len(inputs)))
    for i, name_i in enumerate(in_names):
        if name_i in inputs:
            if name_i in where:
                raise ParameterError(f"input {name_i!r} is external and also driven by a system")
            E[i, inputs.index(name_i)] = 1.0
        elif name_i in where:
            K[i, where[name_i]] = 1.0
    missing = [o for o in outputs if o not in where]
    if missing:
        raise ParameterError(f"no system writes output {missing[0]!r}")
    S = np.zeros((len(outputs), ny))
    for r, o in enumerate(outputs):
        S[r, where[o]] = 1.0
    try:
        F = np.linalg.inv(np.eye(ny) - D @ K)
    except np.linalg.LinAlgError:
        raise ParameterError("the interconnection has a singular algebraic loop") from None
    FC, FDE = F @ C, F @ D @ E
    states = [x for s in systems for x in s.state_labels]
    return _Arrays(A + B @ K @ FC, B @ (K @ FDE + E), S @ FC, S @ FDE, systems[0].dt or 0,
                   states, list(inputs), list(outputs), name)


def _on_common_timebase(plant_lin, controllers):
    dt = timebase([plant_lin, *controllers])
    return sampled(plant_lin, dt), [sampled(c, dt) for c in controllers]


def closed_loop(plant_lin: control.StateSpace, controllers: list[control.StateSpace],
                inputs: list[str], outputs: list[str]) -> control.StateSpace:
    """Join the plant and controllers by signal name; keep ``inputs`` and ``outputs``.

    Each controller's outputs drive the plant inputs of the same name and its inputs read the
    plant outputs of the same name (``control.interconnect``). With a discrete controller
    (``dt > 0``) the loop is discrete: the plant and any continuous controller are sampled with
    a zero-order hold at that sample time.

    Parameters
    ----------
    plant_lin : control.StateSpace
        The linearized plant (:func:`vsps_toolbox.linear.linearize`).
    controllers : list of control.StateSpace
        Linear equivalents of the controllers (e.g. from
        :func:`vsps_toolbox.linear.unit_controllers`).
    inputs : list of str
        External inputs of the closed loop: plant inputs that no controller writes
        (``"P_load"``).
    outputs : list of str
        Outputs of the closed loop, by name (``"omega_pcc"``).

    Returns
    -------
    control.StateSpace
        The closed loop from ``inputs`` to ``outputs``, states named as in the plant and the
        controllers (interconnect's ``<system>_`` prefix of each joined system dropped);
        continuous, or discrete at the controllers' sample time.

    Raises
    ------
    ParameterError
        If a name of ``inputs`` is written by a controller, or discrete controllers with
        different sample times are mixed.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.linear import closed_loop, linearize, unit_controllers
    >>> case = ieee24("vsps", "vic")
    >>> ctr = unit_controllers(case.plant, case.controllers)
    >>> cl = closed_loop(linearize(case.plant), ctr, ["P_load"], ["omega_pcc"])
    >>> cl.nstates, cl.dt
    (26, 0)
    """
    return _closed_loop(plant_lin, controllers, inputs, outputs).to_ss()


def _closed_loop(plant_lin, controllers, inputs, outputs) -> _Arrays:
    """:func:`closed_loop` on arrays."""
    plant_lin, controllers = _on_common_timebase(plant_lin, controllers)
    syslist = [plant_lin, *controllers]
    driven = {o for c in controllers for o in c.output_labels}
    for name in inputs:
        if name in driven:
            raise ParameterError(f"input {name!r} is driven by a controller")
    return _connect(syslist, list(inputs), list(outputs), name="closed_loop")


@dataclass(frozen=True)
class LoopMargins:
    """Classical and disk margins of one loop broken at a controller's output.

    Returned by :func:`vsps_toolbox.linear.loop_margins`; all values are computed on its frequency grid.

    Parameters
    ----------
    gm_db : float
        Gain margin, dB (inf if the phase never crosses -180 deg).
    pm_deg : float
        Phase margin, degrees (inf if the gain never crosses 1).
    sm : float
        Stability margin: the smallest distance of the Nyquist curve to -1, ``1/||S||_inf``
        (dimensionless).
    disk : float
        Symmetric disk margin ``alpha`` (balanced sensitivity, dimensionless); the loop
        tolerates a gain change within ``[(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 -
        alpha/2)]`` together with the matching phase change.
    wc : float
        Gain crossover of the phase margin, rad/s (nan if the gain never crosses 1).
    wpc : float
        Phase crossover of the gain margin, rad/s (nan if the phase never crosses -180 deg).
    wsm : float
        Frequency of the stability margin, rad/s.
    wdisk : float
        Frequency of the disk margin, rad/s.

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.linear import loop_margins
    >>> m = loop_margins(control.tf([2.0], [1.0, 1.0, 0.0]))  # L = 2 / (s (s + 1))
    >>> m.gm_db, round(m.pm_deg, 2), round(m.wc, 3)
    (inf, 38.67, 1.25)
    """

    gm_db: float
    pm_deg: float
    sm: float
    disk: float
    wc: float
    wpc: float = float("nan")
    wsm: float = float("nan")
    wdisk: float = float("nan")

    def to_dict(self) -> dict[str, float]:
        """The margins as a plain dict (the JSON shape of the sweeps).

        Returns
        -------
        dict of str to float
            ``gm_db`` (dB), ``pm_deg`` (deg), ``sm``, ``disk``, and the frequencies ``wc``,
            ``wpc``, ``wsm``, ``wdisk`` (rad/s).
        """
        return {"gm_db": self.gm_db, "pm_deg": self.pm_deg, "sm": self.sm, "disk": self.disk,
                "wc": self.wc, "wpc": self.wpc, "wsm": self.wsm, "wdisk": self.wdisk}


def loop_transfer(plant_lin: control.StateSpace, controllers: list[control.StateSpace],
                  broken: str | control.StateSpace) -> control.StateSpace:
    """The loop gain ``L`` at one actuator channel: opened there, every other channel closed.

    ``L`` has the negative-feedback sign convention of python-control's margins.

    Parameters
    ----------
    plant_lin : control.StateSpace
        The linearized plant.
    controllers : list of control.StateSpace
        Linear equivalents of the controllers (continuous, or discrete: the loop is then
        discrete, see :func:`vsps_toolbox.linear.closed_loop`).
    broken : str or control.StateSpace
        The channel to open: a plant input written by one of the controllers (``"G_ref[1]"``),
        or a single-output controller of ``controllers``.

    Returns
    -------
    control.StateSpace
        SISO ``L = -T`` with ``T`` the response of the controller's output on that channel to
        a signal injected at the plant's input of that channel (the same controller's other
        outputs stay closed). Continuous, or discrete at the controllers' sample time.

    Raises
    ------
    ParameterError
        If ``broken`` is a controller with more than one output, if the channel is written by
        no controller or by more than one, or if discrete controllers with different sample
        times are mixed.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.linear import linearize, loop_margins, loop_transfer, unit_controllers
    >>> case = ieee24("vsps", "vic")
    >>> ctr = unit_controllers(case.plant, case.controllers)
    >>> L = loop_transfer(linearize(case.plant), ctr, "G_ref[1]")
    >>> L.ninputs, L.noutputs, round(loop_margins(L).pm_deg, 1)
    (1, 1, 39.4)
    """
    return _loop_transfer(plant_lin, controllers, broken).to_ss()


def _loop_transfer(plant_lin, controllers, broken) -> _Arrays:
    """:func:`loop_transfer` on arrays."""
    plant_lin, controllers = _on_common_timebase(plant_lin, controllers)
    if isinstance(broken, str):
        channel = broken
    else:
        if broken.noutputs != 1:
            raise ParameterError(f"controller {broken.name!r} has {broken.noutputs} outputs: "
                                 "name the channel to open")
        channel = broken.output_labels[0]
    owners = [c for c in controllers if channel in c.output_labels]
    if len(owners) != 1:
        raise ParameterError(f"channel {channel!r} is written by {len(owners)} controllers; "
                             "expected one (written: " + ", ".join(
                                 o for c in controllers for o in c.output_labels) + ")")
    k = owners[0]
    opened = f"{channel}__loop"
    ka = _arrays(k)
    k_open = dataclasses.replace(
        ka, output_labels=[opened if o == channel else o for o in ka.output_labels],
        name=f"{k.name}_open")
    others = [c for c in controllers if c is not k]
    t = _connect([plant_lin, *others, k_open], [channel], [opened], name=f"loop_{channel}")
    return dataclasses.replace(t, C=-t.C, D=-t.D, output_labels=[channel])


def loop_margins(L: control.StateSpace, omega: np.ndarray | None = None) -> LoopMargins:
    """Gain, phase, stability and disk margins of a SISO loop gain ``L``, with their frequencies.

    From the exact frequency response (:func:`vsps_toolbox.linear.frequency.margins`): one
    decomposition of the loop's ``A`` evaluates it at every frequency of a grid at once, the
    grid brackets each crossover and Brent's method refines it on the exact response; the
    stability and disk margins are refined by bounded minimization. Not from a
    transfer-function polynomial (a plant of some forty states turned into polynomials loses
    its accuracy) nor from interpolated frequency data. A discrete loop's margins are those
    of its response on the unit circle, ``z = exp(j omega dt)``, up to the Nyquist frequency
    ``pi / dt``, where the response of a real loop is real: a crossing of -180 deg there
    counts.

    Parameters
    ----------
    L : control.StateSpace
        The SISO loop gain, negative-feedback convention (e.g. from
        :func:`vsps_toolbox.linear.loop_transfer`); continuous or discrete. Any SISO
        python-control LTI system works (a transfer function is realized first).
    omega : ndarray, optional
        Frequency grid, rad/s (for a discrete loop, values above ``pi / dt`` are dropped);
        default :func:`vsps_toolbox.linear.frequency.default_grid`: 600 points over
        ``1e-4 .. 1e3`` rad/s (or up to ``pi / dt``), denser at lightly damped modes.

    Returns
    -------
    LoopMargins
        Gain margin (dB), phase margin (deg), stability and disk margins, and the frequencies
        of each (rad/s).

    Raises
    ------
    ParameterError
        If ``L`` is not SISO.

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.linear import loop_margins
    >>> m = loop_margins(control.tf([2.0], [1.0, 1.0, 0.0]))  # L = 2 / (s (s + 1))
    >>> round(m.pm_deg, 2), round(m.sm, 3), round(m.disk, 3)
    (38.67, 0.56, 0.667)
    """
    from .frequency import margins

    if L.ninputs != 1 or L.noutputs != 1:
        raise ParameterError(f"loop gain must be SISO, got {L.noutputs}x{L.ninputs}")
    if not isinstance(L, control.StateSpace | _Arrays):
        L = control.ss(L)
    m = margins(L, omega)
    gm_db = 20 * np.log10(m.gm) if np.isfinite(m.gm) and m.gm > 0 else float("inf")
    return LoopMargins(float(gm_db), m.pm_deg, m.sm, m.disk, m.wgc, m.wpc, m.wsm, m.wdisk)
