"""Frequency and limit metrics of a simulation result.

Conventions (stated once, used by the CLI, the reports and :func:`report_schema`):

* a *deviation* is signed, ``f - f_rated`` in Hz (or ``omega_pcc - 1`` in pu): negative below
  the rated frequency; a *maximum deviation* and the RoCoF are magnitudes (>= 0);
* maximum frequency deviation: the largest ``|omega_pcc - 1|`` over the run, in pu and in Hz,
  with its time ``max_deviation_time_s``; ``nadir_hz`` is the signed deviation there;
* RoCoF: the largest ``|d f/dt|`` of the frequency averaged over a sliding window of
  ``rocof_window_s`` (default 0.5 s, a common grid-code window), Hz/s;
* the end of the run: ``end_deviation_hz``, the mean deviation over its last ``end_window_s``
  (default 2 s), and ``drift_hz_s``, the slope of a straight line fitted over that window;
  the frequency counts as ``settled`` when ``|drift_hz_s| <= settle_drift_hz_s`` (default
  0.001 Hz/s), and only then is ``settled_deviation_hz`` (the end value) given and a
  ``settling_time_s`` (the last time the deviation is farther than ``settling_band_fraction``
  of the maximum deviation, ``settling_band_hz``, from the settled value); otherwise both are
  null: the run ended before the frequency settled (lengthen it);
* per unit, the peak *use* of each limit as a fraction of it: ``i_r`` = max ``I_r/i_r_max``,
  ``i_s``, ``u_r`` (the derivation's exact expressions on the trajectory; null (None) for a
  fixed-speed unit, whose synchronous machine has no such converter limits: ``dfim_limits``
  says so), ``speed_range`` (variable-speed units only, absent for a fixed-speed unit: the
  farthest excursion from synchronous speed as a fraction of the way to the range's end),
  ``G_position`` (the peak opening as a fraction of the travel from ``g_min`` to ``g_max``) and
  ``G_rate`` (the peak gate speed over the rate limit); and the extremes in pu
  (``omega_r_min_pu``, ``omega_r_max_pu``, ``G_min_pu``, ``G_max_pu``; the keys without the
  ``_pu`` suffix are the same numbers, kept for scripts).
"""

from __future__ import annotations

import json
from importlib import resources

import numpy as np

from ..errors import ParameterError
from ..models.signals import signal
from .results import SimulationResult

__all__ = ["frequency_metrics", "limit_utilization", "controller_summary", "report_schema",
           "speed_reserve", "limit_overrun", "RESERVE_AFTER_S", "RESERVE_FRACTION"]

#: When a rotor's reserve is read: this long after the disturbance, s.
RESERVE_AFTER_S = 30.0
#: The share of its pre-disturbance speed margin a rotor must have back then (the validation
#: set's bar, :data:`vsps_toolbox.studies.validation.BAR`; the tuner's reserve term).
RESERVE_FRACTION = 0.5


def report_schema() -> dict:
    """The JSON Schema of the report ``vsps simulate --json`` writes (units and sign
    conventions in its descriptions); the file ships with the package.

    Returns
    -------
    dict
        The schema (JSON Schema draft 2020-12): the report's ``metrics`` are the keys of
        :func:`frequency_metrics`, its ``limits`` those of :func:`limit_utilization`, its
        ``diagnostics`` those of :func:`controller_summary`.

    Examples
    --------
    >>> from vsps_toolbox.simulation.metrics import report_schema
    >>> schema = report_schema()
    >>> schema["title"]
    'vsps simulate --json report'
    >>> schema["properties"]["metrics"]["required"][:4]
    ['frequency_hz', 'max_deviation_hz', 'max_deviation_pu', 'max_deviation_time_s']
    """
    text = (resources.files("vsps_toolbox.simulation") / "report.schema.json").read_text(
        encoding="utf-8")
    return json.loads(text)


