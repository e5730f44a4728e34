"""Figure functions; each returns a :class:`matplotlib.figure.Figure` and never shows it."""

from .constraints import plot_correction_factor, plot_feasible_region, save_figure

__all__ = ["plot_correction_factor", "plot_feasible_region", "save_figure"]
