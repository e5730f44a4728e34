"""Sampled-data simulator, scenarios, results and metrics."""

from .engine import Noise, SimulationError, simulate
from .events import InputStep, LoadStep, RenewableRamp, Scenario, UnitTrip
from .results import SimulationResult

__all__ = ["Noise", "SimulationError", "simulate", "InputStep", "LoadStep", "RenewableRamp", "Scenario",
           "UnitTrip", "SimulationResult"]