def frequency_metrics(res: SimulationResult, *, rocof_window_s: float = 0.5,
                      end_window_s: float = 2.0, band: float = 0.05,
                      settle_drift_hz_s: float = 1e-3) -> dict:
    """Frequency metrics of a run (see the module docstring for the definitions).

    The frequency is the grid's at the point of common coupling, ``omega_pcc`` (pu of the
    rated frequency ``res.meta["frequency_hz"]``, 60 Hz if absent). The keys are the same for
    fixed- and variable-speed results.

    Parameters
    ----------
    res : SimulationResult
        A run with the signal ``omega_pcc``, at least ``max(rocof_window_s, end_window_s)``
        long.
    rocof_window_s : float, optional
        Window of the RoCoF's sliding average, s (default 0.5).
    end_window_s : float, optional
        Window at the end of the run for ``end_deviation_hz`` and ``drift_hz_s``, s
        (default 2.0).
    band : float, optional
        Settling band as a fraction of the maximum deviation (default 0.05), dimensionless.
    settle_drift_hz_s : float, optional
        The largest ``|drift_hz_s|`` at which the frequency counts as settled, Hz/s (default
        0.001).

    Returns
    -------
    dict
        ``frequency_hz`` (rated, Hz); ``max_deviation_hz``, ``max_deviation_pu`` (magnitudes,
        Hz and pu of the rated frequency), ``max_deviation_time_s`` and its copy ``time_s``
        (s), ``nadir_hz`` (the signed deviation there, Hz); ``rocof_hz_s`` (Hz/s) and
        ``rocof_window_s``; ``end_deviation_hz`` (Hz), ``end_window_s``, ``drift_hz_s``
        (Hz/s); ``settled`` (bool), ``settle_drift_hz_s``, ``settled_deviation_hz`` (Hz) and
        ``settling_time_s`` (s), both None unless settled; ``settling_band_fraction`` (the
        ``band``) and ``settling_band_hz`` (Hz).

    Raises
    ------
    ParameterError
        If the run is shorter than the RoCoF window or the end window, or has no
        ``omega_pcc``.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.simulation import simulate
    >>> from vsps_toolbox.simulation.metrics import frequency_metrics
    >>> case = ieee24("vsps", "vic")
    >>> res = simulate(case.plant, case.controllers, case.scenario, 3.0, progress=False)
    >>> m = frequency_metrics(res)
    >>> round(m["max_deviation_hz"], 3), round(m["nadir_hz"], 3), m["max_deviation_time_s"]
    (0.84, -0.84, 2.64)
    >>> round(m["rocof_hz_s"], 2), m["settled"], m["settling_time_s"]  # 3 s: not settled yet
    (0.96, False, None)
    """
    t = res.t
    dw = res["omega_pcc"] - 1.0
    f0 = float(res.meta.get("frequency_hz", 60.0))
    if t[-1] - t[0] < max(rocof_window_s, end_window_s):
        raise ParameterError(f"the run ({t[-1] - t[0]:g} s) is shorter than the RoCoF window "
                             f"({rocof_window_s:g} s) or the end window ({end_window_s:g} s)")
    k = int(np.argmax(np.abs(dw)))
    f = dw * f0
    tw = t + rocof_window_s
    fw = np.interp(tw, t, f)
    valid = tw <= t[-1]
    rocof = float(np.max(np.abs((fw[valid] - f[valid]) / rocof_window_s)))
    tail = t >= t[-1] - end_window_s
    end = float(np.mean(f[tail]))
    drift = float(np.polyfit(t[tail], f[tail], 1)[0]) if tail.sum() > 1 else 0.0
    settled = abs(drift) <= settle_drift_hz_s
    band_hz = band * abs(f[k])
    settle = None
    if settled:
        out_of_band = np.abs(f - end) > band_hz
        settle = float(t[np.nonzero(out_of_band)[0][-1]]) if out_of_band.any() else float(t[0])
    return {"frequency_hz": f0,
            "max_deviation_hz": float(abs(f[k])), "max_deviation_pu": float(abs(dw[k])),
            "max_deviation_time_s": float(t[k]), "time_s": float(t[k]),
            "nadir_hz": float(f[k]),
            "rocof_hz_s": rocof, "rocof_window_s": rocof_window_s,
            "end_deviation_hz": end, "end_window_s": end_window_s, "drift_hz_s": drift,
            "settled": bool(settled), "settle_drift_hz_s": settle_drift_hz_s,
            "settled_deviation_hz": end if settled else None,
            "settling_time_s": settle, "settling_band_fraction": band,
            "settling_band_hz": band_hz}


