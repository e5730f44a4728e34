"""Controllers: the interface and the baseline governors."""

from .base import Controller
from .governor import FSPSGovernor, VSPSSpeedGovernor

__all__ = ["Controller", "FSPSGovernor", "VSPSSpeedGovernor"]
