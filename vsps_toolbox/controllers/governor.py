"""Baseline controllers: the FSPS governor and the VSPS speed governor with feedforward.

Each runs the Tustin discretization of its linear law from :mod:`vsps_toolbox.linear.loops`
(:class:`~.base.SampledLTI`), so the sampled controller and its ``linear_equivalent`` are one
definition.
"""

from __future__ import annotations

from collections.abc import Mapping

import control
import numpy as np

from ..linear.loops import fsps_governor, vsps_speed_governor
from ..models.signals import signal
from ..models.turbine import unit_optimum
from ..params import UnitParameters
from .base import Controller, SampledLTI

__all__ = ["FSPSGovernor", "VSPSSpeedGovernor"]


class FSPSGovernor(Controller):
    """PI governor with permanent droop on the gate position (MATLAB hydraulic governor form,
    its derivative gain zero).

    Block diagram::

        e = -(omega_r - 1) - r_p (G - G_0) ;  G_ref = G_0 + k_p e + k_i int e dt

    In steady state ``e = 0``: the gate moves by ``-domega / r_p`` (droop ``r_p``).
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
        """The continuous law (``dt = 0``); it does not depend on the operating point."""
        return self.law.sys

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        self.g0 = u0[self.outputs[0]]
        self.law.reset()
        self.diagnostics = {}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        w, g = (y[n] for n in self.measurements)
        dg = self.law.step(np.array([w - 1.0, g - self.g0]))[0]
        return {self.outputs[0]: self.g0 + dg}


class VSPSSpeedGovernor(Controller):
    """Speed governor of a VSPS unit with the optimizer's feedforward (paper ref. [6]).

    Block diagram::

        P*    = clip(P_set + dP*, p_min, p_max)   (dP* from an outer controller, e.g. VIC)
        w*    = optimal speed (P*, h_s)          G*_ff = gate for P* at head h_s
        G_ref = G*_ff - k_p (omega_r - w*) - (k_p / t_i) int (omega_r - w*) dt

    On its own it writes ``G_ref[i]`` only: the power command stays at the dispatch ``P_set``
    (the plant's steady-state ``P_ref[i]``). An outer controller (:class:`~.vic.VIC`) owns the
    governor and calls :meth:`command` with its ``dP*``.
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
        held within the unit's speed range: at part load its lowest speed)."""
        o = unit_optimum(self.unit, p_cmd, self.h_s)
        return o.omega_r, o.gate

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        self.resume(u0[self.outputs[0]], self.p_set)
        self.diagnostics = {}

    def resume(self, g_ref: float, p_cmd: float) -> None:
        """Restart the integrator so that the gate command is ``g_ref`` at the power command
        ``p_cmd`` with no speed error (a bumpless start, also after another controller)."""
        self.law.reset([g_ref - self.optimum(p_cmd)[1]])

    def power_command(self, dp: float = 0.0) -> float:
        """``P* = clip(P_set + dp)`` to the converter's power range."""
        c = self.unit.converter
        return float(min(max(self.p_set + dp, c.p_min), c.p_max))

    def command(self, y: Mapping[str, float], dp: float = 0.0) -> dict[str, float]:
        """The gate command, and the power command, for an extra power command ``dp``."""
        p_cmd = self.power_command(dp)
        w_opt, g_ff = self.optimum(p_cmd)
        pi = self.law.step(np.array([y[self.measurements[0]] - w_opt]))[0]
        return {signal("P_ref", self.index): p_cmd, self.outputs[0]: g_ff + pi}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        return {self.outputs[0]: self.command(y)[self.outputs[0]]}

    def linear_equivalent(self, plant=None, x=None, u=None) -> control.StateSpace:
        """The continuous PI on the speed (``dt = 0``); the power command is constant."""
        return self.law.sys
