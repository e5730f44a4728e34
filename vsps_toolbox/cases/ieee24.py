"""The modified IEEE 24-bus (RTS-24) test system of the paper's case study.

Bus, load and generator data come from ``pypower.case24_ieee_rts`` (not typed in). The
generation *mix* is modified as the paper describes (its Fig. 6 is lost, so the exact mix is
ours, documented in ``docs/test_system.md``): bus capacities, their distribution and the loads
stay as in the RTS; the types change so that wind and solar (at MPPT, no frequency response) and
a droop battery replace about half of the synchronous kinetic energy, and two 250 MW
pumped-storage units (FSPS or VSPS) stand at bus 13 beside 91 MW of solar.

Without the bus-13 plant the grid holds H_sys0 = 54.39 s and D_sys0 = 0.2 pu on 100 MVA: the
hydro group's inertia constant is the one free number, computed so that H_sys0 is met
(3.49 s against RTS-96's 3.5 s).

Two variants (``system``): ``"rts"`` is the above, with a battery in fast frequency response
(2 % droop, 20 ms lag); ``"calibrated"`` meets the paper's statement that the fixed-speed
units' speed (the grid frequency) falls by about 0.05 pu before the nadir: its battery is in
primary control like the synchronous groups, with their 5 % droop and a first-order
activation lag of :data:`CALIBRATED_BATTERY_LAG_S`, the one number fitted (an FSPS nadir of
0.05 pu, 3.00 Hz, on the stock case). ``docs/test_system.md`` shows which assumptions make the
RTS variant stiffer.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from pypower.case24_ieee_rts import case24_ieee_rts

from ..controllers import Controller, for_plant, resolve
from ..controllers.settings import Settings
from ..errors import ParameterError
from ..models.grid import DEFAULTS, GenerationGroup, GridChange, GridParameters, apply_change
from ..models.plant import InfeasibleDispatchError, Plant, build_plant
from ..params import UnitParameters, load_unit
from ..params.bases import SYSTEM_BASE_MVA
from ..simulation.events import LoadStep, Scenario

__all__ = ["Case", "ieee24", "ieee24_grid", "mix_table", "H_SYS0", "D_SYS0", "PLANT_BUS",
           "SYSTEMS", "CALIBRATED_BATTERY_LAG_S", "CALIBRATED"]

#: Generation capacity at bus 13 in the RTS (MW): the pumped-storage units and solar.
BUS13_MW = 591.0
#: The grid's inertia constant without the bus-13 plant, s on the 100 MVA system base (the
#: hydro group's inertia is computed to meet it).
H_SYS0 = 54.39
#: The grid's load damping, pu on the 100 MVA system base (pu power per pu frequency).
D_SYS0 = 0.2
#: The bus of the pumped-storage plant (the point of common coupling).
PLANT_BUS = 13
#: The test system's variants: the RTS data as modified, and the one calibrated to the paper's
#: statement on the fixed-speed units' speed drop.
SYSTEMS = ("rts", "calibrated")
#: The calibrated battery's activation lag, s: fitted (Brent's method on the FSPS nadir, two
#: stock units at 200 MW, 30 s) so that the fixed-speed case's nadir is 0.050 pu (3.00 Hz).
CALIBRATED_BATTERY_LAG_S = 3.67
#: The calibrated battery's droop: the synchronous groups' 5 %.
CALIBRATED_BATTERY_DROOP = 0.05
#: The calibrated variant as a change of the RTS variant's grid: its battery in primary
#: control (what :func:`ieee24_grid` applies for ``system="calibrated"``).
CALIBRATED = GridChange(
    "battery_primary", f"battery in primary control: {100 * CALIBRATED_BATTERY_DROOP:g} % "
    f"droop, {CALIBRATED_BATTERY_LAG_S:g} s lag (the calibrated variant)",
    {"battery": {"params": {"r": CALIBRATED_BATTERY_DROOP, "t_b": CALIBRATED_BATTERY_LAG_S}}})
#: RTS-96 inertia constants (s, on the unit's capacity) of the kinds kept synchronous.
H_RTS96 = {"nuclear": 5.0, "combustion": 2.8, "oil": 2.8}

#: (bus, P_max MW) of an RTS unit -> (group name, kind) in the modified system.
MIX = {
    (1, 20.0): ("combustion", "steam"), (2, 20.0): ("combustion", "steam"),
    (1, 76.0): ("wind", "wind"), (2, 76.0): ("wind", "wind"),
    (7, 100.0): ("battery", "battery"),
    (15, 12.0): ("oil", "steam"),
    (15, 155.0): ("solar", "solar"), (16, 155.0): ("solar", "solar"),
    (18, 400.0): ("nuclear", "steam_reheat"), (21, 400.0): ("nuclear", "steam_reheat"),
    (22, 50.0): ("hydro", "hydro"),
    (23, 155.0): ("wind", "wind"), (23, 350.0): ("wind", "wind"),
}


@dataclass
class Case:
    """A case: a plant, its controllers and a scenario (what the simulator needs).

    ``name`` is the file-name tag (``ieee24-vsps-ampc-reduced``), ``title`` the line a reader
    recognises (test system, units, controller, disturbance), used on figures.
    :func:`ieee24` builds the paper's.

    Parameters
    ----------
    name : str
        File-name tag of the case.
    plant : Plant
        The built plant, at its steady state.
    controllers : list of Controller
        The controllers that run on it.
    scenario : Scenario
        The disturbance.
    title : str, optional
        The case as a reader names it, for figure titles (default empty).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> case = ieee24("vsps", "vic")
    >>> case.name, case.plant.n_units, [c.name for c in case.controllers]
    ('ieee24-vsps-vic-reduced', 2, ['vic[1]', 'vic[2]'])
    >>> print(case.title)
    Modified IEEE 24-bus system, 2 × 250 MW VSPS, VIC at bus 13: +300 MW: 100 MW at each of
    buses 5, 8, 14 at t = 0
    """

    name: str
    plant: Plant
    controllers: list[Controller]
    scenario: Scenario
    title: str = ""


def _rts_units():
    c = case24_ieee_rts()
    return [(int(g[0]), float(g[8]), float(g[1])) for g in c["gen"] if g[8] > 0], c


def _system(system: str) -> str:
    if system not in SYSTEMS:
        raise ParameterError(f"system = {system!r}: expected one of {', '.join(SYSTEMS)}")
    return system


def ieee24_grid(plant_dispatch_mw: float = 400.0, n_units: int = 2,
                unit_mw: float = 250.0, system: str = "rts") -> GridParameters:
    """The modified RTS-24 grid without the bus-13 plant, dispatched for the plant's output.

    Wind and solar run at MPPT with their full rating available; the battery idles at 0; the
    synchronous groups share the rest of the RTS load (2850 MW) in proportion to capacity.
    ``system="calibrated"`` gives the battery the synchronous groups' 5 % droop and an
    activation lag of :data:`~vsps_toolbox.cases.ieee24.CALIBRATED_BATTERY_LAG_S` (primary
    control instead of fast frequency response); everything else is the same. Bus 13's
    capacity less the pumped-storage units' rating is solar.

    Parameters
    ----------
    plant_dispatch_mw : float, optional
        The pumped-storage plant's total output (all units), MW (default 400.0: two units
        at 200 MW); the synchronous groups supply the load it and the renewables leave.
    n_units : int, optional
        Pumped-storage units at bus 13 (default 2).
    unit_mw : float, optional
        Each unit's rated power, MW (default 250.0).
    system : {"rts", "calibrated"}, optional
        The test system's variant (:data:`~vsps_toolbox.cases.ieee24.SYSTEMS`), default
        ``"rts"``.

    Returns
    -------
    GridParameters
        The generation groups (combustion, wind, battery, oil, solar, nuclear, hydro) with
        their capacities and dispatch (MW) and inertia constants (s on each group's
        capacity), and the load damping :data:`~vsps_toolbox.cases.ieee24.D_SYS0`; its
        ``h_sys`` is :data:`~vsps_toolbox.cases.ieee24.H_SYS0`.

    Raises
    ------
    ParameterError
        If ``system`` is unknown, or ``n_units * unit_mw`` exceeds bus 13's 591 MW.
    InfeasibleDispatchError
        If the synchronous groups cannot supply what the plant and the renewables leave
        (the message gives the feasible per-unit dispatch range).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24_grid
    >>> grid = ieee24_grid(400.0)
    >>> round(grid.h_sys, 2), grid.d_sys, [g.name for g in grid.groups]
    (54.39, 0.2, ['combustion', 'wind', 'battery', 'oil', 'solar', 'nuclear', 'hydro'])
    """
    _system(system)
    units, case = _rts_units()
    cap: dict[str, float] = defaultdict(float)
    kinds: dict[str, str] = {}
    buses: dict[str, set] = defaultdict(set)
    bus13 = 0.0
    for bus, pmax, _ in units:
        if bus == PLANT_BUS:
            bus13 += pmax
            continue
        name, kind = MIX[(bus, pmax)]
        cap[name] += pmax
        kinds[name] = kind
        buses[name].add(bus)
    solar13 = bus13 - n_units * unit_mw
    if solar13 < 0:
        raise ParameterError(f"{n_units} x {unit_mw:g} MW exceed bus {PLANT_BUS}'s "
                             f"{bus13:g} MW")
    cap["solar"] += solar13
    buses["solar"].add(PLANT_BUS)
    load = float(np.sum(case["bus"][:, 2]))
    renewable = cap["wind"] + cap["solar"]
    sync = [n for n in cap if kinds[n] not in ("wind", "solar", "battery")]
    rest = load - renewable - plant_dispatch_mw
    sync_cap = sum(cap[n] for n in sync)
    if not 0 <= rest <= sync_cap:
        lo = (load - renewable - sync_cap) / n_units
        hi = min((load - renewable) / n_units, unit_mw)
        raise InfeasibleDispatchError(
            f"a plant dispatch of {plant_dispatch_mw:g} MW leaves {rest:.1f} MW for the "
            f"synchronous groups (capacity {sync_cap:g} MW): each of the {n_units} units must "
            f"dispatch between {lo:.1f} and {hi:.1f} MW")
    share = rest / sync_cap
    fixed = sum(H_RTS96[n] * cap[n] for n in sync if n in H_RTS96)
    h_hydro = (H_SYS0 * SYSTEM_BASE_MVA - fixed) / cap["hydro"]
    groups = []
    for name in cap:
        kind = kinds[name]
        disp = cap[name] if kind in ("wind", "solar") else (0.0 if kind == "battery"
                                                            else share * cap[name])
        h = H_RTS96.get(name, h_hydro if name == "hydro" else 0.0)
        groups.append(GenerationGroup(name, kind, cap[name], disp, h, tuple(sorted(buses[name])),
                                      {}))
    grid = GridParameters(tuple(groups), d_sys=D_SYS0)
    return apply_change(grid, CALIBRATED) if system == "calibrated" else grid


def mix_table(grid: GridParameters) -> list[dict]:
    """The generation mix as rows (for the docs and reports).

    Parameters
    ----------
    grid : GridParameters
        A grid (e.g. :func:`ieee24_grid`'s).

    Returns
    -------
    list of dict
        One row per generation group: ``group``, ``kind``, ``buses`` (comma-separated),
        ``capacity_mw`` and ``dispatch_mw`` (MW, the dispatch rounded to 0.1), ``h_s``
        (inertia constant, s on the group's capacity, rounded to 1e-4), ``droop`` (pu, None
        for a group without frequency response or droop) and ``lag_s`` (a responding
        battery's activation lag, s, else None).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24_grid, mix_table
    >>> rows = mix_table(ieee24_grid())
    >>> rows[2]
    {'group': 'battery', 'kind': 'battery', 'buses': '7', 'capacity_mw': 300.0,
     'dispatch_mw': 0.0, 'h_s': 0.0, 'droop': 0.02, 'lag_s': 0.02}
    >>> sum(r["dispatch_mw"] for r in rows)  # MW: 2850 MW of load less the plant's 400 MW
    2450.0
    """
    return [{"group": g.name, "kind": g.kind, "buses": ",".join(map(str, g.buses)),
             "capacity_mw": g.capacity_mw, "dispatch_mw": round(g.dispatch_mw, 1),
             "h_s": round(g.h_s, 4),
             "droop": g.value("r") if g.responds and "r" in DEFAULTS[g.kind] else None,
             "lag_s": g.value("t_b") if g.responds and g.kind == "battery" else None}
            for g in grid.groups]


def ieee24(kind: str = "vsps", controller: str = "governor", *,
           unit: UnitParameters | None = None, dispatch_mw: float = 200.0,
           load_step_mw: float = 100.0, sample_time: float = 0.01, plant: str = "reduced",
           settings: Settings | dict | None = None, units_online: int = 2,
           system: str = "rts", grid_change=None, grid: GridParameters | None = None) -> Case:
    """The paper's case: +100 MW at each of buses 5, 8 and 14 at t = 0.

    Builds the grid (:func:`ieee24_grid`), the plant of ``units_online`` identical units at
    bus 13 at their steady state (:func:`vsps_toolbox.models.build_plant`), its controllers
    (:func:`vsps_toolbox.controllers.for_plant`) and the scenario: three
    :class:`~vsps_toolbox.simulation.LoadStep` of ``load_step_mw`` at t = 0.

    Parameters
    ----------
    kind : {"vsps", "fsps"}, optional
        Variable-speed or fixed-speed pumped-storage units (default ``"vsps"``).
    controller : str, optional
        A registered controller (:data:`vsps_toolbox.controllers.CONTROLLERS`): for VSPS units
        ``"governor"`` (constant power command with the speed governor and feedforward,
        the default), ``"vic"`` (virtual inertia control over it), ``"ampc"`` (the adaptive
        MPC) or one of your own; FSPS units have their governors (``"governor"`` or
        ``"fsps"``).
    unit : UnitParameters, optional
        The pumped-storage unit (default: the stock ``paper-250MW``).
    dispatch_mw : float, optional
        Each unit's output before the disturbance, MW, in ``(0, rated power]`` (default
        200.0).
    load_step_mw : float, optional
        The load step at each of buses 5, 8 and 14, MW (default 100.0).
    sample_time : float, optional
        Sample time of the governors and the VIC, s (default 0.01; the AMPC's is in its
        settings).
    plant : {"reduced", "detailed"}, optional
        VSPS unit model: reduced power loop, or the detailed DFIM with vector control
        (default ``"reduced"``; ``"detailed"`` needs ``kind="vsps"``).
    settings : VICSettings, AMPCSettings or dict, optional
        The controller's settings (default: the controller's defaults; the tuned ones are
        :func:`~vsps_toolbox.studies.tuning.tuned_settings`).
    units_online : int, optional
        Identical units at bus 13, 0 to 8 (default 2; 0: the grid alone, no controllers).
    system : {"rts", "calibrated"}, optional
        The test system's variant (:data:`~vsps_toolbox.cases.ieee24.SYSTEMS`): the RTS data
        with a fast battery, or calibrated to the paper's fixed-speed speed drop of 0.05 pu
        (default ``"rts"``).
    grid : GridParameters, optional
        A grid of your own in place of the modified RTS-24 (e.g.
        :meth:`vsps_toolbox.GridParameters.from_toml`, or ``vsps grid import``): its groups
        keep the dispatch of the file (the plant's output comes on top: the load the grid
        serves is its own generation plus the plant's), the load steps the same (three of
        ``load_step_mw`` at t = 0: in one frequency they are one step of ``3 load_step_mw``),
        no bus-13 room check; ``system`` must then be ``"rts"``. Default None.
    grid_change : GridChange, optional
        One changed assumption of the grid (:class:`~vsps_toolbox.models.grid.GridChange`,
        applied by :func:`~vsps_toolbox.models.grid.apply_change`), for sensitivity studies.

    Returns
    -------
    Case
        Named ``ieee24[-calibrated]-fsps-PLANT`` or ``ieee24[-calibrated]-vsps-CONTROLLER-PLANT``,
        with its title.

    Raises
    ------
    ParameterError
        If ``system``, ``kind``, ``controller`` or ``plant`` is not one of its values, if
        ``units_online`` is out of range or does not fit bus 13, if ``controller`` is not
        ``"governor"`` for FSPS units, or if ``settings`` or ``grid_change`` are invalid.
    InfeasibleDispatchError
        If ``dispatch_mw`` is outside the unit's rating, or no steady state exists for it
        within the limits (of the units or of the grid's synchronous groups).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> case = ieee24("vsps", "vic")
    >>> case.name, case.plant.kind, case.plant.dispatch_mw
    ('ieee24-vsps-vic-reduced', 'vsps', [200.0, 200.0])
    >>> [(e.t, e.mw, e.bus) for e in case.scenario.events]
    [(0.0, 100.0, 5), (0.0, 100.0, 8), (0.0, 100.0, 14)]
    >>> ieee24("fsps", system="calibrated").name
    'ieee24-calibrated-fsps-reduced'
    """
    _system(system)
    if kind not in ("vsps", "fsps"):
        raise ParameterError(f"kind = {kind!r}: expected 'vsps' or 'fsps'")
    unit = unit or load_unit("paper-250MW")
    if not (np.isfinite(dispatch_mw) and 0.0 < dispatch_mw <= unit.unit.rated_power_mw):
        raise InfeasibleDispatchError(f"dispatch = {dispatch_mw!r} MW is outside the unit's "
                                      f"rating (0, {unit.unit.rated_power_mw:g}] MW")
    if isinstance(units_online, bool) or not isinstance(units_online, (int, np.integer)) \
            or not 0 <= units_online <= 8:
        raise ParameterError(f"units_online = {units_online!r}: valid range 0 to 8 units",
                             parameter="units_online", value=units_online)
    n = int(units_online)
    own = grid is not None
    if own:
        if system != "rts":
            raise ParameterError(f"system = {system!r} is a variant of the RTS-24: with a grid "
                                 "of your own leave it at 'rts'")
    else:
        room = int(BUS13_MW // unit.unit.rated_power_mw)
        if n > room:
            raise ParameterError(f"units_online = {n}: bus {PLANT_BUS} holds {BUS13_MW:g} MW, "
                                 f"room for at most {room} units of "
                                 f"{unit.unit.rated_power_mw:g} MW",
                                 parameter="units_online", value=n)
        grid = ieee24_grid(n * dispatch_mw, n, unit.unit.rated_power_mw, system)
    if grid_change is not None:
        grid = apply_change(grid, grid_change)
    model = build_plant(grid, [unit] * n, [dispatch_mw] * n, kind, plant)
    ctrl: list[Controller] = for_plant(model, controller, settings=settings,
                                       sample_time=sample_time) if n else []
    if own:
        scenario = Scenario(f"+{3 * load_step_mw:g} MW at t = 0",
                            tuple(LoadStep(0.0, load_step_mw) for _ in range(3)))
    else:
        scenario = Scenario(f"+{3 * load_step_mw:g} MW: {load_step_mw:g} MW at each of buses "
                            "5, 8, 14 at t = 0",
                            tuple(LoadStep(0.0, load_step_mw, bus) for bus in (5, 8, 14)))
    if n == 0:
        name = ("grid" if own else "ieee24" if system == "rts" else f"ieee24-{system}") \
            + "-alone"
        title = (("Your grid" if own else "Modified IEEE 24-bus system"
                  + (" (calibrated)" if system != "rts" else ""))
                 + f" without pumped storage: {scenario.name}")
        return Case(name, model, ctrl, scenario, title)
    prefix = "grid" if own else "ieee24" if system == "rts" else f"ieee24-{system}"
    name = f"{prefix}-{kind}-{plant}" if kind == "fsps" else f"{prefix}-{kind}-{controller}-{plant}"
    spec = resolve(kind, controller)
    what = spec.title if kind == "fsps" else f"VSPS, {spec.title}"
    size = f"{n} × {unit.unit.rated_power_mw:g} MW" if n > 1 else \
        f"one {unit.unit.rated_power_mw:g} MW"
    where = f"at bus {PLANT_BUS}" if not own else "on it"
    title = (("Your grid, " if own else
              f"Modified IEEE 24-bus system{' (calibrated)' if system != 'rts' else ''}, ")
             + f"{size} {what} {where}"
             + (" (detailed DFIM)" if plant == "detailed" else "")
             + f": {scenario.name}")
    return Case(name, model, ctrl, scenario, title)
