"""Optimal control: the performance bound, the best frequency nadir any controller of the
units could reach under the same exact limits (:mod:`.bound`)."""

from .bound import BoundError, BoundResult, BoundSettings, performance_bound

__all__ = ["BoundSettings", "BoundResult", "BoundError", "performance_bound"]
