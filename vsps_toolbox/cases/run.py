"""One closed-loop run of a case, with its report: what ``vsps simulate`` prints and writes,
for a Python user too.

:func:`run_case` simulates a :class:`~vsps_toolbox.cases.ieee24.Case` and returns a
:class:`CaseRun`: the result, :meth:`CaseRun.report` (the JSON document whose schema is
:func:`vsps_toolbox.simulation.metrics.report_schema`), :meth:`CaseRun.table` (the summary
lines) and :meth:`CaseRun.write` (the result's ``.npz`` and ``.json`` and its figure, all or
nothing).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..params import OutputSet
from ..simulation.results import SimulationResult
from .ieee24 import Case

__all__ = ["CaseRun", "run_case", "SCHEMA"]

#: The report's schema name and version.
SCHEMA = "vsps-simulate-report/1"


def _jsonable(v):
    """numpy scalars and tuples in a report as JSON."""
    if hasattr(v, "item"):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"{type(v).__name__} is not JSON serializable")


@dataclass
class CaseRun:
    """A case's closed-loop run (:func:`run_case`) and what is reported of it.

    Parameters
    ----------
    case : Case
        The case that ran.
    result : SimulationResult
        Its result.
    duration : float
        Simulated time, s.
    info : dict, optional
        What the case was built from, as the report names it (``case``, ``system``, ``kind``,
        ``unit``, ``plant``, ``controller``, ``dispatch_mw``, ``settings``); default empty.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.cases.run import run_case
    >>> run = run_case(ieee24("fsps"), 2.0, progress=False)
    >>> run.duration, run.report()["kind"], run.files("x")
    (2.0, 'fsps', ['x.npz', 'x.json', 'x.png'])
    """

    case: Case
    result: SimulationResult
    duration: float
    info: dict = field(default_factory=dict)

    def report(self) -> dict:
        """The run's report (the JSON document of ``vsps simulate --json``).

        Returns
        -------
        dict
            ``schema``, the case (``case``, ``system``, ``case_name``, ``title``, ``kind``,
            ``units``, ``units_online``, ``unit``, ``unit_parameters``, ``plant``,
            ``controller``, ``controllers``, ``dispatch_mw``, ``speed_limited``,
            ``scenario``, ``load_step_mw``), ``duration_s``, ``metrics``
            (:func:`~vsps_toolbox.simulation.metrics.frequency_metrics`), ``limits``
            (:func:`~vsps_toolbox.simulation.metrics.limit_utilization`), ``diagnostics``
            (:func:`~vsps_toolbox.simulation.metrics.controller_summary`), ``wall_time_s``,
            ``realtime_factor``, ``continuous_laws`` and, for a controller with settings,
            ``settings``.
        """
        from ..simulation.metrics import controller_summary, frequency_metrics, limit_utilization

        plant, res, info = self.case.plant, self.result, self.info
        kind = info.get("kind", plant.kind)
        rep = {"schema": SCHEMA, "case": info.get("case", "ieee24"),
               "system": info.get("system", "rts"), "case_name": self.case.name,
               "title": self.case.title, "kind": kind, "units": kind,
               "units_online": plant.n_units, "unit": info.get("unit", ""),
               "unit_parameters": info.get("unit", ""), "plant": info.get("plant", "reduced"),
               "controller": info.get("controller", "governor") if kind == "vsps"
               else "governor",
               "controllers": res.meta["controllers"],
               "continuous_laws": res.meta.get("continuous_laws", []),
               "duration_s": self.duration,
               "dispatch_mw": info.get("dispatch_mw"),
               "speed_limited": [op.speed_limited for op in plant.unit_ops],
               "scenario": self.case.scenario.name,
               "load_step_mw": sum(getattr(e, "mw", 0.0) for e in self.case.scenario.events),
               "metrics": frequency_metrics(res),
               "limits": limit_utilization(res, plant.units, kind),
               "diagnostics": controller_summary(res), "wall_time_s": res.meta["wall_time_s"],
               "realtime_factor": res.meta["realtime_factor"]}
        if info.get("settings") is not None:
            rep["settings"] = info["settings"]
        return rep

    def table(self) -> str:
        """The run's summary: the frequency's metrics, each unit's use of its limits and each
        controller's solver statistics (what ``vsps simulate`` prints).

        Returns
        -------
        str
            The summary lines, newline-separated: the run's time, the frequency's nadir,
            per unit its peak use of each exact limit, per controller its solver counts.
        """
        rep, res = self.report(), self.result
        fm = rep["metrics"]
        lines = [f"{self.case.name}: {self.case.scenario.name}, {self.duration:g} s simulated "
                 f"in {res.meta['wall_time_s']:.2f} s (real-time factor "
                 f"{res.meta['realtime_factor']:.1f})"]
        end = (f"settled at {fm['settled_deviation_hz']:+.4f} Hz" if fm["settled"] else
               f"at the end of the run {fm['end_deviation_hz']:+.4f} Hz, still moving "
               f"{fm['drift_hz_s']:+.4f} Hz/s (not settled)")
        lines.append(f"max frequency deviation {fm['max_deviation_hz']:.4f} Hz "
                     f"({fm['max_deviation_pu']:.5f} pu) at t = "
                     f"{fm['max_deviation_time_s']:.2f} s; RoCoF {fm['rocof_hz_s']:.3f} Hz/s "
                     f"({fm['rocof_window_s']:g} s window); {end}")
        for name, lim in rep["limits"].items():
            use = ", ".join(f"{k} {lim[k]:.3f}" for k in ("i_r", "i_s", "u_r", "speed_range",
                                                           "G_position", "G_rate")
                            if lim.get(k) is not None)
            lines.append(f"{name}: use of limits {use}; omega_r {lim['omega_r_min_pu']:.4f}-"
                         f"{lim['omega_r_max_pu']:.4f} pu, G {lim['G_min_pu']:.3f}-"
                         f"{lim['G_max_pu']:.3f} pu")
        for name, d in rep["diagnostics"].items():
            if "solve_time_median_ms" in d:
                top = ", ".join(f"{a['constraint']} ({100 * a['share']:.0f} %)"
                                for a in d.get("most_active", [])[:3]) or "none"
                lines.append(f"{name}: {d['steps']} steps, solve time median "
                             f"{d['solve_time_median_ms']:.2f} ms, p99 "
                             f"{d['solve_time_p99_ms']:.2f} ms; fallbacks {d['fallbacks']}; "
                             f"most often active: {top}")
        return "\n".join(lines)

    @staticmethod
    def files(stem: str) -> list[str]:
        """The file names :meth:`write` writes for ``stem``.

        Parameters
        ----------
        stem : str
            The files' common name (``ieee24-vsps-ampc-reduced``).

        Returns
        -------
        list of str
            ``STEM.npz`` (the signals), ``STEM.json`` (their metadata), ``STEM.png``.
        """
        return [f"{stem}{e}" for e in (".npz", ".json", ".png")]

    def write(self, out: str | os.PathLike[str], stem: str | None = None, *,
              json_file: str | os.PathLike[str] | None = None, overwrite: bool = False,
              outputs: OutputSet | None = None) -> list[Path]:
        """Write the result, its figure and (optionally) the report, all or nothing.

        Parameters
        ----------
        out : str or os.PathLike or None
            The folder of the result's files (:meth:`files`); None: none of them.
        stem : str, optional
            Their name (default the case's ``name``).
        json_file : str or os.PathLike, optional
            Where to write :meth:`report` as JSON (default None: not written).
        overwrite : bool, optional
            Replace existing files (default False: refuse them).
        outputs : OutputSet, optional
            Add the files to this set instead of committing them here (the caller commits:
            the command line checks its destinations before the run).

        Returns
        -------
        list of pathlib.Path
            The destinations.

        Raises
        ------
        ParameterFileError
            If a destination exists and ``overwrite`` is False, or cannot be written.
        """
        from ..plotting import save_figure

        own = outputs is None
        outputs = outputs or OutputSet(overwrite)
        stem = stem or self.case.name
        dests = [Path(out) / n for n in self.files(stem)] if out is not None else []
        if json_file is not None:
            dests.append(Path(json_file))
        staged = [outputs.add(d) for d in dests]

        def _write():
            if out is not None:
                npz, meta, png = staged[:3]
                self.result.save(npz, overwrite=True)  # the .npz and its .json sidecar
                os.replace(npz.with_suffix(".json"), meta)
                save_figure(self.result.plot(), png, overwrite=True)
            if json_file is not None:
                staged[-1].write_text(json.dumps(self.report(), indent=2, default=_jsonable),
                                      encoding="utf-8")

        if own:
            with outputs:
                _write()
        else:
            _write()
        return dests


def run_case(case: Case, duration: float = 20.0, *, record_dt: float | None = None,
             progress: bool | None = None, info: dict | None = None,
             laws: str = "sampled") -> CaseRun:
    """Simulate ``case`` in closed loop and keep what is reported of it.

    Parameters
    ----------
    case : Case
        The plant, its controllers and the scenario (:func:`~vsps_toolbox.cases.ieee24`).
    duration : float, optional
        Simulated time, s (default 20.0).
    record_dt : float, optional
        Recording interval, s (default the simulator's: see
        :func:`~vsps_toolbox.simulation.simulate`).
    progress : bool, optional
        A progress bar (default None: on a terminal).
    info : dict, optional
        What the case was built from, for the report (:class:`CaseRun`).
    laws : {"sampled", "continuous"}, optional
        Sampled controllers (default), or the linear laws integrated with the plant (see
        :func:`~vsps_toolbox.simulation.simulate`).

    Returns
    -------
    CaseRun
        The result with its report, summary table and files.

    Raises
    ------
    SimulationError
        If the run fails (an integrator failure, a stalled rotor).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.cases.run import run_case
    >>> run = run_case(ieee24("fsps"), 3.0, progress=False)
    >>> rep = run.report()
    >>> rep["schema"], rep["case_name"], round(rep["metrics"]["max_deviation_hz"], 3)
    ('vsps-simulate-report/1', 'ieee24-fsps-reduced', 0.913)
    >>> print(run.table().splitlines()[1][:46])
    max frequency deviation 0.9132 Hz (0.01522 pu)
    """
    from ..simulation import simulate

    res = simulate(case.plant, case.controllers, case.scenario, duration, progress=progress,
                   record_dt=record_dt, laws=laws)
    res.meta["title"] = case.title
    return CaseRun(case, res, duration, dict(info or {}))
