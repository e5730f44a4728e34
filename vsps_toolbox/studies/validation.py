"""The validation set: named, versioned scenarios on which a controller design is judged.

Each :class:`Scenario` changes the stock case study in one respect (the test system's variant,
the dispatch, the disturbance, the grid, the unit, the units online, the plant model or the
AMPC's sample time). :func:`validate` runs on every scenario the fixed-speed units (FSPS),
VIC and the AMPC for 30 s, and the bounds over 10 s (longer where a bound has not recovered
by its window's end, :func:`extended_horizon`): the perfect-foresight one and the
**causal** one, the same optimal-control problem with the units' inputs held until the AMPC's
first informed action (one sample time plus its delay after the disturbance; see
:mod:`vsps_toolbox.optimal.bound`). Every task goes to the study runner
(:func:`~vsps_toolbox.studies.runner.run`): any executor, one progress bar, a resumable store.

What the AMPC is held to on every scenario (:data:`BAR`, checked by :meth:`Validation.bar`):

- **no failure**: no integrator or solver failure, no fallback to the droop law;
- **every exact limit kept**: ``I_r``, ``I_s``, ``U_r``, the gate's travel and rate, the
  rotor's speed range (on the plant it runs on, reduced or detailed);
- **better than FSPS and VIC** wherever the causal bound beats FSPS by more than 2 %;
- **a share of the causal bound** ``(d_fsps - d) / (d_fsps - d_causal)`` of at least 0.85
  where that bound beats FSPS by more than 2 %, and a median of at least 0.9 across the set
  (on the detailed plant, against the reduced plant's bound: the bound is solved on the
  reduced plant only);
- **the reserve restored**: 30 s after the disturbance each rotor's speed is above its floor
  by at least half of its margin before the disturbance, and the frequency does not fall below
  its first extreme again while it recovers.

The sets (:data:`SETS`, version :data:`VERSION`): ``"quick"`` (the stock case: what the test
suite runs) and ``"full"`` (every scenario the toolbox validates against, what ``vsps validate
--set full`` runs and the documentation records).
"""

from __future__ import annotations

import json
import os
import statistics
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import ParameterError
from ..models.grid import GridChange
from ..simulation.metrics import RESERVE_AFTER_S, RESERVE_FRACTION

__all__ = ["Scenario", "SCENARIOS", "SETS", "VERSION", "BAR", "Validation", "validate",
           "first_extreme", "assess_run", "OTHER_UNIT", "extended_horizon", "PLATEAU"]

#: The validation set's version: it changes whenever a scenario or the bar does.
VERSION = "4"
#: The unit of other parameters than the stock one (shipped with the tests).
OTHER_UNIT = "tests/data/units/validation-280MW.toml"
#: The bar the AMPC must reach on every scenario (see the module docstring).
BAR = {"min_share": 0.85, "median_share": 0.9, "material_pct": 2.0,
       "reserve_fraction": RESERVE_FRACTION, "reserve_after_s": RESERVE_AFTER_S,
       "dip_tolerance_hz": 1e-3}


@dataclass(frozen=True)
class Scenario:
    """One scenario of the validation set: the stock case study with one change.

    Parameters
    ----------
    name : str
        A short identifier (``"h05"``), unique in the set.
    label : str
        What a reader calls it (``"H_sys x 0.5"``).
    system : {"rts", "calibrated"}, optional
        The test system's variant (default ``"rts"``).
    unit : dict, optional
        Changes of the unit (as :class:`~vsps_toolbox.studies.sensitivity.Variation`:
        ``t_w`` and ``rate_max`` as factors, other keys as values), default none.
    unit_file : str, optional
        A unit parameter file in place of the stock unit (a path relative to the current
        folder or the package's source tree), default None.
    dispatch_mw : float, optional
        Each unit's output before the step, MW (default 200).
    step_mw : float, optional
        The load step at each of buses 5, 8 and 14, MW (default 100: 300 MW in all).
    units_online : int, optional
        Units at bus 13 (default 2).
    grid : GridChange, optional
        A change of the grid (default None).
    sample_time : float, optional
        The AMPC's sample time, s (default None: its settings').
    plant : {"reduced", "detailed"}, optional
        The plant VIC and the AMPC run on (default ``"reduced"``; FSPS and the bounds are on
        the reduced plant).

    Examples
    --------
    >>> from vsps_toolbox.studies.validation import SETS, Scenario
    >>> [s.name for s in SETS["quick"]]
    ['stock']
    >>> len(SETS["full"]), Scenario("x", "x", step_mw=50.0).step_mw
    (24, 50.0)
    """

    name: str
    label: str
    system: str = "rts"
    unit: dict = field(default_factory=dict)
    unit_file: str | None = None
    dispatch_mw: float | None = None
    step_mw: float | None = None
    units_online: int = 2
    grid: GridChange | None = None
    sample_time: float | None = None
    plant: str = "reduced"

    def case_kwargs(self) -> dict:
        """The keyword arguments of :func:`~vsps_toolbox.cases.ieee24` for this scenario.

        Returns
        -------
        dict
            ``unit`` (the scenario's :class:`~vsps_toolbox.params.UnitParameters`),
            ``dispatch_mw``, ``load_step_mw``, ``units_online``, ``system`` and
            ``grid_change`` (without the plant, the controller and its settings).
        """
        from ..params import load_unit
        from .sensitivity import Variation, _unit_for

        if self.unit_file:
            path = Path(self.unit_file)
            if not path.is_absolute() and not path.exists():
                path = Path(__file__).resolve().parents[2] / self.unit_file
            base = load_unit(path)
        else:
            base = load_unit("paper-250MW")
        u = _unit_for(base, Variation("", "", unit=dict(self.unit)))
        return {"unit": u, "dispatch_mw": self.dispatch_mw or 200.0,
                "load_step_mw": self.step_mw or 100.0, "units_online": self.units_online,
                "system": self.system, "grid_change": self.grid}