def speed_reserve(res: SimulationResult, units, event_t: float = 0.0,
                  after_s: float = RESERVE_AFTER_S) -> dict[str, float]:
    """Each rotor's kinetic reserve after a disturbance: its speed margin above its floor
    ``after_s`` after the disturbance as a fraction of its margin just before.

    Parameters
    ----------
    res : SimulationResult
        A run of a variable-speed plant with these units (signals ``omega_r[i]``); a run
        shorter than ``event_t + after_s`` is read at its end.
    units : sequence
        The plant's units (``dfim.speed_min`` is the floor).
    event_t : float, optional
        The disturbance's time, s (default 0).
    after_s : float, optional
        How long after it the reserve is read, s (default :data:`RESERVE_AFTER_S`).

    Returns
    -------
    dict of str to float
        Per unit, ``"unit1"``, ...: 1 where the margin is restored, 0 at the floor, negative
        below it; a rotor dispatched at its floor (no margin before) gives 1 if it is at or
        above the floor again, else 0.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.simulation import simulate
    >>> from vsps_toolbox.simulation.metrics import speed_reserve
    >>> case = ieee24("vsps", "vic")
    >>> res = simulate(case.plant, case.controllers, case.scenario, 3.0, progress=False)
    >>> r = speed_reserve(res, case.plant.units)
    >>> sorted(r), bool(r["unit1"] < 1.0)  # read at the end of this short run
    (['unit1', 'unit2'], True)
    """
    t = np.asarray(res.t)
    k_after = min(int(np.searchsorted(t, event_t + after_s)), len(t) - 1)
    k0 = max(int(np.searchsorted(t, event_t)) - 1, 0)
    reserve = {}
    for i, u in enumerate(units):
        w = res[signal("omega_r", i + 1)]
        margin0 = w[k0] - u.dfim.speed_min
        if margin0 > 1e-6:
            reserve[f"unit{i + 1}"] = float((w[k_after] - u.dfim.speed_min) / margin0)
        else:  # dispatched at its floor: no margin to restore, only the floor to keep
            reserve[f"unit{i + 1}"] = 1.0 if w[k_after] >= u.dfim.speed_min - 1e-6 else 0.0
    return reserve


def limit_overrun(units, lim: dict, kind: str = "vsps") -> float:
    """The largest limit overrun of a run, as a fraction of its limit (0 if none).

    Parameters
    ----------
    units : sequence
        The plant's units (their ``dfim`` and ``servo`` give the limits).
    lim : dict
        Per unit, :func:`~vsps_toolbox.simulation.metrics.limit_utilization`'s record (the
        peaks ``i_r``, ``i_s``, ``u_r``, ``G_rate`` as fractions of their limits, and
        ``omega_r_min``, ``omega_r_max``, ``G_min``, ``G_max`` in pu; the keys a fixed-speed
        plant lacks, or has as None, are skipped).
    kind : {"vsps", "fsps"}, optional
        The kind of unit (default ``"vsps"``): a fixed-speed unit's rotor runs at the grid's
        speed, so its speed range is not a limit of the run.

    Returns
    -------
    float
        The largest of ``I_r``, ``I_s``, ``U_r`` and the gate's rate beyond 1, the rotor speed
        below its floor or above its ceiling and the gate outside its travel (each relative to
        its limit), and 0.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> from vsps_toolbox.simulation.metrics import limit_overrun
    >>> u = NS(dfim=NS(speed_min=0.85, speed_max=1.1), servo=NS(g_min=0.0, g_max=1.0))
    >>> round(limit_overrun([u], {"unit1": {"i_r": 1.02, "omega_r_min": 0.9}}), 6)
    0.02
    >>> round(limit_overrun([u], {"unit1": {"i_r": 0.9, "omega_r_min": 0.8415}}), 6)
    0.01
    """
    over = 0.0
    for u, v in zip(units, lim.values(), strict=True):
        for k in ("i_r", "i_s", "u_r", "G_rate"):
            if v.get(k) is not None:
                over = max(over, v[k] - 1.0)
        dm, sv = getattr(u, "dfim", None), getattr(u, "servo", None)
        if dm is not None and kind == "vsps":
            if "omega_r_min" in v:
                over = max(over, (dm.speed_min - v["omega_r_min"]) / dm.speed_min)
            if "omega_r_max" in v:
                over = max(over, (v["omega_r_max"] - dm.speed_max) / dm.speed_max)
        if sv is not None:
            span = max(sv.g_max - sv.g_min, 1e-12)
            if "G_min" in v:
                over = max(over, (sv.g_min - v["G_min"]) / span)
            if "G_max" in v:
                over = max(over, (v["G_max"] - sv.g_max) / span)
    return float(max(over, 0.0))


