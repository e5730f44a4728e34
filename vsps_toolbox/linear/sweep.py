"""Analysis across the operating range: one point at a time, or a sweep on any executor.

:func:`vsps_toolbox.linear.analyze_point` builds the plant at an operating point, makes its
controllers with a *controller factory* (``factory(plant, point) -> controllers``, e.g.
:func:`vsps_toolbox.controllers.analysis_controllers`: the linear layer keeps no list of
controllers of its own), closes the loops with their linear equivalents and returns modes and
margins as plain data; :func:`vsps_toolbox.linear.sweep` maps it over a grid of points,
serially or through any ``concurrent.futures``-style executor (a process pool, or a Dask
``distributed.Client``), with a progress bar. A factory sent to other processes must be
picklable (a module-level function).

An operating point's ``power`` is in pu of the unit's rated active power (as the ``--power``
option of ``vsps analyze``), not of the machine base of the plant's ``P_e[i]``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from ..errors import ParameterError, VSPSError
from ..models.grid import GridParameters
from ..models.plant import Plant, build_plant
from ..models.signals import split
from ..params import UnitParameters
from ..params.plant import FSPSParameters, HydraulicParameters, SpeedGovernorParameters
from ..params.specs import specs_of, table_from_mapping, table_to_mapping
from .frequency import FrequencyResponse
from .linearize import _linearize
from .loops import _closed_loop, _loop_transfer, loop_margins
from .modes import Mode, _mode_rows, track_modes
from .transfer import unit_controllers

__all__ = ["AnalysisPoint", "analyze_point", "analyze_points", "sweep", "SweepResult", "grid_points",
           "BODE_OMEGA", "ControllerFactory"]

#: ``factory(plant, point) -> controllers``: the controllers of a point (objects with
#: ``linear_equivalent``), e.g. :func:`vsps_toolbox.controllers.analysis_controllers`.
ControllerFactory = Callable[[Plant, "AnalysisPoint"], Sequence]

#: Frequencies (rad/s) of the stored load-to-frequency responses.
BODE_OMEGA = np.logspace(-3, 2, 120)


@dataclass(frozen=True)
class AnalysisPoint:
    """One operating point of the plant.

    A plain record: nothing is checked on construction;
    :func:`vsps_toolbox.linear.analyze_point` validates the point (and reports an invalid one
    as a row with ``ok = False``).

    Parameters
    ----------
    power : float
        Each unit's output, pu of its **rated active power** (``[unit] rated_power_mw``), not
        of the machine base: the plant is built for ``power * rated_power_mw`` MW per unit,
        which is ``power * rated_power_pu`` pu of the machine base (rated apparent power),
        the base of the plant's ``P_e[i]``. Valid range (0, 1]. The same quantity as the
        ``--power`` option of ``vsps analyze``.
    omega_r : float, optional
        Rotor speed to hold on every unit (VSPS only), pu of synchronous speed; default None:
        the optimizer's speed for the power and head.
    head : float, optional
        Static head (the unit's ``hydraulics.h_0`` for this point), pu; default 1.
    units_online : int, optional
        Identical units on the shared penstock, 1 to 8; default 2.
    kind : {"vsps", "fsps"}, optional
        Variable-speed (doubly-fed) or fixed-speed (synchronous) units; default ``"vsps"``.
    gains : dict, optional
        Overrides of ``[speed_governor]`` (``k_p``, ``t_i``) or ``[fsps]`` (``k_p``, ``k_i``,
        ``r_p``) keys of the unit (by ``kind``); any other key is a setting of the point's
        controller (VIC: ``k_vi``, ``k_d``, ``t_f``; AMPC: the fields of
        :class:`vsps_toolbox.controllers.AMPCSettings`), which the controller factory
        validates. Default empty.
    controller : str, optional
        A registered controller (:data:`vsps_toolbox.controllers.CONTROLLERS`: ``"governor"``,
        ``"vic"``, ``"ampc"`` or one of your own) on the VSPS units; FSPS units have their
        governors. Default ``"governor"``.

    Examples
    --------
    >>> from vsps_toolbox.linear import AnalysisPoint
    >>> pt = AnalysisPoint(power=0.8, controller="vic", gains={"k_vi": 6.0})
    >>> pt.controller_name, pt.controller_settings
    ('vic', {'k_vi': 6.0})
    >>> pt.describe()
    "power = 0.8 pu of rated active power, the optimizer's speed, head = 1 pu, 2 units online"
    """

    power: float
    omega_r: float | None = None
    head: float = 1.0
    units_online: int = 2
    kind: str = "vsps"
    gains: dict = field(default_factory=dict)
    controller: str = "governor"

    @property
    def controller_name(self) -> str:
        """The controller's registered name (None given: the baseline ``"governor"``)."""
        return self.controller if self.controller is not None else "governor"

    @property
    def unit_gains(self) -> dict:
        """The keys of ``gains`` that change the unit's governor tables."""
        table = SpeedGovernorParameters if self.kind == "vsps" else FSPSParameters
        return {k: v for k, v in self.gains.items() if k in specs_of(table)}

    @property
    def controller_settings(self) -> dict:
        """The keys of ``gains`` meant for the controller's settings."""
        return {k: v for k, v in self.gains.items() if k not in self.unit_gains}

    def describe(self) -> str:
        """The point in the terms it was given (for messages).

        Returns
        -------
        str
            Power (pu of rated active power), speed, head and units online, in words.
        """
        speed = "the optimizer's speed" if self.omega_r is None else \
            f"omega_r = {self.omega_r:g} pu held"
        return (f"power = {self.power:g} pu of rated active power, {speed}, head = "
                f"{self.head:g} pu, {self.units_online} units online")

    def coordinates(self) -> dict:
        """The point as flat data.

        Returns
        -------
        dict
            ``power`` (pu of rated active power), ``omega_r`` (pu, or None), ``head`` (pu),
            ``units_online``, ``kind``, ``controller`` (with the default resolved) and every
            key of ``gains``.
        """
        return {"power": self.power, "omega_r": self.omega_r, "head": self.head,
                "units_online": self.units_online, "kind": self.kind,
                "controller": self.controller_name, **self.gains}


def _unit_for(unit: UnitParameters, point: AnalysisPoint) -> UnitParameters:
    """The unit with the point's head and gains, validated like a parameter file."""
    hyd = table_from_mapping(HydraulicParameters, "hydraulics",
                             {**table_to_mapping(unit.hydraulics), "h_0": point.head})
    g = point.unit_gains
    out = dataclasses.replace(unit, hydraulics=hyd)
    if point.kind == "vsps":
        gov = table_from_mapping(SpeedGovernorParameters, "speed_governor",
                                 {**table_to_mapping(out.speed_governor), **g})
        return dataclasses.replace(out, speed_governor=gov)
    gov = table_from_mapping(FSPSParameters, "fsps", {**table_to_mapping(out.fsps), **g})
    return dataclasses.replace(out, fsps=gov)


def analyze_point(unit: UnitParameters, point: AnalysisPoint, grid: GridParameters,
                  controllers: ControllerFactory, participation: bool = True) -> dict:
    """Modes and loop margins at one operating point (plain data, picklable).

    The plant is ``point.units_online`` copies of ``unit`` (with the point's head and governor
    gains) in ``grid``, built at ``point.power * rated_power_mw`` MW each; the closed loop is
    ``P_load -> omega_pcc``. A point that cannot be analyzed (an invalid point, no steady
    state, settings the factory refuses: any :class:`vsps_toolbox.VSPSError`,
    ``ArithmeticError`` or ``ValueError``) is not raised but returned as a row with
    ``ok = False``, so a sweep runs to its end.

    Parameters
    ----------
    unit : UnitParameters
        The pumped-storage unit (every unit of the plant).
    point : AnalysisPoint
        The operating point (its ``power`` in pu of the unit's rated active power).
    grid : GridParameters
        The grid the plant stands in (e.g. :func:`vsps_toolbox.cases.ieee24_grid`).
    controllers : ControllerFactory
        ``controllers(plant, point)`` returns the point's controllers, e.g.
        :func:`vsps_toolbox.controllers.analysis_controllers`.
    participation : bool, optional
        Keep every eigenvalue's participation factors in ``eigen`` (default True: mode
        tracking uses them). False keeps the eigenvalues alone, which a sweep of thousands
        of points needs (the factors are ``states x states`` numbers per point).

    Returns
    -------
    dict
        ``point`` (:meth:`vsps_toolbox.linear.AnalysisPoint.coordinates`), ``ok`` (False,
        with ``error``, if the point cannot be analyzed, e.g. no steady state exists there:
        the point in the units it was given and why; the other keys may then be missing),
        ``speed_limited`` (the optimizer's speed held at an end of the speed range: part
        load), ``omega_r_used`` (unit 1's speed, pu: the held one or the optimizer's),
        ``modes`` (each ``real`` in 1/s, ``imag`` in rad/s, ``frequency_hz``, ``damping``,
        ``dominant_states``), ``eigen`` (every eigenvalue with its ``participation``, for
        :meth:`vsps_toolbox.linear.SweepResult.tracked_eigenvalues`), ``margins`` by loop,
        named by the channel where the loop is opened (``"G_ref[1]"``, ``"P_ref[1]"``: each
        actuator channel of unit 1 that a controller closes; each ``gm_db``, ``pm_deg``,
        ``sm``, ``disk``, ``wc`` as in :class:`vsps_toolbox.linear.LoopMargins`; NaN if the
        closed loop is unstable),
        ``closed_loop_stable``, ``timebase`` (0 continuous, the sample time in s for a
        discrete controller), ``dcgain`` (of ``P_load -> omega_pcc``: pu of frequency per pu
        of load on the 100 MVA system base) and ``bode`` (``mag`` and ``phase_deg`` of
        ``P_load -> omega_pcc`` on :data:`vsps_toolbox.linear.sweep.BODE_OMEGA`, NaN above a
        discrete loop's Nyquist frequency).

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.cases import ieee24_grid
    >>> from vsps_toolbox.controllers import analysis_controllers
    >>> from vsps_toolbox.linear import AnalysisPoint, analyze_point
    >>> unit = load_unit("paper-250MW")
    >>> r = analyze_point(unit, AnalysisPoint(power=0.8), ieee24_grid(),
    ...                   analysis_controllers)  # 200 MW per unit, speed governors
    >>> r["ok"], round(r["omega_r_used"], 4), list(r["margins"])
    (True, 0.9115, ['G_ref[1]'])
    >>> round(r["margins"]["G_ref[1]"]["pm_deg"], 1), r["closed_loop_stable"]
    (39.4, True)
    >>> bad = analyze_point(unit, AnalysisPoint(power=1.5), ieee24_grid(), analysis_controllers)
    >>> bad["ok"]
    False
    >>> print(bad["error"])
    power = 1.5 pu of rated active power, the optimizer's speed, head = 1 pu, 2 units online:
    power = 1.5 pu of rated active power: valid range (0, 1]
    """
    out: dict = {"point": point.coordinates(), "ok": False}
    try:
        with _one_blas_thread():
            return _analyze(unit, point, grid, controllers, out, participation)
    except (VSPSError, ArithmeticError, ValueError) as exc:  # a bad point is a row, not a crash
        out.pop("modes", None)
        why = f"{type(exc).__name__}: {exc}" if not isinstance(exc, VSPSError) else str(exc)
        out["error"] = f"{point.describe()}: {why}"
        return out


def analyze_points(unit: UnitParameters, points: Sequence[AnalysisPoint], grid: GridParameters,
                   controllers: ControllerFactory, participation: bool = True) -> list[dict]:
    """:func:`vsps_toolbox.linear.analyze_point` for several points in one call (one task of
    a sweep's executor).

    Parameters
    ----------
    unit : UnitParameters
        The pumped-storage unit (every unit of the plant).
    points : sequence of AnalysisPoint
        The operating points.
    grid : GridParameters
        The grid the plant stands in.
    controllers : ControllerFactory
        ``controllers(plant, point)`` returns the point's controllers.
    participation : bool, optional
        As for :func:`vsps_toolbox.linear.analyze_point` (default True).

    Returns
    -------
    list of dict
        One row per point, in order, each exactly what
        :func:`vsps_toolbox.linear.analyze_point` returns for it.

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.cases import ieee24_grid
    >>> from vsps_toolbox.controllers import analysis_controllers
    >>> from vsps_toolbox.linear import analyze_points, grid_points
    >>> rows = analyze_points(load_unit("paper-250MW"), grid_points([0.8, 1.5]), ieee24_grid(),
    ...                       analysis_controllers)
    >>> [r["ok"] for r in rows]
    [True, False]
    """
    return [analyze_point(unit, p, grid, controllers, participation) for p in points]


_BLAS = None  # threadpoolctl's controller of this process (made once: it lists the libraries)


def _one_blas_thread():
    """A context in which BLAS runs on one thread. A point's matrices are small (tens of
    states): a multithreaded BLAS only adds synchronization to each product (measured: a
    point took 6.4 ms with OpenBLAS on 2 threads, 3.9 ms on one), and workers each running
    one on the same cores slow each other down several times over (2 workers took 3.5 times
    as long as 1 on two cores). Restored when the point is done: the caller's own setting
    is left as it was."""
    global _BLAS
    if _BLAS is None:
        from threadpoolctl import ThreadpoolController

        _BLAS = ThreadpoolController()
    return _BLAS.limit(limits=1, user_api="blas")


def _analyze(unit: UnitParameters, point: AnalysisPoint, grid: GridParameters,
             factory: ControllerFactory, out: dict, participation: bool = True) -> dict:
    n = point.units_online
    if not (isinstance(n, int) and 1 <= n <= 8):
        raise ParameterError(f"units_online = {n!r}: valid range [1, 8]")
    if not (np.isfinite(point.power) and 0.0 < point.power <= 1.0):
        raise ParameterError(f"power = {point.power!r} pu of rated active power: valid range "
                             "(0, 1]")
    u = _unit_for(unit, point)
    speeds = None if point.omega_r is None else [point.omega_r] * n
    plant = build_plant(grid, [u] * n, [point.power * u.unit.rated_power_mw] * n,
                        point.kind, speeds=speeds)
    out["speed_limited"] = any(op.speed_limited for op in plant.unit_ops)
    out["omega_r_used"] = float(plant.unit_ops[0].omega_r)
    # on arrays: the named StateSpace objects are for people (closed_loop, loop_transfer)
    lin = _linearize(plant)
    ctr = unit_controllers(plant, factory(plant, point))
    # loops of unit 1's actuator channels that a controller closes (a constant output is none)
    loops = [o for c in ctr for k, o in enumerate(c.output_labels)
             if split(o)[1] == "1" and (np.any(c.C[k]) or np.any(c.D[k]))]
    cl = _closed_loop(lin, ctr, ["P_load"], ["omega_pcc"])
    out["timebase"] = float(cl.dt or 0.0)
    # one eigendecomposition: the modes, and every eigenvalue (both halves of a pair) with
    # its participation, for mode tracking
    out["modes"], out["eigen"] = _mode_rows(cl, participation)
    out["margins"] = {name: loop_margins(_loop_transfer(lin, ctr, name)).to_dict()
                      for name in loops}
    # a discrete loop's response exists up to its Nyquist frequency: NaN beyond
    w_ok = BODE_OMEGA < (np.pi / cl.dt if cl.dt else np.inf)
    resp = np.full(len(BODE_OMEGA), np.nan, complex)
    fr = FrequencyResponse(cl)
    resp[w_ok] = fr(BODE_OMEGA[w_ok])
    out["bode"] = {"mag": np.abs(resp).tolist(),
                   "phase_deg": np.degrees(np.unwrap(np.angle(resp[w_ok]))).tolist()
                   + [float("nan")] * int((~w_ok).sum())}
    out["dcgain"] = float(np.real(fr.at(0.0)))  # at z = 1 for a discrete loop
    # margins only mean something for a stable closed loop: NaN where it is unstable
    out["closed_loop_stable"] = bool(max(m["real"] for m in out["modes"]) < 0.0)
    if not out["closed_loop_stable"]:
        out["margins"] = {k: dict.fromkeys(v, float("nan")) for k, v in out["margins"].items()}
    out["ok"] = True
    return out


def grid_points(power: Sequence[float], omega_r: Sequence[float | None] = (None,),
                **common) -> list[AnalysisPoint]:
    """The Cartesian grid ``power x omega_r`` of points sharing ``common`` settings.

    Parameters
    ----------
    power : sequence of float
        Each unit's output, pu of its rated active power (the ``power`` of
        :class:`vsps_toolbox.linear.AnalysisPoint`).
    omega_r : sequence of float or None, optional
        Rotor speeds to hold, pu of synchronous speed; None: the optimizer's speed. Default
        ``(None,)``.
    **common
        Any other field of :class:`vsps_toolbox.linear.AnalysisPoint` (``head``, ``units_online``, ``kind``,
        ``gains``, ``controller``), the same for every point.

    Returns
    -------
    list of AnalysisPoint
        ``len(power) * len(omega_r)`` points, power the outer loop, speed the inner.

    Examples
    --------
    >>> from vsps_toolbox.linear import grid_points
    >>> pts = grid_points([0.7, 1.0], [None, 0.9], units_online=1)
    >>> [(p.power, p.omega_r, p.units_online) for p in pts]
    [(0.7, None, 1), (0.7, 0.9, 1), (1.0, None, 1), (1.0, 0.9, 1)]
    """
    return [AnalysisPoint(power=p, omega_r=w, **common)
            for p, w in itertools.product(power, omega_r)]


@dataclass
class SweepResult:
    """The results of a sweep: one dict per point, a table, and the figures' data.

    Parameters
    ----------
    results : list of dict
        One :func:`vsps_toolbox.linear.analyze_point` result per point, in the sweep's order.

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.cases import ieee24_grid
    >>> from vsps_toolbox.controllers import analysis_controllers
    >>> from vsps_toolbox.linear import AnalysisPoint, SweepResult, analyze_point
    >>> r = analyze_point(load_unit("paper-250MW"), AnalysisPoint(power=0.8), ieee24_grid(),
    ...                   analysis_controllers)
    >>> table = SweepResult([r]).table
    >>> table[["power", "omega_r_used", "G_ref[1].pm_deg"]].round(3).to_dict("records")
    [{'power': 0.8, 'omega_r_used': 0.912, 'G_ref[1].pm_deg': 39.387}]
    """

    results: list[dict]

    @property
    def table(self) -> pd.DataFrame:
        """One row per point: coordinates, least-damped mode, margins of each loop."""
        rows = []
        for r in self.results:
            row = dict(r["point"])
            row["ok"] = r["ok"]
            if r["ok"]:
                osc = [m for m in r["modes"] if m["imag"] > 1e-6] or r["modes"]
                least = min(osc, key=lambda m: m["damping"])
                row.update({"min_damping": least["damping"],
                            "min_damping_hz": least["frequency_hz"],
                            "min_damping_states": " ".join(least["dominant_states"]),
                            "max_real": max(m["real"] for m in r["modes"]),
                            "closed_loop_stable": r["closed_loop_stable"],
                            "omega_r_used": r.get("omega_r_used"),
                            "speed_limited": r.get("speed_limited", False),
                            "dcgain": r["dcgain"]})
                for loop, m in r["margins"].items():
                    row.update({f"{loop}.{k}": v for k, v in m.items()})
            else:
                row["error"] = r.get("error", "")
            rows.append(row)
        return pd.DataFrame(rows)

    def tracked_eigenvalues(self) -> tuple[list[dict], np.ndarray]:
        """Eigenvalues followed across the sweep's points (in order, those with a steady state).

        Matched by :func:`vsps_toolbox.linear.track_modes` on eigenvalue and participation.

        Returns
        -------
        coordinates : list of dict
            The coordinates of each point with ``ok`` (:meth:`vsps_toolbox.linear.AnalysisPoint.coordinates`).
        lam : ndarray of complex
            Shape ``(points, states)``: ``lam[k, j]`` mode ``j`` at point ``k`` (both members
            of each complex pair), 1/s and rad/s (continuous equivalents for a discrete
            loop).

        Raises
        ------
        ParameterError
            If no point has a steady state, or the points have different numbers of states
            (different ``units_online``).
        """
        ok = [r for r in self.results if r["ok"]]
        if not ok:
            raise ParameterError("no point of the sweep has a steady state")
        lists = [[Mode(complex(m["real"], m["imag"]), 0.0, 0.0, m["participation"])
                  for m in r["eigen"]] for r in ok]
        if len({len(x) for x in lists}) != 1:
            raise ParameterError("the points of the sweep have different numbers of states "
                                 "(units online changed): track them separately")
        n = len(lists[0])
        order = track_modes(lists)
        lam = np.array([[lists[k][order[k, j]].eigenvalue for j in range(n)]
                        for k in range(len(ok))])
        return [r["point"] for r in ok], lam

    def to_json(self) -> str:
        """Every point with its coordinates, modes and margins, as strict JSON.

        Returns
        -------
        str
            A JSON list with each result of :func:`vsps_toolbox.linear.analyze_point` without ``bode`` and
            ``eigen`` (no Bode data, no participation vectors); non-finite numbers are
            ``null``. Powers as in the results (``point.power``: pu of rated active power).
        """
        def clean(v):
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            if isinstance(v, list | tuple):
                return [clean(x) for x in v]
            if isinstance(v, np.generic):
                v = v.item()
            if isinstance(v, float) and not math.isfinite(v):
                return None
            return v

        doc = [clean({k: v for k, v in r.items() if k not in ("bode", "eigen")})
               for r in self.results]
        return json.dumps(doc, indent=2, allow_nan=False)


def sweep(unit: UnitParameters, points: Iterable[AnalysisPoint], grid: GridParameters,
          controllers: ControllerFactory, *, executor=None, progress: bool | None = None,
          store=None, chunk_size: int = 200, participation: bool = True,
          batch_size: int | None = None) -> SweepResult:
    """Analyze every point, in order.

    Each point goes through :func:`vsps_toolbox.linear.analyze_point`: a point that cannot be analyzed is a
    row with ``ok = False``, not an error.

    Parameters
    ----------
    unit : UnitParameters
        The pumped-storage unit (every unit of each point's plant).
    points : iterable of AnalysisPoint
        The points (e.g. from :func:`vsps_toolbox.linear.grid_points`); their ``power`` in pu
        of the unit's rated active power.
    grid : GridParameters
        The grid the plant stands in (e.g. :func:`vsps_toolbox.cases.ieee24_grid`).
    controllers : ControllerFactory
        ``controllers(plant, point)`` gives each point's controllers, e.g.
        :func:`vsps_toolbox.controllers.analysis_controllers` (picklable, for an executor).
    executor : optional
        Anything with ``submit(fn, *args)`` returning futures with ``result()``: a
        ``concurrent.futures.ProcessPoolExecutor``, or a Dask ``distributed.Client`` for a
        cluster. Default: serial, in this process.
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    store : str or os.PathLike, optional
        A folder that keeps the results as they come (:class:`vsps_toolbox.linear.store.SweepStore`:
        the sweep's definition and chunks of results, each written atomically). If it holds
        results of the same sweep (an interrupted run), those points are not computed again:
        the sweep resumes. Results then pass through the store's JSON (tuples become lists,
        NaN and infinity kept), the same whether computed now or read back.
    chunk_size : int, optional
        Results per chunk file of the store (default 200; at most that many are lost when a
        run is killed).
    participation : bool, optional
        Keep each eigenvalue's participation factors (default True; see
        :func:`vsps_toolbox.linear.analyze_point`): False for sweeps of thousands of points.
    batch_size : int, optional
        Points per task sent to the executor (and per step of the progress bar); default
        automatic: about 64 tasks, 1 to 50 points each. The results do not depend on it.

    Returns
    -------
    SweepResult
        One result per point, in the order of ``points``; the same numbers whatever the
        executor, the number of workers, or how often the sweep was interrupted and resumed.

    Raises
    ------
    ParameterError
        If ``points`` is empty, or ``store`` holds the results of another sweep.

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.cases import ieee24_grid
    >>> from vsps_toolbox.controllers import analysis_controllers
    >>> from vsps_toolbox.linear import grid_points, sweep
    >>> res = sweep(load_unit("paper-250MW"), grid_points([0.7, 1.0]), ieee24_grid(),
    ...             analysis_controllers, progress=False)
    >>> res.table[["power", "omega_r_used", "speed_limited", "min_damping"]].round(3)
       power  omega_r_used  speed_limited  min_damping
    0    0.7          0.85           True        0.750
    1    1.0          1.15           True        0.348
    """
    pts = list(points)
    if not pts:
        raise ParameterError("sweep: no points")
    show = None if progress is None else not progress
    db = done = None
    if store is not None:
        from .store import SweepStore, definition

        db = SweepStore(store, definition(unit, grid, controllers, pts, participation=participation),
                        chunk_size=chunk_size)
        done = db.done()
    results: dict[int, dict] = dict(done or {})
    todo = [i for i in range(len(pts)) if i not in results]
    bar = tqdm(total=len(pts), initial=len(pts) - len(todo), desc="analyze", unit="point",
               disable=show)
    # points go out in batches: one task per point would spend more on sending the unit and
    # the grid to a worker than on the point (tasks enough for load balance: about 64)
    size = batch_size or max(1, min(50, math.ceil(len(todo) / 64)))
    batches = [todo[k:k + size] for k in range(0, len(todo), size)]
    try:
        if executor is None:
            outcomes = ((b, analyze_points(unit, [pts[i] for i in b], grid, controllers,
                                           participation)) for b in batches)
        else:
            futures = [(b, executor.submit(analyze_points, unit, [pts[i] for i in b], grid,
                                           controllers, participation)) for b in batches]
            outcomes = ((b, f.result()) for b, f in futures)
        for b, rows in outcomes:
            for i, r in zip(b, rows, strict=True):
                results[i] = r if db is None else db.add(i, r)  # as the store holds it
            bar.update(len(b))
    finally:
        if db is not None:
            db.flush()  # what is done survives an interruption
        bar.close()
    return SweepResult([results[i] for i in range(len(pts))])

