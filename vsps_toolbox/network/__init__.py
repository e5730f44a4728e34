"""A user's own grid: its import from a network case (:mod:`.importer`, ANDES) and the
network reference its equivalent is checked against (:mod:`.reference`)."""

from .importer import GridImport, import_grid, load_case
from .reference import Comparison, NetworkResponse, andes_load_step, compare, single_bus_load_step

__all__ = ["GridImport", "import_grid", "load_case", "NetworkResponse", "Comparison",
           "andes_load_step", "single_bus_load_step", "compare"]
