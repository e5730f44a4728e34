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


def vsps_speed_governor(unit: UnitParameters, index: int) -> control.StateSpace:
    """Speed governor of the VSPS unit at a constant power command (continuous, deviations).

    Block diagram::

        dG_ref = -k_p (1 + 1/(t_i s)) d omega_r
    """
    g = unit.speed_governor
    t = f"[{index}]"
    return control.ss([[0.0]], [[-g.k_p / g.t_i]], [[1.0]], [[-g.k_p]],
                      inputs=[f"omega_r{t}"], outputs=[f"G_ref{t}"], states=[f"spd_int{t}"],
                      name=f"speed_governor{t}")


def vic(index: int, k_vi: float, k_d: float = 0.0, t_f: float = 0.03) -> control.StateSpace:
    """Virtual inertia control with droop, filtered (paper ref. [11]).

    Block diagram::

        dP* = -(k_vi s + k_d) / (t_f s + 1) d omega_pcc
    """
    if k_vi < 0 or k_d < 0 or t_f <= 0:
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
    meas = list(broken.input_labels)
    inner = control.interconnect([plant_lin, *others], inplist=u_name, outlist=meas,
                                 inputs=u_name, outputs=meas, check_unused=False)
    return -control.series(inner, broken)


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