def _g(name, label, **kw):
    return GridChange(name, label, **kw)


#: Every scenario of the full set, in the order of the tables.
SCENARIOS: tuple[Scenario, ...] = (
    Scenario("stock", "the stock case"),
    Scenario("calibrated", "calibrated variant", system="calibrated"),
    Scenario("p150", "150 MW per unit", dispatch_mw=150.0),
    Scenario("p175", "175 MW per unit", dispatch_mw=175.0),
    Scenario("p225", "225 MW per unit", dispatch_mw=225.0),
    Scenario("p250", "250 MW per unit", dispatch_mw=250.0),
    Scenario("step150", "load step 150 MW", step_mw=50.0),
    Scenario("step450", "load step 450 MW", step_mw=150.0),
    Scenario("h05", "H_sys x 0.5", grid=_g("h05", "H_sys x 0.5", inertia_factor=0.5)),
    Scenario("h2", "H_sys x 2", grid=_g("h2", "H_sys x 2", inertia_factor=2.0)),
    Scenario("tw05", "T_w x 0.5", unit={"t_w": 0.5}),
    Scenario("tw2", "T_w x 2", unit={"t_w": 2.0}),
    Scenario("rate05", "gate rate x 0.5", unit={"rate_max": 0.5}),
    Scenario("bat5", "battery at 5 % droop", grid=_g(
        "bat5", "battery at 5 % droop", groups={"battery": {"params": {"r": 0.05}}})),
    Scenario("nuc", "nuclear governors blocked", grid=_g(
        "nuc", "nuclear blocked", groups={"nuclear": {"frequency_response": False}})),
    Scenario("floor088", "speed floor 0.88 pu", unit={"speed_min": 0.88}),
    Scenario("ts005", "AMPC at 0.05 s", sample_time=0.05),
    Scenario("ts02", "AMPC at 0.2 s", sample_time=0.2),
    Scenario("units1", "1 unit online", units_online=1),
    Scenario("units3", "3 units of 190 MW online", units_online=3, dispatch_mw=150.0,
             unit={"rated_power_mw": 190.0, "rated_apparent_power_mva": 211.1}),
    Scenario("units4", "4 units of 145 MW online", units_online=4, dispatch_mw=115.0,
             unit={"rated_power_mw": 145.0, "rated_apparent_power_mva": 161.1}),
    Scenario("detailed", "detailed DFIM plant", plant="detailed"),
    Scenario("detailed_cal", "detailed DFIM plant, calibrated", system="calibrated",
             plant="detailed"),
    Scenario("other_unit", "another unit (280 MW)", unit_file=OTHER_UNIT, dispatch_mw=220.0),
)
#: The named sets.
SETS: dict[str, tuple[Scenario, ...]] = {"quick": SCENARIOS[:1], "full": SCENARIOS}


def first_extreme(dev, drop: float = 0.02) -> tuple[float, int]:
    """The first extreme of a deviation and where it is.

    The first extreme is the running maximum at the first instant the deviation has fallen
    ``drop`` (a fraction) below it: the frequency has turned. A deviation that never turns
    has its maximum as its first extreme.

    Parameters
    ----------
    dev : array_like
        The deviation (positive in the direction the disturbance drives it), any unit.
    drop : float, optional
        The fall below the running maximum that marks the turn (default 0.02).

    Returns
    -------
    tuple of (float, int)
        The extreme's value and index.

    Examples
    --------
    >>> from vsps_toolbox.studies.validation import first_extreme
    >>> first_extreme([0.0, 0.5, 1.0, 0.9, 0.95, 1.2])
    (1.0, 2)
    >>> first_extreme([0.0, 1.0, 2.0])
    (2.0, 2)
    """
    import numpy as np

    d = np.asarray(dev, float)
    run = np.maximum.accumulate(d)
    turned = np.nonzero(d < (1.0 - drop) * run)[0]
    if len(turned) == 0:
        k = int(np.argmax(d))
        return float(d[k]), k
    k = int(np.argmax(d[:turned[0] + 1]))
    return float(d[k]), k


