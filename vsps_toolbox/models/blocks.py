"""Dynamic blocks, each adding its states and equations to a :class:`vsps_toolbox.models.ModelBuilder`.

A dynamic block is a function ``block(b, tag, inputs..., params) -> output``; ``tag`` is
appended to every name it declares (``"[1]"`` for unit 1, ``"[nuclear]"`` for a group), and
its output is a CasADi expression (:func:`lag` takes the full state name instead of a tag;
:func:`clip`, :func:`stop` and :func:`turbine_power` are plain expressions that declare
nothing). Per-unit bases: the unit blocks (:func:`servo`, :func:`penstock`,
:func:`turbine_power`, :func:`vsps_shaft`, :func:`power_loop`) work on the machine base of the
unit; the group blocks (:func:`tgov1`, :func:`ieeeg1`, :func:`hygov`,
:func:`low_order_reheat`, :func:`battery`) on the group's capacity (its power base, MW), their
speed input ``domega`` being the grid's frequency deviation in pu of the nominal frequency.
:func:`vsps_toolbox.models.grid.add_group_response` scales a group's output to the 100 MVA
system base.

Limits are exact (non-smooth) CasADi ``fmin``/``fmax`` corners, which the stiff
variable-step integrator handles; inside :func:`smoothed` they are built with smooth corners
for optimizers that need continuous derivatives.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator, Sequence

import casadi as ca

from ..errors import ParameterError
from ..params.plant import (
    ConverterParameters,
    HydraulicParameters,
    ServoParameters,
    ShaftParameters,
)
from .core import ModelBuilder

__all__ = ["clip", "stop", "smoothed", "servo", "penstock", "turbine_power", "vsps_shaft", "power_loop",
           "low_order_reheat", "tgov1", "ieeeg1", "ieeeg1_fractions", "hygov", "gast",
           "converter_droop", "lag"]


_SMOOTHING: contextvars.ContextVar[float] = contextvars.ContextVar("smoothing", default=0.0)


@contextlib.contextmanager
def smoothed(width: float) -> Iterator[None]:
    """Build blocks whose limits (:func:`clip`, :func:`stop`) are smooth, for an optimizer.

    A context manager: inside the ``with`` block, ``min(a, b)`` becomes
    ``(a + b - sqrt((a - b)^2 + w^2))/2`` (and ``max`` likewise): at most ``w/2`` from the
    exact corner, and equal to it up to ``w^2 / (4 |a - b|)`` away from it. Newton-type
    solvers (IPOPT in the performance bound) need continuous derivatives; the simulator uses
    the exact corners. Only expressions built inside the block are smooth; the setting is
    restored on leaving it (also on an error).

    Parameters
    ----------
    width : float
        ``w``, in the clipped quantity's units for :func:`clip`, and in the state's for
        :func:`stop` (``width / T_STOP`` in its rate); 0 gives the exact corners.

    Yields
    ------
    None
        Nothing; blocks built inside the ``with`` block are smooth.

    Raises
    ------
    ValueError
        If ``width`` is negative or NaN.

    Examples
    --------
    >>> from vsps_toolbox.models.blocks import clip, smoothed
    >>> clip(1.0, 0.0, 1.0)
    1.0
    >>> with smoothed(0.1):
    ...     round(clip(1.0, 0.0, 1.0), 4)  # about w/2 below the exact corner
    0.9512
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
    """``min(max(x, lo), hi)`` (smooth inside :func:`smoothed`).

    Parameters
    ----------
    x : casadi.SX or float
        The value to limit.
    lo, hi : casadi.SX or float
        The lower and upper limits (``lo <= hi``), in the units of ``x``.

    Returns
    -------
    casadi.SX or float
        ``x`` held in ``[lo, hi]``; a float for float arguments outside :func:`smoothed`.

    Examples
    --------
    >>> from vsps_toolbox.models.blocks import clip
    >>> clip(1.5, 0.0, 1.0), clip(-0.2, 0.0, 1.0), clip(0.4, 0.0, 1.0)
    (1.0, 0.0, 0.4)
    """
    return _min(_max(x, lo), hi)


#: Time constant (s) with which a limited state approaches its limit: the limit enters the
#: right-hand side continuously (a discontinuous stop makes a stiff solver chatter).
T_STOP = 1e-3


