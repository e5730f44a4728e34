"""How strong is the test system? The fixed-speed case under one changed assumption at a time.

The paper states that the fixed-speed units' speed, which is the grid frequency, falls by about
0.05 pu before the nadir; the RTS variant of :func:`~.ieee24.ieee24` gives about 0.015 pu. Each
:class:`GridChange` changes one assumption of the grid (a group's response, droop, lag or
headroom, the load damping, the inertia) and :func:`grid_strength` simulates the fixed-speed
case on it, so that a table shows which assumptions make the grid stiff.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field

from ..errors import ParameterError
from ..models.grid import GridParameters
from .ieee24 import CALIBRATED_BATTERY_DROOP as BATTERY_DROOP
from .ieee24 import CALIBRATED_BATTERY_LAG_S as BATTERY_LAG

__all__ = ["GridChange", "GRID_CHANGES", "apply_change", "grid_strength"]


@dataclass(frozen=True)
class GridChange:
    """One changed assumption of a grid.

    :func:`apply_change` applies it to a grid; :func:`~vsps_toolbox.cases.ieee24` takes one
    as ``grid_change``; :data:`GRID_CHANGES` holds the ones :func:`grid_strength` varies.

    Parameters
    ----------
    key : str
        Short name (``"battery_primary"``).
    label : str
        What changes, for a table.
    groups : mapping, optional
        Per group name, the :class:`~vsps_toolbox.models.GenerationGroup` fields to replace
        (``{"battery": {"params": {"r": 0.05}}}``; ``params`` are merged into the group's
        own); default none.
    d_sys : float, optional
        Load damping to use instead, pu on the 100 MVA system base (default None: the
        grid's).
    inertia_factor : float, optional
        The grid's inertia constant (without the plant) is multiplied by this (> 0, default
        1.0: unchanged).

    Examples
    --------
    >>> from vsps_toolbox.cases.strength import GridChange
    >>> change = GridChange("bat5", "battery at 5 % droop", {"battery": {"params": {"r": 0.05}}})
    >>> change.key, change.d_sys, change.inertia_factor
    ('bat5', None, 1.0)
    """

    key: str
    label: str
    groups: Mapping[str, Mapping] = field(default_factory=dict)
    d_sys: float | None = None
    inertia_factor: float = 1.0


#: The assumptions :func:`grid_strength` varies by default (on the RTS variant).
GRID_CHANGES: tuple[GridChange, ...] = (
    GridChange("rts", "none (the RTS variant: battery at 2 % droop, 20 ms lag)"),
    GridChange("battery_droop_5", "battery droop 5 % (as the synchronous groups)",
               {"battery": {"params": {"r": 0.05}}}),
    GridChange("battery_lag_1s", "battery lag 1 s (2 % droop)",
               {"battery": {"params": {"t_b": 1.0}}}),
    GridChange("battery_primary", f"battery in primary control: {100 * BATTERY_DROOP:g} % "
               f"droop, {BATTERY_LAG:g} s lag (the calibrated variant)",
               {"battery": {"params": {"r": BATTERY_DROOP, "t_b": BATTERY_LAG}}}),
    GridChange("battery_off", "battery without frequency response",
               {"battery": {"frequency_response": False}}),
    GridChange("nuclear_blocked", "nuclear governors blocked (base load)",
               {"nuclear": {"frequency_response": False}}),
    GridChange("no_load_damping", "no load damping (D_sys = 0)", d_sys=0.0),
    GridChange("load_damping_1pct", "load damping 1 % of load per 1 % of frequency "
               "(D_sys = 28.5 pu)", d_sys=28.5),
    GridChange("inertia_half", "grid inertia halved", inertia_factor=0.5),
    GridChange("inertia_double", "grid inertia doubled", inertia_factor=2.0),
)


def apply_change(grid: GridParameters, change: GridChange) -> GridParameters:
    """The grid with ``change`` applied (a new object; ``grid`` is not modified).

    Parameters
    ----------
    grid : GridParameters
        The grid (e.g. :func:`~vsps_toolbox.cases.ieee24_grid`'s).
    change : GridChange
        What to change.

    Returns
    -------
    GridParameters
        A copy with the groups' fields replaced (their ``params`` merged), ``d_sys`` replaced
        if given, and ``h_extra`` shifted so that ``h_sys`` (s on 100 MVA) is
        ``inertia_factor`` times the original.

    Raises
    ------
    ParameterError
        If ``change`` names a group the grid does not have, ``inertia_factor <= 0``, or a
        replaced group field is invalid (:class:`~vsps_toolbox.models.GenerationGroup`
        checks it).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24_grid
    >>> from vsps_toolbox.cases.strength import GRID_CHANGES, apply_change
    >>> grid = ieee24_grid()
    >>> changes = {c.key: c for c in GRID_CHANGES}
    >>> round(grid.h_sys, 3), round(apply_change(grid, changes["inertia_half"]).h_sys, 3)
    (54.39, 27.195)
    >>> round(grid.droop_sum, 2), round(apply_change(grid, changes["battery_droop_5"]).droop_sum, 2)
    (410.49, 320.49)
    """
    names = {g.name for g in grid.groups}
    unknown = set(change.groups) - names
    if unknown:
        raise ParameterError(f"change {change.key!r}: no group {sorted(unknown)[0]!r} in the "
                             f"grid; groups: {', '.join(sorted(names))}")
    if not change.inertia_factor > 0:
        raise ParameterError(f"change {change.key!r}: inertia_factor = "
                             f"{change.inertia_factor!r} must be > 0")
    groups = []
    for g in grid.groups:
        kw = dict(change.groups.get(g.name, {}))
        if "params" in kw:
            kw["params"] = {**g.params, **kw["params"]}
        groups.append(dataclasses.replace(g, **kw) if kw else g)
    new = dataclasses.replace(grid, groups=tuple(groups))
    if change.d_sys is not None:
        new = dataclasses.replace(new, d_sys=float(change.d_sys))
    if change.inertia_factor != 1.0:
        h = new.h_sys
        new = dataclasses.replace(new, h_extra=new.h_extra + (change.inertia_factor - 1.0) * h)
    return new


def _one(change: GridChange, system: str, duration: float) -> dict:
    from ..controllers import for_plant
    from ..models.plant import build_plant
    from ..simulation import simulate
    from ..simulation.engine import SimulationError
    from ..simulation.metrics import frequency_metrics
    from .ieee24 import ieee24

    base = ieee24("fsps", system=system)
    grid = apply_change(base.plant.grid, change)
    plant = build_plant(grid, base.plant.units, base.plant.dispatch_mw, "fsps")
    row = {"key": change.key, "change": change.label, "h_sys_s": grid.h_sys,
           "droop_sum_pu": grid.droop_sum, "d_sys_pu": grid.d_sys,
           "headroom_mw": sum(g.capacity_mw - g.dispatch_mw for g in grid.groups if g.responds),
           "plant_headroom_mw": sum(u.unit.rated_power_mw - p for u, p in
                                    zip(plant.units, plant.dispatch_mw, strict=True))}
    try:
        res = simulate(plant, for_plant(plant, "governor"), base.scenario, duration,
                       progress=False)
    except SimulationError as exc:
        return {**row, "nadir_hz": None, "nadir_pu": None, "nadir_time_s": None,
                "recovers": False, "note": str(exc)}
    m = frequency_metrics(res)
    return {**row, "nadir_hz": m["max_deviation_hz"], "nadir_pu": m["max_deviation_pu"],
            "nadir_time_s": m["max_deviation_time_s"],
            # a nadir at the end of the run is no nadir: the frequency is still falling
            "recovers": m["max_deviation_time_s"] < duration - 1.0, "note": ""}


def grid_strength(changes: Sequence[GridChange] = GRID_CHANGES, *, system: str = "rts",
                  duration: float = 40.0, executor: Executor | None = None,
                  progress: bool | None = None) -> list[dict]:
    """The fixed-speed case's nadir on the test system with each change (one row each).

    Each row is one simulation of ``ieee24("fsps", system=system)`` with its grid changed,
    over ``duration``.

    Parameters
    ----------
    changes : sequence of GridChange, optional
        The changes, one run each (default :data:`GRID_CHANGES`).
    system : {"rts", "calibrated"}, optional
        The test system's variant the changes apply to (default ``"rts"``).
    duration : float, optional
        Simulated time of each run, s (default 40.0).
    executor : Executor, optional
        Runs the changes in parallel (anything with ``submit``: a
        :mod:`concurrent.futures` executor, a Dask client); default None: one after another.
    progress : bool, optional
        A progress bar on stderr unless False (default None: shown).

    Returns
    -------
    list of dict
        One row per change, in order: ``key``, ``change``, ``nadir_hz`` (the maximum frequency
        deviation, a magnitude, Hz), ``nadir_pu`` (pu of the rated frequency),
        ``nadir_time_s``, ``recovers`` (False if the frequency still falls at the end of the
        run), ``h_sys_s`` (s on 100 MVA), ``droop_sum_pu`` (the grid's ``sum S_j / delta_j``
        on 100 MVA), ``d_sys_pu``, ``headroom_mw`` (upward reserve of the grid's responding
        groups; a battery's is its rating), ``plant_headroom_mw`` (the pumped-storage units'
        rating less their dispatch), ``note`` (why a run failed: then the nadir keys are
        None and ``recovers`` is False).

    Raises
    ------
    ParameterError
        If ``system`` is unknown or a change does not apply to the grid
        (:func:`apply_change`); a failed simulation gives a row with a ``note`` instead.

    Examples
    --------
    One change over 5 s (the default is every change over 40 s):

    >>> from vsps_toolbox.cases.strength import GRID_CHANGES, grid_strength
    >>> [row] = grid_strength(GRID_CHANGES[:1], duration=5.0, progress=False)
    >>> row["key"], round(row["nadir_hz"], 3), row["nadir_time_s"], row["recovers"]
    ('rts', 0.913, 2.48, True)
    """
    from tqdm.auto import tqdm

    args = [(c, system, duration) for c in changes]
    if executor is None:
        it = (_one(*a) for a in args)
    else:
        futures = [executor.submit(_one, *a) for a in args]  # Dask clients too
        it = (f.result() for f in futures)
    return list(tqdm(it, total=len(args), desc="grid strength", disable=progress is False))
