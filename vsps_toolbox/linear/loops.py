"""Linear controller models, closed loops and loop margins.

The baseline controllers of :mod:`vsps_toolbox.controllers` are linear laws defined here once
(in deviations from the operating point, named inputs = measurements, named outputs = plant
inputs): the sampled controllers run their ZOH discretization and return them as their
``linear_equivalent``, so that ``control.interconnect`` joins them to
:func:`~.linearize.linearize` by signal name. A discrete controller (the AMPC's unconstrained
law) makes the loop discrete: the plant is sampled with a zero-order hold.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import control
import numpy as np

from ..errors import ParameterError
from ..models.signals import tag
from ..models.turbine import unit_optimum
from ..params import UnitParameters

__all__ = ["fsps_governor", "vsps_speed_governor", "vic", "LinearEquivalent", "closed_loop",
           "LoopMargins", "loop_margins", "loop_transfer", "timebase", "sampled"]


@runtime_checkable
class LinearEquivalent(Protocol):
    """What a controller offers for linear analysis: its linear equivalent at a point
    (:class:`vsps_toolbox.controllers.Controller` implements it)."""

    name: str

    def linear_equivalent(self, plant, x=None, u=None) -> control.StateSpace:
        """Continuous (``dt = 0``) or discrete (``dt = sample_time``) StateSpace from
        measurements to plant inputs, by name."""
        ...


def fsps_governor(unit: UnitParameters, index: int) -> control.StateSpace:
    """PID governor with permanent droop on the gate (continuous, deviations).

    Block diagram::

        e = -d omega_r - r_p dG ;  dG_ref = (k_p + k_i / s) e
    """
    p = unit.fsps
    t = tag(index)
    return control.ss([[0.0]], [[-p.k_i, -p.k_i * p.r_p]], [[1.0]], [[-p.k_p, -p.k_p * p.r_p]],
                      inputs=[f"omega_r{t}", f"G{t}"], outputs=[f"G_ref{t}"],
                      states=[f"gov_int{t}"], name=f"fsps_governor{t}")


def vsps_speed_governor(unit: UnitParameters, index: int, p0: float | None = None,
                        head: float | None = None) -> control.StateSpace:
    """Speed governor of the VSPS unit (continuous, deviations).

    Block diagram::

        dG_ref = -k_p (1 + 1/(t_i s)) (d omega_r - dw*/dP dP_ref) + dG*/dP dP_ref

    With ``p0`` (the operating point's power command, pu) the optimizer's feedforward is kept:
    ``P_ref[i]`` is an input, and the slopes of the optimal speed and gate (from
    :func:`~vsps_toolbox.models.turbine.optimal_point`) carry a power-command change (VIC) into
    the gate and the speed reference. Without it the power command is constant.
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


def vic(index: int, k_vi: float, k_d: float = 0.0, t_f: float = 0.03) -> control.StateSpace:
    """Virtual inertia control with droop, filtered (paper ref. [11]).

    Block diagram::

        dP* = -(k_vi s + k_d) / (t_f s + 1) d omega_pcc
    """
    if not (0 <= k_vi < np.inf and 0 <= k_d < np.inf and 0 < t_f < np.inf):
        raise ParameterError(f"vic: k_vi = {k_vi:g}, k_d = {k_d:g} must be >= 0, t_f = {t_f:g} "
                             "> 0")
    t = tag(index)
    # -(k_vi s + k_d)/(t_f s + 1) = -k_vi/t_f + (k_vi/t_f - k_d)/(t_f s + 1)
    return control.ss([[-1.0 / t_f]], [[1.0 / t_f]], [[k_vi / t_f - k_d]], [[-k_vi / t_f]],
                      inputs=["omega_pcc"], outputs=[f"P_ref{t}"], states=[f"vic_f{t}"],
                      name=f"vic{t}")


def timebase(systems) -> float:
    """The common timebase of a set of systems: 0 if all are continuous, else the one sample
    time of the discrete ones (continuous systems are then sampled at it).

    Raises
    ------
    ParameterError
        If discrete systems with different sample times are mixed.
    """
    dts = {float(s.dt) for s in systems if s.dt not in (0, None)}
    if len(dts) > 1:
        raise ParameterError(f"discrete systems with different sample times {sorted(dts)} s "
                             "cannot share one loop; resample them to one sample time")
    return dts.pop() if dts else 0.0


def sampled(sys: control.StateSpace, dt: float) -> control.StateSpace:
    """``sys`` on the timebase ``dt``: unchanged if it already is, else its ZOH sampling (the
    continuous plant seen by a discrete controller through its hold and its sampler)."""
    if dt == 0.0 or sys.dt == dt:
        return sys
    return control.c2d(sys, dt, "zoh")


def _on_common_timebase(plant_lin, controllers):
    dt = timebase([plant_lin, *controllers])
    return sampled(plant_lin, dt), [sampled(c, dt) for c in controllers]


def closed_loop(plant_lin: control.StateSpace, controllers: list[control.StateSpace],
                inputs: list[str], outputs: list[str]) -> control.StateSpace:
    """Join the plant and controllers by signal name; keep ``inputs`` and ``outputs``.

    With a discrete controller (``dt > 0``) the loop is discrete: the plant and any continuous
    controller are sampled with a zero-order hold at that sample time.
    """
    plant_lin, controllers = _on_common_timebase(plant_lin, controllers)
    syslist = [plant_lin, *controllers]
    driven = {o for c in controllers for o in c.output_labels}
    for name in inputs:
        if name in driven:
            raise ParameterError(f"input {name!r} is driven by a controller")
    sys = control.interconnect(syslist, inplist=inputs, outlist=outputs,
                               inputs=inputs, outputs=outputs, check_unused=False)
    return _plain_state_names(sys, syslist)


def _plain_state_names(sys: control.StateSpace, syslist) -> control.StateSpace:
    """Drop the ``<system>_`` prefixes interconnect puts on state names (ours are unique)."""
    names = []
    for label in sys.state_labels:
        for sub in syslist:
            prefix = f"{sub.name}_"
            if label.startswith(prefix):
                label = label[len(prefix):]
                break
        names.append(label)
    return control.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, states=names,
                      inputs=list(sys.input_labels), outputs=list(sys.output_labels),
                      name=sys.name)