def stop(rate, x, lo=None, hi=None):
    """Limit ``dx/dt = rate`` so that ``x`` stays in ``[lo, hi]`` without winding up.

    ``clip(rate, (lo - x)/T_STOP, (hi - x)/T_STOP)``, with ``T_STOP`` = 1 ms: away from a
    limit nothing changes; at the limit the state cannot move outward (anti-windup), beyond
    it it returns with the time constant ``T_STOP``, and the right-hand side stays continuous.

    Parameters
    ----------
    rate : casadi.SX or float
        The unlimited derivative ``dx/dt`` (units of ``x`` per s).
    x : casadi.SX or float
        The state.
    lo, hi : casadi.SX or float, optional
        The state's limits, in its units; ``None`` (default): no limit on that side.

    Returns
    -------
    casadi.SX or float
        The limited derivative, units of ``x`` per s.

    Examples
    --------
    >>> from vsps_toolbox.models.blocks import stop
    >>> stop(-1.0, 0.5, lo=0.0)  # inside the range: unchanged
    -1.0
    >>> stop(-1.0, 0.0, lo=0.0)  # at the lower limit: cannot move further down
    0.0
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

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    name : str
        The state's full name (the caller appends the tag, ``"P_e[1]"``).
    u : casadi.SX
        The lag's input, in the units of ``x``.
    t : float or casadi.SX
        Time constant, s (> 0).
    x0 : float, optional
        Initial state, default 0.
    lo, hi : casadi.SX or float, optional
        Limits of the state (:func:`stop`); ``None`` (default): none.

    Returns
    -------
    casadi.SX
        The state ``x``.

    Examples
    --------
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import lag
    >>> b = ModelBuilder("lag")
    >>> x = lag(b, "x", b.input("u", 1.0), 0.5, hi=0.8)
    >>> m = b.build()
    >>> m.states, float(m.f(0.0, 1.0, m.p0)), round(float(m.f(0.8, 1.0, m.p0)), 6)
    (['x'], 2.0, 0.0)
    """
    x = b.state(name, x0)
    b.ode(name, stop((u - x) / t, x, lo, hi))
    return x


def servo(b: ModelBuilder, tag: str, g_cmd, p: ServoParameters, g0: float):
    """Guide-vane servo with rate and position limits (anti-windup), machine base.

    Block diagram::

        G_cmd -(+)-> [ k_a ] -> [ clip +-rate ] -> [ 1/(t_a s+1) ] -> v -> [ 1/s, g_min..g_max ] -> G
               -^                                                                                |
                +--------------------------------------------------------------------------------+

    The velocity ``v`` lags a rate-limited command, so it stays within the rate limit; the
    position stays within its travel (:func:`stop`): at a limit, a command pushing outward
    leaves the state where it is. Declares the states ``gv{tag}`` (``v``, pu/s) and
    ``G{tag}``, the parameter ``servo_rate{tag}`` (= ``p.rate_max``) and the outputs
    ``G{tag}`` and ``G_rate{tag}`` (``dG/dt``, pu/s).

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The unit's tag, ``"[1]"``.
    g_cmd : casadi.SX
        Gate command ``G_ref``, pu of full opening.
    p : ServoParameters
        The unit's ``[servo]`` table (``k_a`` 1/s, ``t_a`` s, ``rate_max`` pu/s,
        ``g_min``, ``g_max`` pu).
    g0 : float
        Initial gate opening, pu (the velocity starts at 0).

    Returns
    -------
    casadi.SX
        The gate opening ``G``, pu.

    Examples
    --------
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import servo
    >>> from vsps_toolbox.params.plant import ServoParameters
    >>> b = ModelBuilder("servo")
    >>> g = servo(b, "[1]", b.input("G_ref[1]", 0.8), ServoParameters(), 0.7)
    >>> m = b.build()
    >>> m.states, m.outputs
    (['gv[1]', 'G[1]'], ['G[1]', 'G_rate[1]'])
    >>> [round(float(v), 4) for v in m.f(m.x0, m.u0, m.p0).nonzeros()]  # rate-limited
    [2.0, 0.0]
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
    """Rigid water columns of ``n`` units on one shared conduit, machine base.

    Block diagram::

        T_W dq/dt = h_0 1 - f_pc (sum q)^2 1 - f_p q^2 - h,    h_i = (q_i / (a_t G_i))^2
        T_W = t_w I + t_wc 1 1^T

    (``G_i`` floored at 1e-3 in the head.) Declares the states ``q{tag}``, the parameters
    ``t_w``, ``t_wc``, ``h_0`` (shared, untagged) and the outputs ``q{tag}``, ``h{tag}``.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tags : sequence of str
        The units' tags, ``["[1]", "[2]"]``.
    gates : sequence of casadi.SX
        The units' gate openings ``G_i``, pu.
    p : HydraulicParameters
        The shared ``[hydraulics]`` table (``t_w``, ``t_wc`` s; ``h_0``, ``f_p``, ``f_pc``,
        ``q_nl`` pu; ``a_t``).
    q0 : sequence of float
        Initial flows, pu.

    Returns
    -------
    tuple of (list of casadi.SX, list of casadi.SX)
        The flows ``q_i`` and the net heads at the turbines ``h_i``, pu.

    Examples
    --------
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import penstock
    >>> from vsps_toolbox.params.plant import HydraulicParameters
    >>> b = ModelBuilder("penstock")
    >>> gates = [b.input("G[1]", 0.7), b.input("G[2]", 0.7)]
    >>> q, h = penstock(b, ["[1]", "[2]"], gates, HydraulicParameters(), [0.6, 0.6])
    >>> m = b.build()
    >>> {k: round(v, 4) for k, v in m.outputs_of(m.x0, m.u0).items()}
    {'q[1]': 0.6, 'h[1]': 0.7347, 'q[2]': 0.6, 'h[2]': 0.7347}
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
    """Mechanical power ``P_m = eta a_t h (q - q_nl) - d_t G domega`` (IEEE WG 1992 form).

    Parameters
    ----------
    q : casadi.SX or float
        Flow, pu.
    h : casadi.SX or float
        Net head at the turbine, pu.
    gate : casadi.SX or float
        Gate opening ``G``, pu.
    p : HydraulicParameters
        The ``[hydraulics]`` table (``a_t``, ``q_nl``).
    d_t : float
        Turbine damping, pu power per pu speed deviation.
    domega : casadi.SX or float
        Speed deviation from the steady speed, pu.
    eta : casadi.SX or float, optional
        Relative efficiency of the hill chart, default 1.

    Returns
    -------
    casadi.SX or float
        ``P_m``, pu of the machine base.

    Examples
    --------
    >>> from vsps_toolbox.models.blocks import turbine_power
    >>> from vsps_toolbox.params.plant import HydraulicParameters
    >>> turbine_power(0.8, 0.95, 0.82, HydraulicParameters(), d_t=0.0, domega=0.0, eta=0.98)
    0.7448
    """
    return eta * p.a_t * h * (q - p.q_nl) - d_t * gate * domega