def limit_utilization(res: SimulationResult, units, kind: str) -> dict[str, dict]:
    """Peak use of every limit of every unit (fractions of the limit) and the extremes of
    speed and gate (pu); see the module docstring.

    ``I_r[i]``, ``I_s[i]``, ``U_r[i]`` are the plant's outputs, generated from the derivation's
    exact expressions (:func:`vsps_toolbox.symbolic.numeric.casadi_limits`). Only a VSPS
    result has them: for ``kind="fsps"`` they are not read.

    Parameters
    ----------
    res : SimulationResult
        A run of a plant with these units (signals ``omega_r[i]``, ``G[i]``, ``G_rate[i]``,
        and for VSPS ``I_r[i]``, ``I_s[i]``, ``U_r[i]``).
    units : sequence of UnitParameters
        The plant's units, in order (``case.plant.units``): their limits (``dfim``, ``servo``).
    kind : {"vsps", "fsps"}
        The kind of unit (``case.plant.kind``).

    Returns
    -------
    dict of str to dict
        Per unit, ``"unit1"``, ``"unit2"``, ...:

        * for both kinds: ``omega_r_min``, ``omega_r_max`` (pu of synchronous speed),
          ``G_min``, ``G_max`` (pu of full opening), the same four with a ``_pu`` suffix,
          ``G_position`` and ``G_rate`` (fractions), ``i_r``, ``i_s``, ``u_r`` and
          ``dfim_limits``;
        * ``kind="vsps"``: ``i_r``, ``i_s``, ``u_r`` are the peaks of ``I_r/i_r_max``,
          ``I_s/i_s_max``, ``U_r/u_r_max`` (fractions, 1 = at the limit), ``dfim_limits`` is
          ``"applies"``, and ``speed_range`` (fraction) is added;
        * ``kind="fsps"``: ``i_r``, ``i_s``, ``u_r`` are None, ``dfim_limits`` is
          ``"not applicable: ..."`` (a synchronous machine has no rotor converter), and there
          is no ``speed_range`` key.

    Raises
    ------
    ParameterError
        If ``kind`` is neither ``"vsps"`` nor ``"fsps"``, or a signal it reads is not in
        ``res`` (more units than the run has, or ``kind="vsps"`` on a fixed-speed run).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.simulation import simulate
    >>> from vsps_toolbox.simulation.metrics import limit_utilization
    >>> case = ieee24("vsps", "vic")
    >>> res = simulate(case.plant, case.controllers, case.scenario, 3.0, progress=False)
    >>> u1 = limit_utilization(res, case.plant.units, "vsps")["unit1"]
    >>> u1["dfim_limits"], round(u1["i_r"], 3), round(u1["speed_range"], 3)
    ('applies', 0.841, 0.908)
    >>> fsps = ieee24("fsps")
    >>> res = simulate(fsps.plant, fsps.controllers, fsps.scenario, 2.0, progress=False)
    >>> u1 = limit_utilization(res, fsps.plant.units, "fsps")["unit1"]
    >>> u1["i_r"], "speed_range" in u1, u1["dfim_limits"]
    (None, False, "not applicable: a fixed-speed unit's synchronous machine has no rotor converter")
    """
    if kind not in ("vsps", "fsps"):
        raise ParameterError(f"kind = {kind!r}: expected 'vsps' or 'fsps'")
    out: dict[str, dict] = {}
    for i, u in enumerate(units):
        w = res[signal("omega_r", i + 1)]
        g = res[signal("G", i + 1)]
        sv = u.servo
        ext = {"omega_r_min": float(w.min()), "omega_r_max": float(w.max()),
               "G_min": float(g.min()), "G_max": float(g.max())}
        d = {**ext, **{f"{k}_pu": v for k, v in ext.items()},
             "G_position": float((g.max() - sv.g_min) / (sv.g_max - sv.g_min)),
             "G_rate": float(np.max(np.abs(res[signal("G_rate", i + 1)]))) / sv.rate_max,
             "i_r": None, "i_s": None, "u_r": None,
             "dfim_limits": "not applicable: a fixed-speed unit's synchronous machine has no "
                            "rotor converter"}
        if kind == "vsps":
            dm = u.dfim
            d.update({"i_r": float(np.max(res[signal("I_r", i + 1)])) / dm.i_r_max,
                      "i_s": float(np.max(res[signal("I_s", i + 1)])) / dm.i_s_max,
                      "u_r": float(np.max(res[signal("U_r", i + 1)])) / dm.u_r_max,
                      "dfim_limits": "applies",
                      "speed_range": float(max((w.max() - 1.0) / (dm.speed_max - 1.0),
                                               (1.0 - w.min()) / (1.0 - dm.speed_min)))})
        out[f"unit{i + 1}"] = d
    return out


