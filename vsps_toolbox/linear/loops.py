"""Linear controller models, closed loops and loop margins.

Each controller of :mod:`vsps_toolbox.controllers` has a continuous linear equivalent here, in
deviations from the operating point, with named inputs (measurements) and outputs (plant inputs),
so that ``control.interconnect`` joins them to :func:`~.linearize.linearize` by signal name.
The AMPC issue fills :class:`LinearEquivalent` for its unconstrained controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import control
import numpy as np

from ..errors import ParameterError
from ..models.turbine import hill_chart_of, optimal_point
from ..params import UnitParameters

__all__ = ["fsps_governor", "vsps_speed_governor", "vic", "LinearEquivalent", "closed_loop",
           "LoopMargins", "loop_margins", "loop_transfer"]


class LinearEquivalent(Protocol):
    """What a controller offers for linear analysis: its linear equivalent at a point."""

    def linear_equivalent(self, plant, x, u) -> control.StateSpace:  # pragma: no cover
        """Continuous (or discrete) StateSpace from measurements to plant inputs, by name."""


def fsps_governor(unit: UnitParameters, index: int) -> control.StateSpace:
    """PID governor with permanent droop on the gate (continuous, deviations).

    Block diagram::

        e = -d omega_r - r_p dG ;  dG_ref = (k_p + k_i / s) e
    """
    p = unit.fsps
    t = f"[{index}]"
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
    t = f"[{index}]"
    if p0 is None:
        return control.ss([[0.0]], [[-g.k_p / g.t_i]], [[1.0]], [[-g.k_p]],
                          inputs=[f"omega_r{t}"], outputs=[f"G_ref{t}"], states=[f"spd_int{t}"],
                          name=f"speed_governor{t}")
    h = unit.hydraulics.h_0 if head is None else head
    step = 1e-6

    def opt(p):
        return optimal_point(p, h, rated_power_pu=unit.rated_power_pu, d_f=unit.shaft.d_f,
                             a_t=unit.hydraulics.a_t, q_nl=unit.hydraulics.q_nl,
                             chart=hill_chart_of(unit))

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
    t = f"[{index}]"
    # -(k_vi s + k_d)/(t_f s + 1) = -k_vi/t_f + (k_vi/t_f - k_d)/(t_f s + 1)
    return control.ss([[-1.0 / t_f]], [[1.0 / t_f]], [[k_vi / t_f - k_d]], [[-k_vi / t_f]],
                      inputs=["omega_pcc"], outputs=[f"P_ref{t}"], states=[f"vic_f{t}"],
                      name=f"vic{t}")


def closed_loop(plant_lin: control.StateSpace, controllers: list[control.StateSpace],
                inputs: list[str], outputs: list[str]) -> control.StateSpace:
    """Join the plant and controllers by signal name; keep ``inputs`` and ``outputs``."""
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
    return control.ss(sys.A, sys.B, sys.C, sys.D, states=names, inputs=list(sys.input_labels),
                      outputs=list(sys.output_labels), name=sys.name)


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
                  broken: control.StateSpace) -> control.StateSpace:
    """The loop gain ``L = -K P`` at the output of ``broken`` (its loop opened, the others
    closed), with the negative-feedback sign convention of python-control's margins."""
    others = [c for c in controllers if c is not broken]
    u_name = list(broken.output_labels)
    produced = set(plant_lin.output_labels) | {o for c in others for o in c.output_labels}
    # a measurement no one produces (a constant power command) has no deviation: drop it
    keep = [k for k, m in enumerate(broken.input_labels) if m in produced]
    meas = [broken.input_labels[k] for k in keep]
    k_loop = control.ss(broken.A, broken.B[:, keep], broken.C, broken.D[:, keep],
                        states=list(broken.state_labels), inputs=meas,
                        outputs=u_name, name=f"{broken.name}_loop")
    inner = control.interconnect([plant_lin, *others], inplist=u_name, outlist=meas,
                                 inputs=u_name, outputs=meas, check_unused=False)
    return -control.series(inner, k_loop)


def loop_margins(L: control.StateSpace, omega: np.ndarray | None = None) -> LoopMargins:
    """Gain, phase, stability and disk margins of a SISO loop gain ``L``.

    Computed from the frequency response on a dense grid (default 4000 points over
    ``1e-4 .. 1e3`` rad/s), not from a transfer-function polynomial: a plant of some forty states
    turned into polynomials loses its accuracy.
    """
    if L.ninputs != 1 or L.noutputs != 1:
        raise ParameterError(f"loop gain must be SISO, got {L.noutputs}x{L.ninputs}")
    omega = np.logspace(-4, 3, 4000) if omega is None else np.asarray(omega, float)
    frd = control.frequency_response(L, omega)
    resp = np.asarray(frd.complex).ravel()
    gm, pm, _, _, wgc, _ = control.stability_margins(control.frd(resp, omega))
    sm = float(np.min(np.abs(1.0 + resp)))
    dm = control.disk_margins(L, omega, skew=0.0)
    alpha = float(np.min(np.asarray(dm[0]))) if isinstance(dm, tuple) else float(np.min(dm))
    gm_db = 20 * np.log10(gm) if np.isfinite(gm) and gm > 0 else float("inf")
    return LoopMargins(float(gm_db), float(pm), sm, alpha,
                       float(wgc) if np.isfinite(wgc) else float("nan"))