def vsps_shaft(b: ModelBuilder, tag: str, w, p_m, p_e, p: ShaftParameters) -> None:
    """Rotor swing of the doubly-fed unit, torque form, for a declared speed state ``w``.

    Block diagram::

        2 H d omega_r/dt = (P_m - P_e) / omega_r - d_f omega_r

    (``w`` is declared by the caller because ``P_m`` depends on it through the efficiency.)
    Sets the equation of the state ``omega_r{tag}`` and declares it as an output.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The unit's tag, ``"[1]"``.
    w : casadi.SX
        The declared state ``omega_r{tag}``, rotor speed in pu of synchronous speed.
    p_m, p_e : casadi.SX
        Mechanical and electrical power, pu of the machine base.
    p : ShaftParameters
        The ``[shaft]`` table (``h`` s on the machine base, ``d_f`` pu).

    Examples
    --------
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import vsps_shaft
    >>> from vsps_toolbox.params.plant import ShaftParameters
    >>> b = ModelBuilder("shaft")
    >>> w = b.state("omega_r[1]", 0.9)
    >>> vsps_shaft(b, "[1]", w, b.input("P_m[1]", 0.8), b.input("P_e[1]", 0.7), ShaftParameters())
    >>> m = b.build()
    >>> round(float(m.f(m.x0, m.u0, m.p0)), 4)  # d omega_r/dt, pu/s
    0.0189
    """
    b.ode(f"omega_r{tag}", ((p_m - p_e) / w - p.d_f * w) / (2.0 * p.h))
    b.output(f"omega_r{tag}", w)


