"""Frequency and limit metrics of a simulation result.

Definitions (stated once, used by the CLI and the reports):

* maximum frequency deviation: the largest ``|omega_pcc - 1|`` over the run, in pu and in Hz
  (times the rated frequency), with its time;
* RoCoF: the largest ``|d f/dt|`` of the frequency averaged over a sliding window of
  ``rocof_window_s`` (default 0.5 s, a common grid-code window), Hz/s;
* quasi-steady deviation: the mean of ``omega_pcc - 1`` over the last ``tail_s`` seconds
  (default 2 s), Hz;
* settling time: the last time ``|omega_pcc - 1 - quasi-steady|`` exceeds ``band`` (default
  5 %) of the maximum deviation;
* per unit: peak utilization of each limit, as a fraction of it: ``I_r/i_r_max``,
  ``I_s/i_s_max``, ``U_r/u_r_max`` (exact steady expressions of the derivation, evaluated on
  the trajectory; ``None`` for FSPS units, where they do not apply), rotor-speed extremes (pu),
  the guide-vane position (``G_position``: the peak opening as a fraction of the travel from
  ``g_min`` to ``g_max``) and rate (``G_rate``: peak speed over the rate limit).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..models.signals import signal
from .results import SimulationResult

__all__ = ["frequency_metrics", "limit_utilization", "controller_summary"]


def frequency_metrics(res: SimulationResult, *, rocof_window_s: float = 0.5,
                      tail_s: float = 2.0, band: float = 0.05) -> dict[str, float]:
    """Frequency metrics of a run (see the module docstring for the definitions)."""
    t = res.t
    dw = res["omega_pcc"] - 1.0
    f0 = float(res.meta.get("frequency_hz", 60.0))
    if t[-1] - t[0] < rocof_window_s:
        raise ParameterError(f"rocof_window_s = {rocof_window_s:g} s is longer than the run")
    k = int(np.argmax(np.abs(dw)))
    f = dw * f0
    tw = t + rocof_window_s
    fw = np.interp(tw, t, f)
    valid = tw <= t[-1]
    rocof = float(np.max(np.abs((fw[valid] - f[valid]) / rocof_window_s)))
    tail = t >= t[-1] - tail_s
    qs = float(np.mean(dw[tail]))
    out_of_band = np.abs(dw - qs) > band * abs(dw[k])
    settle = float(t[np.nonzero(out_of_band)[0][-1]]) if out_of_band.any() else float(t[0])
    return {"max_deviation_hz": float(abs(dw[k]) * f0), "max_deviation_pu": float(abs(dw[k])),
            "time_s": float(t[k]), "rocof_hz_s": rocof, "rocof_window_s": rocof_window_s,
            "quasi_steady_deviation_hz": qs * f0, "settling_time_s": settle,
            "settling_band": band}


def limit_utilization(res: SimulationResult, units, kind: str) -> dict[str, dict[str, float]]:
    """Peak utilization of every limit of every unit (fractions of the limit; speeds in pu).

    ``I_r[i]``, ``I_s[i]``, ``U_r[i]`` are the plant's outputs, generated from the derivation's
    exact expressions (:func:`vsps_toolbox.symbolic.numeric.casadi_limits`).
    """
    out: dict[str, dict[str, float]] = {}
    for i, u in enumerate(units):
        w = res[signal("omega_r", i + 1)]
        g = res[signal("G", i + 1)]
        sv = u.servo
        d = {"omega_r_min": float(w.min()), "omega_r_max": float(w.max()),
             "G_min": float(g.min()), "G_max": float(g.max()),
             "G_position": float((g.max() - sv.g_min) / (sv.g_max - sv.g_min)),
             "G_rate": float(np.max(np.abs(res[signal("G_rate", i + 1)]))) / sv.rate_max,
             # the DFIM limits do not apply to a synchronous machine: null for FSPS units
             "i_r": None, "i_s": None, "u_r": None}
        if kind == "vsps":
            dm = u.dfim
            d.update({"i_r": float(np.max(res[signal("I_r", i + 1)])) / dm.i_r_max,
                      "i_s": float(np.max(res[signal("I_s", i + 1)])) / dm.i_s_max,
                      "u_r": float(np.max(res[signal("U_r", i + 1)])) / dm.u_r_max,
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
