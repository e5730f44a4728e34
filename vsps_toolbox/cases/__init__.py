"""Test systems and the paper's case study."""

from .ieee24 import Case, ieee24, ieee24_grid, mix_table

__all__ = ["Case", "ieee24", "ieee24_grid", "mix_table"]