def power_loop(b: ModelBuilder, tag: str, p_cmd, t_p: float, p: ConverterParameters,
               p0: float):
    """Closed power loop of the converter-fed machine with the converter's limits.

    Block diagram::

        P* -> [clip p_min..p_max] -> [ 1/(t_p s+1) ] -> P_e

    Declares the state ``P_e{tag}``.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The unit's tag, ``"[1]"``.
    p_cmd : casadi.SX
        Power command ``P*`` (``P_ref``), pu of the machine base.
    t_p : float
        Closed-loop time constant, s.
    p : ConverterParameters
        The ``[converter]`` table (``p_min``, ``p_max`` pu of the machine base).
    p0 : float
        Initial power, pu of the machine base.

    Returns
    -------
    casadi.SX
        ``P_e``, pu of the machine base.

    Examples
    --------
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import power_loop
    >>> from vsps_toolbox.params.plant import ConverterParameters
    >>> b = ModelBuilder("loop")
    >>> pe = power_loop(b, "[1]", b.input("P_ref[1]", 1.2), 0.05, ConverterParameters(), 0.7)
    >>> m = b.build()
    >>> round(float(m.f(m.x0, m.u0, m.p0)), 4)  # toward p_max = 1.05, not 1.2
    7.0
    """
    return lag(b, f"P_e{tag}", clip(p_cmd, p.p_min, p.p_max), t_p, p0)


def low_order_reheat(b: ModelBuilder, tag: str, domega, r: float, k_m: float, f_h: float,
                     t_r: float):
    """Anderson-Mirheydar low-order reheat turbine-governor, deviation form.

    Block diagram::

        domega -> [ -k_m/r ] -> u -> [ 1/(t_r s+1) ] -> y ;   dP_m = y + f_h (u - y)

        i.e. dP_m = -(k_m / r) (1 + f_h t_r s) / (1 + t_r s) domega

    Declares the state ``reheat{tag}`` (``y``). No limits.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The group's tag, ``"[nuclear]"``.
    domega : casadi.SX
        Frequency deviation, pu of the nominal frequency.
    r : float
        Droop, pu speed per pu of the group's capacity.
    k_m : float
        Mechanical power gain (pu).
    f_h : float
        Fraction of the power from the high-pressure turbine.
    t_r : float
        Reheat time constant, s.

    Returns
    -------
    casadi.SX
        ``dP_m``, pu of the group's capacity (steady-state gain ``-k_m / r``).

    Examples
    --------
    >>> import numpy as np
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import low_order_reheat
    >>> b = ModelBuilder("reheat")
    >>> _ = b.output("dP", low_order_reheat(b, "[g]", b.input("domega"), 0.05, 0.95, 0.3, 8.0))
    >>> _, _, A, B, C, D = b.build().linearization([0.0], [0.0])
    >>> round((D - C @ np.linalg.solve(A, B)).item(), 4)  # steady-state gain, -k_m/r
    -19.0
    """
    u = -(k_m / r) * domega
    y = lag(b, f"reheat{tag}", u, t_r)
    return y + f_h * (u - y)


def _lag_or_pass(b: ModelBuilder, name: str, u, t: float, **limits):
    """``lag`` for ``t > 0``; ``u`` itself for a stage with no time constant."""
    return lag(b, name, u, t, **limits) if t > 0 else u


def tgov1(b: ModelBuilder, tag: str, domega, *, R: float, T1: float, T2: float, T3: float,
          VMAX: float, VMIN: float, Dt: float, p0: float):
    """TGOV1 steam governor and reheat turbine (PSS/E and ANDES ``TGOV1``), deviation form.

    Block diagram (per unit of the governor's base, the group's capacity)::

        -domega/R -> [ 1/(T1 s+1), VMIN..VMAX ] -> P_v -> [ (1+T2 s)/(1+T3 s) ] -(+)-> P_m
                                                                  -Dt domega -^

    The valve limits ``VMIN``, ``VMAX`` are absolute valve positions (the lag's non-windup
    limits, ``VMIN - p0 .. VMAX - p0`` as deviations from the dispatch ``p0``); ``Dt`` is the
    turbine damping. The lead-lag is a lag ``z = dP_v/(T3 s+1)`` with ``dP_m = z + (T2/T3)
    (dP_v - z)``. Declares the states ``tgov_v{tag}`` (``dP_v``) and ``tgov_z{tag}``. In
    steady state ``dP_m = -(1/R + Dt) domega``.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The group's tag, ``"[nuclear]"``.
    domega : casadi.SX
        Frequency deviation, pu of the nominal frequency.
    R : float
        Permanent droop, pu speed per pu power.
    T1 : float
        Valve time constant, s (> 0).
    T2, T3 : float
        Lead and lag time constants of the reheater, s (``T3 > 0``).
    VMAX, VMIN : float
        Valve position limits, pu of the governor's base.
    Dt : float
        Turbine damping, pu power per pu speed.
    p0 : float
        Dispatch (valve position in steady state), pu of the governor's base.

    Returns
    -------
    casadi.SX
        ``dP_m``, the deviation of the mechanical power from ``p0``, pu of the group's
        capacity.

    Examples
    --------
    >>> import numpy as np
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import tgov1
    >>> b = ModelBuilder("tgov1")
    >>> dp = tgov1(b, "[g]", b.input("domega"), R=0.05, T1=0.5, T2=3.0, T3=10.0, VMAX=1.0,
    ...            VMIN=0.0, Dt=0.5, p0=0.9)
    >>> _ = b.output("dP", dp)
    >>> m = b.build()
    >>> _, _, A, B, C, D = m.linearization(m.x0, m.u0)
    >>> m.states, round((D - C @ np.linalg.solve(A, B)).item(), 4)  # -(1/R + Dt)
    (['tgov_v[g]', 'tgov_z[g]'], -20.5)
    """
    pv = lag(b, f"tgov_v{tag}", -domega / R, T1, lo=VMIN - p0, hi=VMAX - p0)
    z = lag(b, f"tgov_z{tag}", pv, T3)
    return z + (T2 / T3) * (pv - z) - Dt * domega


