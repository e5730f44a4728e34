"""Sensitivity of the case study to the assumptions the paper's figures rest on.

One assumption changes at a time (:data:`VARIATIONS`): the dispatch (and with it the initial
rotor speed the optimizer gives), the water inertia ``T_w``, the gate rate limit, the grid's
inertia and droop mix, the rotor-speed floor, and the controllers' sample time. For each, the
three improvements of the paper (VIC and AMPC over FSPS, AMPC over VIC) and the bound's.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field

from ..models.grid import GridChange
from ..params import UnitParameters

__all__ = ["Variation", "VARIATIONS", "Sensitivity", "sensitivity"]


@dataclass(frozen=True)
class Variation:
    """One changed assumption of the case study.

    Parameters
    ----------
    group : str
        What is varied (``"T_w"``), for the table and the figure.
    label : str
        The value, as a reader wants it (``"T_w x 2 (2.58 s)"``).
    unit : dict, optional
        Unit parameters to replace (:meth:`vsps_toolbox.params.UnitParameters.replace` keys,
        in each key's unit), default none. The values of ``t_w`` and ``rate_max`` are
        *factors* of the unit's own value (``{"t_w": 2.0}`` doubles the water inertia);
        the others are new values (``{"speed_min": 0.80}``, pu of synchronous speed).
    dispatch_mw : float, optional
        Each unit's output before the step, MW (default None: the case study's 200 MW).
    grid : GridChange, optional
        A changed assumption of the grid (default None: the test system as it is).
    sample_time : float, optional
        The AMPC's sample time, s (default None: the tuned settings'); the VIC and the
        governors keep theirs.

    Examples
    --------
    >>> from vsps_toolbox.studies.sensitivity import VARIATIONS, Variation
    >>> v = Variation("T_w", "T_w x 2", unit={"t_w": 2.0})
    >>> v in VARIATIONS, v.dispatch_mw, len(VARIATIONS)
    (True, None, 15)
    """

    group: str
    label: str
    unit: dict = field(default_factory=dict)
    dispatch_mw: float | None = None
    grid: GridChange | None = None
    sample_time: float | None = None


#: The default study.
VARIATIONS: tuple[Variation, ...] = (
    Variation("stock", "the stock case"),
    Variation("dispatch", "150 MW per unit", dispatch_mw=150.0),
    Variation("dispatch", "225 MW per unit", dispatch_mw=225.0),
    Variation("T_w", "T_w x 0.5", unit={"t_w": 0.5}),
    Variation("T_w", "T_w x 2", unit={"t_w": 2.0}),
    Variation("gate rate", "gate rate x 0.5", unit={"rate_max": 0.5}),
    Variation("gate rate", "gate rate x 2", unit={"rate_max": 2.0}),
    Variation("grid inertia", "H_sys x 0.5", grid=GridChange("h05", "H_sys x 0.5",
                                                             inertia_factor=0.5)),
    Variation("grid inertia", "H_sys x 2", grid=GridChange("h2", "H_sys x 2",
                                                           inertia_factor=2.0)),
    Variation("droop mix", "battery at 5 % droop", grid=GridChange(
        "bat5", "battery at 5 % droop", {"battery": {"params": {"r": 0.05}}})),
    Variation("droop mix", "nuclear governors blocked", grid=GridChange(
        "nuc", "nuclear blocked", {"nuclear": {"frequency_response": False}})),
    Variation("speed floor", "speed_min 0.80 pu", unit={"speed_min": 0.80}),
    Variation("speed floor", "speed_min 0.88 pu", unit={"speed_min": 0.88}),
    Variation("sample time", "AMPC at 0.05 s", sample_time=0.05),
    Variation("sample time", "AMPC at 0.2 s", sample_time=0.2),
)
#: Keys of :data:`VARIATIONS` whose ``unit`` values are factors of the stock value.
_FACTORS = ("t_w", "rate_max")


def _unit_for(base: UnitParameters, v: Variation) -> UnitParameters:
    if not v.unit:
        return base
    data = base.to_dict()
    changes = {}
    for k, val in v.unit.items():
        if k in _FACTORS:
            cur = next(data[t][k] for t in data if isinstance(data[t], dict) and k in data[t])
            changes[k] = cur * val
        else:
            changes[k] = val
    return base.replace(**changes)


def _settings_for(spec, system: str, v: Variation):
    """A configuration's settings in variation ``v``: the shipped ones, with the variation's
    sample time for a controller whose settings hold its own (the AMPC's)."""
    from .tuning import tuned_settings

    st = tuned_settings(spec.name, system) if spec.settings is not None else None
    if v.sample_time is not None and st is not None and "sample_time" in st.field_names():
        st = st.replace(sample_time=v.sample_time)
    return st


def _one(v: Variation, system: str, unit: UnitParameters | None, duration: float,
         bound_horizon: float, bound: bool, controllers: tuple = ()) -> dict:
    from ..cases.ieee24 import ieee24
    from ..controllers import registry
    from ..optimal.bound import BoundSettings, performance_bound
    from ..params import load_unit
    from ..simulation import simulate
    from ..simulation.metrics import frequency_metrics
    from .case_study import improvements, shares_of_bound, study_controllers

    u = _unit_for(unit or load_unit("paper-250MW"), v)
    disp = v.dispatch_mw or 200.0
    common = {"unit": u, "dispatch_mw": disp, "system": system, "grid_change": v.grid}
    dev, row = {}, {"group": v.group, "variation": v.label}
    errors = []
    names = study_controllers(list(controllers) or None)
    specs = [registry.get(n) for n in names]
    runs = [(s.name, s.plant_kind, s.name, _settings_for(s, system, v)) for s in specs]
    for key, kind, ctrl, st in runs + ([("bound", "vsps", None, None)] if bound else []):
        try:  # a variation may leave a configuration without a feasible run: say which
            case = ieee24(kind, ctrl, settings=st, **common)
            if key == "bound":
                dev[key] = performance_bound(case, BoundSettings(horizon_s=bound_horizon),
                                             progress=False).max_deviation_hz
            else:
                res = simulate(case.plant, case.controllers, case.scenario, duration,
                               progress=False)
                dev[key] = frequency_metrics(res)["max_deviation_hz"]
            row[f"{key}_hz"] = dev[key]
        except Exception as exc:  # noqa: BLE001
            msg = str(exc).splitlines()[0]
            if "integrator failed" in msg:
                msg = msg.split(" (")[0] + " (the rotor stalls or the loop is unstable)"
            errors.append(f"{key}: {msg[:160]}")
    if errors:
        row["error"] = "; ".join(errors)
    if set(names) <= set(dev):
        row.update({f"{k}_pct": val for k, val in improvements(dev).items()})
        if "bound" in dev:
            row.update({f"share_{k}": val for k, val in shares_of_bound(dev).items()})
    return row


@dataclass
class Sensitivity:
    """Rows of :func:`sensitivity` (one per variation) and their table and figure.

    Parameters
    ----------
    rows : list of dict
        One row per variation, with the keys :func:`sensitivity` describes (maximum
        deviations in Hz, improvements in %).
    controllers : list of str, optional
        The compared configurations, the fixed-speed reference first (default: read from
        the rows' ``NAME_hz`` keys).

    Examples
    --------
    Made-up rows, to show the table's layout (they are not results: :func:`sensitivity`
    computes the real ones, in minutes; the shipped study is docs/study/sensitivity.json):

    >>> from vsps_toolbox.studies.sensitivity import Sensitivity
    >>> sens = Sensitivity([
    ...     {"group": "made-up", "variation": "a made-up row", "fsps_hz": 1.0,
    ...      "vic_hz": 0.9, "ampc_hz": 0.8, "vic_vs_fsps_pct": 10.0,
    ...      "ampc_vs_fsps_pct": 20.0, "ampc_vs_vic_pct": 11.1},
    ...     {"group": "made-up", "variation": "a made-up failure", "fsps_hz": 1.0,
    ...      "vic_hz": 0.9, "vic_vs_fsps_pct": 10.0, "bound_hz": 0.75,
    ...      "error": "ampc: it failed"}])
    >>> print(sens.table())
    variation                         FSPS Hz   VIC %  AMPC % AMPC/VIC %  bound %
    paper                                       35.28   49.07      21.30
    a made-up row                       1.000   10.00   20.00      11.10        -
    a made-up failure                   1.000   10.00       -          -    25.00  failed: ampc: it failed
    >>> len(sens.plot().axes)
    1
    """

    rows: list[dict]
    controllers: list[str] = field(default_factory=list)

    def _names(self) -> list[str]:
        """The compared configurations, in the rows' order (the fixed-speed one first)."""
        if self.controllers:
            return list(self.controllers)
        for r in self.rows:
            names = [k[:-3] for k in r if k.endswith("_hz") and k != "bound_hz"]
            if "error" not in r:
                return names
        return [k[:-3] for k in self.rows[0] if k.endswith("_hz") and k != "bound_hz"] \
            if self.rows else []

    def _pairs(self) -> list[tuple[str, str]]:
        """The improvements shown: every configuration against the first, then every other
        pair, as (key, label)."""
        from .case_study import _title

        names = self._names()
        ref = names[0] if names else ""
        out = [(f"{x}_vs_{ref}_pct", f"{_title(x)} %") for x in names[1:]]
        out += [(f"{x}_vs_{o}_pct", f"{_title(x)}/{_title(o)} %")
                for j, x in enumerate(names) for o in names[1:j]]
        return out

    def table(self) -> str:
        """The rows as a plain-text table, below the paper's improvements.

        Returns
        -------
        str
            One line per variation: the FSPS maximum deviation (Hz) and the improvements
            of every configuration over FSPS, of every other pair (AMPC over VIC) and, when
            solved, the bound's over FSPS (%); where a configuration failed, its columns
            show "-", the others and the bound stay, and the line ends with the ``error``.
        """
        from .case_study import paper_pct

        names = self._names()
        ref = names[0] if names else ""
        pairs = self._pairs()
        widths = [max(7, len(lab)) for _, lab in pairs]
        head = f"{'variation':32s} {'FSPS Hz':>8s} " + " ".join(
            f"{lab:>{w}s}" for (_, lab), w in zip(pairs, widths, strict=True)) + f" {'bound %':>8s}"
        paper = paper_pct(names)
        lines = [head, f"{'paper':32s} {'':8s} " + " ".join(
            (f"{paper[k[:-4]]:{w}.2f}" if k[:-4] in paper else " " * w)
            for (k, _), w in zip(pairs, widths, strict=True)).rstrip()]
        for r in self.rows:
            if f"{ref}_hz" not in r:
                lines.append(f"{r['variation']:32s} failed: {r.get('error', '')}")
                continue
            bound = r.get(f"bound_vs_{ref}_pct")
            if bound is None and r.get("bound_hz") is not None:  # kept where a run failed
                bound = 100.0 * (1.0 - r["bound_hz"] / r[f"{ref}_hz"])
            line = f"{r['variation']:32s} {r[f'{ref}_hz']:8.3f} " + " ".join(
                (f"{r[k]:{w}.2f}" if k in r else f"{'-':>{w}s}")
                for (k, _), w in zip(pairs, widths, strict=True))
            line += f" {bound:8.2f}" if bound is not None else f" {'-':>8s}"
            lines.append(line + (f"  failed: {r['error']}" if r.get("error") else ""))
        return "\n".join(lines)

    #: The file names :meth:`write` writes.
    FILES = ("sensitivity.json", "sensitivity.png")

    def write(self, out: str | os.PathLike[str], *, overwrite: bool = False,
              outputs=None) -> list:
        """Write the rows (JSON) and the figure into ``out``, all or nothing.

        Parameters
        ----------
        out : str or os.PathLike
            The folder.
        overwrite : bool, optional
            Replace existing files (default False).
        outputs : OutputSet, optional
            Add the files to this set instead of committing them here.

        Returns
        -------
        list of pathlib.Path
            The destinations (:attr:`FILES` in ``out``).
        """
        import json
        from pathlib import Path

        from ..params import OutputSet
        from ..plotting import save_figure

        own = outputs is None
        outputs = outputs or OutputSet(overwrite)
        dests = [Path(out) / n for n in self.FILES]
        js, png = (outputs.add(d) for d in dests)

        def _write():
            js.write_text(json.dumps(self.rows, indent=2, default=float), encoding="utf-8")
            save_figure(self.plot(), png, overwrite=True)

        if own:
            with outputs:
                _write()
        else:
            _write()
        return dests

    def plot(self):
        """The improvements per variation, with the paper's as lines.

        Returns
        -------
        matplotlib.figure.Figure
            One axes of horizontal bars (%), one group per variation that ran (failed ones
            are left out); the paper's improvements dashed.
        """
        import numpy as np
        from matplotlib.figure import Figure

        from .case_study import _title, paper_pct

        names = self._names()
        ref = names[0] if names else ""
        pairs = self._pairs()
        ok = [r for r in self.rows if pairs and pairs[0][0] in r]
        fig = Figure(figsize=(10, 0.45 * len(ok) + 2), layout="constrained")
        ax = fig.subplots()
        y = np.arange(len(ok))
        colors = _pair_colors(names)
        keys = [(k, lab.replace(" %", "").replace("/", " vs ")
                 + ("" if "/" in lab else f" vs {_title(ref)}"), colors[k]) for k, lab in pairs]
        keys.append((f"bound_vs_{ref}_pct", f"bound vs {_title(ref)}", "k"))
        h = 0.8 / len(keys)
        for j, (k, lab, c) in enumerate(keys):
            vals = [r.get(k, np.nan) for r in ok]
            ax.barh(y + (j - (len(keys) - 1) / 2) * h, vals, height=h, color=c, label=lab)
        for k, val in paper_pct(names).items():
            ax.axvline(val, color=colors[f"{k}_pct"], ls="--", lw=1)
        ax.set_yticks(y, [r["variation"] for r in ok])
        ax.invert_yaxis()
        ax.set_xlabel("reduction of the maximum frequency deviation (%); dashed: the paper's")
        ax.grid(axis="x", alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
        fig.suptitle("Sensitivity of the case study (one assumption changed at a time)",
                     fontsize=10)
        return fig


def _pair_colors(names: list[str]) -> dict[str, str]:
    """A colour per improvement: each configuration's own against the reference, then
    the colour cycle past the registered ones for the other pairs."""
    from ..controllers import registry

    ref = names[0] if names else ""
    out, spare = {}, 4
    for j, x in enumerate(names):
        try:
            out[f"{x}_vs_{ref}_pct"] = registry.get(x).color
        except Exception:  # noqa: BLE001 - a row of a controller no longer registered
            out[f"{x}_vs_{ref}_pct"] = f"C{spare}"
            spare += 1
        for o in names[1:j]:
            out[f"{x}_vs_{o}_pct"] = f"C{spare}"
            spare += 1
    return out


def sensitivity(variations: Sequence[Variation] = VARIATIONS, *, system: str = "rts",
                unit: UnitParameters | None = None, duration: float = 30.0,
                bound: bool = True, bound_horizon: float = 10.0,
                executor: Executor | None = None, progress: bool | None = None,
                controllers: Sequence[str] | None = None,
                store: str | os.PathLike[str] | None = None) -> Sensitivity:
    """Run the case study once per variation (FSPS, VIC, AMPC and the bound).

    Each variation runs the three configurations of
    :func:`~vsps_toolbox.studies.case_study.case_study` on the reduced plant with the settings
    shipped for ``system`` (:func:`~vsps_toolbox.studies.tuning.tuned_settings`), and, with
    ``bound``, the performance bound. A configuration that fails (an infeasible dispatch, a
    stalled rotor) is reported in the row's ``error``; the others still run.

    Parameters
    ----------
    variations : sequence of Variation, optional
        The variations, one row each (default :data:`VARIATIONS`).
    system : {"rts", "calibrated"}, optional
        The test system's variant (default ``"rts"``).
    unit : UnitParameters, optional
        The unit the variations change (default the stock ``paper-250MW``).
    duration : float, optional
        Simulated time of each run, s (default 30.0).
    bound : bool, optional
        Also solve the performance bound per variation (default True; the slowest part).
    bound_horizon : float, optional
        The bound's horizon, s (default 10.0).
    executor : Executor, optional
        Runs the variations in parallel (anything with ``submit``: a
        :mod:`concurrent.futures` executor, a Dask client); default None: one after another.
    progress : bool, optional
        A progress bar on stderr unless False (default None: shown).
    controllers : sequence of str, optional
        The compared configurations (registered names; default None: the paper's three, as
        :func:`~vsps_toolbox.studies.case_study.study_controllers` gives them).
    store : str or os.PathLike, optional
        A folder that keeps each variation's row as it comes
        (:class:`~vsps_toolbox.studies.StudyStore`): run again with the same folder, a killed
        study computes only the rows it lacks. Default None: nothing written.

    Returns
    -------
    Sensitivity
        Rows: ``group``, ``variation``, ``NAME_hz`` per configuration (``fsps_hz``,
        ``vic_hz``, ``ampc_hz``) and ``bound_hz`` (maximum deviations, Hz), the improvements
        of every pair ``vic_vs_fsps_pct``, ``ampc_vs_fsps_pct``, ``ampc_vs_vic_pct``,
        ``bound_vs_fsps_pct`` (%, only when every configuration ran), the shares of the
        bound ``share_NAME`` (``share_vic``, ``share_ampc``: fractions, with the
        bound); ``error`` when a configuration of the variation has no feasible run.

    Raises
    ------
    ParameterError
        If a variation's ``unit`` changes are invalid
        (:meth:`~vsps_toolbox.params.UnitParameters.replace`); errors of the runs themselves
        go into the rows.

    Examples
    --------
    A study takes minutes (four configurations per variation, 30 s each), so it is not run
    here; it returns a :class:`Sensitivity` whose ``table()`` prints the rows:

    >>> from vsps_toolbox.studies.sensitivity import Variation, sensitivity
    >>> mine = [Variation("stock", "the stock case"),
    ...         Variation("dispatch", "150 MW per unit", dispatch_mw=150.0)]
    >>> [v.label for v in mine]
    ['the stock case', '150 MW per unit']
    >>> result = sensitivity(mine, bound=False, progress=False)  # doctest: +SKIP
    >>> print(result.table())  # doctest: +SKIP
    """
    import dataclasses

    from ..params import load_unit
    from .case_study import study_controllers
    from .runner import StudyStore, Task, run

    names = tuple(study_controllers(controllers))
    tasks = [Task(f"{i:03d} {v.label}", _one, (v, system, unit, duration, bound_horizon, bound,
                                                names)) for i, v in enumerate(variations)]
    if store is not None:
        store = StudyStore(store, {
            "study": "sensitivity", "system": system,
            "unit": (unit or load_unit("paper-250MW")).to_dict(), "duration_s": duration,
            "bound": bound, "bound_horizon_s": bound_horizon, "controllers": list(names),
            "variations": [dataclasses.asdict(v) for v in variations]})
    results = run(tasks, executor=executor, progress=progress, desc="sensitivity", store=store)
    return Sensitivity(list(results.values()), list(names))
