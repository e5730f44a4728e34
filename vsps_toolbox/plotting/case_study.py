"""The case study's figures: the paper's Fig. 8 (response) and Fig. 9 (limits) analogues."""

from __future__ import annotations

import textwrap

import numpy as np
from matplotlib.figure import Figure

from ..controllers import registry
from ..errors import ParameterError
from ..models.signals import signal

__all__ = ["plot_response", "plot_limits"]



def _label(key: str) -> str:
    """A configuration's label on the figures: its registry entry's."""
    return "bound" if key == "bound" else registry.get(key).label


def _color(key: str) -> str:
    """A configuration's colour on the figures: its registry entry's (the bound black)."""
    return "k" if key == "bound" else registry.get(key).color


def _title(study, what: str) -> str:
    r = study.report
    sys_name = "calibrated" if r["system"] == "calibrated" else "RTS data"
    return textwrap.fill(f"{what}: modified IEEE 24-bus system ({sys_name}), "
                         f"{r['units_online']} × {r['unit']} at {r['dispatch_mw']:g} MW, "
                         f"+{3 * r['step_mw']:g} MW ({r['step_mw']:g} MW at each of buses 5, 8, "
                         f"14) at t = 0; {r['plant']} plant", 100)


def plot_response(study) -> Figure:
    """Fig. 8 analogue: the frequency and unit 1's response under each controller.

    Parameters
    ----------
    study : CaseStudy
        A run of :func:`vsps_toolbox.studies.case_study.case_study` (its ``results``, ``bound`` and
        ``report``).

    Returns
    -------
    matplotlib.figure.Figure
        Four panels: the grid frequency in Hz with each run's nadir marked and labelled (value
        and time), unit 1's rotor speed (pu of synchronous speed), its electrical and its
        mechanical power (MW, from pu of the machine base), for FSPS, VIC and the AMPC, and the
        bound dashed (its frequency, speed and power over its horizon). Not shown.

    Examples
    --------
    >>> from vsps_toolbox.studies.case_study import case_study
    >>> from vsps_toolbox.plotting.case_study import plot_response
    >>> study = case_study(bound=False, duration=3.0, bound_horizon=1.0, progress=False)
    >>> fig = plot_response(study)
    >>> [a.get_ylabel() for a in fig.axes]  # doctest: +NORMALIZE_WHITESPACE
    ['grid frequency (Hz)', 'unit 1 rotor speed (pu)', 'unit 1 electrical power P_e (MW)',
     'unit 1 mechanical power P_m (MW)']
    """
    fig = Figure(figsize=(11, 8), layout="constrained")
    ax = fig.subplots(2, 2)
    f0 = 60.0
    for key, res in study.results.items():
        f0 = float(res.meta.get("frequency_hz", 60.0))
        base = res.meta.get("unit_bases_mva", [1.0])[0]
        dw = res["omega_pcc"] - 1.0
        k = int(np.argmax(np.abs(dw)))
        ax[0, 0].plot(res.t, f0 * (1 + dw), color=_color(key),
                      label=f"{_label(key)}: {f0 * dw[k]:+.3f} Hz at {res.t[k]:.2f} s")
        ax[0, 0].plot(res.t[k], f0 * (1 + dw[k]), "v", color=_color(key), ms=7)
        ax[0, 1].plot(res.t, res[signal("omega_r", 1)], color=_color(key), label=_label(key))
        ax[1, 0].plot(res.t, base * res[signal("P_e", 1)], color=_color(key), label=_label(key))
        ax[1, 1].plot(res.t, base * res[signal("P_m", 1)], color=_color(key), label=_label(key))
    b = study.bound
    if b is not None:
        dw = b["omega_pcc"] - 1.0
        ax[0, 0].plot(b.t, f0 * (1 + dw), "--", color=_color("bound"),
                      label=f"bound: {-b.max_deviation_hz:+.3f} Hz "
                            f"(over {b.t[-1]:g} s)")
        ax[0, 1].plot(b.t, b[signal("omega_r", 1)], "--", color="k", label="bound")
        ax[1, 0].plot(b.t, res.meta.get("unit_bases_mva", [1.0])[0] * b[signal("P_e", 1)],
                      "--", color="k", label="bound")
    ax[0, 0].axhline(f0, color="k", lw=0.6)
    for a, lab in zip(ax.ravel(), ("grid frequency (Hz)", "unit 1 rotor speed (pu)",
                                   "unit 1 electrical power P_e (MW)",
                                   "unit 1 mechanical power P_m (MW)"), strict=True):
        a.set_ylabel(lab)
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
        a.ticklabel_format(axis="y", useOffset=False, style="plain")
        a.legend(fontsize=8, loc="best")
    fig.suptitle(_title(study, "Fig. 8 analogue"), fontsize=10)
    return fig


def plot_limits(study) -> Figure:
    """Fig. 9 analogue: each unit's DFIM limits and gate under each variable-speed
    configuration (VIC and the AMPC in the paper's comparison).

    Parameters
    ----------
    study : CaseStudy
        A run of :func:`vsps_toolbox.studies.case_study.case_study` with at least one variable-speed
        configuration (the fixed-speed units have no DFIM limits).

    Returns
    -------
    matplotlib.figure.Figure
        One column per unit, rows ``I_r``, ``I_s``, ``U_r`` (pu of the machine base, each with
        its limit dashed in red) and the gate ``G`` (pu of full opening). Not shown.

    Raises
    ------
    ParameterError
        If the study has no variable-speed configuration.

    Examples
    --------
    >>> from vsps_toolbox.studies.case_study import case_study
    >>> from vsps_toolbox.plotting.case_study import plot_limits
    >>> study = case_study(bound=False, duration=3.0, bound_horizon=1.0, progress=False)
    >>> fig = plot_limits(study)
    >>> len(fig.axes), fig.axes[0].get_ylabel()  # 4 rows x 2 units
    (8, 'unit 1 I_r (pu)')
    """
    keys = [k for k in study.report.get("limits", {}) if k in study.results]
    if not keys:
        raise ParameterError("plot_limits: the study has no variable-speed configuration (the "
                             "fixed-speed units have no DFIM limits)", parameter="study")
    res0 = study.results[keys[0]]
    n = len(res0.meta.get("units", [1]))
    fig = Figure(figsize=(11, 2.2 * 4), layout="constrained")
    ax = fig.subplots(4, n, squeeze=False, sharex=True)
    for j in range(n):
        for key in keys:
            res = study.results[key]
            for i, name in enumerate(("I_r", "I_s", "U_r", "G")):
                ax[i, j].plot(res.t, res[signal(name, j + 1)], color=_color(key),
                              label=_label(key))
        lim = study.report.get("limit_values", {})
        for i, name in enumerate(("I_r", "I_s", "U_r", "G")):
            v = lim.get(name)
            if v is not None:
                ax[i, j].axhline(v, color="r", ls="--", lw=1, label=f"limit {v:g} pu")
            ax[i, j].set_ylabel(f"unit {j + 1} {name} (pu)")
            ax[i, j].grid(alpha=0.3)
            ax[i, j].ticklabel_format(axis="y", useOffset=False, style="plain")
            ax[i, j].legend(fontsize=7, loc="best")
        ax[-1, j].set_xlabel("t (s)")
    fig.suptitle(_title(study, "Fig. 9 analogue"), fontsize=10)
    return fig