@dataclass(frozen=True)
class LoopMargins:
    """Classical and disk margins of one loop broken at a controller's output.

    Attributes
    ----------
    gm_db : float
        Gain margin, dB (inf if the phase never crosses -180 deg).
    pm_deg : float
        Phase margin, degrees (inf if the gain never crosses 1).
    sm : float
        Stability margin: the smallest distance of the Nyquist curve to -1, ``1/||S||_inf``.
    disk : float
        Symmetric disk margin ``alpha`` (balanced sensitivity); the loop tolerates a gain
        change within ``[(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 - alpha/2)]`` together
        with the matching phase change.
    wc : float
        Gain crossover, rad/s.
    """

    gm_db: float
    pm_deg: float
    sm: float
    disk: float
    wc: float

    def to_dict(self) -> dict[str, float]:
        """JSON shape: ``gm_db``, ``pm_deg``, ``sm``, ``disk``, ``wc``."""
        return {"gm_db": self.gm_db, "pm_deg": self.pm_deg, "sm": self.sm, "disk": self.disk,
                "wc": self.wc}


def loop_transfer(plant_lin: control.StateSpace, controllers: list[control.StateSpace],
                  broken: str | control.StateSpace) -> control.StateSpace:
    """The loop gain ``L`` at one actuator channel, the loop opened there and every other
    channel closed, with the negative-feedback sign convention of python-control's margins.

    Parameters
    ----------
    plant_lin : control.StateSpace
        The linearized plant.
    controllers : list of control.StateSpace
        Linear equivalents of the controllers (continuous, or discrete: the loop is then
        discrete, see :func:`closed_loop`).
    broken : str or control.StateSpace
        The channel to open: a plant input written by one of the controllers (``"G_ref[1]"``),
        or a single-output controller of ``controllers``.

    Returns
    -------
    control.StateSpace
        ``L = -T`` with ``T`` the response of the controller's output on that channel to a
        signal injected at the plant's input of that channel (the same controller's other
        outputs stay closed).
    """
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
    k_open = control.ss(k.A, k.B, k.C, k.D, k.dt, states=list(k.state_labels),
                        inputs=list(k.input_labels),
                        outputs=[opened if o == channel else o for o in k.output_labels],
                        name=f"{k.name}_open")
    others = [c for c in controllers if c is not k]
    t = control.interconnect([plant_lin, *others, k_open], inplist=[channel], outlist=[opened],
                             inputs=[channel], outputs=[channel], check_unused=False)
    return -t


def loop_margins(L: control.StateSpace, omega: np.ndarray | None = None) -> LoopMargins:
    """Gain, phase, stability and disk margins of a SISO loop gain ``L``.

    Computed from the frequency response on a dense grid (default 4000 points over
    ``1e-4 .. 1e3`` rad/s, for a discrete loop up to its Nyquist frequency ``pi / dt``, where
    the response of a real loop is real: a crossing of -180 deg there counts), not from a
    transfer-function polynomial: a plant of some forty states turned
    into polynomials loses its accuracy. A discrete loop's margins are those of its response on
    the unit circle, ``z = exp(j omega dt)``.
    """
    if L.ninputs != 1 or L.noutputs != 1:
        raise ParameterError(f"loop gain must be SISO, got {L.noutputs}x{L.ninputs}")
    if omega is None:
        top = 3.0 if not L.dt else np.log10(np.pi / L.dt)
        omega = np.logspace(-4, top, 4000)
    omega = np.asarray(omega, float)
    if L.dt:
        omega = np.minimum(omega, np.pi / L.dt)
    frd = control.frequency_response(L, omega)
    resp = np.asarray(frd.complex).ravel()
    gm, pm, _, _, wgc, _ = control.stability_margins(control.frd(resp, omega))
    sm = float(np.min(np.abs(1.0 + resp)))
    dm = control.disk_margins(L, omega, skew=0.0)
    alpha = float(np.min(np.asarray(dm[0]))) if isinstance(dm, tuple) else float(np.min(dm))
    gm_db = 20 * np.log10(gm) if np.isfinite(gm) and gm > 0 else float("inf")
    return LoopMargins(float(gm_db), float(pm), sm, alpha,
                       float(wgc) if np.isfinite(wgc) else float("nan"))