def assess_run(res, case, event_t: float = 0.0) -> dict:
    """What the validation set reads of one closed-loop run.

    Parameters
    ----------
    res : SimulationResult
        A run of ``case`` at least ``BAR["reserve_after_s"]`` after the disturbance (for the
        reserve; a shorter run is assessed at its end).
    case : Case
        The case it ran (its plant's units give the limits).
    event_t : float, optional
        The disturbance's time, s (default 0).

    Returns
    -------
    dict
        ``max_deviation_hz``, ``time_s``; ``fallbacks`` (controller steps that did not apply
        their own solution); with variable-speed units: ``limits_kept`` (bool) and
        ``limits`` (the worst use per limit: ``i_r``, ``i_s``, ``u_r``, ``g_rate`` as fractions,
        ``omega_r_min``, ``omega_r_max``, ``g_min``, ``g_max`` in pu), ``reserve`` (per unit
        the speed margin above the floor 30 s after the disturbance as a fraction of its
        margin before; 1 for a rotor dispatched at its floor that is there again, else 0),
        ``reserve_restored`` (bool), ``first_extreme_hz``,
        ``later_max_hz`` (the largest deviation after the first extreme) and
        ``no_second_dip`` (bool).

    Examples
    --------
    A short run of the stock VIC (the validation set's runs last 30 s):

    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.simulation import simulate
    >>> from vsps_toolbox.studies.validation import assess_run
    >>> case = ieee24("vsps", "vic")
    >>> res = simulate(case.plant, case.controllers, case.scenario, 3.0, progress=False)
    >>> a = assess_run(res, case)
    >>> a["limits_kept"], a["fallbacks"], sorted(a["reserve"])
    (True, 0, ['unit1', 'unit2'])
    """
    import numpy as np

    from ..simulation.metrics import (frequency_metrics, limit_overrun, limit_utilization,
                                      speed_reserve)

    m = frequency_metrics(res)
    out = {"max_deviation_hz": m["max_deviation_hz"], "time_s": m["time_s"]}
    fb = 0
    for name in res.diagnostics:
        d = res.diagnostics_frame(name)
        if "fallback" in d:
            fb += int((d["fallback"] != "none").sum())
    out["fallbacks"] = fb
    plant = case.plant
    if plant.kind != "vsps":
        return out
    lim = limit_utilization(res, plant.units, "vsps")
    tol = 1e-6
    worst = {k: max(v[k] for v in lim.values()) for k in ("i_r", "i_s", "u_r", "G_rate")}
    out["limits_kept"] = bool(limit_overrun(plant.units, lim, "vsps") <= tol)
    out["limits"] = {"i_r": worst["i_r"], "i_s": worst["i_s"], "u_r": worst["u_r"],
                     "g_rate": worst["G_rate"],
                     "omega_r_min": min(v["omega_r_min"] for v in lim.values()),
                     "omega_r_max": max(v["omega_r_max"] for v in lim.values()),
                     "g_min": min(v["G_min"] for v in lim.values()),
                     "g_max": max(v["G_max"] for v in lim.values())}
    t = np.asarray(res.t)
    k0 = max(int(np.searchsorted(t, event_t)) - 1, 0)
    reserve = speed_reserve(res, plant.units, event_t, BAR["reserve_after_s"])
    out["reserve"] = reserve
    out["reserve_restored"] = bool(all(r >= BAR["reserve_fraction"] for r in reserve.values()))
    f0 = plant.frequency_hz
    w_pcc = np.asarray(res["omega_pcc"])
    sign = 1.0 if w_pcc[k0:].min() - 1.0 < -(w_pcc[k0:].max() - 1.0) else -1.0
    dev = sign * (1.0 - w_pcc[k0:]) * f0
    ext, k = first_extreme(dev)
    later = float(dev[k + 1:].max()) if k + 1 < len(dev) else ext
    out.update({"first_extreme_hz": ext, "later_max_hz": later,
                "no_second_dip": bool(later <= ext + BAR["dip_tolerance_hz"])})
    return out


def _settings(name: str, sc: Scenario):
    from ..controllers import registry
    from .tuning import tuned_settings

    spec = registry.get(name)
    st = tuned_settings(name, sc.system) if spec.settings is not None else None
    if sc.sample_time is not None and st is not None and "sample_time" in st.field_names():
        st = st.replace(sample_time=sc.sample_time)
    return st


def _study_kwargs(sc: Scenario) -> dict:
    """The case's keyword arguments in the case study's own form (the same dict, key order
    included, for an unchanged case): a scenario's runs are then the case study's tasks, and
    a result cache (:mod:`~vsps_toolbox.studies.cache`) serves both."""
    kw = sc.case_kwargs()
    stock = not sc.unit and not sc.unit_file
    base = {"unit": None if stock else kw["unit"], "dispatch_mw": kw["dispatch_mw"],
            "load_step_mw": kw["load_step_mw"], "units_online": kw["units_online"],
            "system": kw["system"], "grid": None}
    if sc.grid is not None:
        base["grid_change"] = sc.grid
    return base


