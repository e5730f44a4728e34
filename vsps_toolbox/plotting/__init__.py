"""Figure functions; each returns a :class:`matplotlib.figure.Figure` and never shows it."""

from .analysis import plot_bode_family, plot_margin_map, plot_pole_migration
from .constraints import plot_correction_factor, plot_feasible_region, save_figure

__all__ = ["plot_bode_family", "plot_margin_map", "plot_pole_migration",
           "plot_correction_factor", "plot_feasible_region", "save_figure"]