def ieeeg1_fractions(K: dict[str, float]) -> dict[str, float]:
    """IEEEG1's stage fractions K1 to K8 normalized to sum 1 (as ANDES and PSS/E do).

    Parameters
    ----------
    K : dict of str to float
        ``K1`` to ``K8`` (missing ones 0).

    Returns
    -------
    dict of str to float
        Each divided by their sum.

    Raises
    ------
    ParameterError
        If they do not sum to a positive number.

    Examples
    --------
    >>> from vsps_toolbox.models.blocks import ieeeg1_fractions
    >>> ieeeg1_fractions({"K1": 0.3, "K3": 0.3, "K5": 0.4, "K7": 0.5})["K7"]
    0.3333333333333333
    """
    keys = [f"K{i}" for i in range(1, 9)]
    total = sum(float(K.get(k, 0.0)) for k in keys)
    if not total > 0:
        raise ParameterError(f"IEEEG1: K1 + ... + K8 = {total:g}: must be > 0")
    return {k: float(K.get(k, 0.0)) / total for k in keys}


def ieeeg1(b: ModelBuilder, tag: str, domega, *, K: float, T1: float, T2: float, T3: float,
           UO: float, UC: float, PMAX: float, PMIN: float, T4: float, T5: float, T6: float,
           T7: float, K1: float, K2: float, K3: float, K4: float, K5: float, K6: float,
           K7: float, K8: float, p0: float):
    """IEEEG1 steam governor and turbine (PSS/E and ANDES ``IEEEG1``), deviation form.

    Block diagram (per unit of the governor's base)::

        -domega -> [ K (1 + T2 s)/(1 + T1 s) ] -(+)-> [1/T3, rate UC..UO] -> [1/s, PMIN..PMAX] -> gv
                                                -^                                                 |
                                                 +-------------------------------------------------+
        gv -> [1/(T4 s+1)] -> x4 -> [1/(T5 s+1)] -> x5 -> [1/(T6 s+1)] -> x6 -> [1/(T7 s+1)] -> x7
        dP_m = (K1 + K2) x4 + (K3 + K4) x5 + (K5 + K6) x6 + (K7 + K8) x7   (K1..K8 normalized)

    Both shafts' power (high pressure ``K1, K3, K5, K7``, low pressure ``K2, K4, K6, K8``) is
    the group's: a single-bus grid receives them at one bus. The fractions are normalized to
    sum 1 (:func:`ieeeg1_fractions`), as ANDES and PSS/E do, so the steady state is
    ``dP_m = -K domega``. The valve position ``gv`` stays within ``PMIN .. PMAX`` (absolute,
    pu) and its speed within ``UC .. UO`` (pu/s). A stage with zero time constant passes its
    input through; ``T1 = 0`` needs ``T2 = 0``. Declares the states ``g1_ll{tag}`` (if
    ``T1 > 0``), ``g1_gv{tag}``, and ``g1_x4{tag}`` .. ``g1_x7{tag}`` (those with a time
    constant).

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The group's tag, ``"[coal]"``.
    domega : casadi.SX
        Frequency deviation, pu of the nominal frequency.
    K : float
        Governor gain (the inverse droop), pu power per pu speed.
    T1, T2 : float
        Lag and lead of the governor's lead-lag, s.
    T3 : float
        Valve servo time constant, s (> 0).
    UO, UC : float
        Valve opening and closing rate limits, pu/s (``UC < 0 < UO``).
    PMAX, PMIN : float
        Valve position limits, pu of the governor's base.
    T4, T5, T6, T7 : float
        Steam chest, reheater, crossover and second reheater time constants, s (>= 0).
    K1, K2, K3, K4, K5, K6, K7, K8 : float
        Power fractions of the stages (high pressure odd, low pressure even).
    p0 : float
        Dispatch, pu of the governor's base.

    Returns
    -------
    casadi.SX
        ``dP_m``, pu of the group's capacity.

    Examples
    --------
    >>> import numpy as np
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import ieeeg1
    >>> b = ModelBuilder("ieeeg1")
    >>> dp = ieeeg1(b, "[g]", b.input("domega"), K=20.0, T1=0.0, T2=0.0, T3=0.1, UO=0.1,
    ...             UC=-0.1, PMAX=1.0, PMIN=0.0, T4=0.4, T5=9.0, T6=0.5, T7=0.0, K1=0.3,
    ...             K2=0.0, K3=0.4, K4=0.0, K5=0.3, K6=0.0, K7=0.0, K8=0.0, p0=0.8)
    >>> _ = b.output("dP", dp)
    >>> m = b.build()
    >>> _, _, A, B, C, D = m.linearization(m.x0, m.u0)
    >>> round((D - C @ np.linalg.solve(A, B)).item(), 4)  # -K
    -20.0
    """
    if T1 <= 0 and T2 != 0:
        raise ParameterError(f"IEEEG1{tag}: T1 = {T1:g} with T2 = {T2:g}: a lead needs T1 > 0")
    kn = ieeeg1_fractions({"K1": K1, "K2": K2, "K3": K3, "K4": K4, "K5": K5, "K6": K6,
                           "K7": K7, "K8": K8})
    u = -K * domega
    if T1 > 0:
        ll = lag(b, f"g1_ll{tag}", u, T1)
        u = ll + (T2 / T1) * (u - ll)
    gv = b.state(f"g1_gv{tag}")
    b.ode(f"g1_gv{tag}", stop(clip((u - gv) / T3, UC, UO), gv, PMIN - p0, PMAX - p0))
    x4 = _lag_or_pass(b, f"g1_x4{tag}", gv, T4)
    x5 = _lag_or_pass(b, f"g1_x5{tag}", x4, T5)
    x6 = _lag_or_pass(b, f"g1_x6{tag}", x5, T6)
    x7 = _lag_or_pass(b, f"g1_x7{tag}", x6, T7) if kn["K7"] or kn["K8"] else 0.0
    return ((kn["K1"] + kn["K2"]) * x4 + (kn["K3"] + kn["K4"]) * x5
            + (kn["K5"] + kn["K6"]) * x6 + (kn["K7"] + kn["K8"]) * x7)


