"""The paper's case study: FSPS, VSPS + VIC and VSPS + AMPC on its 300 MW step, with the bound,
or any registered controllers.

:func:`case_study` runs the chosen controllers (default the paper's three, the registry's
``case_study`` entries) and the performance bound of :mod:`.bound` on one version of the
modified IEEE 24-bus case and returns a :class:`CaseStudy`: the results, and a report with the
paper's figures next to ours.

The paper's claim (its Sec. V): relative to fixed-speed units the maximum frequency deviation
falls by 35.28 % with VIC and by 49.07 % with the AMPC, and the AMPC's is 21.30 % below VIC's.
An improvement here is ``100 (d_ref - d) / d_ref`` for maximum deviations ``d``, for every
controller against the fixed-speed units and for every pair; the share of the bound is
``(d_fsps - d) / (d_fsps - d_bound)``: the part of the best improvement found (the bound is
the best a local NLP solver found, see :mod:`.bound`) that a controller achieves.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path

from ..controllers import registry
from ..controllers.settings import Settings
from ..errors import ParameterError
from ..models.grid import GridParameters
from ..params import UnitParameters

__all__ = ["CaseStudy", "case_study", "improvements", "shares_of_bound", "paper_pct",
           "study_controllers", "causal_hold", "BOUNDS", "HOLD_START", "BASELINE_START",
           "best_of_starts"]


#: The report's bound entries: the perfect-foresight bound and the causal one.
BOUNDS = ("bound", "causal_bound")


def _reference() -> str:
    """The configuration every improvement is measured against: the fixed-speed baseline."""
    return registry.default_for("fsps").name


def study_controllers(controllers: Sequence[str] | None = None) -> list[str]:
    """The configurations of a case study: ``controllers`` (default the registry's
    ``case_study`` entries, the paper's three), the fixed-speed reference first.

    Parameters
    ----------
    controllers : sequence of str, optional
        Registered names (default None: the paper's comparison).

    Returns
    -------
    list of str
        The names in the given order, with the fixed-speed baseline put first (added if
        missing: every improvement is measured against it), without repetitions.

    Raises
    ------
    ParameterError
        If a name is not registered, or the list is empty.

    Examples
    --------
    >>> from vsps_toolbox.studies.case_study import study_controllers
    >>> study_controllers(), study_controllers(["ampc", "governor"])
    (['fsps', 'vic', 'ampc'], ['fsps', 'ampc', 'governor'])
    """
    if controllers is None:
        names = [s.name for s in registry.specs() if s.case_study]
    else:
        if isinstance(controllers, str) or not len(controllers):
            raise ParameterError(f"controllers = {controllers!r}: expected a non-empty list of "
                                 f"registered names ({', '.join(registry.names())})",
                                 parameter="controllers", value=controllers)
        names = [registry.get(c).name for c in controllers]
    ref = _reference()
    out = [ref]
    for n in names:
        if n not in out:
            out.append(n)
    return out


def paper_pct(controllers: Sequence[str]) -> dict[str, float]:
    """The paper's improvements among ``controllers``, %, keyed as :func:`improvements`.

    Parameters
    ----------
    controllers : sequence of str
        Registered names.

    Returns
    -------
    dict of str to float
        ``"X_vs_REF"`` for every entry's ``paper_pct`` whose reference is among
        ``controllers``.

    Examples
    --------
    >>> from vsps_toolbox.studies.case_study import paper_pct
    >>> paper_pct(["fsps", "vic", "ampc"])
    {'vic_vs_fsps': 35.28, 'ampc_vs_fsps': 49.07, 'ampc_vs_vic': 21.3}
    """
    out = {}
    for name in controllers:
        for ref, value in registry.get(name).paper_pct.items():
            if ref in controllers:
                out[f"{name}_vs_{ref}"] = float(value)
    return out


def improvements(dev: Mapping[str, float]) -> dict[str, float]:
    """Improvements (%) of the maximum deviations ``dev``, for every pair of configurations.

    An improvement of ``x`` over ``ref`` is ``100 (dev[ref] - dev[x]) / dev[ref]``; each pair
    appears once, as ``"x_vs_ref"`` with ``ref`` the earlier of the two in ``dev`` (so every
    controller is measured against the fixed-speed units when they come first). With a
    ``bound`` entry, ``bound_vs_REF`` against the fixed-speed reference.

    Parameters
    ----------
    dev : mapping of str to float
        Maximum frequency deviations by configuration (any one unit, e.g. Hz), the reference
        first (``fsps``, ``vic``, ``ampc``, ...), and optionally ``bound``.

    Returns
    -------
    dict of str to float
        ``"x_vs_ref"`` for every pair in ``dev``'s order and, with a bound,
        ``bound_vs_fsps``, in % (positive: a smaller deviation).

    Examples
    --------
    >>> from vsps_toolbox.studies.case_study import improvements, paper_pct
    >>> pct = improvements({"fsps": 3.0, "vic": 1.9416, "ampc": 1.5279})
    >>> {k: round(v, 2) for k, v in pct.items()}
    {'vic_vs_fsps': 35.28, 'ampc_vs_fsps': 49.07, 'ampc_vs_vic': 21.31}
    >>> paper_pct(["fsps", "vic", "ampc"])["ampc_vs_fsps"]
    49.07
    """
    def pct(ref, x):
        return 100.0 * (dev[ref] - dev[x]) / dev[ref]

    names = [k for k in dev if k not in BOUNDS]
    out = {f"{x}_vs_{ref}": pct(ref, x) for j, x in enumerate(names) for ref in names[:j]}
    ref = _reference()
    for b in BOUNDS:
        if b in dev and ref in dev:
            out[f"{b}_vs_{ref}"] = pct(ref, b)
    return out


def shares_of_bound(dev: Mapping[str, float], bound: str = "bound") -> dict[str, float]:
    """``(d_fsps - d) / (d_fsps - d_bound)`` for every configuration but the fixed-speed one.

    Parameters
    ----------
    dev : mapping of str to float
        Maximum frequency deviations by configuration, with ``fsps`` and ``bound``.
    bound : str, optional
        Which bound's entry of ``dev`` to measure against (default ``"bound"``, the
        perfect-foresight one; ``"causal_bound"``).

    Returns
    -------
    dict of str to float
        The share of the bound's improvement over FSPS that each configuration achieves
        (1: the bound's, 0: none, negative: worse than FSPS).

    Raises
    ------
    KeyError
        If ``dev`` has no ``fsps`` or ``bound`` entry.

    Examples
    --------
    >>> from vsps_toolbox.studies.case_study import shares_of_bound
    >>> shares = shares_of_bound({"fsps": 1.0, "vic": 0.9, "ampc": 0.8, "bound": 0.7})
    >>> {k: round(v, 4) for k, v in shares.items()}
    {'vic': 0.3333, 'ampc': 0.6667}
    """
    ref = _reference()
    gap = dev[ref] - dev[bound]
    return {k: (dev[ref] - dev[k]) / gap for k in dev if k != ref and k not in BOUNDS}


@dataclass
class CaseStudy:
    """The outcome of :func:`case_study`.

    Parameters
    ----------
    results : dict of str to SimulationResult
        The runs by configuration (registered controller names: ``fsps``, ``vic``, ``ampc``,
        ...).
    bound : BoundResult or None
        The performance bound, if it was solved.
    report : dict
        The numbers (see :func:`case_study`); :meth:`table` needs its ``controllers`` (the
        fixed-speed reference first), ``improvement_pct`` and ``limits`` (of the VSPS
        configurations), and shows ``paper_pct`` and ``share_of_bound`` where given.
    titles : dict of str to str, optional
        Each run's case title, by configuration (default empty).

    Examples
    --------
    A hand-made report (:func:`case_study` computes one in minutes):

    >>> from vsps_toolbox.studies.case_study import CaseStudy, improvements, paper_pct
    >>> dev = {"fsps": 0.913, "vic": 0.818, "ampc": 0.700}  # Hz
    >>> ctrl = {k: {"max_deviation_hz": d, "max_deviation_pu": d / 60, "time_s": 2.5,
    ...             "rocof_hz_s": 0.9} for k, d in dev.items()}
    >>> study = CaseStudy({}, None, {"controllers": ctrl, "improvement_pct": improvements(dev),
    ...                              "paper_pct": paper_pct(list(dev)),
    ...                              "limits": {"vic": {}, "ampc": {}}})
    >>> print(study.table())
              max dev (Hz)     (pu)  at (s)  RoCoF (Hz/s)  vs FSPS (%)  paper (%)  share of bound
    fsps            0.9130  0.01522    2.50         0.900
    vic             0.8180  0.01363    2.50         0.900        10.41      35.28
    ampc            0.7000  0.01167    2.50         0.900        23.33      49.07
    AMPC vs VIC: 14.43 % (paper 21.30 %)
    """

    results: dict
    bound: object | None
    report: dict
    titles: dict = field(default_factory=dict)

    def figures(self) -> dict:
        """The paper's Fig. 8 and Fig. 9 analogues (``{"fig8": Figure, "fig9": Figure}``).

        Returns
        -------
        dict of str to matplotlib.figure.Figure
            ``fig8``: the frequency and power responses
            (:func:`vsps_toolbox.plotting.case_study.plot_response`); ``fig9``: the limits'
            use (:func:`vsps_toolbox.plotting.case_study.plot_limits`), only with a
            variable-speed configuration. Not shown.
        """
        from ..plotting.case_study import plot_limits, plot_response

        figs = {"fig8": plot_response(self)}
        if self.report.get("limits"):
            figs["fig9"] = plot_limits(self)
        return figs

    @staticmethod
    def files(variable_speed: bool = True) -> list[str]:
        """The file names :meth:`write` writes into its folder.

        Parameters
        ----------
        variable_speed : bool, optional
            Whether the study has a variable-speed configuration (then ``fig9.png`` too);
            default True.

        Returns
        -------
        list of str
            ``case-study.json`` (:attr:`report`), ``fig8.png``, ``table.txt`` and
            ``fig9.png``.
        """
        return ["case-study.json", "fig8.png", "table.txt"] + \
            (["fig9.png"] if variable_speed else [])

    def write(self, out: str | os.PathLike[str] | None, *,
              json_file: str | os.PathLike[str] | None = None, overwrite: bool = False,
              outputs=None) -> list[Path]:
        """Write the report, the table and the figures, all or nothing.

        Parameters
        ----------
        out : str or os.PathLike or None
            The folder of :meth:`files` (None: none of them).
        json_file : str or os.PathLike, optional
            Where to write :attr:`report` as JSON as well (default None).
        overwrite : bool, optional
            Replace existing files (default False: refuse them).
        outputs : OutputSet, optional
            Add the files to this set instead of committing them here (the command line
            checks its destinations before the study runs).

        Returns
        -------
        list of pathlib.Path
            The destinations.

        Raises
        ------
        ParameterFileError
            If a destination exists and ``overwrite`` is False, or cannot be written.
        """
        from ..params import OutputSet
        from ..plotting import save_figure

        own = outputs is None
        outputs = outputs or OutputSet(overwrite)
        names = self.files(bool(self.report.get("limits"))) if out is not None else []
        dests = [Path(out) / n for n in names] + ([Path(json_file)] if json_file else [])
        staged = {d: outputs.add(d) for d in dests}
        text = json.dumps(self.report, indent=2, default=_jsonable)

        def _write():
            figs = self.figures() if out is not None else {}
            for d, path in staged.items():
                if d.suffix == ".png":
                    save_figure(figs[d.stem], path, overwrite=True)
                elif d.name == "table.txt" and out is not None and d.parent == Path(out):
                    path.write_text(self.table() + "\n", encoding="utf-8")
                else:
                    path.write_text(text, encoding="utf-8")

        if own:
            with outputs:
                _write()
        else:
            _write()
        return dests

    def table(self) -> str:
        """The comparison as a plain-text table (what ``vsps case-study`` prints).

        Returns
        -------
        str
            Per configuration (and the bound): maximum deviation (Hz, pu), its time (s), the
            RoCoF (Hz/s), the improvement over FSPS and the paper's (%), the share of the
            causal bound (each controller against the bound that holds the inputs until it
            can first act) and of the perfect-foresight one ("free"); the rows ``bound``
            (perfect foresight) and ``causal`` (the longest hold of the study's
            controllers); then every other pair (``AMPC vs VIC``), each bound's peak from
            every start (with ``bound_starts``), and per VSPS configuration and unit the
            limits' use.
        """
        r = self.report
        rows = [f"{'':8s} {'max dev (Hz)':>13s} {'(pu)':>8s} {'at (s)':>7s} {'RoCoF (Hz/s)':>13s}"
                f" {'vs FSPS (%)':>12s} {'paper (%)':>10s} {'share of bound':>15s}"
                + (f" {'(free)':>7s}" if r.get("share_of_free_bound") else "")]
        names = [k for k in r["controllers"] if k not in BOUNDS]
        ref = names[0] if names else _reference()
        paper = r.get("paper_pct", {})
        for k in [*names, *BOUNDS]:
            c = r["controllers"].get(k)
            if c is None:
                continue
            imp = r["improvement_pct"].get(f"{k}_vs_{ref}")
            share = r.get("share_of_bound", {}).get(k)
            rocof = c.get("rocof_hz_s")
            p = paper.get(f"{k}_vs_{ref}")
            label = "causal" if k == "causal_bound" else k
            rows.append(f"{label:8s} {c['max_deviation_hz']:13.4f} {c['max_deviation_pu']:8.5f} "
                        f"{c['time_s']:7.2f} "
                        + (f"{rocof:13.3f}" if rocof is not None else f"{'':>13s}")
                        + (f" {imp:12.2f}" if imp is not None else f" {'':>12s}")
                        + (f" {p:10.2f}" if p is not None else f" {'':>10s}")
                        + (f" {share:15.3f}" if share is not None else "")
                        + (f" {r['share_of_free_bound'][k]:7.3f}"
                           if k in r.get("share_of_free_bound", {}) else ""))
        for j, x in enumerate(names):
            for other in names[1:j]:
                iv = r["improvement_pct"][f"{x}_vs_{other}"]
                p = paper.get(f"{x}_vs_{other}")
                rows.append(f"{_title(x)} vs {_title(other)}: {iv:.2f} %"
                            + (f" (paper {p:.2f} %)" if p is not None else ""))
        for k, found in r.get("bound_starts", {}).items():
            label = "causal bound" if k == "causal_bound" else "bound"
            rows.append(f"{label} by start (Hz): " + ", ".join(
                f"{st} " + (f"{v:.4f}" if not isinstance(v, str) else "failed")
                for st, v in found.items()) + f"; kept: {r['bound_start'][k]}")
        for k, units in r["limits"].items():
            for unit, lim in units.items():
                rows.append(f"{k} {unit}: I_r {lim['i_r']:.3f}, I_s {lim['i_s']:.3f}, "
                            f"U_r {lim['u_r']:.3f} of their limits; omega_r min "
                            f"{lim['omega_r_min']:.4f} pu; G max {lim['g_max']:.4f} pu")
        return "\n".join(rows)


def _jsonable(v):
    """numpy scalars and tuples in a report as JSON."""
    if hasattr(v, "item"):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"{type(v).__name__} is not JSON serializable")


def _title(name: str) -> str:
    """How a table names a configuration (its registry title; the name if unregistered)."""
    try:
        return registry.get(name).title
    except ParameterError:
        return name


def _run(key: str, spec, kw: dict, duration: float):
    from ..cases.ieee24 import ieee24
    from ..simulation import simulate
    from ..simulation.engine import SimulationError

    registry.register(spec)  # a worker process of a fresh interpreter learns the entry
    case = ieee24(spec.plant_kind, spec.name, **kw)
    try:
        res = simulate(case.plant, case.controllers, case.scenario, duration, progress=False)
    except SimulationError as exc:
        raise SimulationError(f"{key} ({case.title}): {exc}; settings tuned for another unit "
                              "or system can stall the rotor: tune them (vsps tune, or "
                              "vsps case-study --tune)", t=exc.t) from None
    res.meta["title"] = case.title
    return key, res, case.title


#: The bound's start that needs no controller: the units' inputs held at their values before
#: the disturbance (``bound_starts`` of :func:`case_study` takes it besides controller names).
HOLD_START = "hold"
#: The start every bound is solved from: a run with the VSPS units' baseline speed governors.
BASELINE_START = "baseline"


def _bound(kw: dict, horizon: float, hold_s: float = 0.0, start: str | None = None,
           start_settings: Settings | None = None, ordering: str = "auto"):
    """The bound, started from a closed-loop run of ``start`` (None: the baseline governors;
    ``"hold"``: no controller; else a registered VSPS controller with ``start_settings``),
    with IPOPT's linear solver ordered by ``ordering`` (:class:`BoundSettings`)."""
    from ..cases.ieee24 import ieee24
    from ..optimal.bound import BoundSettings, performance_bound

    kw = {**kw, "plant": "reduced", "settings": None}
    bs = BoundSettings(horizon_s=horizon, hold_s=hold_s, ordering=ordering)
    if start in (None, BASELINE_START):
        case = ieee24("vsps", **kw)  # the baseline controllers: the bound replaces them
        return performance_bound(case, bs, progress=False)
    if start == HOLD_START:
        from ..simulation import simulate

        case = ieee24("vsps", **kw)
        initial = simulate(case.plant, [], case.scenario, horizon, progress=False)
        return performance_bound(case, bs, initial=initial, progress=False)
    case = ieee24("vsps", start, **{**kw, "settings": start_settings})
    return performance_bound(case, bs, progress=False)


def best_of_starts(found: Mapping[str, object]) -> tuple[object, str, dict]:
    """The best of one bound's solves from several starts.

    Parameters
    ----------
    found : mapping of str to BoundResult or str
        Per start, its :class:`~vsps_toolbox.optimal.bound.BoundResult`, or the message of
        the solve that failed; at least one solved.

    Returns
    -------
    tuple
        The result with the lowest peak (``max_deviation_hz``), its start, and per start its
        peak in Hz or its message (as ``bound_starts`` of the report records them).

    Raises
    ------
    ParameterError
        If no start solved.

    Examples
    --------
    >>> from types import SimpleNamespace as R
    >>> from vsps_toolbox.studies.case_study import best_of_starts
    >>> best, start, peaks = best_of_starts({"baseline": R(max_deviation_hz=0.61),
    ...                                      "vic": R(max_deviation_hz=0.60),
    ...                                      "hold": "BoundError: not solved"})
    >>> start, best.max_deviation_hz, peaks["hold"]
    ('vic', 0.6, 'BoundError: not solved')
    """
    ok = {st: b for st, b in found.items() if not isinstance(b, str)}
    if not ok:
        raise ParameterError("best_of_starts: no start solved the bound: "
                             + "; ".join(f"{k}: {v}" for k, v in found.items()),
                             parameter="found", value=sorted(found))
    start = min(ok, key=lambda k: ok[k].max_deviation_hz)
    return ok[start], start, {k: (b if isinstance(b, str) else b.max_deviation_hz)
                              for k, b in found.items()}


def _bound_from(kw: dict, horizon: float, hold_s: float, start: str,
                start_settings: Settings | None):
    """:func:`_bound` from an extra start, its failure returned as its message (a start that
    does not converge is recorded, not fatal: the baseline start's bound stands)."""
    from ..optimal.bound import BoundError
    from ..simulation.engine import SimulationError

    try:
        return _bound(kw, horizon, hold_s, start, start_settings)
    except (BoundError, SimulationError) as exc:
        return f"{type(exc).__name__}: {exc}"


def causal_hold(controllers) -> float:
    """How long after a disturbance a case's controllers can first act, s: the smallest
    ``sample_time + delay`` among them (0 for a continuous one).

    Parameters
    ----------
    controllers : sequence of Controller
        A case's controllers (:attr:`~vsps_toolbox.cases.Case.controllers`).

    Returns
    -------
    float
        The causal bound's ``hold_s`` for them (0 without controllers).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.studies.case_study import causal_hold
    >>> causal_hold(ieee24("vsps", "ampc").controllers), causal_hold(ieee24("vsps", "vic").controllers)
    (0.1, 0.01)
    """
    holds = [float(getattr(c, "sample_time", 0.0) or 0.0) + float(getattr(c, "delay", 0.0) or 0.0)
             for c in controllers]
    return min(holds) if holds else 0.0


def _held(hold_s: float, interval_s: float) -> int:
    """The bound's held intervals for a hold (as :mod:`~vsps_toolbox.optimal.bound`)."""
    import math

    return int(math.floor(hold_s / interval_s + 1e-9))


def case_study(*, system: str = "rts", unit: UnitParameters | None = None,
               step_mw: float = 100.0, dispatch_mw: float = 200.0, units_online: int = 2,
               plant: str = "reduced", bound: bool = True, duration: float = 30.0,
               bound_horizon: float = 10.0, settings: Mapping[str, Settings] | None = None,
               executor: Executor | None = None, progress: bool | None = None,
               grid: GridParameters | None = None,
               controllers: Sequence[str] | None = None,
               bound_starts: Sequence[str] = ()) -> CaseStudy:
    """Run the paper's comparison: FSPS, VSPS + VIC, VSPS + AMPC (or any registered
    controllers), and the bound.

    Every case is built first (an infeasible request fails before any run); the FSPS
    configuration always runs on the reduced plant.

    Parameters
    ----------
    system : {"rts", "calibrated"}, optional
        The test system's variant (:func:`~vsps_toolbox.cases.ieee24`), default ``"rts"``.
    unit : UnitParameters, optional
        The pumped-storage unit (default the stock ``paper-250MW``), on every position.
    step_mw : float, optional
        Load step at each of buses 5, 8 and 14, MW (default 100.0).
    dispatch_mw : float, optional
        Each unit's output before the step, MW (default 200.0).
    units_online : int, optional
        Units at bus 13 (default 2).
    plant : {"reduced", "detailed"}, optional
        The VSPS plant the controllers run on (default ``"reduced"``; the bound is over the
        reduced plant).
    bound : bool, optional
        Solve the performance bound (default True).
    duration : float, optional
        Simulated time of each run, s (default 30.0).
    bound_horizon : float, optional
        The bound's horizon, s, in ``(0, duration]`` (default 10.0): a lower bound on any
        controller's maximum deviation over a run at least this long (a longer horizon can
        only raise it).
    settings : mapping, optional
        Settings by controller name (``{"vic": VICSettings, "ampc": AMPCSettings}``, any of
        the compared controllers that have settings); default the settings shipped for
        ``system`` (:func:`~vsps_toolbox.studies.tuning.tuned_settings`).
    executor : Executor, optional
        Runs the configurations (and the bound) in parallel (anything with ``submit``);
        default None: one after another.
    progress : bool, optional
        A progress bar on stderr unless False (default None: shown).
    grid : GridParameters, optional
        A grid of your own in place of the modified RTS-24 (``grid`` of
        :func:`~vsps_toolbox.cases.ieee24`); default None.
    controllers : sequence of str, optional
        The compared configurations, registered controller names (default None: the paper's
        ``fsps``, ``vic``, ``ampc``); the fixed-speed reference is always run first
        (:func:`study_controllers`).
    bound_starts : sequence of str, optional
        More starts for every bound (default none). IPOPT finds a local optimum of a
        non-convex problem from the closed-loop run it starts from; each bound is solved
        from the baseline governors' run (``"baseline"``, always) and from a run of each
        start given here: a registered VSPS controller (with the study's settings if it is
        compared, else its shipped ones) or ``"hold"`` (the units' inputs held). The lowest
        peak found is the bound reported; ``bound_starts`` in the report keeps every start's.

    Returns
    -------
    CaseStudy
        ``report`` holds ``controllers`` (per configuration the keys of
        :func:`~vsps_toolbox.simulation.metrics.frequency_metrics`; for ``bound`` those of
        :meth:`~vsps_toolbox.optimal.bound.BoundResult.metrics` with ``rocof_hz_s`` None,
        ``horizon_s``, ``plant`` and ``hold_s`` 0; for ``causal_bound`` the same, held for
        the longest of the controllers' holds), ``improvement_pct`` (%, every configuration against
        FSPS and every pair, :func:`improvements`), ``paper_pct`` (the paper's, where it
        has them), ``share_of_bound`` (fractions, empty without the bound: each VSPS
        controller's share of the improvement of the causal bound for its own first action,
        the bound with the units' inputs held until ``causal_hold_s[NAME]`` after the
        disturbance, :func:`causal_hold`), ``share_of_free_bound`` (against the
        perfect-foresight bound), ``causal_hold_s``, ``limits`` (per
        VSPS configuration and unit: ``i_r``, ``i_s``, ``u_r`` as fractions of the limit,
        ``omega_r_min`` and ``g_max`` in pu, ``g_rate`` and ``speed_range`` as fractions;
        the FSPS run has no DFIM limits and no entry), ``limit_values`` (the unit's ``I_r``,
        ``I_s``, ``U_r`` limits, pu of the machine base, ``G`` and ``omega_r_min`` in pu),
        with ``bound_starts`` given: ``bound_starts`` (per bound, ``bound`` and
        ``causal_bound``, each start's maximum deviation in Hz, or the message of a start
        that failed) and ``bound_start`` (per bound, the start of the value reported),
        ``settings`` (of the configurations that have settings), ``plant``, ``system``,
        ``unit``, ``step_mw``, ``dispatch_mw``, ``units_online``, ``duration_s`` and
        ``wall_time_s``.

    Raises
    ------
    ParameterError
        If ``system`` or ``plant`` is not one of its values, ``bound_horizon`` is outside
        ``(0, duration]``, a controller is not registered, a start of ``bound_starts`` is
        neither ``"hold"`` nor a registered VSPS controller, ``settings`` has a key that is not
        a compared controller with settings, or a case cannot be built
        (:func:`~vsps_toolbox.cases.ieee24`).
    InfeasibleDispatchError
        If ``dispatch_mw`` has no steady state (before any run).
    SimulationError
        If a run fails (the message names the configuration and suggests tuning).
    BoundError
        If the bound's optimal-control problem is not solved.

    Examples
    --------
    The study runs three 30 s simulations and the bound (minutes), so it is not run here;
    it returns a :class:`CaseStudy` (its ``table()`` is what ``vsps case-study`` prints):

    >>> from vsps_toolbox.studies.case_study import case_study, study_controllers
    >>> study_controllers()
    ['fsps', 'vic', 'ampc']
    >>> study = case_study(bound=False, progress=False)  # doctest: +SKIP
    >>> sorted(study.results)  # doctest: +SKIP
    ['ampc', 'fsps', 'vic']
    """
    from ..cases.ieee24 import SYSTEMS, ieee24
    from ..simulation.metrics import frequency_metrics, limit_utilization
    from .runner import Task, run
    from .tuning import tuned_settings

    if system not in SYSTEMS:
        raise ParameterError(f"system = {system!r}: expected one of {', '.join(SYSTEMS)}",
                             parameter="system", value=system)
    if plant not in ("reduced", "detailed"):
        raise ParameterError(f"plant = {plant!r}: expected 'reduced' or 'detailed'",
                             parameter="plant", value=plant)
    if not 0 < bound_horizon <= duration:
        raise ParameterError(f"bound_horizon = {bound_horizon!r}: valid range (0, duration = "
                             f"{duration:g}] s", parameter="bound_horizon", value=bound_horizon)
    names = study_controllers(controllers)
    specs = {n: registry.get(n) for n in names}
    with_settings = [n for n in names if specs[n].settings is not None]
    chosen = dict(settings or {})
    unknown = set(chosen) - set(with_settings)
    if unknown:
        raise ParameterError(f"settings: unknown controller {sorted(unknown)[0]!r}; valid: "
                             + ", ".join(with_settings), parameter="settings",
                             value=sorted(unknown)[0])
    for k in with_settings:
        chosen[k] = specs[k].make_settings(chosen[k]) if k in chosen else \
            tuned_settings(k, system)
    vsps_names = registry.names("vsps")
    starts = []
    for st in bound_starts:
        if st not in (HOLD_START, BASELINE_START, *vsps_names):
            raise ParameterError(
                f"bound_starts = {st!r}: not a start; valid: {HOLD_START}, {BASELINE_START}, "
                + ", ".join(vsps_names), parameter="bound_starts", value=st)
        if st != BASELINE_START and st not in starts:
            starts.append(st)
    start_settings = {st: (chosen[st] if st in chosen else tuned_settings(st, system)
                           if registry.get(st).settings is not None else None)
                      for st in starts if st != HOLD_START}
    base = {"unit": unit, "dispatch_mw": dispatch_mw, "load_step_mw": step_mw,
            "units_online": units_online, "system": system, "grid": grid}

    # build every case first: an infeasible request fails before any run
    from ..optimal.bound import BoundSettings

    interval = BoundSettings().interval_s
    cases, holds = {}, {}
    for key in names:
        vsps = specs[key].plant_kind == "vsps"
        kw = {**base, "plant": plant if vsps else "reduced", "settings": chosen.get(key)}
        cases[key] = kw
        built = ieee24(specs[key].plant_kind, key, **kw)
        if vsps:
            holds[key] = causal_hold(built.controllers)
    # one causal bound per distinct number of held intervals (0: the perfect-foresight one)
    held = {key: _held(h, interval) for key, h in holds.items()}
    n_causal = max(held.values(), default=0)
    t0 = time.perf_counter()
    tasks = [Task(key, _run, (key, specs[key], kw, duration)) for key, kw in cases.items()]
    if bound:
        extra = sorted({n for n in held.values() if n > 0})
        first = []
        for n in [0, *extra]:
            key = f"causal_bound {n}" if n else "bound"
            first.append(Task(key, _bound, (base, bound_horizon, n * interval)))
            first += [Task(f"{key} from {st}", _bound_from,
                           (base, bound_horizon, n * interval, st, start_settings.get(st)))
                      for st in starts]
        tasks = first + tasks  # the bounds first: the longest tasks
    out = run(tasks, executor=executor, progress=progress, desc="case study")

    def _found(key):
        return {BASELINE_START: out[key], **{st: out[f"{key} from {st}"] for st in starts}}

    best = {n: best_of_starts(_found(f"causal_bound {n}" if n else "bound"))
            for n in ([0, *extra] if bound else [])}
    bound_res = best[0][0] if bound else None

    def _bound_of(n):
        return best[n][0]
    results = {key: out[key][1] for key in names}
    titles = {key: out[key][2] for key in names}

    from ..params import load_unit

    units = [unit or load_unit("paper-250MW")] * units_online
    ctrl_metrics, limits, dev = {}, {}, {}
    for key in names:
        res = results[key]
        m = frequency_metrics(res)
        ctrl_metrics[key] = m
        dev[key] = m["max_deviation_hz"]
        if specs[key].plant_kind == "vsps":
            lim = limit_utilization(res, units, "vsps")
            limits[key] = {u: {"i_r": v["i_r"], "i_s": v["i_s"], "u_r": v["u_r"],
                               "omega_r_min": v["omega_r_min"], "g_max": v["G_max"],
                               "g_rate": v["G_rate"], "speed_range": v["speed_range"]}
                           for u, v in lim.items()}
    shares, free_shares = {}, {}
    if bound_res is not None:
        ctrl_metrics["bound"] = {**bound_res.metrics(), "rocof_hz_s": None,
                                 "horizon_s": bound_horizon, "plant": "reduced",
                                 "hold_s": 0.0}
        dev["bound"] = bound_res.max_deviation_hz
        causal = _bound_of(n_causal)
        ctrl_metrics["causal_bound"] = {**causal.metrics(), "rocof_hz_s": None,
                                        "horizon_s": bound_horizon, "plant": "reduced",
                                        "hold_s": n_causal * interval}
        dev["causal_bound"] = causal.max_deviation_hz
        free_shares = shares_of_bound(dev)
        ref = names[0]
        for key in names[1:]:  # each against the causal bound of its own first action
            b = _bound_of(held.get(key, 0)).max_deviation_hz
            shares[key] = (dev[ref] - dev[key]) / (dev[ref] - b)
    report = {
        "controllers": ctrl_metrics,
        "improvement_pct": improvements(dev),
        "paper_pct": paper_pct(names),
        "share_of_bound": shares,
        "share_of_free_bound": free_shares,
        "causal_hold_s": holds,
        **({"bound_starts": {"bound": best[0][2], "causal_bound": best[n_causal][2]},
            "bound_start": {"bound": best[0][1], "causal_bound": best[n_causal][1]}}
           if bound and starts else {}),
        "limits": limits,
        "limit_values": {"I_r": units[0].dfim.i_r_max, "I_s": units[0].dfim.i_s_max,
                         "U_r": units[0].dfim.u_r_max, "G": units[0].servo.g_max,
                         "omega_r_min": units[0].dfim.speed_min},
        "settings": {k: chosen[k].to_dict() for k in with_settings},
        "plant": plant, "system": system,
        "unit": (unit.name if unit is not None else "paper-250MW"),
        "step_mw": step_mw, "dispatch_mw": dispatch_mw, "units_online": units_online,
        "duration_s": duration, "wall_time_s": time.perf_counter() - t0,
    }
    return CaseStudy(results, bound_res, report, titles)
