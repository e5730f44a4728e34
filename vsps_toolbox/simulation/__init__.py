"""Sampled-data simulator, scenarios, results and metrics."""

from .engine import Noise, simulate
from .events import InputStep, LoadStep, Scenario
from .results import SimulationResult

__all__ = ["Noise", "simulate", "InputStep", "LoadStep", "Scenario", "SimulationResult"]
