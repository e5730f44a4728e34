"""Nonlinear plant models as CasADi expressions with named signals."""

from .core import Model, ModelBuilder
from .grid import GenerationGroup, GridChange, GridParameters, apply_change
from .plant import InfeasibleDispatchError, Plant, UnitOperatingPoint, build_plant

__all__ = ["Model", "ModelBuilder", "GenerationGroup", "GridParameters", "GridChange",
           "apply_change",
           "InfeasibleDispatchError", "Plant", "UnitOperatingPoint", "build_plant"]
