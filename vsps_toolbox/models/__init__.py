"""Nonlinear plant models as CasADi expressions with named signals."""

from .core import Model, ModelBuilder
from .grid import GenerationGroup, GridParameters
from .plant import InfeasibleDispatchError, Plant, UnitOperatingPoint, build_plant

__all__ = ["Model", "ModelBuilder", "GenerationGroup", "GridParameters",
           "InfeasibleDispatchError", "Plant", "UnitOperatingPoint", "build_plant"]
