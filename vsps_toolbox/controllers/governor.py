"""Baseline controllers: the FSPS governor and the VSPS speed governor with feedforward.

Each runs the Tustin discretization of its linear law from :mod:`vsps_toolbox.linear.loops`
(:class:`~vsps_toolbox.controllers.SampledLTI`), so the sampled controller and its
``linear_equivalent`` are one definition.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import control
import numpy as np

from ..linear.loops import fsps_governor, vsps_speed_governor
from ..models.signals import signal
from ..models.turbine import unit_optimum
from ..params import UnitParameters
from .base import ContinuousLaw, Controller, SampledLTI, steady_input
from .registry import ControllerSpec, register

__all__ = ["FSPSGovernor", "VSPSSpeedGovernor", "FSPS_SPEC", "GOVERNOR_SPEC"]


class FSPSGovernor(Controller):
    """PI governor with permanent droop on the gate position (MATLAB hydraulic governor form,
    its derivative gain zero).

    Block diagram::

        e = -(omega_r - 1) - r_p (G - G_0) ;  G_ref = G_0 + k_p e + k_i int e dt

    with ``k_p``, ``k_i`` and ``r_p`` from the unit's ``[fsps]`` table
    (:class:`~vsps_toolbox.params.plant.FSPSParameters`), ``omega_r`` in pu of synchronous
    speed, ``G`` in pu of the gate opening and ``G_0`` the steady-state gate command given to
    :meth:`reset`. In steady state ``e = 0``: the gate moves by ``-domega / r_p`` (droop
    ``r_p``). It reads ``omega_r[i]`` and ``G[i]`` and writes ``G_ref[i]``.

    Parameters
    ----------
    unit : UnitParameters
        The fixed-speed unit (:class:`vsps_toolbox.UnitParameters`); its ``fsps`` table holds
        the gains.
    index : int
        The unit's number in the plant (1-based): it tags the signal names.
    sample_time : float, optional
        Sample time, s. Default 0.01.
    delay : float, optional
        Computation delay, s, in ``[0, sample_time]``. Default 0.

    Attributes
    ----------
    law : SampledLTI
        The sampled law (:func:`vsps_toolbox.linear.fsps_governor`, in deviations).

    Raises
    ------
    ParameterError
        If ``sample_time`` or ``delay`` is invalid (see
        :class:`~vsps_toolbox.controllers.Controller`).

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.controllers import FSPSGovernor
    >>> gov = FSPSGovernor(load_unit("paper-250MW"), 1)
    >>> gov.measurements, gov.outputs
    (('omega_r[1]', 'G[1]'), ('G_ref[1]',))
    >>> gov.reset({"omega_r[1]": 1.0, "G[1]": 0.8}, {"G_ref[1]": 0.8})
    >>> round(float(gov.step(0.0, {"omega_r[1]": 0.99, "G[1]": 0.8})["G_ref[1]"]), 5)
    0.81164
    """

    def __init__(self, unit: UnitParameters, index: int, sample_time: float = 0.01,
                 delay: float = 0.0) -> None:
        super().__init__(sample_time, delay)
        self.unit, self.index = unit, index
        self.name = signal("fsps_governor", index)
        self.outputs = (signal("G_ref", index),)
        self.measurements = (signal("omega_r", index), signal("G", index))
        self.law = SampledLTI(fsps_governor(unit, index), self.sample_time)

    def linear_equivalent(self, plant=None, x=None, u=None) -> control.StateSpace:
        """The continuous law (``dt = 0``); it does not depend on the operating point.

        Parameters
        ----------
        plant : Plant, optional
            Ignored.
        x, u : ndarray, optional
            Ignored.

        Returns
        -------
        control.StateSpace
            Inputs ``omega_r[i]``, ``G[i]``; output ``G_ref[i]``; in deviations.
        """
        return self.law.sys

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        """Start at the steady state: ``G_0`` is the gate command ``u0["G_ref[i]"]``.

        Parameters
        ----------
        y0 : mapping of str to float
            Steady-state measurements (not used).
        u0 : mapping of str to float
            Holds ``G_ref[i]``, the steady-state gate command, pu.
        """
        self.g0 = u0[self.outputs[0]]
        self.law.reset()
        self.diagnostics = {}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        """The gate command from the speed and the gate position.

        Parameters
        ----------
        t : float
            Sample instant, s (not used: the law is time-invariant).
        y : mapping of str to float
            ``omega_r[i]`` (pu of synchronous speed) and ``G[i]`` (pu).

        Returns
        -------
        dict of str to float
            ``{"G_ref[i]": gate command, pu}``.
        """
        w, g = (y[n] for n in self.measurements)
        dg = self.law.step(np.array([w - 1.0, g - self.g0]))[0]
        return {self.outputs[0]: self.g0 + dg}

    def continuous_law(self) -> ContinuousLaw:
        """The PI with droop in continuous time, from the state the last step left.

        Returns
        -------
        ContinuousLaw
            The law :func:`vsps_toolbox.linear.fsps_governor` around synchronous speed and
            the steady gate command ``G_0``.
        """
        return ContinuousLaw(self.law.sys, np.array([1.0, self.g0]), np.array([self.g0]),
                             self.law.continuous_state())


class VSPSSpeedGovernor(Controller):
    """Speed governor of a VSPS unit with the optimizer's feedforward (paper ref. [6]).

    Block diagram::

        P*    = clip(P_set + dP*, p_min, p_max)   (dP* from an outer controller, e.g. VIC)
        w*    = optimal speed (P*, h_s)          G*_ff = gate for P* at head h_s
        G_ref = G*_ff - k_p (omega_r - w*) - (k_p / t_i) int (omega_r - w*) dt

    with ``k_p`` and ``t_i`` from the unit's ``[speed_governor]`` table
    (:class:`~vsps_toolbox.params.plant.SpeedGovernorParameters`); powers in pu of the
    machine's rated apparent power, ``omega_r`` in pu of synchronous speed, ``G`` in pu of the
    gate opening. The optimizer (:meth:`optimum`) works at the static head ``h_s`` (the
    unit's ``hydraulics.h_0``).

    On its own it reads ``omega_r[i]`` and writes ``G_ref[i]`` only: the power command stays at
    the dispatch ``P_set`` (the plant's steady-state ``P_ref[i]``). An outer controller
    (:class:`~vsps_toolbox.controllers.VIC`) owns the governor and calls :meth:`command` with
    its ``dP*``.

    Parameters
    ----------
    unit : UnitParameters
        The variable-speed unit (:class:`vsps_toolbox.UnitParameters`).
    index : int
        The unit's number in the plant (1-based): it tags the signal names.
    p_set : float
        Dispatched power command ``P_set``, pu of the machine base (rated apparent power).
    sample_time : float, optional
        Sample time, s. Default 0.01.
    delay : float, optional
        Computation delay, s, in ``[0, sample_time]``. Default 0.

    Attributes
    ----------
    h_s : float
        The static head the optimizer uses, pu.
    law : SampledLTI
        The sampled PI (:func:`vsps_toolbox.linear.vsps_speed_governor` without feedforward).

    Raises
    ------
    ParameterError
        If ``sample_time`` or ``delay`` is invalid (see
        :class:`~vsps_toolbox.controllers.Controller`).

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.controllers import VSPSSpeedGovernor
    >>> gov = VSPSSpeedGovernor(load_unit("paper-250MW"), 1, p_set=0.72)
    >>> w_opt, g_ff = gov.optimum(0.72)
    >>> round(w_opt, 4), round(g_ff, 4)
    (0.9116, 0.7283)
    >>> gov.reset({"omega_r[1]": w_opt}, {"G_ref[1]": g_ff})
    >>> round(float(gov.step(0.0, {"omega_r[1]": w_opt - 0.01})["G_ref[1]"]), 4)
    0.7363
    """

    def __init__(self, unit: UnitParameters, index: int, p_set: float,
                 sample_time: float = 0.01, delay: float = 0.0) -> None:
        super().__init__(sample_time, delay)
        self.unit, self.index = unit, index
        self.p_set = float(p_set)
        self.name = signal("speed_governor", index)
        self.outputs = (signal("G_ref", index),)
        self.measurements = (signal("omega_r", index),)
        # the optimizer works with the static head h_s (paper, section I): the net head at the
        # turbine swings with the water hammer, and a feedforward on it would feed that back
        self.h_s = unit.hydraulics.h_0
        self.law = SampledLTI(vsps_speed_governor(unit, index), self.sample_time)

    def optimum(self, p_cmd: float) -> tuple[float, float]:
        """The optimizer: ``(omega_r*, G*)`` for a power command at the static head (the speed
        held within the unit's speed range: at part load its lowest speed).

        Parameters
        ----------
        p_cmd : float
            Power command, pu of the machine base.

        Returns
        -------
        tuple of float
            ``(omega_r*, G*)``: the optimal rotor speed (pu of synchronous speed) and the gate
            opening that delivers the power at it (pu), from
            :func:`vsps_toolbox.models.turbine.unit_optimum`.
        """
        # a pure function of the command, the (frozen) unit and the head: the last one is
        # kept (in steady operation every sample asks for the same command)
        key = (p_cmd, self.h_s, id(self.unit))
        last = getattr(self, "_last_optimum", None)
        if last is None or last[0] != key or last[1] is not self.unit:
            o = unit_optimum(self.unit, p_cmd, self.h_s)
            last = self._last_optimum = (key, self.unit, (o.omega_r, o.gate))
        return last[2]

    def optimum_table(self, points: int = 401, tol: float = 1e-6
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The optimizer tabulated over the converter's power range, for a continuous law.

        :meth:`optimum` at ``points`` commands spread evenly over ``[p_min, p_max]`` and at
        the commands where the optimal speed reaches the speed range's ends (found by
        bisection), then halved wherever the piecewise-linear interpolation misses the
        optimizer at an interval's middle by more than ``tol`` (its steep sections and jumps
        beyond the turbine's range); kept per unit, head and
        arguments after the first call (about a second).

        Parameters
        ----------
        points : int, optional
            Evenly spread commands to start from (default 401; >= 2).
        tol : float, optional
            The interpolation's tolerance at the intervals' middles, pu (default 1e-6).

        Returns
        -------
        tuple of ndarray
            The commands (pu of the machine base, increasing), the optimal speeds (pu) and
            the feedforward gate openings (pu).
        """
        return _optimum_table(self.unit, float(self.h_s), int(points), float(tol))

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        """Start bumplessly at the steady-state gate command and the dispatch ``P_set``.

        Parameters
        ----------
        y0 : mapping of str to float
            Steady-state measurements (not used).
        u0 : mapping of str to float
            Holds ``G_ref[i]``, the steady-state gate command, pu.
        """
        self.resume(u0[self.outputs[0]], self.p_set)
        self.diagnostics = {}

    def resume(self, g_ref: float, p_cmd: float) -> None:
        """Restart the integrator so that the gate command is ``g_ref`` at the power command
        ``p_cmd`` with no speed error (a bumpless start, also after another controller).

        Parameters
        ----------
        g_ref : float
            The gate command to continue from, pu.
        p_cmd : float
            The power command to continue from, pu of the machine base.
        """
        self.law.reset([g_ref - self.optimum(p_cmd)[1]])

    def power_command(self, dp: float = 0.0) -> float:
        """``P* = clip(P_set + dp)`` to the converter's power range.

        Parameters
        ----------
        dp : float, optional
            Extra power command ``dP*``, pu of the machine base. Default 0.

        Returns
        -------
        float
            ``P_set + dp`` clipped to ``[converter.p_min, converter.p_max]``, pu of the machine
            base.
        """
        c = self.unit.converter
        return float(min(max(self.p_set + dp, c.p_min), c.p_max))

    def command(self, y: Mapping[str, float], dp: float = 0.0) -> dict[str, float]:
        """The gate command, and the power command, for an extra power command ``dp``.

        Advances the PI one sample (call it once per sample, in place of :meth:`step`).

        Parameters
        ----------
        y : mapping of str to float
            Holds ``omega_r[i]``, pu of synchronous speed.
        dp : float, optional
            Extra power command ``dP*`` (e.g. the VIC's), pu of the machine base. Default 0.

        Returns
        -------
        dict of str to float
            ``P_ref[i]`` (the clipped power command :meth:`power_command`, pu of the machine
            base) and ``G_ref[i]`` (the feedforward ``G*`` plus the PI's output, pu).
        """
        p_cmd = self.power_command(dp)
        w_opt, g_ff = self.optimum(p_cmd)
        pi = self.law.step(np.array([y[self.measurements[0]] - w_opt]))[0]
        return {signal("P_ref", self.index): p_cmd, self.outputs[0]: g_ff + pi}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        """The gate command at the dispatch ``P_set`` (:meth:`command` with ``dp = 0``).

        Parameters
        ----------
        t : float
            Sample instant, s (not used: the law is time-invariant).
        y : mapping of str to float
            Holds ``omega_r[i]``, pu of synchronous speed.

        Returns
        -------
        dict of str to float
            ``{"G_ref[i]": gate command, pu}``.
        """
        return {self.outputs[0]: self.command(y)[self.outputs[0]]}

    def continuous_law(self) -> ContinuousLaw:
        """The PI on the speed in continuous time at the dispatch ``P_set`` (the optimizer's
        speed and gate at ``P_set`` are constants then), from the state the last step left.

        Returns
        -------
        ContinuousLaw
            ``G_ref = G*(P_set) + PI(omega_r - omega_r*(P_set))``.
        """
        w_opt, g_ff = self.optimum(self.power_command())
        return ContinuousLaw(self.law.sys, np.array([w_opt]), np.array([g_ff]),
                             self.law.continuous_state())

    def linear_equivalent(self, plant=None, x=None, u=None) -> control.StateSpace:
        """The continuous PI on the speed (``dt = 0``); the power command is constant.

        Parameters
        ----------
        plant : Plant, optional
            Ignored.
        x, u : ndarray, optional
            Ignored.

        Returns
        -------
        control.StateSpace
            Input ``omega_r[i]``, output ``G_ref[i]``; in deviations.
        """
        return self.law.sys



@functools.lru_cache(maxsize=32)
def _optimum_table(unit: UnitParameters, head: float, points: int, tol: float):
    """:meth:`VSPSSpeedGovernor.optimum_table`'s table (see there), for a unit and head."""
    c = unit.converter

    def opt(p):
        o = unit_optimum(unit, float(p), head)
        return (o.omega_r, o.gate)

    def limited(p):
        return unit_optimum(unit, float(p), head).speed_limited

    grid = list(np.linspace(c.p_min, c.p_max, max(2, points)))
    flags = [limited(p) for p in grid]
    for a, b, fa, fb in zip(grid[:-1], grid[1:], flags[:-1], flags[1:], strict=True):
        if fa == fb:
            continue
        lo, hi = a, b  # the speed range's end lies between: bisect to it
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if limited(mid) == fa:
                lo = mid
            else:
                hi = mid
        grid += [lo, hi]
    # halved where the linear interpolation misses the optimizer at an interval's middle by
    # more than tol (steep sections, and the jumps beyond the turbine's range)
    pts = {float(v): opt(v) for v in np.unique(np.asarray(grid))}
    keys = sorted(pts)
    check = list(zip(keys[:-1], keys[1:], strict=True))
    while check and len(pts) < 20000:
        a, b = check.pop()
        if b - a < 1e-9:  # a jump: kept as a step this narrow
            continue
        m = 0.5 * (a + b)
        om = opt(m)
        if max(abs(om[k] - 0.5 * (pts[a][k] + pts[b][k])) for k in (0, 1)) > tol:
            pts[m] = om
            check += [(a, m), (m, b)]
    p = np.array(sorted(pts))
    values = np.array([pts[v] for v in p])
    return p, values[:, 0].copy(), values[:, 1].copy()

def _build_fsps(plant, settings, sample_time: float, unit: int) -> FSPSGovernor:
    """One unit's FSPS governor (the registry's builder)."""
    return FSPSGovernor(plant.units[unit - 1], unit, sample_time)


def _build_speed_governor(plant, settings, sample_time: float, unit: int) -> VSPSSpeedGovernor:
    """One unit's speed governor at its dispatched power command (the registry's builder)."""
    return VSPSSpeedGovernor(plant.units[unit - 1], unit,
                             steady_input(plant, signal("P_ref", unit)), sample_time)


#: The fixed-speed units' governors (the baseline of FSPS units).
FSPS_SPEC = register(ControllerSpec(
    "fsps", "fixed-speed units with their PI governors with permanent droop (paper Sec. V)",
    _build_fsps, plant_kind="fsps", baseline=True, label="FSPS", color="C0",
    title="FSPS with governors", case_study=True))

#: The variable-speed units' speed governors at a constant power command (their baseline).
GOVERNOR_SPEC = register(ControllerSpec(
    "governor", "constant power command; speed governor with the optimizer's feedforward",
    _build_speed_governor, baseline=True, label="VSPS, constant power", color="C7",
    title="constant power"))