def _cached(key, fn, *args):
    """``fn(*args)`` through the study runner in this process (so through the environment's
    result cache, when one is set)."""
    from .runner import Task, run

    return run([Task(key, fn, args)], progress=False)[key]


def _run_task(sc: Scenario, name: str, duration: float, overrides: dict | None = None
              ) -> dict:
    """One configuration's run on one scenario, assessed (an error is a row, not a crash);
    ``overrides`` change its settings (an ablation's)."""
    from ..cases.ieee24 import ieee24
    from ..controllers import registry
    from .case_study import _run

    spec = registry.get(name)
    plant = sc.plant if spec.plant_kind == "vsps" else "reduced"
    st = _settings(name, sc)
    if overrides:
        st = st.replace(**overrides)
    kw = {**_study_kwargs(sc), "plant": plant, "settings": st}
    try:
        case = ieee24(spec.plant_kind, name, **kw)
        _, res, _ = _cached(name, _run, name, spec, kw, duration)
    except Exception as exc:  # noqa: BLE001 - a scenario may defeat a controller: record it
        return {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"}
    return {**assess_run(res, case), "plant": plant}


#: The ordering of IPOPT's linear solver for the set's bounds
#: (:attr:`~vsps_toolbox.optimal.bound.BoundSettings.ordering`): METIS, for the extended
#: bounds over 30 s (``benchmarks/bound.py`` measures the ratio).
ORDERING = "metis"

#: A bound whose deviation at its window's end is still this share of its peak or more has
#: not recovered by then (a plateau held to the end): :func:`extended_horizon` solves it over
#: the runs' length.
PLATEAU = 0.99


def extended_horizon(peak_time_s: float, horizon_s: float, interval_s: float,
                     longest_s: float, end_share: float = 0.0) -> float | None:
    """The next horizon of a bound that has not recovered by its window's end, or None.

    A bound over ``[0, horizon_s]`` is a lower bound on any controller's largest deviation
    over a longer run too, but where it has not recovered by the window's end the optimizer
    has traded what comes after the horizon for the window's peak, and the bound is looser
    than it need be. Two cases:

    - its peak lies in its last interval: it is solved again over 1.5 times the horizon
      (whole intervals, at most ``longest_s``, the run's length) until its peak lies inside;
    - its deviation at the window's end is still :data:`PLATEAU` (0.99) of its peak or more
      (``end_share``; the peak was reached earlier and held, typically with the rotors at
      their speed floor at the end: the kinetic energy spent by the window's end): it is
      solved over ``longest_s`` at once, since a longer window would only hold the plateau
      longer.

    Parameters
    ----------
    peak_time_s : float
        The bound's time of its largest deviation, s.
    horizon_s, interval_s : float
        Its horizon and its interval, s.
    longest_s : float
        The longest horizon, s (the runs' length).
    end_share : float, optional
        Its deviation at the window's end as a share of its peak, in [0, 1] (default 0:
        recovered).

    Returns
    -------
    float or None
        The horizon to solve it over next, s; None if it recovered inside the window or the
        horizon is already the longest.

    Examples
    --------
    >>> from vsps_toolbox.studies.validation import extended_horizon
    >>> extended_horizon(10.0, 10.0, 0.1, 30.0), extended_horizon(0.6, 10.0, 0.1, 30.0)
    (15.0, None)
    >>> extended_horizon(29.95, 22.5, 0.1, 30.0), extended_horizon(30.0, 30.0, 0.1, 30.0)
    (30.0, None)
    >>> extended_horizon(0.6, 10.0, 0.1, 30.0, end_share=0.999)  # a plateau to the end
    30.0
    >>> extended_horizon(0.6, 10.0, 0.1, 30.0, end_share=0.9)  # recovering
    """
    if horizon_s >= longest_s - 1e-9:
        return None
    if end_share >= PLATEAU:
        return float(longest_s)
    if peak_time_s < horizon_s - interval_s - 1e-9:
        return None
    return float(min(longest_s, round(1.5 * horizon_s / interval_s) * interval_s))


def _bound_task(sc: Scenario, hold_s: float, horizon: float, longest: float | None = None
                ) -> dict:
    """A scenario's bound with the units' inputs held ``hold_s`` after the disturbance, over
    ``horizon`` s, extended up to ``longest`` s while it has not recovered by its window's
    end (:func:`extended_horizon`); the record keeps each horizon's peak and the last one's
    deviation at its end."""
    from .case_study import _bound

    tried: dict[str, float] = {}
    h = horizon
    while True:
        args = (_study_kwargs(sc), h, hold_s, None, None, ORDERING)
        try:
            b = _cached("bound", _bound, *args)
        except Exception as exc:  # noqa: BLE001
            if not tried:
                return {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"}
            tried[f"{h:g}"] = f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
            break  # the last solved horizon's bound stands
        best = b
        tried[f"{h:g}"] = b.max_deviation_hz
        nxt = extended_horizon(b.max_deviation_time_s, h, _interval(),
                               longest if longest is not None else h, _end_share(b))
        if nxt is None:
            break
        h = nxt
    return {"max_deviation_hz": best.max_deviation_hz, "time_s": best.max_deviation_time_s,
            "hold_s": hold_s, "plant": "reduced", "horizon_s": float(best.settings.horizon_s),
            "horizons": tried, "end_share": _end_share(best)}


def _end_share(b) -> float:
    """A bound's deviation at its window's end as a share of its peak (0 for no peak)."""
    if b.max_deviation_pu <= 0.0:
        return 0.0
    return float(abs(b["omega_pcc"][-1] - 1.0) / b.max_deviation_pu)


def _held(sc: Scenario, name: str) -> int:
    """The causal bound's held intervals for configuration ``name`` on scenario ``sc``: its
    first action (:func:`~vsps_toolbox.studies.case_study.causal_hold` of its case's
    controllers) in whole intervals of the bound (0 below one interval)."""
    from ..cases.ieee24 import ieee24
    from ..controllers import registry
    from ..optimal.bound import BoundSettings
    from .case_study import _held as held_intervals
    from .case_study import causal_hold

    spec = registry.get(name)
    case = ieee24(spec.plant_kind, name, settings=_settings(name, sc), plant="reduced",
                  **sc.case_kwargs())
    return held_intervals(causal_hold(case.controllers), BoundSettings().interval_s)


@dataclass
class Validation:
    """The outcome of :func:`validate`: one row per scenario.

    Parameters
    ----------
    rows : list of dict
        Per scenario: ``scenario``, ``label``, ``plant``, ``system``, ``controllers`` (the
        compared configurations, the reference first), ``judged``; per configuration the
        record of :func:`assess_run` (or ``error``); ``bound`` and ``causal_bound`` (the
        judged configuration's: ``max_deviation_hz``, ``hold_s``, or ``error``); the derived
        ``causal_gain_pct`` (the causal bound's improvement over the reference),
        ``share_NAME`` per configuration (of the improvement of the causal bound of its own
        first action: a controller sampled every 10 ms gets the perfect-foresight one) and
        ``bar`` (each criterion of :data:`BAR` for the judged one: True, False, or None
        where it does not apply).
    set_name : str
        The set that ran.
    version : str, optional
        The set's version (default :data:`VERSION`).
    wall_time_s : float, optional
        Wall-clock time of the tasks the run computed (not those read from a store), s; in
        the record when known.
    resumed : int, optional
        How many of the run's ``tasks`` results were read from its store, not computed
        (default 0; in the record with ``tasks`` when known).
    tasks : int, optional
        How many tasks the run had (default None: not known).

    Examples
    --------
    >>> from vsps_toolbox.studies.validation import Validation
    >>> v = Validation([], "quick")
    >>> v.version, v.summary()["scenarios"]
    ('4', 0)
    """

    rows: list[dict]
    set_name: str
    version: str = VERSION
    wall_time_s: float | None = None
    resumed: int = 0
    tasks: int | None = None

    def _names(self) -> tuple[list[str], str]:
        """The compared configurations (the reference first) and the judged one."""
        for r in self.rows:
            if "controllers" in r:
                return list(r["controllers"]), r["judged"]
        return [], ""

    def summary(self) -> dict:
        """The set's verdict on the judged controller.

        Returns
        -------
        dict
            ``scenarios``; ``judged`` (its name); ``passed`` (scenarios meeting every
            criterion that applies), ``failed`` (their names and the criteria they miss),
            ``median_share`` (over the scenarios where the causal bound gains more than
            ``BAR["material_pct"]``) and ``median_ok``.
        """
        _, judged = self._names()
        failed = {}
        shares = []
        for r in self.rows:
            miss = [k for k, v in r.get("bar", {}).items() if v is False]
            if miss:
                failed[r["scenario"]] = miss
            v = r.get(f"share_{judged}")
            if v is not None and (r.get("causal_gain_pct") or 0) > BAR["material_pct"]:
                shares.append(v)
        med = statistics.median(shares) if shares else None
        return {"scenarios": len(self.rows), "judged": judged,
                "passed": len(self.rows) - len(failed), "failed": failed,
                "median_share": med,
                "median_ok": None if med is None else med >= BAR["median_share"]}

    def table(self) -> str:
        """The rows as a plain-text table (Hz; shares of the causal bound's improvement).

        Returns
        -------
        str
            Per scenario: every compared configuration, the causal and the perfect-foresight
            bound (Hz), the shares of every configuration but the reference, and the criteria
            the judged one misses ("ok" when none); then the summary and the failed runs.
        """
        from .case_study import _title

        names, judged = self._names()
        def short(n):
            return _title(n).split()[0][:5]

        head = f"{'scenario':34s} " + " ".join(f"{short(n):>7s}" for n in names) + \
            f" {'causal':>7s} {'bound':>7s} " + \
            " ".join(f"{short(n) + ' sh':>8s}" for n in names[1:]) + "  bar"
        lines = [f"validation set {self.set_name!r} v{self.version} (maximum frequency "
                 "deviation, Hz; shares of the causal bound's improvement over "
                 f"{short(names[0]) if names else 'the reference'})", head]

        def hz(r, k):
            v = r.get(k, {})
            return f"{v['max_deviation_hz']:7.4f}" if "max_deviation_hz" in v else \
                f"{'failed':>7s}"

        def sh(v):
            return f"{v:8.3f}" if v is not None else " " * 8

        for r in self.rows:
            miss = [k for k, v in r.get("bar", {}).items() if v is False]
            lines.append(f"{r['label'][:34]:34s} " + " ".join(hz(r, n) for n in names)
                         + f" {hz(r, 'causal_bound')} {hz(r, 'bound')} "
                         + " ".join(sh(r.get(f"share_{n}")) for n in names[1:]) + "  "
                         + (", ".join(miss) if miss else "ok"))
        s = self.summary()
        med = s["median_share"]
        lines.append(f"{_title(judged) if judged else 'judged'}: {s['passed']} of "
                     f"{s['scenarios']} scenarios meet the bar; median share "
                     + (f"{med:.4f}" if med is not None else "n/a")
                     + f" (bar {BAR['median_share']}, over the set)")
        for err in [f"{r['label']}: {k}: {r[k]['error']}" for r in self.rows
                    for k in (*names, "bound", "causal_bound") if "error" in r.get(k, {})]:
            lines.append("failed: " + err)
        return "\n".join(lines)

    def plot(self):
        """Each controller's share of the causal bound's improvement, per scenario.

        Returns
        -------
        matplotlib.figure.Figure
            Horizontal bars (every configuration but the reference) per scenario; the bar's
            0.85 dashed, 1 (the bound) solid; scenarios where a run failed are marked.
        """
        import numpy as np
        from matplotlib.figure import Figure

        from ..controllers import registry

        names, judged = self._names()
        fig = Figure(figsize=(9, 0.32 * len(self.rows) + 1.8), layout="constrained")
        ax = fig.subplots()
        y = np.arange(len(self.rows))
        others = names[1:]
        h = 0.8 / max(len(others), 1)
        for j, name in enumerate(others):
            vals = [r.get(f"share_{name}") for r in self.rows]
            spec = registry.get(name)
            ax.barh(y + (j - (len(others) - 1) / 2) * h,
                    [np.nan if v is None else v for v in vals], height=h, color=spec.color,
                    label=spec.title)
        ax.axvline(BAR["min_share"], color="k", ls="--", lw=1,
                   label=f"the bar ({BAR['min_share']})")
        ax.axvline(1.0, color="k", lw=1, label="the causal bound")
        ax.set_yticks(y, [r["label"] + (" (failed run)" if any(
            "error" in r.get(k, {}) for k in others) else "") for r in self.rows])
        ax.invert_yaxis()
        ax.set_xlabel("share of the causal bound's reduction of the maximum frequency "
                      "deviation")
        ax.grid(axis="x", alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")
        fig.suptitle(f"Validation set {self.set_name!r} (v{self.version})", fontsize=10)
        return fig

    #: The file names :meth:`write` writes into its folder.
    FILES = ("validation.json", "validation.txt", "validation.png")

    def to_json(self) -> dict:
        """The record, what :meth:`write` puts in ``validation.json``.

        Returns
        -------
        dict
            ``set``, ``version``, ``bar`` (:data:`BAR`), ``summary`` (:meth:`summary`),
            ``rows`` and, when known, ``wall_time_s``, ``tasks`` and ``resumed`` (how many
            of them were read from the store).
        """
        out = {"set": self.set_name, "version": self.version, "bar": BAR,
               "summary": self.summary(), "rows": self.rows}
        if self.wall_time_s is not None:
            out["wall_time_s"] = self.wall_time_s
        if self.tasks is not None:
            out["tasks"], out["resumed"] = self.tasks, self.resumed
        return out

    def write(self, out: str | os.PathLike[str] | None, *,
              json_file: str | os.PathLike[str] | None = None, overwrite: bool = False,
              outputs=None) -> list[Path]:
        """Write the record, the table and the figure, all or nothing.

        Parameters
        ----------
        out : str or os.PathLike or None
            The folder of :attr:`FILES` (None: none of them).
        json_file : str or os.PathLike, optional
            The record as JSON elsewhere as well (default None).
        overwrite : bool, optional
            Replace existing files (default False: refuse them).
        outputs : OutputSet, optional
            Add the files to this set instead of committing them here.

        Returns
        -------
        list of pathlib.Path
            The destinations.
        """
        from ..params import OutputSet

        dests = ([Path(out) / n for n in self.FILES] if out is not None else []) + \
            ([Path(json_file)] if json_file else [])
        text = json.dumps(self.to_json(), indent=2, default=float)
        return OutputSet.written(dests, lambda staged: _write_record(
            staged, text, self.table, self.plot), overwrite=overwrite, outputs=outputs)


def _write_record(staged: dict, text: str, table, figure) -> None:
    """Write a study's record files to their staged paths by suffix: ``.png`` the figure of
    ``figure()`` (closed afterwards), ``.txt`` the table of ``table()``, any other the JSON
    ``text`` (the validation set's and the robustness study's :meth:`write`)."""
    import matplotlib.pyplot as plt

    from ..plotting import save_figure

    for d, path in staged.items():
        if d.suffix == ".png":
            fig = figure()
            save_figure(fig, path, overwrite=True)
            plt.close(fig)
        elif d.suffix == ".txt":
            path.write_text(table() + "\n", encoding="utf-8")
        else:
            path.write_text(text, encoding="utf-8")


def _interval() -> float:
    from ..optimal.bound import BoundSettings

    return BoundSettings().interval_s


def _share(ref: float, d: float, b: float) -> float | None:
    gap = ref - b
    return (ref - d) / gap if gap > 0 else None


def _row(sc: Scenario, got: dict, names: Sequence[str], judged: str,
         own: dict | None = None) -> dict:
    """A scenario's row from its tasks' records, with the shares and the bar.

    ``got`` holds a record per configuration of ``names`` (the reference first), ``bound``
    and ``causal_bound`` (the judged configuration's), and for each configuration the key of
    its own causal bound in ``own`` (default: the judged one's causal bound for the judged
    configuration, the perfect-foresight bound for the others)."""
    ref_name = names[0]
    row = {"scenario": sc.name, "label": sc.label, "plant": sc.plant, "system": sc.system,
           "controllers": list(names), "judged": judged,
           **{k: got[k] for k in (*names, "bound", "causal_bound")}}
    dev = {k: got[k].get("max_deviation_hz") for k in (*names, "bound", "causal_bound")}
    ref, causal = dev[ref_name], dev["causal_bound"]
    gain = 100.0 * (ref - causal) / ref if ref is not None and causal is not None else None
    row["causal_gain_pct"] = gain
    own = own or {}
    for name in names[1:]:
        b = got[own.get(name, "causal_bound" if name == judged else "bound")]
        d, bd = dev[name], b.get("max_deviation_hz")
        row[f"share_{name}"] = _share(ref, d, bd) if None not in (ref, d, bd) else None
    a = got[judged]
    material = gain is not None and gain > BAR["material_pct"]
    ok = "error" not in a
    bar = {"no_failure": ok and a.get("fallbacks", 1) == 0,
           "limits_kept": ok and bool(a.get("limits_kept")),
           "beats_the_others": None, "share": None,
           "reserve_restored": ok and bool(a.get("reserve_restored")),
           "no_second_dip": ok and bool(a.get("no_second_dip"))}
    if material:
        from ..controllers import registry

        others = [dev[k] for k in names
                  if k != judged and not registry.get(k).reference]  # not the references
        bar["beats_the_others"] = ok and all(o is None or dev[judged] < o for o in others)
        share = row[f"share_{judged}"]
        bar["share"] = share is not None and share >= BAR["min_share"]
    row["bar"] = bar
    return row


def _tasks(scenarios, names, duration: float, bound_horizon: float,
           longest: float | None = None):
    """The study's tasks: every configuration's run on every scenario (``duration`` s), then
    one bound per distinct bound problem (over ``bound_horizon`` s, extended up to
    ``longest``); with each scenario's held intervals per VSPS configuration and,
    per ``(scenario, held intervals)``, the key of its bound's task (scenarios whose bound
    problems are the same, as the detailed plant's and the reduced plant's, share one)."""
    from ..controllers import registry
    from .runner import Task

    vsps = [n for n in names if registry.get(n).plant_kind == "vsps"]
    tasks, held = [], {}
    bounds: dict[tuple[str, int], str] = {}  # (scenario, held intervals) -> its bound's task
    first: dict[str, str] = {}  # one task per distinct bound problem (the detailed plant's
    for sc in scenarios:        # scenarios, a sample time's, share the reduced plant's)
        for name in names:
            tasks.append(Task(f"{sc.name} {name}", _run_task, (sc, name, duration)))
        held[sc.name] = {n: _held(sc, n) for n in vsps}
        for k in sorted({0, *held[sc.name].values()}):
            problem = json.dumps([_study_kwargs(sc), k], sort_keys=True, default=repr)
            if problem not in first:
                first[problem] = f"{sc.name} bound{k}"
                tasks.append(Task(first[problem], _bound_task,
                                  (sc, k * _interval(), bound_horizon,
                                   duration if longest is None else longest)))
            bounds[sc.name, k] = first[problem]
    # the bounds first: the longest tasks, started first, leave the short runs for the tail
    tasks.sort(key=lambda t: t.fn is not _bound_task)
    return tasks, held, bounds


def validate(set_name: str = "quick", *, scenarios: Sequence[Scenario] | None = None,
             duration: float = 30.0, bound_horizon: float = 10.0,
             executor: Executor | None = None, progress: bool | None = None,
             store: str | os.PathLike[str] | None = None,
             controllers: Sequence[str] | None = None, judged: str | None = None,
             extend: bool | None = None) -> Validation:
    """Run the validation set: FSPS, VIC, the AMPC and both bounds on every scenario.

    Parameters
    ----------
    set_name : {"quick", "full"}, optional
        The named set (:data:`SETS`), default ``"quick"``.
    scenarios : sequence of Scenario, optional
        Scenarios of your own instead of the named set (``set_name`` then only names them).
    duration : float, optional
        Each run's length, s (default 30: the reserve is read 30 s after the disturbance).
    bound_horizon : float, optional
        The bounds' horizon, s (default 10); a bound that has not recovered by its window's
        end is solved again over a longer one, up to ``duration`` (:func:`extended_horizon`).
    executor : Executor, optional
        Runs the tasks in parallel (anything with ``submit``); default None: one after
        another.
    progress : bool, optional
        A progress bar on stderr unless False.
    store : str or os.PathLike, optional
        A folder that keeps each task's record as it comes (a killed run resumes).
    controllers : sequence of str, optional
        The compared configurations, registered names (default: the paper's comparison,
        :func:`~vsps_toolbox.studies.case_study.study_controllers`; the fixed-speed reference
        first).
    judged : str, optional
        The configuration held to :data:`BAR` (default the last compared one that is not a
        reference design: the AMPC in the paper's comparison, also when the NMPC is
        compared). It must beat the compared configurations but the references.
    extend : bool, optional
        Solve a bound that has not recovered by its window's end again over a longer one
        (:func:`extended_horizon`). Default: for every set but ``"quick"``, whose bounds stay
        over ``bound_horizon`` (the test suite's budget; there the stock case's bounds are
        the case study's problems, not extended).

    Returns
    -------
    Validation
        One row per scenario (see :class:`Validation`).

    Raises
    ------
    ParameterError
        If ``set_name`` is not a named set (without ``scenarios``), the scenario names are
        not unique, or ``duration`` is not in ``[bound_horizon, 600]``.

    Examples
    --------
    The quick set takes minutes (three 30 s runs and two bounds), so it is not run here:

    >>> from vsps_toolbox.studies.validation import validate
    >>> validate("medium")
    Traceback (most recent call last):
    ...
    vsps_toolbox.errors.ParameterError: set = 'medium': expected one of quick, full
    >>> result = validate("quick", progress=False)  # doctest: +SKIP
    >>> print(result.table())  # doctest: +SKIP
    """
    from .runner import StudyStore, run

    if scenarios is None:
        if set_name not in SETS:
            raise ParameterError(f"set = {set_name!r}: expected one of {', '.join(SETS)}",
                                 parameter="set", value=set_name)
        scenarios = SETS[set_name]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise ParameterError(f"scenarios: the names must be unique ({names})",
                             parameter="scenarios", value=names)
    if not bound_horizon <= duration <= 600:
        raise ParameterError(f"duration = {duration!r}: valid range [bound_horizon = "
                             f"{bound_horizon:g}, 600] s", parameter="duration", value=duration)
    from .case_study import study_controllers

    names = study_controllers(controllers)
    from ..controllers import registry

    judged = judged or [n for n in names if not registry.get(n).reference][-1]
    if judged not in names[1:]:
        raise ParameterError(f"judged = {judged!r}: expected one of the compared controllers "
                             f"({', '.join(names[1:])})", parameter="judged", value=judged)
    if extend is None:
        extend = set_name != "quick"
    tasks, held, bounds = _tasks(scenarios, names, duration, bound_horizon,
                                 duration if extend else bound_horizon)
    if store is not None:
        store = StudyStore(store, {"study": "validation", "set": set_name, "version": VERSION,
                                   "duration_s": duration, "bound_horizon_s": bound_horizon,
                                   **({} if extend else {"extend": False}),
                                   "controllers": list(names), "judged": judged,
                                   "scenarios": [asdict(s) for s in scenarios],
                                   "tasks": [t.key for t in tasks]})
    out = run(tasks, executor=executor, progress=progress, desc=f"validation ({set_name})",
              store=store)
    rows = []
    for sc in scenarios:
        got = {n: out[f"{sc.name} {n}"] for n in names}
        for k in {0, *held[sc.name].values()}:
            got[f"bound{k}"] = out[bounds[sc.name, k]]
        got["bound"] = got["bound0"]
        got["causal_bound"] = got[f"bound{held[sc.name].get(judged, 0)}"]
        own = {n: f"bound{held[sc.name].get(n, 0)}" for n in names[1:]}
        row = _row(sc, got, names, judged, own)
        rows.append(row)
    return Validation(rows, set_name, wall_time_s=out.wall_time_s, resumed=out.resumed,
                      tasks=len(tasks))
