"""Virtual inertia control (the paper's baseline, its ref. [11]) on the VSPS speed governor.

Block diagram (paper Fig. 1(b)), per unit ``i``::

    omega_pcc -> [ -(k_vi s + k_d) / (t_f s + 1) ] -> dP* ---+
                                                             v
    P_set ------------------------------------------------> (+) -> clip -> P* = P_ref[i]
                                                                     |
              +------------------------------------------------------+
              v
    optimizer: omega_r*(P*), G*(P*) -> speed governor (PI on omega_r - omega_r*) + G* -> G_ref[i]

The VIC owns the unit's :class:`~.governor.VSPSSpeedGovernor` and hands it ``dP*``: one
controller writes ``P_ref[i]`` and ``G_ref[i]``, with no second writer of either input.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import control
import numpy as np

from ..errors import ParameterError
from ..linear.loops import vic as vic_law
from ..linear.loops import vsps_speed_governor
from ..models.signals import signal
from ..params import UnitParameters
from ..params.specs import Spec, param
from .base import Controller, SampledLTI
from .governor import VSPSSpeedGovernor
from .settings import Settings

__all__ = ["VIC", "VICSettings"]


@dataclass(frozen=True)
class VICSettings(Settings):
    """Gains of the virtual inertia control, per unit on the machine base.

    Parameters
    ----------
    k_vi : float
        Virtual inertia gain: power command (pu of the machine's rated apparent power) per pu/s
        of rate of change of the grid frequency (``2 H`` of an emulated machine, s).
    k_d : float
        Droop gain: power command (pu, machine base) per pu of frequency deviation; a droop
        ``delta`` on the rated active power is ``k_d = (rated_power_mw / rated_mva) / delta``.
    t_f : float
        Time constant of the filter on the derivative (and droop), s.

    Notes
    -----
    The defaults come from a grid search on the stock case (the 300 MW step, 30 s, two stock
    units at 200 MW): ``k_vi`` in 0-15, ``k_d`` in 0-4; the smallest maximum frequency
    deviation whose run keeps every limit (``I_r``, ``I_s``, ``U_r`` below their limits, the
    rotor speed above ``speed_min``) with a margin: ``k_vi = 6``, ``k_d = 3`` (0.823 Hz; the
    grid's best, ``k_d = 3.5``, is 0.811 Hz but half a step from gains whose droop drags the
    rotor below the hill chart's stable region and stalls it). A droop of 5 % on the rated
    power (``k_d = 18``) asks more power than the rate-limited gate can follow and stalls the
    rotor within seconds.
    """

    k_vi: float = param(Spec("pu s", "virtual inertia gain, dP*/(d domega/dt)", 0.0, 1e3,
                             low_open=False, high_open=False), 6.0)
    k_d: float = param(Spec("pu/pu", "droop gain, dP*/domega", 0.0, 1e3, low_open=False,
                            high_open=False), 3.0)
    t_f: float = param(Spec("s", "derivative filter time constant", 0.0, 10.0), 0.03)


class VIC(Controller):
    """Virtual inertia control with droop on unit ``index``'s power command, over its speed
    governor with the optimizer's feedforward.

    Parameters
    ----------
    unit : UnitParameters
    index : int
        The unit (1-based).
    p_set : float
        Dispatched power command, pu on the machine base.
    settings : VICSettings
    sample_time, delay : float
        Seconds; both the VIC and its speed governor run at this sample time.
    """

    def __init__(self, unit: UnitParameters, index: int, p_set: float,
                 settings: VICSettings | None = None, sample_time: float = 0.01,
                 delay: float = 0.0) -> None:
        super().__init__(sample_time, delay)
        self.settings = settings or VICSettings()
        if not isinstance(self.settings, VICSettings):
            raise ParameterError(f"settings = {self.settings!r}: expected VICSettings")
        self.unit, self.index = unit, index
        self.governor = VSPSSpeedGovernor(unit, index, p_set, sample_time, delay)
        self.name = signal("vic", index)
        self.outputs = (signal("P_ref", index), signal("G_ref", index))
        self.measurements = ("omega_pcc", signal("omega_r", index))
        s = self.settings
        self.law = SampledLTI(vic_law(index, s.k_vi, s.k_d, s.t_f), self.sample_time)

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        self.governor.reset(y0, u0)
        self.law.reset()
        self.diagnostics = {}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        dp = float(self.law.step(np.array([y["omega_pcc"] - 1.0]))[0])
        out = self.governor.command(y, dp)
        p_cmd = out[self.outputs[0]]
        self.diagnostics = {"dP_star": dp, "P_star_clipped": bool(abs(p_cmd - self.governor.p_set
                                                                      - dp) > 1e-12)}
        return out

    def linear_equivalent(self, plant=None, x=None, u=None) -> control.StateSpace:
        """The continuous VIC in series with the speed governor and its feedforward
        (``dt = 0``): inputs ``omega_pcc``, ``omega_r[i]``; outputs ``P_ref[i]``, ``G_ref[i]``."""
        gov = vsps_speed_governor(self.unit, self.index, p0=self.governor.p_set)
        return control.interconnect([self.law.sys, gov], inplist=list(self.measurements),
                                    outlist=list(self.outputs), inputs=list(self.measurements),
                                    outputs=list(self.outputs), name=self.name)
