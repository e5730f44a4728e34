"""Controllers on one contract (:class:`Controller`): the baseline governors, virtual inertia
control and the adaptive MPC, and the catalogue of which a plant gets."""

from .ampc import AMPC, AMPCSettings
from .base import Controller, SampledLTI
from .catalog import CONTROLLERS, analysis_controllers, for_plant
from .governor import FSPSGovernor, VSPSSpeedGovernor
from .settings import Settings
from .vic import VIC, VICSettings

__all__ = ["Controller", "SampledLTI", "Settings", "FSPSGovernor", "VSPSSpeedGovernor", "VIC",
           "VICSettings", "AMPC", "AMPCSettings", "CONTROLLERS", "for_plant",
           "analysis_controllers"]