def hygov(b: ModelBuilder, tag: str, domega, *, R: float, r: float, Tr: float, Tf: float,
          Tg: float, VELM: float, GMAX: float, GMIN: float, Tw: float, At: float, Dt: float,
          qNL: float, p0: float):
    """HYGOV hydro governor and turbine (PSS/E ``HYGOV``; ANDES names), absolute form.

    Block diagram (per unit of the governor's base)::

        e = -domega - R (c - c_0)                      (permanent droop R on the gate command)
        Tf de_f/dt = e - e_f                           (filter)
        c = PI(e_f) = e_f / r + (1 / (r Tr)) int e_f   (temporary droop r, reset time Tr),
            |dc/dt| <= VELM, GMIN <= c <= GMAX        (the limits act on c, as PSS/E draws them)
        Tg dg/dt = c - g                               (gate servo)
        h = (q/g)^2,  Tw dq/dt = 1 - h                 (rigid water column, unit static head)
        P_m = At h (q - qNL) - Dt g domega

    The PI is one state ``c`` (``dc/dt = e_f/(r Tr) + (e - e_f)/(r Tf)``) so that its
    velocity and position limits act on the gate command, non-windup, as in the PSS/E block
    diagram (ANDES implements the same placement but integrates ``e_f`` without the
    ``1/(r Tr)`` gain: the same model only for ``r Tr = 1``). Starts in equilibrium at the
    mechanical power ``p0``: ``h = 1``, ``q_0 = g_0 = c_0 = p0/At + qNL``, ``e_f = 0``.
    Declares the states ``hygov_e{tag}`` (``e_f``), ``hygov_c{tag}`` (``c``), ``hygov_g{tag}``
    and ``hygov_q{tag}``. In steady state ``dP_m = -(At/R + Dt g_0) domega``.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The group's tag, ``"[hydro]"``.
    domega : casadi.SX
        Frequency deviation, pu of the nominal frequency.
    R : float
        Permanent droop, pu speed per pu gate.
    r : float
        Temporary droop, pu.
    Tr : float
        Governor reset time, s.
    Tf : float
        Filter time constant, s (> 0).
    Tg : float
        Gate servo time constant, s (> 0).
    VELM : float
        Gate command velocity limit, pu/s.
    GMAX, GMIN : float
        Gate command limits, pu.
    Tw : float
        Water starting time, s.
    At : float
        Turbine gain (pu power per pu of net flow at unit head).
    Dt : float
        Turbine damping, pu power per pu speed deviation and pu gate.
    qNL : float
        No-load flow, pu.
    p0 : float
        Initial mechanical power, pu of the governor's base.

    Returns
    -------
    casadi.SX
        ``P_m`` (absolute, not a deviation), pu of the group's capacity.

    Examples
    --------
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import hygov
    >>> b = ModelBuilder("hygov")
    >>> pm = hygov(b, "[h]", b.input("domega"), R=0.05, r=0.3, Tr=5.0, Tf=0.05, Tg=0.5,
    ...            VELM=0.2, GMAX=0.9, GMIN=0.0, Tw=1.25, At=1.2, Dt=0.2, qNL=0.08, p0=0.8)
    >>> _ = b.output("P_m", pm)
    >>> m = b.build()
    >>> m.states
    ['hygov_e[h]', 'hygov_c[h]', 'hygov_g[h]', 'hygov_q[h]']
    >>> round(m.outputs_of(m.x0, m.u0)["P_m"], 4), float(abs(m.f(m.x0, m.u0, m.p0).full()).max())
    (0.8, 0.0)
    """
    q0 = p0 / At + qNL
    g0 = c0 = q0
    e_f = b.state(f"hygov_e{tag}", 0.0)
    c = b.state(f"hygov_c{tag}", c0)
    g = b.state(f"hygov_g{tag}", g0)
    q = b.state(f"hygov_q{tag}", q0)
    e = -domega - R * (c - c0)
    b.ode(f"hygov_e{tag}", (e - e_f) / Tf)
    b.ode(f"hygov_c{tag}", stop(clip(e_f / (r * Tr) + (e - e_f) / (r * Tf), -VELM, VELM), c,
                                GMIN, GMAX))
    b.ode(f"hygov_g{tag}", (c - g) / Tg)
    h = (q / ca.fmax(g, 1e-3)) ** 2
    b.ode(f"hygov_q{tag}", (1.0 - h) / Tw)
    return At * h * (q - qNL) - Dt * g * domega


