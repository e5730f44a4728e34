"""How strong is the test system? The fixed-speed case under one changed assumption at a time.

The paper states that the fixed-speed units' speed, which is the grid frequency, falls by about
0.05 pu before the nadir; the RTS variant of :func:`~.ieee24.ieee24` gives about 0.015 pu. Each
:class:`GridChange` changes one assumption of the grid (a group's response, droop, lag or
headroom, the load damping, the inertia) and :func:`grid_strength` simulates the fixed-speed
case on it, so that a table shows which assumptions make the grid stiff.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import Executor

from ..cases.ieee24 import CALIBRATED
from ..models.grid import GridChange, apply_change

__all__ = ["GRID_CHANGES", "grid_strength"]


#: The assumptions :func:`grid_strength` varies by default (on the RTS variant).
GRID_CHANGES: tuple[GridChange, ...] = (
    GridChange("rts", "none (the RTS variant: battery at 2 % droop, 20 ms lag)"),
    GridChange("battery_droop_5", "battery droop 5 % (as the synchronous groups)",
               {"battery": {"params": {"r": 0.05}}}),
    GridChange("battery_lag_1s", "battery lag 1 s (2 % droop)",
               {"battery": {"params": {"t_b": 1.0}}}),
    CALIBRATED,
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


def _one(change: GridChange, system: str, duration: float) -> dict:
    from ..cases.ieee24 import ieee24
    from ..controllers import for_plant
    from ..models.plant import build_plant
    from ..simulation import simulate
    from ..simulation.engine import SimulationError
    from ..simulation.metrics import frequency_metrics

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
                  progress: bool | None = None,
                  store: str | os.PathLike[str] | None = None) -> list[dict]:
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
    store : str or os.PathLike, optional
        A folder that keeps each row as it comes (:class:`~vsps_toolbox.studies.StudyStore`;
        a killed study resumes from it). Default None: nothing written.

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

    >>> from vsps_toolbox.studies.strength import GRID_CHANGES, grid_strength
    >>> [row] = grid_strength(GRID_CHANGES[:1], duration=5.0, progress=False)
    >>> row["key"], round(row["nadir_hz"], 3), row["nadir_time_s"], row["recovers"]
    ('rts', 0.913, 2.48, True)
    """
    import dataclasses

    from .runner import StudyStore, Task, run

    tasks = [Task(f"{i:03d} {c.key}", _one, (c, system, duration)) for i, c in enumerate(changes)]
    if store is not None:
        store = StudyStore(store, {"study": "grid_strength", "system": system,
                                   "duration_s": duration,
                                   "changes": [dataclasses.asdict(c) for c in changes]})
    return list(run(tasks, executor=executor, progress=progress, desc="grid strength",
                    store=store).values())
