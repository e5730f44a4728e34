"""Sampled-data simulator, scenarios, results and metrics."""

from .engine import Noise, simulate
from .events import InputStep, LoadStep, RenewableRamp, Scenario, UnitTrip
from .results import SimulationResult

__all__ = ["Noise", "simulate", "InputStep", "LoadStep", "RenewableRamp", "Scenario",
           "UnitTrip", "SimulationResult"]