def gast(b: ModelBuilder, tag: str, domega, *, R: float, T1: float, T2: float, T3: float,
         AT: float, KT: float, VMAX: float, VMIN: float, Dt: float, p0: float):
    """GAST gas turbine governor (PSS/E and ANDES ``GAST``), deviation form.

    Block diagram (per unit of the governor's base)::

        p_d = p0 - domega/R
        v_9 = AT + KT (AT - x3)                        (exhaust temperature limit)
        [ 1/(T1 s+1), VMIN..VMAX ] (min(p_d, v_9)) -> x1 -> [ 1/(T2 s+1) ] -> x2 -> P_m = x2 - Dt domega
        x2 -> [ 1/(T3 s+1) ] -> x3                     (load limit's measurement)

    The low-value gate passes the smaller of the speed governor's demand and the load
    limit; the fuel valve lag is non-windup limited to ``VMIN .. VMAX`` (absolute). Starts at
    ``p0 <= AT``. Declares the states ``gast_x{tag}`` (``x3``), ``gast_v{tag}`` (``x1``) and
    ``gast_t{tag}`` (``x2``), as deviations from ``p0``. In steady state below the load
    limit ``dP_m = -(1/R + Dt) domega``.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The group's tag, ``"[gas]"``.
    domega : casadi.SX
        Frequency deviation, pu of the nominal frequency.
    R : float
        Droop, pu speed per pu power.
    T1, T2, T3 : float
        Fuel valve, turbine and load-limit measurement time constants, s (> 0).
    AT : float
        Ambient temperature load limit, pu of the governor's base.
    KT : float
        Load limit's feedback gain.
    VMAX, VMIN : float
        Fuel valve limits, pu of the governor's base.
    Dt : float
        Turbine damping, pu power per pu speed.
    p0 : float
        Dispatch, pu of the governor's base (at most ``AT``).

    Returns
    -------
    casadi.SX
        ``dP_m``, pu of the group's capacity.

    Examples
    --------
    >>> import numpy as np
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import gast
    >>> b = ModelBuilder("gast")
    >>> dp = gast(b, "[g]", b.input("domega"), R=0.05, T1=0.4, T2=0.1, T3=3.0, AT=1.0, KT=2.0,
    ...           VMAX=1.0, VMIN=0.0, Dt=0.0, p0=0.7)
    >>> _ = b.output("dP", dp)
    >>> m = b.build()
    >>> _, _, A, B, C, D = m.linearization(m.x0, m.u0)
    >>> m.states, round((D - C @ np.linalg.solve(A, B)).item(), 4)
    (['gast_x[g]', 'gast_v[g]', 'gast_t[g]'], -20.0)
    """
    x3 = b.state(f"gast_x{tag}")  # declared first: the gate reads it
    demand = -domega / R
    limit = AT + KT * (AT - (p0 + x3)) - p0
    x1 = lag(b, f"gast_v{tag}", _min(demand, limit), T1, lo=VMIN - p0, hi=VMAX - p0)
    x2 = lag(b, f"gast_t{tag}", x1, T2)
    b.ode(f"gast_x{tag}", (x2 - x3) / T3)
    return x2 - Dt * domega


