"""Pump-turbine: the optimal operating point and the efficiency surface.

No public pump-turbine hill chart exists for the paper's unit (MODELS.md section 3), so the
toolbox uses an **assumed** smooth efficiency surface whose optimum lies on the published
optimal-point law (Sandia SAND2022-12375)::

    omega_r*(P, H) = 1 + 1.25 (P - 0.8) - 0.25 (H - 0.8) - 0.05
    eta(omega_r, P, H) = max(1 - k_eta (omega_r - omega_r*(P, H))^2, 0.5)

with ``P`` the hydraulic power in pu of the unit's *rated active power* and ``H`` the head in
pu. The guide-vane feedforward ``G*`` is the opening that delivers ``P`` at head ``H`` through
the turbine model itself (``P = a_t H q``, ``q = a_t G sqrt(H)``), so that the feedforward and the
plant agree in steady state.
"""

from __future__ import annotations

import math

import casadi as ca

__all__ = ["optimal_speed", "efficiency", "gate_for_power", "optimal_point"]


def optimal_speed(p_rated_pu, head):
    """``omega_r*`` for a power (pu of rated active power) and head (pu); CasADi or float."""
    return 1.0 + 1.25 * (p_rated_pu - 0.8) - 0.25 * (head - 0.8) - 0.05


#: Floor of the relative efficiency: the quadratic surface is only meant near the optimum.
ETA_MIN = 0.5


def efficiency(omega_r, p_rated_pu, head, k_eta: float):
    """Relative efficiency, 1 on the optimal-point law, floored at :data:`ETA_MIN`."""
    eta = 1.0 - k_eta * (omega_r - optimal_speed(p_rated_pu, head)) ** 2
    return ca.fmax(eta, ETA_MIN) if isinstance(eta, ca.SX | ca.MX) else max(eta, ETA_MIN)


def gate_for_power(p_machine_pu: float, head: float, a_t: float, q_nl: float = 0.0) -> float:
    """Steady gate opening for a mechanical power (pu machine base) at a head, eta = 1."""
    q = p_machine_pu / (a_t * head) + q_nl
    return q / (a_t * math.sqrt(head))


def gate_for_power_ca(p_machine_pu, head, a_t: float, q_nl: float = 0.0):
    """:func:`gate_for_power` on CasADi expressions."""
    q = p_machine_pu / (a_t * head) + q_nl
    return q / (a_t * ca.sqrt(head))


def optimal_point(p_e: float, head: float, *, rated_power_pu: float, d_f: float, a_t: float,
                  q_nl: float = 0.0) -> tuple[float, float, float]:
    """``(omega_r*, G*, P_m)`` for an electrical power ``p_e`` (pu machine base) at a head.

    The law is evaluated at the hydraulic power ``P_m = p_e + d_f omega_r*^2`` (the friction
    loss depends on the speed): a fixed point, solved by iteration (a contraction:
    ``d_f`` is small).
    """
    w = optimal_speed(p_e / rated_power_pu, head)
    for _ in range(60):
        w_new = optimal_speed((p_e + d_f * w**2) / rated_power_pu, head)
        if abs(w_new - w) < 1e-15:
            break
        w = w_new
    pm = p_e + d_f * w**2
    return w, gate_for_power(pm, head, a_t, q_nl), pm
