"""Tuning controllers on the case study by pattern search (paper Sec. IV, Fig. 5).

Every registered controller with a tuning space (its
:class:`~vsps_toolbox.controllers.ControllerSpec`'s ``tuning_space``: the AMPC's and VIC's,
or one of your own) is tuned by the same code, on the same objective, so that the comparison is
fair (the paper tunes VIC "to minimize the maximum grid frequency deviation as much as possible
within the constraints"): the closed-loop maximum frequency deviation in Hz, plus
``penalty`` Hz per unit of limit overrun (the largest of ``I_r``, ``I_s``, ``U_r`` and the
gate's rate beyond their limits, the rotor speed outside its range, the gate outside its
travel, as fractions), plus ``reserve_penalty`` Hz per unit of reserve shortfall (in a run
of at least 30 s, the largest shortfall of a rotor's speed margin above its floor 30 s after
the disturbance from half its margin before, as the validation set reads it:
:func:`reserve_shortfall`), and :data:`FAILED` plus the time left when a run fails (a
stalled rotor, an integrator failure): a later failure is less bad, which gives the search
a direction out of a region where every run fails.

The settings shipped for the stock unit (a registry entry's ``tuned``; the toolbox's own in
``vsps_toolbox/controllers/tuned/<system>-<controller>.toml``) were written by
``vsps tune ieee24 --system SYSTEM --controller NAME --out FILE``; :func:`tuned_settings`
reads them.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass

import tomli_w

from ..errors import ParameterError
from ..models.grid import GridParameters
from ..params import UnitParameters
from ..search import Dimension, SearchResult, pattern_search
from ..simulation.metrics import RESERVE_AFTER_S, RESERVE_FRACTION, limit_overrun

__all__ = ["FAILED", "TuningObjective", "tune", "tuning_space", "tuned_settings", "settings_toml",
           "read_settings", "reserve_shortfall", "limit_overrun", "RESERVE_FRACTION",
           "scalar_settings"]

#: The objective of a run that fails, Hz (worse than any run that finishes).
FAILED = 100.0

def reserve_shortfall(reserve: dict, fraction: float = RESERVE_FRACTION) -> float:
    """The largest shortfall of the units' restored reserve from ``fraction``.

    Parameters
    ----------
    reserve : dict
        Per unit, its speed margin above the floor after the transient as a fraction of its
        margin before (:func:`~vsps_toolbox.studies.validation.assess_run`'s ``reserve``).
    fraction : float, optional
        The reserve to restore, a fraction of the margin (default 0.5, the validation set's
        bar), in ``[0, 1]``.

    Returns
    -------
    float
        ``max(0, fraction - min(reserve))``: 0 when every unit has its reserve back, up to
        ``fraction`` for a rotor at its floor (more for one below it).

    Raises
    ------
    ParameterError
        If ``fraction`` is outside ``[0, 1]``.

    Examples
    --------
    >>> from vsps_toolbox.studies.tuning import reserve_shortfall
    >>> reserve_shortfall({"unit1": 0.8, "unit2": 0.2}), reserve_shortfall({"unit1": 0.9})
    (0.3, 0.0)
    """
    if not 0.0 <= fraction <= 1.0:
        raise ParameterError(f"fraction = {fraction!r}: valid range [0, 1]",
                             parameter="fraction", value=fraction)
    if not reserve:
        return 0.0
    return float(max(0.0, fraction - min(reserve.values())))


def scalar_settings(settings) -> dict:
    """A settings object's fields whose values are scalars (no tables or sequences: the
    AMPC's ``measured``, ``measurement_std``), by name: what a settings file holds.

    Parameters
    ----------
    settings : Settings
        A controller's settings (``VICSettings``, ``AMPCSettings``, ...).

    Returns
    -------
    dict
        The scalar fields, in the settings' order.

    Examples
    --------
    >>> from vsps_toolbox.studies.tuning import scalar_settings, tuned_settings
    >>> scalar_settings(tuned_settings("vic"))
    {'k_vi': 7.5, 'k_d': 3.0, 't_f': 0.03, 'guard_band': 0.02}
    """
    return {k: v for k, v in settings.to_dict().items() if not isinstance(v, dict | list | tuple)}


def _spec(controller: str):
    """The registry's entry of a tunable controller."""
    from ..controllers import registry

    spec = registry.get(controller)
    if not spec.tuning_space:
        tunable = [s.name for s in registry.specs() if s.tuning_space]
        raise ParameterError(f"controller = {controller!r} has no tuning space; tunable: "
                             + ", ".join(tunable), parameter="controller", value=controller)
    return spec


def tuning_space(controller: str) -> tuple[Dimension, ...]:
    """The coordinates :func:`tune` searches for ``controller`` (its registry entry's).

    Parameters
    ----------
    controller : str
        A registered controller with a tuning space.

    Returns
    -------
    tuple of Dimension
        One per tuned setting: its name, its range and its search resolution.

    Raises
    ------
    ParameterError
        If ``controller`` is not registered or has no tuning space.

    Examples
    --------
    >>> from vsps_toolbox.studies.tuning import tuning_space
    >>> [(d.name, d.low, d.high) for d in tuning_space("vic")]
    [('k_vi', 0.0, 30.0), ('k_d', 0.0, 20.0)]
    """
    return _spec(controller).tuning_space


@dataclass(frozen=True)
class TuningObjective:
    """The tuning objective (picklable, for a process pool): one closed-loop run per call.

    Calling it with a point ``x`` (settings by name, e.g. ``{"k_vi": 7.5, "k_d": 3.0}``)
    simulates ``ieee24("vsps", controller)`` with those settings over ``duration`` and returns
    ``(value, info)``: the maximum frequency deviation in Hz plus ``penalty`` times the
    largest limit overrun (:func:`~vsps_toolbox.simulation.metrics.limit_overrun`) plus
    ``reserve_penalty`` times the reserve shortfall (the module docstring), with ``info``
    holding ``max_deviation_hz``, ``overrun`` (fraction), ``i_r`` (the largest peak
    ``I_r/i_r_max``), ``omega_r_min`` (pu) and, in a run of 30 s or more, ``reserve`` (per
    unit) and ``reserve_shortfall``. A point that is not a valid setting gives
    ``(FAILED, {"error": ...})``; a failed run :data:`FAILED` plus the time left, s, with
    ``error`` and ``failed_at_s``.

    Parameters
    ----------
    controller : str
        A registered controller with a tuning space (``"ampc"``, ``"vic"``, or one of your
        own).
    system : {"rts", "calibrated"}, optional
        The test system's variant (default ``"rts"``).
    unit : UnitParameters, optional
        The pumped-storage unit (default None: the stock ``paper-250MW``).
    duration : float, optional
        Simulated time of each run, s (default 30.0).
    penalty : float, optional
        Hz per unit of limit overrun (an overrun is a fraction of the limit), default 10.0.
    base : tuple, optional
        Settings held fixed, as ``(name, value)`` pairs (hashable, picklable; default none):
        the search's coordinates override them.
    grid : GridParameters, optional
        A grid of your own in place of the modified RTS-24 (default None).
    reserve_penalty : float, optional
        Hz per unit of reserve shortfall (:func:`reserve_shortfall` of the run's reserve 30 s
        after the disturbance, read only in runs of at least 30 s), default 1.0: a rotor
        left at its floor costs 0.5 Hz, more than the deviations the search trades.

    Raises
    ------
    ParameterError
        If ``penalty`` or ``reserve_penalty`` is negative or not finite.

    Examples
    --------
    One evaluation at the shipped VIC gains, over 3 s (a tuning run uses 30 s):

    >>> from vsps_toolbox.studies.tuning import TuningObjective
    >>> objective = TuningObjective("vic", duration=3.0)
    >>> value, info = objective({"k_vi": 7.5, "k_d": 3.0})
    >>> round(value, 3), info["overrun"], round(info["omega_r_min"], 3)
    (0.845, 0.0, 0.861)
    >>> objective({"k_vi": -1.0})[0]  # not a valid setting
    100.0
    """

    controller: str
    system: str = "rts"
    unit: UnitParameters | None = None
    duration: float = 30.0
    penalty: float = 10.0
    base: tuple = ()
    grid: GridParameters | None = None
    reserve_penalty: float = 1.0

    def __post_init__(self):
        for name in ("penalty", "reserve_penalty"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"{name} = {v!r}: valid range [0, inf) Hz per unit",
                                     parameter=name, value=v)

    def __call__(self, x: dict) -> tuple[float, dict]:
        """The objective at ``x`` (see the class docstring): ``(value in Hz, info)``."""
        from ..cases.ieee24 import ieee24
        from ..simulation import simulate
        from ..simulation.metrics import frequency_metrics, limit_utilization, speed_reserve

        spec = _spec(self.controller)
        cls = spec.settings
        try:
            settings = cls.from_mapping({**dict(self.base), **x})
        except ParameterError as exc:  # e.g. Nc > N: not a valid design
            return FAILED, {"error": str(exc)}
        case = ieee24(spec.plant_kind, self.controller, unit=self.unit, settings=settings,
                      system=self.system, grid=self.grid)
        from ..simulation.engine import SimulationError

        try:
            res = simulate(case.plant, case.controllers, case.scenario, self.duration,
                           progress=False)
        except SimulationError as exc:  # a stalled rotor, an unstable loop
            left = self.duration - (exc.t if exc.t is not None else 0.0)
            return FAILED + left, {"error": str(exc).splitlines()[0][:200], "failed_at_s": exc.t}
        m = frequency_metrics(res)
        lim = limit_utilization(res, case.plant.units, spec.plant_kind)
        over = limit_overrun(case.plant.units, lim, spec.plant_kind)
        value = m["max_deviation_hz"] + self.penalty * over
        info = {"max_deviation_hz": m["max_deviation_hz"], "overrun": over,
                "i_r": max((v["i_r"] for v in lim.values() if v["i_r"] is not None),
                           default=None),
                "omega_r_min": min(v["omega_r_min"] for v in lim.values())}
        if spec.plant_kind == "vsps" and self.duration >= RESERVE_AFTER_S - 1e-9:
            reserve = speed_reserve(res, case.plant.units)  # as the validation set reads it
            short = reserve_shortfall(reserve, RESERVE_FRACTION)
            value += self.reserve_penalty * short
            info.update(reserve=reserve, reserve_shortfall=short)
        return value, info


def tune(controller: str, *, system: str = "rts", unit: UnitParameters | None = None,
         x0: dict | None = None, duration: float = 30.0, penalty: float = 10.0,
         m1: float = 2.0, m2: float = 0.5, epsilon: float = 0.05, max_evaluations: int = 120,
         executor=None, progress: bool | None = None,
         grid: GridParameters | None = None,
         reserve_penalty: float = 1.0) -> tuple[object, SearchResult]:
    """Tune a controller's settings by pattern search; returns ``(settings, search)``.

    ``x0`` defaults to the shipped (or default) settings' values of the coordinates in
    :func:`tuning_space` (the registry entry's). The returned settings are the best point's,
    the other fields as shipped.
    Each evaluation is one :class:`TuningObjective` run (see
    :func:`vsps_toolbox.search.pattern_search` for the search).

    Parameters
    ----------
    controller : str
        A registered controller with a tuning space (``"ampc"``, ``"vic"``, ...).
    system : {"rts", "calibrated"}, optional
        The test system's variant (default ``"rts"``); its shipped settings are the start.
    unit : UnitParameters, optional
        The pumped-storage unit (default None: the stock ``paper-250MW``).
    x0 : dict, optional
        Start values of some coordinates (the others start at the shipped settings').
    duration : float, optional
        Simulated time of each run, s (default 30.0).
    penalty : float, optional
        Hz of objective per unit of limit overrun (fraction), default 10.0.
    m1 : float, optional
        Mesh expansion factor after a successful poll (> 1, default 2.0).
    m2 : float, optional
        Mesh contraction factor after a failed poll (in (0, 1), default 0.5).
    epsilon : float, optional
        Stop when the mesh size falls below this, in (0, 1) (the mesh starts at 1, in units
        of each coordinate's initial step), default 0.05.
    max_evaluations : int, optional
        Budget of objective evaluations (closed-loop runs), default 120: the AMPC's three
        coordinates on the other unit of the validation set converged within it.
    executor : Executor, optional
        Evaluates the polls of an iteration in parallel (a process pool, a Dask client);
        default None: one after another.
    progress : bool, optional
        ``False`` hides the search's progress bar over the evaluations (on stderr); ``True``
        and the default None show it.
    grid : GridParameters, optional
        A grid of your own in place of the modified RTS-24 (default None: the start is
        still the settings shipped for ``system``).
    reserve_penalty : float, optional
        Hz of objective per unit of reserve shortfall (:func:`reserve_shortfall`, read in
        runs of 30 s or more), default 1.0.

    Returns
    -------
    settings : VICSettings or AMPCSettings
        The best point's settings, the other fields as shipped.
    search : SearchResult
        The search's outcome: best point, value (Hz), evaluations, history.

    Raises
    ------
    ParameterError
        If ``controller`` is not registered or has no tuning space, the search's options are invalid
        (:func:`~vsps_toolbox.search.pattern_search`), or no evaluated setting gave a run
        that finishes (start from other settings, ``x0``).

    Examples
    --------
    A tuning takes tens of runs of 30 s (many minutes), so it is not run here; it returns the
    best settings and the :class:`~vsps_toolbox.search.SearchResult`:

    >>> from vsps_toolbox.studies.tuning import tune, tuning_space
    >>> [d.name for d in tuning_space("vic")]
    ['k_vi', 'k_d']
    >>> best, search = tune("vic", max_evaluations=20, progress=False)  # doctest: +SKIP
    >>> best.k_vi, search.value  # doctest: +SKIP
    """
    spec = _spec(controller)
    cls = spec.settings
    start = tuned_settings(controller, system)
    space = spec.tuning_space
    x0 = {d.name: getattr(start, d.name) for d in space} | dict(x0 or {})
    base = tuple((k, v) for k, v in scalar_settings(start).items() if k not in x0)
    obj = TuningObjective(controller, system, unit, duration, penalty, base, grid,
                          reserve_penalty)
    res = pattern_search(obj, x0, space, m1=m1, m2=m2, epsilon=epsilon,
                         max_evaluations=max_evaluations, executor=executor, progress=progress)
    best = cls.from_mapping({**dict(base), **{k: res.x[k] for k in x0}})
    if res.value >= FAILED:
        raise ParameterError(f"tuning {controller}: no evaluated setting gave a run that "
                             "finishes; start from other settings (x0)")
    return best, res


def settings_toml(controller: str, settings, search: SearchResult | None = None,
                  note: str = "") -> str:
    """The settings as a TOML document (``[ampc]`` or ``[vic]``), with the search's outcome
    as comments.

    Fields whose values are tables or sequences (the AMPC's ``measured``,
    ``measurement_std``) are left out: they keep their defaults when the file is read back.

    Parameters
    ----------
    controller : str
        The table's name (the controller's registered name).
    settings : VICSettings or AMPCSettings
        The settings to write.
    search : SearchResult, optional
        The search that found them: its value (Hz), evaluations, iterations, convergence
        and the best run's maximum deviation and overrun become a comment line (default
        None: none).
    note : str, optional
        A comment line to add (default none).

    Returns
    -------
    str
        The document, what ``vsps tune --out FILE`` writes and :func:`tuned_settings` reads.

    Examples
    --------
    >>> from vsps_toolbox.studies.tuning import settings_toml, tuned_settings
    >>> print(settings_toml("vic", tuned_settings("vic"), note="hand-checked"))
    # vic settings tuned by pattern search (vsps tune)
    # hand-checked
    [vic]
    k_vi = 7.5
    k_d = 3.0
    t_f = 0.03
    guard_band = 0.02
    """
    data = scalar_settings(settings)
    head = [f"# {controller} settings tuned by pattern search (vsps tune)"]
    if note:
        head.append(f"# {note}")
    if search is not None:
        info = search.info
        head.append(f"# objective {search.value:.6g} Hz after {search.evaluations} "
                    f"evaluations, {search.iterations} iterations "
                    f"({'converged' if search.converged else 'budget spent'}); "
                    f"max deviation {info.get('max_deviation_hz', math.nan):.6g} Hz, "
                    f"overrun {info.get('overrun', math.nan):.3g}"
                    + (f", reserve shortfall {info['reserve_shortfall']:.3g}"
                       if "reserve_shortfall" in info else ""))
    return "\n".join(head) + "\n" + tomli_w.dumps({controller: data})


def read_settings(controller: str, text: str):
    """Settings from a TOML document written by :func:`settings_toml`.

    Parameters
    ----------
    controller : str
        A registered controller with settings; the document's table of that name is read.
    text : str
        The TOML document.

    Returns
    -------
    Settings
        The controller's settings class, with the table's values (checked by their specs)
        and the class's defaults for the rest.

    Raises
    ------
    ParameterError
        If the document has no table ``[controller]``, the controller takes no settings or
        a value is invalid.

    Examples
    --------
    >>> from vsps_toolbox.studies.tuning import read_settings, settings_toml, tuned_settings
    >>> read_settings("vic", settings_toml("vic", tuned_settings("vic"))) == tuned_settings("vic")
    True
    >>> read_settings("vic", "[vic]\\nk_vi = 4.0\\n").k_vi
    4.0
    """
    doc = tomllib.loads(text)
    if controller not in doc:
        raise ParameterError(f"no [{controller}] table in the settings file; tables: "
                             + (", ".join(doc) or "none"), parameter="controller",
                             value=controller)
    from ..controllers import registry

    cls = registry.get(controller).settings
    if cls is None:
        raise ParameterError(f"controller = {controller!r} takes no settings",
                             parameter="controller", value=controller)
    return cls.from_mapping(doc[controller])


def tuned_settings(controller: str, system: str = "rts"):
    """The settings shipped for the stock unit on ``system`` (the defaults where none are
    shipped).

    Parameters
    ----------
    controller : str
        A registered controller.
    system : {"rts", "calibrated"}, optional
        The test system's variant (default ``"rts"``); a variant without a shipped file
        gives the defaults.

    Returns
    -------
    Settings or None
        The registry entry's shipped settings for ``system`` (the toolbox's own read from
        ``vsps_toolbox/controllers/tuned/<system>-<controller>.toml``), or the class's
        defaults; None for a controller without settings.

    Raises
    ------
    ParameterError
        If ``controller`` is not registered, ``system`` is not a variant of the
        test system, or the shipped file is invalid.

    Examples
    --------
    >>> from vsps_toolbox.studies.tuning import tuned_settings
    >>> tuned_settings("vic")
    VICSettings(k_vi=7.5, k_d=3.0, t_f=0.03, guard_band=0.02)
    >>> s = tuned_settings("ampc")
    >>> s.steps, s.Nc, s.sample_time, s.objective
    (60, 20, 0.1, 'peak')
    """
    from ..cases.ieee24 import SYSTEMS
    from ..controllers import registry

    spec = registry.get(controller)
    if system not in SYSTEMS:
        raise ParameterError(f"system = {system!r}: valid: {', '.join(SYSTEMS)}",
                             parameter="system", value=system)
    return spec.tuned_settings(system)
