"""Virtual inertia control (the paper's baseline, its ref. [11]) on the VSPS speed governor.

Block diagram (paper Fig. 1(b)), per unit ``i``::

    omega_pcc -> [ -(k_vi s + k_d) / (t_f s + 1) ] -> dP* ---+
                                                             v
    P_set ------------------------------------------------> (+) -> clip -> P* = P_ref[i]
                                                                     |
              +------------------------------------------------------+
              v
    optimizer: omega_r*(P*), G*(P*) -> speed governor (PI on omega_r - omega_r*) + G* -> G_ref[i]

The VIC owns the unit's :class:`~vsps_toolbox.controllers.VSPSSpeedGovernor` and hands it
``dP*``: one controller writes ``P_ref[i]`` and ``G_ref[i]``, with no second writer of either
input.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources

import casadi as ca
import control
import numpy as np

from ..errors import ParameterError
from ..linear.loops import vsps_speed_governor
from ..models.signals import signal, tag
from ..params import UnitParameters
from ..params.specs import Spec, param
from ..search import Dimension
from .base import Controller, NonlinearLaw, SampledLTI, steady_input
from .governor import VSPSSpeedGovernor
from .registry import ControllerSpec, register
from .settings import Settings

__all__ = ["VIC", "VICSettings", "SPEC", "vic_law"]


def vic_law(index: int, k_vi: float, k_d: float = 0.0, t_f: float = 0.03) -> control.StateSpace:
    """Virtual inertia control with droop, filtered (paper ref. [11]).

    Block diagram::

        dP* = -(k_vi s + k_d) / (t_f s + 1) d omega_pcc

    The output is the change of the unit's power command, pu of the machine base (the unit's
    rated apparent power); the input the grid frequency at the PCC, pu. Its static gain is
    ``-k_d`` (the droop).

    Parameters
    ----------
    index : int
        The unit's number on the penstock (1-based): the ``[i]`` of ``P_ref[i]``.
    k_vi : float
        Virtual inertia gain, pu s: power command (pu of the machine base) per pu/s of rate of
        change of the grid frequency; ``>= 0``.
    k_d : float, optional
        Droop gain, pu/pu: power command (pu of the machine base) per pu of frequency
        deviation; ``>= 0``, default 0.
    t_f : float, optional
        Time constant of the filter, s; ``> 0``, default 0.03.

    Returns
    -------
    control.StateSpace
        One state ``vic_f[i]``; input ``omega_pcc``, output ``P_ref[i]``.

    Raises
    ------
    ParameterError
        If ``k_vi`` or ``k_d`` is negative or not finite, or ``t_f`` is not a positive finite
        number.

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.controllers.vic import vic_law
    >>> law = vic_law(1, k_vi=6.0, k_d=3.0)
    >>> law.input_labels, law.output_labels
    (['omega_pcc'], ['P_ref[1]'])
    >>> round(float(control.dcgain(law)), 6)  # -k_d
    -3.0
    """
    if not (0 <= k_vi < np.inf and 0 <= k_d < np.inf and 0 < t_f < np.inf):
        raise ParameterError(f"vic_law: k_vi = {k_vi:g}, k_d = {k_d:g} must be >= 0, t_f = {t_f:g} "
                             "> 0")
    t = tag(index)
    # -(k_vi s + k_d)/(t_f s + 1) = -k_vi/t_f + (k_vi/t_f - k_d)/(t_f s + 1)
    return control.ss([[-1.0 / t_f]], [[1.0 / t_f]], [[k_vi / t_f - k_d]], [[-k_vi / t_f]],
                      inputs=["omega_pcc"], outputs=[f"P_ref{t}"], states=[f"vic_f{t}"],
                      name=f"vic{t}")


@dataclass(frozen=True)
class VICSettings(Settings):
    """Gains of the virtual inertia control, per unit on the machine base.

    Parameters
    ----------
    k_vi : float, optional
        Virtual inertia gain: power command (pu of the machine's rated apparent power) per pu/s
        of rate of change of the grid frequency (``2 H`` of an emulated machine, s), in
        ``[0, 1000]``. Default 6.
    k_d : float, optional
        Droop gain: power command (pu, machine base) per pu of frequency deviation; a droop
        ``delta`` on the rated active power is ``k_d = (rated_power_mw / rated_mva) / delta``.
        In ``[0, 1000]``; default 3.
    t_f : float, optional
        Time constant of the filter on the derivative (and droop), s, in ``(0, 10)``.
        Default 0.03.
    guard_band : float, optional
        The speed guard, pu of synchronous speed, in ``[0, 0.2]``: within this band above
        the rotor's speed floor (below its ceiling) the VIC's power command that draws on
        (feeds) the rotor's kinetic energy is scaled down linearly, to nothing at the limit,
        so that VIC never drives the rotor into its limit and the speed governor brings the
        speed back (the protection practical inertia emulation has). 0 switches it off.
        Default 0.02.

    Raises
    ------
    ParameterError
        If a gain is not a number in its valid range.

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

    Examples
    --------
    >>> from vsps_toolbox.controllers import VICSettings
    >>> VICSettings()
    VICSettings(k_vi=6.0, k_d=3.0, t_f=0.03, guard_band=0.02)
    >>> VICSettings(k_d=2.0).to_dict()
    {'k_vi': 6.0, 'k_d': 2.0, 't_f': 0.03, 'guard_band': 0.02}
    """

    k_vi: float = param(Spec("pu s", "virtual inertia gain, dP*/(d domega/dt)", 0.0, 1e3,
                             low_open=False, high_open=False), 6.0)
    k_d: float = param(Spec("pu/pu", "droop gain, dP*/domega", 0.0, 1e3, low_open=False,
                            high_open=False), 3.0)
    t_f: float = param(Spec("s", "derivative filter time constant", 0.0, 10.0), 0.03)
    guard_band: float = param(Spec("pu", "speed guard band above the floor", 0.0, 0.2,
                                   low_open=False, high_open=False), 0.02)


class VIC(Controller):
    """Virtual inertia control with droop on unit ``index``'s power command, over its speed
    governor with the optimizer's feedforward.

    It reads ``omega_pcc`` and ``omega_r[i]`` and writes ``P_ref[i]`` and ``G_ref[i]``; its
    diagnostics per step are ``dP_star`` (the VIC's power command before the clip, pu of the
    machine base), ``guard`` (the speed guard's factor on it, 1 away from the speed limits)
    and ``P_star_clipped`` (whether the converter's range clipped it).

    Parameters
    ----------
    unit : UnitParameters
        The variable-speed unit (:class:`vsps_toolbox.UnitParameters`).
    index : int
        The unit's number in the plant (1-based): it tags the signal names.
    p_set : float
        Dispatched power command ``P_set``, pu on the machine base (rated apparent power).
    settings : VICSettings, optional
        The gains (default ``VICSettings()``).
    sample_time : float, optional
        Sample time of the VIC and its speed governor, s. Default 0.01.
    delay : float, optional
        Computation delay of both, s, in ``[0, sample_time]``. Default 0.

    Attributes
    ----------
    governor : VSPSSpeedGovernor
        The unit's speed governor with the optimizer's feedforward, which the VIC drives.
    law : SampledLTI
        The sampled VIC law (:func:`vsps_toolbox.controllers.vic.vic_law`).

    Raises
    ------
    ParameterError
        If ``settings`` is not a :class:`~vsps_toolbox.controllers.VICSettings`, or
        ``sample_time`` or ``delay`` is invalid.

    Examples
    --------
    A grid frequency 0.001 pu below rated at the first sample:

    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.controllers import VIC
    >>> vic = VIC(load_unit("paper-250MW"), 1, p_set=0.72)
    >>> vic.measurements, vic.outputs
    (('omega_pcc', 'omega_r[1]'), ('P_ref[1]', 'G_ref[1]'))
    >>> w_opt, g_ff = vic.governor.optimum(0.72)
    >>> vic.reset({"omega_pcc": 1.0, "omega_r[1]": w_opt}, {"P_ref[1]": 0.72, "G_ref[1]": g_ff})
    >>> out = vic.step(0.0, {"omega_pcc": 0.999, "omega_r[1]": w_opt})
    >>> round(out["P_ref[1]"], 4), round(vic.diagnostics["dP_star"], 4)
    (0.8919, 0.1719)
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
        """Start at the steady state: the VIC's filter at zero, the governor bumpless.

        Parameters
        ----------
        y0 : mapping of str to float
            Steady-state measurements (not used).
        u0 : mapping of str to float
            Holds ``G_ref[i]``, the steady-state gate command, pu.
        """
        self.governor.reset(y0, u0)
        self.law.reset()
        self.diagnostics = {}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        """The power and gate commands from the grid frequency and the rotor speed.

        Parameters
        ----------
        t : float
            Sample instant, s (not used: the law is time-invariant).
        y : mapping of str to float
            ``omega_pcc`` (pu of rated frequency) and ``omega_r[i]`` (pu of synchronous
            speed).

        Returns
        -------
        dict of str to float
            ``P_ref[i]`` (pu of the machine base, clipped to the converter's range) and
            ``G_ref[i]`` (pu).
        """
        dp = float(self.law.step(np.array([y["omega_pcc"] - 1.0]))[0])
        scale = self.guard(float(y[self.measurements[1]]), dp)
        dp *= scale
        out = self.governor.command(y, dp)
        p_cmd = out[self.outputs[0]]
        self.diagnostics = {"dP_star": dp, "guard": scale,
                            "P_star_clipped": bool(abs(p_cmd - self.governor.p_set - dp)
                                                   > 1e-12)}
        return out

    def continuous_law(self) -> NonlinearLaw:
        """The VIC and its speed governor in continuous time, from the states the last step
        left (each sampled law's state mapped to its continuous one).

        The same blocks as :meth:`step`, as CasADi expressions: the filtered VIC law, the
        speed guard (:meth:`guard`), the clip to the converter's range
        (:meth:`VSPSSpeedGovernor.power_command`), the optimizer's speed and gate
        (:meth:`VSPSSpeedGovernor.optimum`, interpolated piecewise-linearly in
        :meth:`VSPSSpeedGovernor.optimum_table`, its kinks at the speed range's ends
        exact) and the PI on the speed error.

        Returns
        -------
        NonlinearLaw
            Two states (the VIC's filter, the PI's integrator); measurements
            ``omega_pcc``, ``omega_r[i]``; outputs ``P_ref[i]``, ``G_ref[i]``.
        """
        gov, d, c = self.governor, self.unit.dfim, self.unit.converter
        band = self.settings.guard_band
        p_tab, w_tab, g_tab = gov.optimum_table()
        w_of = ca.interpolant(f"w_opt_{self.index}", "linear", [p_tab], w_tab)
        g_of = ca.interpolant(f"g_ff_{self.index}", "linear", [p_tab], g_tab)
        mats = [tuple(ca.DM(np.asarray(M, float)) for M in (s.A, s.B, s.C, s.D))
                for s in (self.law.sys, gov.law.sys)]
        nv = self.law.sys.nstates

        def equations(xi, y):
            (Av, Bv, Cv, Dv), (Ag, Bg, Cg, Dg) = mats
            w_pcc, w_r = y[0], y[1]
            xv, xg = xi[:nv], xi[nv:]
            dp = Cv @ xv + Dv @ (w_pcc - 1.0)
            if band > 0.0:
                room = ca.if_else(dp > 0, w_r - d.speed_min, d.speed_max - w_r)
                dp = dp * ca.fmin(ca.fmax(room / band, 0.0), 1.0)
            p_cmd = ca.fmin(ca.fmax(gov.p_set + dp, c.p_min), c.p_max)
            e = w_r - w_of(p_cmd)
            g_ref = g_of(p_cmd) + Cg @ xg + Dg @ e
            rates = ca.vertcat(Av @ xv + Bv @ (w_pcc - 1.0), Ag @ xg + Bg @ e)
            return rates, ca.vertcat(p_cmd, g_ref)

        x0 = np.concatenate([self.law.continuous_state(), gov.law.continuous_state()])
        return NonlinearLaw(len(x0), x0, equations)

    def guard(self, omega_r: float, dp: float) -> float:
        """The speed guard's factor on the VIC's power command ``dp`` at rotor speed
        ``omega_r``.

        Parameters
        ----------
        omega_r : float
            The rotor's speed, pu of synchronous speed.
        dp : float
            The VIC's power command change, pu of the machine base (positive: more power,
            drawn from the rotor's kinetic energy).

        Returns
        -------
        float
            In ``[0, 1]``: 1 more than ``guard_band`` away from the limit ``dp`` drives the
            rotor to (the floor for ``dp > 0``, the ceiling for ``dp < 0``), 0 at the limit,
            linear in between; 1 with ``guard_band = 0``.

        Examples
        --------
        >>> from vsps_toolbox import load_unit
        >>> from vsps_toolbox.controllers import VIC
        >>> vic = VIC(load_unit("paper-250MW"), 1, p_set=0.72)  # speed range 0.85-1.15 pu
        >>> [round(vic.guard(w, dp), 6) for w, dp in ((0.9, 0.1), (0.86, 0.1), (0.86, -0.1),
        ...                                           (0.84, 0.1))]
        [1.0, 0.5, 1.0, 0.0]
        """
        band = self.settings.guard_band
        if band <= 0.0 or dp == 0.0:
            return 1.0
        d = self.unit.dfim
        room = omega_r - d.speed_min if dp > 0 else d.speed_max - omega_r
        return float(min(max(room / band, 0.0), 1.0))

    def linear_equivalent(self, plant=None, x=None, u=None) -> control.StateSpace:
        """The continuous VIC in series with the speed governor and its feedforward
        (``dt = 0``): inputs ``omega_pcc``, ``omega_r[i]``; outputs ``P_ref[i]``, ``G_ref[i]``.

        The feedforward's slopes are taken at the dispatch ``P_set``; the clip of the power
        command is not modelled.

        Parameters
        ----------
        plant : Plant, optional
            Ignored.
        x, u : ndarray, optional
            Ignored.

        Returns
        -------
        control.StateSpace
            The continuous law in deviations, two states (the VIC's filter and the PI's
            integrator).
        """
        gov = vsps_speed_governor(self.unit, self.index, p0=self.governor.p_set)
        return control.interconnect([self.law.sys, gov], inplist=list(self.measurements),
                                    outlist=list(self.outputs), inputs=list(self.measurements),
                                    outputs=list(self.outputs), name=self.name)


def _build(plant, settings: VICSettings, sample_time: float, unit: int) -> VIC:
    """One unit's VIC at its dispatched power command (the registry's builder)."""
    return VIC(plant.units[unit - 1], unit, steady_input(plant, signal("P_ref", unit)),
               settings, sample_time)


_TUNED = resources.files("vsps_toolbox.controllers") / "tuned"

#: The registry's entry of the virtual inertia control.
SPEC = register(ControllerSpec(
    "vic", "virtual inertia control with droop over the speed governor (paper ref. [11])",
    _build, settings=VICSettings, label="VSPS + VIC", color="C1", title="VIC",
    tuning_space=(Dimension("k_vi", 0.0, 30.0, step=3.0), Dimension("k_d", 0.0, 20.0, step=1.5)),
    tuned={"rts": _TUNED / "rts-vic.toml", "calibrated": _TUNED / "calibrated-vic.toml"},
    paper_pct={"fsps": 35.28}, case_study=True))
