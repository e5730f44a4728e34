"""Dynamic blocks, each adding its states and equations to a :class:`~.core.ModelBuilder`.

Every block is a function ``block(b, tag, inputs..., params) -> outputs``; ``tag`` is
appended to every name it declares (``"[1]"`` for unit 1). Limits are written with
smooth-free CasADi ``fmin``/``fmax``/``if_else``: a stiff variable-step integrator
handles the corners.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator, Sequence

import casadi as ca

from ..params.plant import (
    ConverterParameters,
    HydraulicParameters,
    ServoParameters,
    ShaftParameters,
)
from .core import ModelBuilder

__all__ = ["clip", "stop", "smoothed", "servo", "penstock", "turbine_power", "vsps_shaft", "power_loop",
           "low_order_reheat", "tgov1", "ieeeg1", "hygov", "battery", "lag"]


_SMOOTHING: contextvars.ContextVar[float] = contextvars.ContextVar("smoothing", default=0.0)


@contextlib.contextmanager
def smoothed(width: float) -> Iterator[None]:
    """Build blocks whose limits (:func:`clip`, :func:`stop`) are smooth, for an optimizer.

    Inside the ``with`` block, ``min(a, b)`` becomes ``(a + b - sqrt((a - b)^2 + w^2))/2``
    (and ``max`` likewise): at most ``w/2`` from the exact corner, and equal to it up to
    ``w^2 / (4 |a - b|)`` away from it. ``w`` is ``width`` in the clipped quantity's units for
    :func:`clip`, and in the state's for :func:`stop` (``width / T_STOP`` in its rate).
    Newton-type solvers (IPOPT in the performance bound) need continuous derivatives; the
    simulator uses the exact corners.
    """
    if not width >= 0:
        raise ValueError(f"width = {width!r} must be >= 0")
    token = _SMOOTHING.set(float(width))
    try:
        yield
    finally:
        _SMOOTHING.reset(token)


def _min(a, b, scale: float = 1.0):
    w = _SMOOTHING.get() * scale
    return ca.fmin(a, b) if w == 0.0 else 0.5 * (a + b - ca.sqrt((a - b) ** 2 + w * w))


def _max(a, b, scale: float = 1.0):
    w = _SMOOTHING.get() * scale
    return ca.fmax(a, b) if w == 0.0 else 0.5 * (a + b + ca.sqrt((a - b) ** 2 + w * w))


def clip(x, lo, hi):
    """``min(max(x, lo), hi)`` (smooth inside :func:`smoothed`)."""
    return _min(_max(x, lo), hi)


#: Time constant (s) with which a limited state approaches its limit: the limit enters the
#: right-hand side continuously (a discontinuous stop makes a stiff solver chatter).
T_STOP = 1e-3


def stop(rate, x, lo=None, hi=None):
    """Limit ``dx/dt = rate`` so that ``x`` stays in ``[lo, hi]`` without winding up.

    ``clip(rate, (lo - x)/T_STOP, (hi - x)/T_STOP)``: away from a limit nothing changes; at
    the limit the state cannot move outward (anti-windup), and the right-hand side stays
    continuous.
    """
    if lo is not None:
        rate = _max(rate, (lo - x) / T_STOP, 1.0 / T_STOP)
    if hi is not None:
        rate = _min(rate, (hi - x) / T_STOP, 1.0 / T_STOP)
    return rate


def lag(b: ModelBuilder, name: str, u, t: float | ca.SX, x0: float = 0.0, lo=None, hi=None):
    """First-order lag ``1/(t s + 1)`` with an optional non-windup state limit.

    Block diagram::

        u --> [ 1/(t s+1) ] --> x      (x held in [lo, hi]; it never winds up beyond)
    """
    x = b.state(name, x0)
    b.ode(name, stop((u - x) / t, x, lo, hi))
    return x


def servo(b: ModelBuilder, tag: str, g_cmd, p: ServoParameters, g0: float):
    """Guide-vane servo with rate and position limits (anti-windup).

    Block diagram::

        G_cmd -(+)-> [ k_a/(t_a s+1) ] -> v -> [rate limit] -> [1/s, travel limit] -> G
                ^-------------------------------------------------------------|

    The velocity lags a rate-limited command, so it stays within the rate limit; the
    position stays within its travel (:func:`stop`): at a limit, a command pushing outward
    leaves the state where it is.
    """
    v = b.state(f"gv{tag}", 0.0)
    g = b.state(f"G{tag}", g0)
    rate = b.param(f"servo_rate{tag}", p.rate_max)
    # the velocity lags a rate-limited command, so it never exceeds the rate limit
    b.ode(f"gv{tag}", (clip(p.k_a * (g_cmd - g), -rate, rate) - v) / p.t_a)
    dg = stop(v, g, p.g_min, p.g_max)
    b.ode(f"G{tag}", dg)
    b.output(f"G{tag}", g)
    b.output(f"G_rate{tag}", dg)
    return g


def penstock(b: ModelBuilder, tags: Sequence[str], gates, p: HydraulicParameters,
             q0: Sequence[float]):
    """Rigid water columns of ``n`` units on one shared conduit.

    Block diagram::

        T_W dq/dt = h_0 1 - f_pc (sum q)^2 1 - f_p q^2 - h,    h_i = (q_i / (a_t G_i))^2
        T_W = t_w I + t_wc 1 1^T

    Returns the flows and the heads at the turbines (outputs ``q[i]``, ``h[i]``).
    """
    n = len(tags)
    q = [b.state(f"q{t}", q0[i]) for i, t in enumerate(tags)]
    t_w = b.param("t_w", p.t_w)
    t_wc = b.param("t_wc", p.t_wc)
    h0 = b.param("h_0", p.h_0)
    total = sum(q)
    heads = [(q[i] / (p.a_t * ca.fmax(gates[i], 1e-3))) ** 2 for i in range(n)]
    rhs = ca.vertcat(*[h0 - p.f_pc * total**2 - p.f_p * q[i] ** 2 - heads[i] for i in range(n)])
    T = t_w * ca.SX.eye(n) + t_wc * ca.SX.ones(n, n)
    dq = ca.solve(T, rhs)
    for i, t in enumerate(tags):
        b.ode(f"q{t}", dq[i])
        b.output(f"q{t}", q[i])
        b.output(f"h{t}", heads[i])
    return q, heads


def turbine_power(q, h, gate, p: HydraulicParameters, d_t: float, domega, eta=1.0):
    """Mechanical power ``P_m = eta a_t h (q - q_nl) - d_t G domega`` (IEEE WG 1992 form)."""
    return eta * p.a_t * h * (q - p.q_nl) - d_t * gate * domega


def vsps_shaft(b: ModelBuilder, tag: str, w, p_m, p_e, p: ShaftParameters) -> None:
    """Rotor swing of the doubly-fed unit, torque form, for a declared speed state ``w``.

    Block diagram::

        2 H d omega_r/dt = (P_m - P_e) / omega_r - d_f omega_r

    (``w`` is declared by the caller because ``P_m`` depends on it through the efficiency.)
    """
    b.ode(f"omega_r{tag}", ((p_m - p_e) / w - p.d_f * w) / (2.0 * p.h))
    b.output(f"omega_r{tag}", w)


def power_loop(b: ModelBuilder, tag: str, p_cmd, t_p: float, p: ConverterParameters,
               p0: float):
    """Closed power loop of the converter-fed machine with the converter's limits.

    Block diagram::

        P* -> [clip p_min..p_max] -> [ 1/(t_p s+1) ] -> P_e
    """
    return lag(b, f"P_e{tag}", clip(p_cmd, p.p_min, p.p_max), t_p, p0)


def low_order_reheat(b: ModelBuilder, tag: str, domega, r: float, k_m: float, f_h: float,
                     t_r: float):
    """Anderson-Mirheydar low-order reheat turbine-governor, deviation form.

    Block diagram::

        dP_m = -(k_m / r) (1 + f_h t_r s) / (1 + t_r s) domega
    """
    u = -(k_m / r) * domega
    y = lag(b, f"reheat{tag}", u, t_r)
    return y + f_h * (u - y)


def tgov1(b: ModelBuilder, tag: str, domega, r: float, t1: float, t2: float, t3: float,
          dv_min: float, dv_max: float):
    """TGOV1 steam governor, deviation form (valve limits as deviations from the dispatch).

    Block diagram::

        -domega/r -> [ 1/(t1 s+1), limited ] -> dP_v -> [ (1+t2 s)/(1+t3 s) ] -> dP_m
    """
    pv = lag(b, f"tgov_v{tag}", -domega / r, t1, lo=dv_min, hi=dv_max)
    z = lag(b, f"tgov_z{tag}", pv, t3)
    return z + (t2 / t3) * (pv - z)


def ieeeg1(b: ModelBuilder, tag: str, domega, *, k: float, t3: float, u_o: float, u_c: float,
           t4: float, k1: float, t5: float, k3: float, t6: float, k5: float, dv_min: float,
           dv_max: float):
    """IEEEG1 steam governor and turbine (tandem reheat), deviation form.

    Block diagram::

        -k domega -(+)-> [1/t3, rate u_c..u_o, travel dv_min..dv_max] -> dP_gv
                   ^--------------------------------------------|
        dP_gv -> [1/(t4 s+1)] -> x4 -> [1/(t5 s+1)] -> x5 -> [1/(t6 s+1)] -> x6
        dP_m = k1 x4 + k3 x5 + k5 x6

    The valve position stays within its travel (deviations from the dispatch) and its speed
    within ``[u_c, u_o]`` (pu/s); in steady state ``dP_m = -k (k1 + k3 + k5) domega``.
    """
    gv = b.state(f"g1_gv{tag}")
    b.ode(f"g1_gv{tag}", stop(clip((-k * domega - gv) / t3, u_c, u_o), gv, dv_min, dv_max))
    x4 = lag(b, f"g1_x4{tag}", gv, t4)
    x5 = lag(b, f"g1_x5{tag}", x4, t5)
    x6 = lag(b, f"g1_x6{tag}", x5, t6)
    return k1 * x4 + k3 * x5 + k5 * x6


def hygov(b: ModelBuilder, tag: str, domega, *, r: float, r_t: float, t_r: float, t_f: float,
          t_g: float, velm: float, g_max: float, g_min: float, t_w: float, a_t: float,
          d_turb: float, q_nl: float, p0: float):
    """HYGOV hydro governor and turbine (absolute form, per unit of the group's capacity).

    Block diagram::

        e = -domega - r c ; t_f de_f/dt = e - e_f ; c = x_i + e_f / r_t ; dx_i/dt = e_f/(r_t t_r)
        t_g dg/dt = c - g (rate velm, travel [g_min, g_max]) ; t_w dq/dt = 1 - (q/g)^2
        P_m = a_t h (q - q_nl) - d_turb g domega

    Starts in equilibrium at mechanical power ``p0``. Returns ``P_m``.
    """
    # equilibrium: h = 1, q = p0/a_t + q_nl, g = q, c = g, e = 0 -> x_i = g + ... with r c = -domega
    q0 = p0 / a_t + q_nl
    g0 = q0
    c0 = g0
    xi0 = c0  # e_f = 0
    e_f = b.state(f"hygov_e{tag}", 0.0)
    x_i = b.state(f"hygov_x{tag}", xi0)
    g = b.state(f"hygov_g{tag}", g0)
    q = b.state(f"hygov_q{tag}", q0)
    c = x_i + e_f / r_t
    e = -domega - r * (c - c0)
    b.ode(f"hygov_e{tag}", (e - e_f) / t_f)
    b.ode(f"hygov_x{tag}", e_f / (r_t * t_r))
    b.ode(f"hygov_g{tag}", stop(clip((c - g) / t_g, -velm, velm), g, g_min, g_max))
    h = (q / ca.fmax(g, 1e-3)) ** 2
    b.ode(f"hygov_q{tag}", (1.0 - h) / t_w)
    return a_t * h * (q - q_nl) - d_turb * g * domega


def battery(b: ModelBuilder, tag: str, domega, r_b: float, t_b: float, p_lim: float):
    """Battery with droop and a converter lag, deviation form.

    Block diagram::

        dP_b = -(1/r_b) domega / (1 + t_b s),  |dP_b| <= p_lim
    """
    return lag(b, f"battery{tag}", -domega / r_b, t_b, lo=-p_lim, hi=p_lim)
