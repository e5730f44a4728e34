"""Baseline controllers: the FSPS governor and the VSPS speed governor with feedforward."""

from __future__ import annotations

from collections.abc import Mapping

from ..linear.loops import fsps_governor, vsps_speed_governor
from ..models.turbine import hill_chart_of, optimal_point
from ..params import UnitParameters
from .base import Controller

__all__ = ["FSPSGovernor", "VSPSSpeedGovernor"]


class FSPSGovernor(Controller):
    """PID governor with permanent droop on the gate position (MATLAB hydraulic governor form).

    Block diagram::

        e = -(omega_r - 1) - r_p (G - G_0) ;  G_ref = G_0 + k_p e + k_i int e dt

    In steady state ``e = 0``: the gate moves by ``-domega / r_p`` (droop ``r_p``).
    """

    def __init__(self, unit: UnitParameters, index: int, sample_time: float = 0.01,
                 delay: float = 0.0) -> None:
        super().__init__(sample_time, delay)
        self.unit, self.index = unit, index
        self.p = unit.fsps
        self.tag = f"[{index}]"
        self.outputs = (f"G_ref{self.tag}",)
        self.measurements = (f"omega_r{self.tag}", f"G{self.tag}")

    def linear_equivalent(self, plant=None, x=None, u=None):
        """The continuous linear equivalent, for :mod:`vsps_toolbox.linear`."""
        return fsps_governor(self.unit, self.index)

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        self.g0 = u0[f"G_ref{self.tag}"]
        self.integral = 0.0

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        e = -(y[f"omega_r{self.tag}"] - 1.0) - self.p.r_p * (y[f"G{self.tag}"] - self.g0)
        self.integral += self.p.k_i * e * self.sample_time
        return {f"G_ref{self.tag}": self.g0 + self.p.k_p * e + self.integral}


class VSPSSpeedGovernor(Controller):
    """Constant power command, speed governor and optimizer feedforward (paper ref. [6]).

    Block diagram::

        P*    = P_set (+ dP* from an outer controller, e.g. VIC; 0 here)
        w*    = optimal-point law (P*, h_s)        G*_ff = gate for P* at head h_s
        G_ref = G*_ff - k_p (omega_r - w*) - (k_p / t_i) int (omega_r - w*) dt
    """

    def __init__(self, unit: UnitParameters, index: int, p_set: float,
                 sample_time: float = 0.01, delay: float = 0.0) -> None:
        super().__init__(sample_time, delay)
        self.unit, self.index = unit, index
        self.p_set = float(p_set)
        self.tag = f"[{index}]"
        self.outputs = (f"P_ref{self.tag}", f"G_ref{self.tag}")
        self.measurements = (f"omega_r{self.tag}",)
        # the optimizer works with the static head h_s (paper, section I): the net head at the
        # turbine swings with the water hammer, and a feedforward on it would feed that back
        self.h_s = unit.hydraulics.h_0

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        g_ff = self._feedforward(self.p_set, self.h_s)
        # the integrator starts where the plant's steady gate needs it
        self.integral = u0[f"G_ref{self.tag}"] - g_ff
        self.last = {f"P_ref{self.tag}": self.p_set, f"G_ref{self.tag}": u0[f"G_ref{self.tag}"]}

    def _optimum(self, p_cmd: float, head: float) -> tuple[float, float]:
        u = self.unit
        w, g, _ = optimal_point(p_cmd, head, rated_power_pu=u.rated_power_pu, d_f=u.shaft.d_f,
                                a_t=u.hydraulics.a_t, q_nl=u.hydraulics.q_nl,
                                chart=hill_chart_of(u))
        return w, g

    def _feedforward(self, p_cmd: float, head: float) -> float:
        return self._optimum(p_cmd, head)[1]

    def command(self, t: float, y: Mapping[str, float], dp: float = 0.0) -> dict[str, float]:
        """The outputs for an extra power command ``dp`` (used by VIC)."""
        p_cmd = self.p_set + dp
        w_opt, g_ff = self._optimum(p_cmd, self.h_s)
        err = y[f"omega_r{self.tag}"] - w_opt
        g = self.unit.speed_governor
        self.integral -= (g.k_p / g.t_i) * err * self.sample_time
        g_ref = g_ff - g.k_p * err + self.integral
        return {f"P_ref{self.tag}": p_cmd, f"G_ref{self.tag}": g_ref}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        return self.command(t, y)

    def linear_equivalent(self, plant=None, x=None, u=None):
        """The continuous linear equivalent, with the optimizer's feedforward at ``p_set``."""
        return vsps_speed_governor(self.unit, self.index, p0=self.p_set)
