"""Figures of the linear analysis: pole migration, Bode families, margin maps."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from ..errors import ParameterError
from ..linear.sweep import BODE_OMEGA, SweepResult

__all__ = ["plot_pole_migration", "plot_bode_family", "plot_margin_map"]


def plot_pole_migration(res: SweepResult, color_by: str = "power", *,
                        xlim: tuple[float, float] | None = (-2.0, 0.2)) -> Figure:
    """Closed-loop poles of every point, colored by a coordinate; returns the figure."""
    fig = Figure(figsize=(7, 5), layout="constrained")
    ax = fig.subplots()
    ok = [r for r in res.results if r["ok"]]
    if not ok:
        raise ParameterError("no point of the sweep has a steady state: nothing to plot")
    vals = np.array([np.nan if r["point"][color_by] is None else r["point"][color_by]
                     for r in ok], float)
    lo, hi = np.nanmin(vals), np.nanmax(vals)
    cmap = colormaps["viridis"]
    for r, v in zip(ok, vals, strict=True):
        c = cmap(0.5 if hi == lo else (v - lo) / (hi - lo))
        re = [m["real"] for m in r["modes"]]
        im = [m["imag"] for m in r["modes"]]
        ax.plot(re, im, "o", ms=3, color=c)
    ax.axvline(0.0, color="k", lw=0.8)
    if xlim:
        ax.set_xlim(*xlim)
    ax.set_ylim(bottom=-0.05)
    ax.set_xlabel("real (1/s)")
    ax.set_ylabel("imag (rad/s)")
    ax.set_title(f"closed-loop poles (upper half plane), color: {color_by} {lo:g} to {hi:g}")
    ax.grid(alpha=0.3)
    return fig


def plot_bode_family(res: SweepResult, label_by: tuple[str, ...] = ("power", "omega_r")
                     ) -> Figure:
    """Bode plots of ``P_load -> omega_pcc`` at every point; returns the figure."""
    fig = Figure(figsize=(7, 6), layout="constrained")
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    for r in res.results:
        if not r["ok"]:
            continue
        lab = ", ".join(f"{k}={r['point'][k]}" for k in label_by if r["point"].get(k) is not None)
        ax_m.loglog(BODE_OMEGA, r["bode"]["mag"], lw=1, label=lab)
        ax_p.semilogx(BODE_OMEGA, r["bode"]["phase_deg"], lw=1)
    ax_m.set_ylabel("|omega_pcc / P_load| (pu/pu)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("omega (rad/s)")
    for a in (ax_m, ax_p):
        a.grid(alpha=0.3, which="both")
    if len(res.results) <= 12:
        ax_m.legend(fontsize=7)
    ax_m.set_title("load to grid frequency, closed loop")
    return fig


def plot_margin_map(res: SweepResult, loop: str, metric: str = "pm_deg") -> Figure:
    """A margin over the ``(power, omega_r)`` grid of a sweep; returns the figure."""
    t = res.table
    col = f"{loop}.{metric}"
    if col not in t:
        raise KeyError(f"no {col!r} in the sweep; columns: {', '.join(t.columns)}")
    t = t.copy()
    t["omega_r"] = t["omega_r"].astype(float)
    piv = t.pivot_table(index="omega_r", columns="power", values=col, aggfunc="first",
                        dropna=False)
    fig = Figure(figsize=(6.5, 5), layout="constrained")
    ax = fig.subplots()
    data = np.ma.masked_invalid(piv.values.astype(float))
    im = ax.pcolormesh(piv.columns.values, piv.index.values, data, shading="nearest",
                       cmap="RdYlGn")
    for (i, w), (j, p) in ((a, b) for a in enumerate(piv.index) for b in enumerate(piv.columns)):
        v = piv.values[i, j]
        ax.text(p, w, "n/a" if not np.isfinite(v) else f"{v:.3g}", ha="center", va="center",
                fontsize=7)
    fig.colorbar(im, ax=ax, label=f"{loop} {metric}")
    ax.set_xlabel("power (pu of rated)")
    ax.set_ylabel("omega_r (pu)")
    ax.set_title(f"{loop}: {metric} over the operating range (n/a: no steady state)")
    return fig
