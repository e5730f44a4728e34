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
  ``i_s``, ``u_r`` (the derivation's exact expressions on the trajectory; null for a fixed-speed
  unit, whose synchronous machine has no such converter limits: ``dfim_limits`` says so),
  ``speed_range`` (the farthest excursion from synchronous speed as a fraction of the way to
  the range's end), ``G_position`` (the peak opening as a fraction of the travel from ``g_min``
  to ``g_max``) and ``G_rate`` (the peak gate speed over the rate limit); and the extremes in pu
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

__all__ = ["frequency_metrics", "limit_utilization", "controller_summary", "report_schema"]


def report_schema() -> dict:
    """The JSON Schema of the report ``vsps simulate --json`` writes (units and sign
    conventions in its descriptions); the file ships with the package."""
    text = (resources.files("vsps_toolbox.simulation") / "report.schema.json").read_text(
        encoding="utf-8")
    return json.loads(text)


def frequency_metrics(res: SimulationResult, *, rocof_window_s: float = 0.5,
                      end_window_s: float = 2.0, band: float = 0.05,
                      settle_drift_hz_s: float = 1e-3) -> dict:
    """Frequency metrics of a run (see the module docstring for the definitions)."""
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


def limit_utilization(res: SimulationResult, units, kind: str) -> dict[str, dict]:
    """Peak use of every limit of every unit (fractions of the limit) and the extremes of
    speed and gate (pu); see the module docstring.

    ``I_r[i]``, ``I_s[i]``, ``U_r[i]`` are the plant's outputs, generated from the derivation's
    exact expressions (:func:`vsps_toolbox.symbolic.numeric.casadi_limits`).
    """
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
    ``{"constraint": "gate_rate unit 1", "steps": n, "share": n / steps}``, most frequent first.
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