def controller_summary(res: SimulationResult) -> dict[str, dict]:
    """What each controller's per-step diagnostics add up to, by controller name.

    For every controller with diagnostics: ``steps``; with solve times (the AMPC):
    ``solve_time_median_ms``, ``solve_time_p99_ms`` and the same of the whole step
    (``step_time_*``), ``fallbacks`` (steps that did not apply a fresh solution) and
    ``fallback_kinds``, ``iterations_median``, ``slack_max`` (the largest slack, pu) and
    ``most_active``: the constraints most often active in a step's plan, each
    ``{"constraint": "gate_rate unit 1", "steps": n, "share": n / steps}``, most frequent first
    (at most 10). Each key is there only when the records carry what it needs: a controller
    whose records have none of these (the VIC's) gets ``steps`` alone.

    Parameters
    ----------
    res : SimulationResult
        A run; its :attr:`~vsps_toolbox.simulation.SimulationResult.diagnostics` are summarized.

    Returns
    -------
    dict of str to dict
        Per controller with diagnostics (by name), the keys above; times in ms, ``share`` a
        fraction of the steps. Empty if no controller recorded any (the governors).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.simulation import simulate
    >>> from vsps_toolbox.simulation.metrics import controller_summary
    >>> case = ieee24("vsps", "ampc")
    >>> res = simulate(case.plant, case.controllers, case.scenario, 0.3, progress=False)
    >>> s = controller_summary(res)["ampc"]
    >>> s["steps"], s["fallbacks"], sorted(s)
    (4, 0, ['fallback_kinds', 'fallbacks', 'iterations_median', 'most_active', 'slack_max',
            'solve_time_median_ms', 'solve_time_p99_ms', 'step_time_median_ms',
            'step_time_p99_ms', 'steps'])
    """
    out: dict[str, dict] = {}
    for name, records in res.diagnostics.items():
        d: dict = {"steps": len(records)}
        solve = np.array([r.get("t_solve_s", np.nan) for r in records], float)
        if np.isfinite(solve).any():
            step = np.array([r.get("t_step_s", np.nan) for r in records], float)
            d.update({"solve_time_median_ms": float(np.nanmedian(solve) * 1e3),
                      "solve_time_p99_ms": float(np.nanpercentile(solve, 99) * 1e3),
                      "step_time_median_ms": float(np.nanmedian(step) * 1e3),
                      "step_time_p99_ms": float(np.nanpercentile(step, 99) * 1e3)})
            iters = [r["iterations"] for r in records if "iterations" in r]
            if iters:
                d["iterations_median"] = float(np.median(iters))
        if any("fallback" in r for r in records):
            kinds: dict[str, int] = {}
            for r in records:
                k = r.get("fallback", "none")
                if k != "none":
                    kinds[k] = kinds.get(k, 0) + 1
            d["fallbacks"] = int(sum(kinds.values()))
            d["fallback_kinds"] = kinds
        slacks = [r["slack_max"] for r in records if "slack_max" in r]
        if slacks:
            d["slack_max"] = float(max(slacks))
        counts: dict[str, int] = {}
        for r in records:
            for part in filter(None, str(r.get("active", "")).split("; ")):
                key = part.rsplit(" ", 1)[0]  # "gate_rate unit 1 k+0..9" -> "gate_rate unit 1"
                counts[key] = counts.get(key, 0) + 1
        if any("active" in r for r in records):
            d["most_active"] = [{"constraint": k, "steps": v, "share": v / len(records)}
                                for k, v in sorted(counts.items(), key=lambda kv: -kv[1])[:10]]
        out[name] = d
    return out