def converter_droop(b: ModelBuilder, tag: str, domega, *, Ddn: float, Dup: float,
                    fdbd1: float, fdbd2: float, Tlag: float, Pmax: float, Pmin: float,
                    p0: float):
    """Frequency droop of a converter-interfaced plant (wind, solar, battery): the frequency
    path of WECC's plant controller ``REPC_A`` with its power limits, first order.

    Block diagram (per unit of the plant's capacity)::

        P_cmd = Dup max(fdbd1 - domega, 0) + Ddn min(fdbd2 - domega, 0)
        [ 1/(Tlag s+1), Pmin..Pmax ] (P_cmd) -> dP

    ``Dup`` (under-frequency) and ``Ddn`` (over-frequency) are the droop gains in pu power
    per pu frequency, ``fdbd1 <= 0 <= fdbd2`` the deadband in pu frequency, ``Tlag`` the
    plant controller's lag (REPC_A's ``Tlag``; the inverter's own current loop, REGC_A, is
    much faster and left out), ``Pmin .. Pmax`` the absolute power limits (REEC_A's
    ``Pmin``, ``Pmax``; a battery ``-1 .. 1``, a curtailed wind plant its headroom); the lag is
    non-windup limited to them. Without a deadband and with ``Dup = Ddn`` the droop is the
    linear ``-Dup domega``; with a deadband the linearization at nominal frequency has no
    droop (inside the deadband). Declares the state ``droop_p{tag}``.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    tag : str
        The group's tag, ``"[battery]"``.
    domega : casadi.SX
        Frequency deviation, pu of the nominal frequency.
    Ddn, Dup : float
        Droop gains for over- and under-frequency, pu power per pu frequency (>= 0).
    fdbd1, fdbd2 : float
        Deadband's lower (<= 0) and upper (>= 0) edge, pu frequency.
    Tlag : float
        Lag, s (> 0).
    Pmax, Pmin : float
        Power limits, pu of the capacity (``Pmin <= p0 <= Pmax``).
    p0 : float
        Dispatch, pu of the capacity.

    Returns
    -------
    casadi.SX
        ``dP``, pu of the capacity.

    Examples
    --------
    >>> import numpy as np
    >>> from vsps_toolbox.models import ModelBuilder
    >>> from vsps_toolbox.models.blocks import converter_droop
    >>> b = ModelBuilder("droop")
    >>> dp = converter_droop(b, "[b]", b.input("domega"), Ddn=50.0, Dup=50.0, fdbd1=0.0,
    ...                      fdbd2=0.0, Tlag=0.02, Pmax=1.0, Pmin=-1.0, p0=0.0)
    >>> _ = b.output("dP", dp)
    >>> _, _, A, B, C, D = b.build().linearization([0.0], [0.0])
    >>> round((D - C @ np.linalg.solve(A, B)).item(), 4)  # -Dup
    -50.0
    """
    if Dup == Ddn and fdbd1 == 0.0 and fdbd2 == 0.0:
        cmd = -Dup * domega
    else:
        cmd = Dup * _max(fdbd1 - domega, 0.0) + Ddn * _min(fdbd2 - domega, 0.0)
    return lag(b, f"droop_p{tag}", cmd, Tlag, lo=Pmin - p0, hi=Pmax - p0)
