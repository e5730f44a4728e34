"""The plant: a grid with a pumped-storage plant of n units (0 to 8) at the PCC.

Signals (per unit ``i``): ``omega_r[i]``, ``P_e[i]``, ``P_m[i]``, ``G[i]``, ``G_rate[i]``,
``q[i]``, ``h[i]``, for VSPS units also ``I_r[i]``, ``I_s[i]``, ``U_r[i]``,
``omega_r_opt[i]`` (and for the detailed DFIM ``Q[i]``, ``i_rd[i]``, ``i_rq[i]``,
``u_rd[i]``, ``u_rq[i]``); plant: ``omega_pcc``, ``P_plant`` (the units' injection change,
pu of 100 MVA), ``dP[group]`` per responding generation group (pu of 100 MVA); inputs
``P_ref[i]`` (VSPS), ``G_ref[i]``, ``online[i]`` (1, or 0 after a trip), ``P_load`` (load
increase on the system, in pu of 100 MVA). Per unit on each machine's base inside a unit, on
the 100 MVA system base in the grid equation.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
from scipy.optimize import fsolve

from ..errors import ParameterError, VSPSError
from ..params import UnitParameters
from ..params.bases import SYSTEM_BASE_MVA
from ..symbolic.numeric import casadi_limits
from .blocks import penstock, power_loop, servo, smoothed, turbine_power, vsps_shaft
from .core import Model, ModelBuilder
from .dfim_detailed import detailed_dfim
from .grid import GridParameters, add_group_response
from .signals import signal, tag, unit_signals
from .turbine import hill_chart_of, unit_optimum

__all__ = ["Plant", "build_plant", "InfeasibleDispatchError", "UnitOperatingPoint"]

UnitKind = Literal["vsps", "fsps"]
PlantLevel = Literal["reduced", "detailed"]


class InfeasibleDispatchError(VSPSError):
    """No steady state exists within the limits for the requested dispatch.

    Raised by :func:`vsps_toolbox.models.build_plant` (and by the test systems that build
    plants); a :class:`vsps_toolbox.VSPSError`, so also a ``ValueError``. The message
    says which limit or balance fails and, where one unit is at fault, names it and the value.

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.models import (GenerationGroup, GridParameters,
    ...                                  InfeasibleDispatchError, build_plant)
    >>> grid = GridParameters((GenerationGroup("steam", "steam_reheat", 2000.0, 1600.0, h_s=5.0),))
    >>> try:
    ...     build_plant(grid, [load_unit("paper-250MW")], [300.0])
    ... except InfeasibleDispatchError as exc:
    ...     print(exc)
    unit 'paper-250MW': dispatch = 300.0 MW is outside its rating (0, 250] MW
    """


@dataclass(frozen=True)
class UnitOperatingPoint:
    """Steady state of one unit (pu on its machine base).

    Parameters
    ----------
    P_e : float
        Electrical power to the grid, pu of the machine base (rated apparent power).
    P_m : float
        Mechanical power, pu of the machine base.
    omega_r : float
        Rotor speed, pu of synchronous speed.
    G : float
        Gate opening, pu.
    q : float
        Flow, pu.
    h : float
        Net head at the turbine, pu.
    delta : float, optional
        Load angle of a fixed-speed unit, rad; default 0 (VSPS units).
    speed_limited : bool, optional
        Whether the optimizer's speed for the dispatch lay outside the speed range (part load:
        the unit then runs at its lowest speed, with the hill chart's efficiency there);
        default ``False``.

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.models import GenerationGroup, GridParameters, build_plant
    >>> grid = GridParameters((GenerationGroup("steam", "steam_reheat", 2000.0, 1600.0, h_s=5.0),))
    >>> op = build_plant(grid, [load_unit("paper-250MW")], [200.0]).unit_ops[0]
    >>> round(op.P_e, 4), round(op.omega_r, 4), round(op.G, 4), op.speed_limited
    (0.7199, 0.9115, 0.7403, False)
    """

    P_e: float
    P_m: float
    omega_r: float
    G: float
    q: float
    h: float
    delta: float = 0.0
    #: Whether the optimizer's speed for the dispatch lay outside the speed range (part load:
    #: the unit then runs at its lowest speed, with the hill chart's efficiency there).
    speed_limited: bool = False


@dataclass
class Plant:
    """A built plant: the model, its steady state and its units.

    Made by :func:`vsps_toolbox.models.build_plant`. Inside a unit the signals are in pu of
    that machine's base: ``omega_r[i]``, ``P_e[i]``, ``P_m[i]``, ``G[i]``, ``q[i]``, ``h[i]``
    (VSPS also ``I_r[i]``, ``I_s[i]``, ``U_r[i]``, ``omega_r_opt[i]``), inputs ``P_ref[i]``,
    ``G_ref[i]``, ``online[i]``; in the grid equation in pu of the 100 MVA system base:
    ``omega_pcc`` (pu frequency), ``P_plant``, ``dP[group]`` and the input ``P_load``.

    Parameters
    ----------
    model : Model
        Named-signal CasADi model.
    x0, u0 : ndarray
        Steady state and the inputs that hold it (``P_load`` 0, ``online`` 1, ``G_ref`` at
        the gates, ``P_ref`` at the dispatch).
    units : list of UnitParameters
        The units, in order (unit ``i`` is ``units[i - 1]``).
    kind : {"vsps", "fsps"}
        Variable-speed (doubly-fed) or fixed-speed (synchronous) units.
    grid : GridParameters
        The grid without the plant.
    unit_ops : list of UnitOperatingPoint
        Each unit's steady state.
    level : {"reduced", "detailed"}, optional
        The VSPS unit model: the reduced power loop or the detailed dq DFIM; default
        ``"reduced"``.
    dispatch_mw : list of float, optional
        Each unit's output before the disturbance, MW (what
        :func:`vsps_toolbox.models.build_plant` was given); default ``None``.

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.models import GenerationGroup, GridParameters, build_plant
    >>> grid = GridParameters((GenerationGroup("steam", "steam_reheat", 2000.0, 1600.0, h_s=5.0),))
    >>> plant = build_plant(grid, [load_unit("paper-250MW")] * 2, [200.0, 200.0])
    >>> plant.n_units, plant.kind, plant.level, plant.residual() < 1e-9
    (2, 'vsps', 'reduced', True)
    >>> y = plant.outputs_at(plant.x0, plant.u0)
    >>> y["omega_pcc"], round(y["P_e[1]"], 4), y["P_plant"]  # pu; P_e on 277.8 MVA
    (1.0, 0.7199, 0.0)
    """

    model: Model
    x0: np.ndarray
    u0: np.ndarray
    units: list[UnitParameters]
    kind: UnitKind
    grid: GridParameters
    unit_ops: list[UnitOperatingPoint]
    level: PlantLevel = "reduced"
    dispatch_mw: list[float] | None = None

    @property
    def record_dt(self) -> float | None:
        """The recording interval the plant's fastest oscillation needs, s, or None.

        The detailed DFIM has a lightly damped stator-flux mode near the grid frequency (for
        the stock unit 59.3 Hz, time constant 0.27 s, excited by every step): recorded at
        10 ms it aliases (to about 41 Hz, near the 50 Hz Nyquist frequency) into a
        sample-to-sample alternation of P_e. At 1 / (16 f_rated), rounded down to 0.1 ms
        (1 ms at 60 Hz), it is resolved. The reduced models have no such mode: None.
        """
        if self.level != "detailed" or self.kind != "vsps":
            return None
        f = max(u.unit.frequency_hz for u in self.units)
        return math.floor(1e4 / (16.0 * f)) / 1e4

    @property
    def n_units(self) -> int:
        """Number of pumped-storage units."""
        return len(self.units)

    @property
    def frequency_hz(self) -> float:
        """Rated frequency, Hz: the grid's, else the units' (60 Hz for a grid alone)."""
        if self.grid.frequency_hz is not None:
            return float(self.grid.frequency_hz)
        return float(self.units[0].unit.frequency_hz) if self.units else 60.0

    def residual(self) -> float:
        """Largest ``|dx/dt|`` at the steady state (0 up to solver tolerance).

        Returns
        -------
        float
            ``max |f(x0, u0, p0)|``, in the states' units per s.
        """
        return float(np.max(np.abs(np.asarray(self.model.f(self.x0, self.u0, self.model.p0)))))

    def outputs_at(self, x, u) -> dict[str, float]:
        """Named outputs at a state and input (the model's parameters ``p0``).

        Parameters
        ----------
        x : array_like
            The states, in ``model.states`` order.
        u : array_like
            The inputs, in ``model.inputs`` order.

        Returns
        -------
        dict of str to float
            Every output by name (pu: see :class:`vsps_toolbox.models.Plant`).
        """
        return self.model.outputs_of(np.asarray(x), np.asarray(u))


def _flows(units: list[UnitParameters], pm: list[float], w: list[float],
           with_efficiency: bool) -> tuple[list[float], list[float]]:
    """Flows and net heads on the shared penstock that deliver the mechanical powers ``pm``.

    Unit ``i`` converts the hydraulic power ``a_t h_i (q_i - q_nl)`` at its net head
    ``h_i = h_0 - f_pc (sum q)^2 - f_p q_i^2`` with the efficiency of its hill chart at its
    speed ``w[i]``, that power and that head (1 without ``with_efficiency``: FSPS units); the
    flows solve ``a_t h_i (q_i - q_nl) eta_i = pm_i`` together, by Newton from the flows of
    full efficiency at the static head (the solution nearest full efficiency). Identical
    units at one dispatch and speed share one flow: a scalar equation.
    """
    hyd = units[0].hydraulics
    n = len(units)
    charts = [hill_chart_of(u) for u in units]
    rated = [u.rated_power_pu for u in units]
    same = all(u is units[0] or u == units[0] for u in units) and len(set(pm)) == 1 \
        and len(set(w)) == 1
    m = 1 if same else n  # unknowns

    def heads_of(q):
        tot = sum(q) * (n if same else 1)
        return [hyd.h_0 - hyd.f_pc * tot**2 - hyd.f_p * q[i] ** 2 for i in range(m)]

    def res(q):
        heads = heads_of(q)
        out = []
        for i in range(m):
            ph = hyd.a_t * heads[i] * (q[i] - hyd.q_nl)
            eta = charts[i].eta(w[i], ph / rated[i], heads[i]) if with_efficiency else 1.0
            out.append(ph * eta - pm[i])
        return out

    q, _, _, msg = fsolve(res, [pm[i] / hyd.a_t + hyd.q_nl for i in range(m)],
                          full_output=True, xtol=1e-14)
    q = [float(v) for v in q]
    if not max(abs(r) for r in res(q)) <= 1e-10:
        if with_efficiency and _flows_exist(units, pm, w):
            raise InfeasibleDispatchError(
                f"no steady state at omega_r = {', '.join(f'{v:.4g}' for v in w)} pu: so far "
                "from the hill chart's optimal speed the turbine cannot deliver the dispatch "
                "(its efficiency falls faster than the flow can make up)")
        raise InfeasibleDispatchError(f"no hydraulic steady state for the dispatch: {msg}")
    heads = heads_of(q)
    return (q * n, heads * n) if same else (q, heads)


def _flows_exist(units, pm, w) -> bool:
    """Whether the penstock can carry the powers ``pm`` at full efficiency (what tells a
    hydraulic limit from an efficiency that falls too fast)."""
    try:
        _flows(units, pm, w, with_efficiency=False)
    except InfeasibleDispatchError:
        return False
    return True


def _unit_steady(units: list[UnitParameters], dispatch_pu: list[float], kind: UnitKind,
                 speeds: list[float] | None = None) -> list[UnitOperatingPoint]:
    """Steady state of all units on the shared penstock for a dispatch (pu machine base)."""
    if not units:
        return []
    hyd = units[0].hydraulics
    n = len(units)
    for u, p in zip(units, dispatch_pu, strict=True):
        conv = u.converter
        if kind == "vsps" and not conv.p_min <= p <= conv.p_max:
            raise InfeasibleDispatchError(
                f"unit {u.name!r}: dispatch P_e = {p:.4g} pu is outside the converter's power "
                f"range [{conv.p_min:g}, {conv.p_max:g}] pu")

    # VSPS: the speed is the optimizer's omega_r* for the dispatch at the static head h_s
    # (what the speed governor holds); the efficiency at that speed and the net head then
    # sets the hydraulic power the flows must carry.
    limited = [False] * n
    if kind == "vsps":
        opt = [unit_optimum(u, p, hyd.h_0) for u, p in zip(units, dispatch_pu, strict=True)]
        w = [o.omega_r for o in opt] if speeds is None else [float(v) for v in speeds]
        if speeds is None:
            limited = [o.speed_limited for o in opt]
        pm = [p + u.shaft.d_f * wi**2 for p, u, wi in zip(dispatch_pu, units, w, strict=True)]
    else:
        w, pm = [1.0] * n, list(dispatch_pu)
    q, heads = _flows(units, pm, w, kind == "vsps")
    if kind == "vsps":
        for u, wi in zip(units, w, strict=True):
            d = u.dfim
            if not d.speed_min <= wi <= d.speed_max:
                raise InfeasibleDispatchError(
                    f"unit {u.name!r}: the held speed omega_r = {wi:.4g} pu is outside the "
                    f"speed range [{d.speed_min:g}, {d.speed_max:g}] pu")
    ops = []
    for i, u in enumerate(units):
        h = heads[i]
        if h <= 0:
            raise InfeasibleDispatchError(f"unit {u.name!r}: net head {h:.3g} pu <= 0")
        g = q[i] / (hyd.a_t * math.sqrt(h))
        sv = u.servo
        if not sv.g_min <= g <= sv.g_max:
            raise InfeasibleDispatchError(
                f"unit {u.name!r}: the dispatch needs a gate opening G = {g:.4g} pu, outside "
                f"the servo's travel [{sv.g_min:g}, {sv.g_max:g}] pu")
        delta = 0.0
        if kind == "fsps":
            ratio = dispatch_pu[i] / u.fsps.p_max_sync
            if ratio >= 1.0:
                raise InfeasibleDispatchError(f"unit {u.name!r}: P_e = {dispatch_pu[i]:.4g} "
                                              f"exceeds the synchronizing power")
            delta = math.asin(ratio)
        ops.append(UnitOperatingPoint(dispatch_pu[i], pm[i], w[i], float(g), float(q[i]),
                                      float(h), delta, limited[i]))
    return ops


def build_plant(grid: GridParameters, units: list[UnitParameters], dispatch_mw: list[float],
                kind: UnitKind = "vsps", plant: Literal["reduced", "detailed"] = "reduced",
                speeds: list[float] | None = None, smoothing: float = 0.0) -> Plant:
    """Build the grid-plus-plant model and its steady state for a dispatch.

    Parameters
    ----------
    grid : GridParameters
        The grid without the plant.
    units : list of UnitParameters
        0 to 8 units on one shared penstock (the hydraulics of the first unit apply); none:
        a study of the grid alone.
    dispatch_mw : list of float
        Each unit's electrical output before the disturbance, MW, in ``(0, rated_power_mw]``
        (converted to pu of the unit's rated apparent power).
    kind : {"vsps", "fsps"}, optional
        Variable-speed (doubly-fed) or fixed-speed (synchronous) units; default ``"vsps"``.
    plant : {"reduced", "detailed"}, optional
        For VSPS units: the reduced power loop ``1/(t_p s + 1)`` (the prediction model's
        level) or the detailed dq electromagnetic DFIM with vector control
        (:func:`vsps_toolbox.models.dfim_detailed.detailed_dfim`), the verification plant; default
        ``"reduced"``.
    speeds : list of float, optional
        VSPS rotor speeds to hold instead of the optimizer's, pu of synchronous speed (for
        analysis across the speed range); the efficiency is then that of the hill chart at
        those speeds. Default ``None``: the optimizer's.
    smoothing : float, optional
        Width of the smoothed corners of every limit
        (:func:`vsps_toolbox.models.blocks.smoothed`; default 0: exact), for optimizers that
        need continuous derivatives.

    Returns
    -------
    Plant
        The model and its steady state: the optimizer's speed at the static head held
        within the speed range, the flows and net heads on the shared penstock, the gate
        openings, the load angles (FSPS); for the detailed plant the electrical and control
        states by Newton, and the grid balanced for what the detailed machine delivers.

    Raises
    ------
    ParameterError
        If ``kind`` or ``plant`` is not one of its values, ``plant="detailed"`` is asked for
        FSPS units, there are not 0 to 8 units or not one dispatch per unit, a unit is rated
        for another frequency than the grid's ``frequency_hz``, the units do
        not share their ``[hydraulics]`` table, ``speeds`` is given for FSPS units or not
        one per unit, ``smoothing`` is negative or not finite, or the grid's inertia
        ``h_sys`` is not positive.
    InfeasibleDispatchError
        If no steady state exists within the limits: a dispatch outside the unit's rating or
        the converter's power range, a held speed outside the speed range, a gate opening
        outside the servo's travel, a power above the synchronizing power (FSPS), a net head
        <= 0, no hydraulic or efficiency fixed point, or a steady state that does not
        balance.

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.models import GenerationGroup, GridParameters, build_plant
    >>> grid = GridParameters((GenerationGroup("steam", "steam_reheat", 2000.0, 1600.0, h_s=5.0),))
    >>> unit = load_unit("paper-250MW")
    >>> plant = build_plant(grid, [unit], [200.0])
    >>> plant.model.states
    ['omega_pcc', 'gv[1]', 'G[1]', 'q[1]', 'omega_r[1]', 'P_e[1]', 'tgov_v[steam]', 'tgov_z[steam]']
    >>> detailed = build_plant(grid, [unit], [200.0], plant="detailed")
    >>> round(detailed.unit_ops[0].P_e * 277.8, 1), detailed.record_dt  # MW, s
    (198.7, 0.001)
    """
    if kind not in ("vsps", "fsps"):
        raise ParameterError(f"kind = {kind!r}: expected 'vsps' or 'fsps'")
    if plant not in ("reduced", "detailed"):
        raise ParameterError(f"plant = {plant!r}: expected 'reduced' or 'detailed'")
    if plant == "detailed" and kind != "vsps":
        raise ParameterError("plant = 'detailed' is the doubly-fed machine: it needs kind='vsps'")
    if not 0 <= len(units) <= 8:
        raise ParameterError(f"number of units = {len(units)} outside [0, 8]")
    if len(dispatch_mw) != len(units):
        raise ParameterError(f"{len(dispatch_mw)} dispatch values for {len(units)} units")
    for u, p in zip(units, dispatch_mw, strict=True):
        if not (np.isfinite(p) and 0.0 < p <= u.unit.rated_power_mw):
            raise InfeasibleDispatchError(
                f"unit {u.name!r}: dispatch = {p!r} MW is outside its rating (0, "
                f"{u.unit.rated_power_mw:g}] MW")
    f_grid = grid.frequency_hz
    for u in units:
        if f_grid is not None and u.unit.frequency_hz != f_grid:
            raise ParameterError(f"unit {u.name!r} is rated for {u.unit.frequency_hz:g} Hz, the "
                                 f"grid for {f_grid:g} Hz")
    if units and any(u.hydraulics != units[0].hydraulics for u in units):
        raise ParameterError("units on one penstock must share their [hydraulics] table "
                             "(the conduit, head and turbine constants are common)")
    disp_pu = [p / u.unit.rated_apparent_power_mva for p, u in zip(dispatch_mw, units,
                                                                   strict=True)]
    if speeds is not None and (kind != "vsps" or len(speeds) != len(units)):
        raise ParameterError("speeds: one per unit, and only for VSPS units")
    ops = _unit_steady(units, disp_pu, kind, speeds)
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise ParameterError(f"smoothing = {smoothing!r} must be a finite number >= 0")
    model = _cached_model(grid, units, ops, kind, plant, smoothing)
    x0 = model.x0.copy()
    u0 = model.u0.copy()
    if plant == "detailed":
        x0, u0, ops = _detailed_steady(model, x0, u0, units, ops, disp_pu)
    built = Plant(model, x0, u0, list(units), kind, grid, ops, plant,
                  [float(p) for p in dispatch_mw])
    res = built.residual()
    # fixed-point and Newton tolerances (the states are O(1)); smoothed corners move the
    # equilibrium by O(width^2 / distance to the corner)
    if res > 1e-7 + 10.0 * smoothing:
        raise InfeasibleDispatchError(f"the computed steady state does not balance: "
                                      f"max |dx/dt| = {res:.3g}")
    return built


#: Models already built, by structure (grid, units, kind, level, smoothing): a new operating
#: point of the same structure reuses the CasADi expressions and generated functions and
#: only gets its own values (a sweep builds one model, not one per point).
_MODELS: dict[tuple, Model] = {}
_MODELS_MAX = 32


def _cached_model(grid, units, ops, kind, plant, smoothing) -> Model:
    """The model at ``ops``: a value copy of a cached model of the same structure, or built.

    The equations depend on the operating point only through the values :func:`_op_values`
    sets (initial states, nominal inputs, the parameters ``omega_r0`` and ``P_e0``); the
    detailed plant, whose steady state is solved on the model, is always built anew.
    """
    if plant == "detailed":
        with smoothed(smoothing):
            return _build_model(grid, units, ops, kind, plant)
    key = (repr(grid), tuple(repr(u) for u in units), kind, plant, float(smoothing))
    base = _MODELS.get(key)
    if base is None:
        with smoothed(smoothing):
            model = _build_model(grid, units, ops, kind, plant)
        if len(_MODELS) >= _MODELS_MAX:
            _MODELS.pop(next(iter(_MODELS)))
        _ = model.taylor  # generate the functions once: every copy shares them
        _MODELS[key] = _value_copy(model)  # pristine: plants may change their own values
        return model
    model = _value_copy(base)
    _op_values(model, ops, kind)
    return model


def _value_copy(model: Model) -> Model:
    """The same equations and generated functions, with values of its own."""
    out = copy.copy(model)
    out.x0, out.u0, out.p0 = model.x0.copy(), model.u0.copy(), model.p0.copy()
    out.__dict__["_evaluators"] = {}  # evaluators read their own model's p0
    return out


def _op_values(model: Model, ops: list[UnitOperatingPoint], kind: UnitKind) -> None:
    """Set the values that depend on the operating point, as :func:`_build_model` does."""
    def put(kind_, name, value):
        arr = {"state": model.x0, "input": model.u0, "param": model.p0}[kind_]
        arr[model.index(kind_, name)] = value

    for i, op in enumerate(ops):
        t = tag(i + 1)
        put("state", f"G{t}", op.G)
        put("state", f"gv{t}", 0.0)
        put("state", f"q{t}", op.q)
        put("input", f"G_ref{t}", op.G)
        put("input", f"online{t}", 1.0)
        put("param", f"P_e0{t}", op.P_e)
        if kind == "vsps":
            put("state", f"omega_r{t}", op.omega_r)
            put("state", f"P_e{t}", op.P_e)
            put("input", f"P_ref{t}", op.P_e)
            put("param", f"omega_r0{t}", op.omega_r)
        else:
            put("state", f"omega_r{t}", 1.0)
            put("state", f"delta{t}", op.delta)
    put("state", "omega_pcc", 1.0)
    put("input", "P_load", 0.0)


def _build_model(grid: GridParameters, units: list[UnitParameters],
                 ops: list[UnitOperatingPoint], kind: UnitKind, plant: PlantLevel) -> Model:
    b = ModelBuilder(f"ieee-plant-{kind}")
    w_pcc = b.state("omega_pcc", 1.0)
    b.output("omega_pcc", w_pcc)
    p_load = b.input("P_load", 0.0)
    dw = w_pcc - 1.0
    tags = [tag(i + 1) for i in range(len(units))]
    gates = [servo(b, t, b.input(f"G_ref{t}", op.G), u.servo, op.G)
             for t, u, op in zip(tags, units, ops, strict=True)]
    # no pumped-storage unit: a study of the grid alone
    q, heads = penstock(b, tags, gates, units[0].hydraulics, [op.q for op in ops]) if units \
        else ([], [])
    injection = 0.0
    for i, (t, u, op) in enumerate(zip(tags, units, ops, strict=True)):
        hyd = u.hydraulics
        online = b.input(f"online{t}", 1.0)  # 0 after a trip: the breaker is open
        if kind == "vsps":
            w_r = b.state(f"omega_r{t}", op.omega_r)
            p_ref = b.input(f"P_ref{t}", op.P_e)
            p_h = hyd.a_t * heads[i] * (q[i] - hyd.q_nl)
            chart = hill_chart_of(u)
            eta = chart.eta(w_r, p_h / u.rated_power_pu, heads[i])
            # turbine damping acts on the deviation from the steady speed (a VSPS runs off
            # synchronous speed; its speed dependence is otherwise the hill chart's)
            w0 = b.param(f"omega_r0{t}", op.omega_r)
            pm = turbine_power(q[i], heads[i], gates[i], hyd, u.turbine.d_t, w_r - w0, eta)
            if plant == "reduced":
                pe = online * power_loop(b, t, p_ref, u.dfim.t_p, u.converter, op.P_e)
                vsps_shaft(b, t, w_r, pm, pe, u.shaft)
                limits = casadi_limits()(pe, w_pcc, w_r, 1.0, 0.0, u)
            else:
                pe, t_e, limits = detailed_dfim(b, t, p_ref, w_pcc, w_r, u)
                pe, t_e = online * pe, online * t_e
                sh = u.shaft
                b.ode(f"omega_r{t}", (pm / w_r - t_e - sh.d_f * w_r) / (2.0 * sh.h))
                b.output(f"omega_r{t}", w_r)
                for name in ("Q", "i_rd", "i_rq", "u_rd", "u_rq"):
                    b.output(f"{name}{t}", limits[name])
            b.output(f"P_e{t}", pe)
            for name in ("I_r", "I_s", "U_r"):
                b.output(f"{name}{t}", limits[name])
            b.output(f"omega_r_opt{t}", chart.optimal_speed(p_h / u.rated_power_pu, heads[i]))
        else:
            fp = u.fsps
            w_r = b.state(f"omega_r{t}", 1.0)
            delta = b.state(f"delta{t}", op.delta)
            pe = online * fp.p_max_sync * ca.sin(delta)
            pm = turbine_power(q[i], heads[i], gates[i], hyd, u.turbine.d_t, w_r - 1.0)
            b.ode(f"delta{t}", u.omega_b * (w_r - w_pcc))
            b.ode(f"omega_r{t}", ((pm - pe) / w_r - fp.d * (w_r - w_pcc)) / (2.0 * fp.h))
            b.output(f"omega_r{t}", w_r)
            b.output(f"P_e{t}", pe)
        b.output(f"P_m{t}", pm)
        pe0 = b.param(f"P_e0{t}", op.P_e)  # the dispatch the grid was balanced for
        injection = injection + (pe - pe0) * u.unit.rated_apparent_power_mva / SYSTEM_BASE_MVA
    response = sum((add_group_response(b, g, dw) for g in grid.groups), start=ca.SX(0))
    h_sys = grid.h_sys
    if h_sys <= 0:
        raise ParameterError(f"grid inertia H_sys = {h_sys:g} s must be positive")
    b.ode("omega_pcc", (response + injection - p_load - grid.d_sys * dw) / (2.0 * h_sys))
    b.output("P_plant", injection)
    return b.build()


def _detailed_steady(model: Model, x0, u0, units, ops, disp_pu):
    """Steady state of the detailed plant: electrical and control states by Newton on their
    equations (exact Jacobian) at the optimizer's speed, then the hydraulics for the resulting
    mechanical power, then Newton once more on everything but the speeds."""
    n = len(units)
    x = x0.copy()
    for i, (u, op) in enumerate(zip(units, ops, strict=True)):
        t = tag(i + 1)
        d = u.dfim
        i_rd = op.P_e * d.l_s / (d.l_m * op.omega_r)
        i_rq = -1.0 / d.l_m
        i_sd, i_sq = -d.l_m / d.l_s * i_rd, 0.0
        guess = {"psi_sd": d.l_s * i_sd + d.l_m * i_rd, "psi_sq": d.l_s * i_sq + d.l_m * i_rq,
                 "psi_rd": d.l_m * i_sd + d.l_r * i_rd, "psi_rq": d.l_m * i_sq + d.l_r * i_rq,
                 "P_f": op.P_e, "x_id": d.r_r * i_rd, "x_iq": d.r_r * i_rq}
        for k, v in guess.items():
            x[model.index("state", f"{k}{t}")] = v
    speeds = [model.index("state", s) for s in unit_signals("omega_r", n)]
    fixed = {*speeds, model.index("state", "omega_pcc")}
    free = [k for k in range(len(x)) if k not in fixed]
    g_idx = [model.index("input", s) for s in unit_signals("G_ref", n)]
    g_state = [model.index("state", s) for s in unit_signals("G", n)]
    # with G_ref = G the gate's own equation holds for any G: the shaft's balance at the
    # optimizer's speed is the equation that fixes the gate instead
    eqs = [k for k in free if k not in g_state] + speeds

    def solve(x, u):
        def res(z):
            xx = x.copy()
            xx[free] = z
            uu = u.copy()
            uu[g_idx] = xx[g_state]  # the servo rests where its command is
            return np.asarray(model.f(xx, uu, model.p0)).ravel()[eqs]

        def jac(z):
            xx = x.copy()
            xx[free] = z
            uu = u.copy()
            uu[g_idx] = xx[g_state]
            _, _, J, Ju, _, _ = model.linearization(xx, uu)
            J[:, g_state] += Ju[:, g_idx]  # G_ref = G here: d f/d G_ref acts on the gates
            return J[np.ix_(eqs, free)]

        z, _, ier, msg = fsolve(res, x[free], fprime=jac, full_output=True, xtol=1e-13)
        if max(abs(res(z))) > 1e-9:
            raise InfeasibleDispatchError(f"no steady state of the detailed plant: {msg}")
        xx = x.copy()
        xx[free] = z
        uu = u.copy()
        uu[g_idx] = xx[g_state]
        return xx, uu

    x, u0 = solve(x, u0)
    y = model.outputs_of(x, u0)
    for i in range(n):  # the grid is balanced for the detailed machine's own output
        model.p0[model.index("param", signal("P_e0", i + 1))] = y[signal("P_e", i + 1)]
    new_ops = []
    y = model.outputs_of(x, u0)
    for i, op in enumerate(ops):
        t = tag(i + 1)
        new_ops.append(UnitOperatingPoint(y[f"P_e{t}"], y[f"P_m{t}"], op.omega_r, y[f"G{t}"],
                                          y[f"q{t}"], y[f"h{t}"], speed_limited=op.speed_limited))
    return x, u0, new_ops

