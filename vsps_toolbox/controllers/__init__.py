"""Controllers on one contract (:class:`Controller`): the baseline governors, virtual inertia
control, the adaptive MPC and its nonlinear reference, the one registry of controllers (:func:`register`,
:class:`ControllerSpec`; installed packages add theirs through the entry-point group
``vsps_toolbox.controllers``) and the catalogue of which a plant gets.

Names are loaded on first access (the controllers pull in CasADi, python-control and PIQP).
"""

import importlib

_EXPORTS = {
    "AMPC": ".ampc", "AMPCSettings": ".ampc", "NMPC": ".ampc.nmpc", "NMPCSettings": ".ampc.nmpc",
    "Controller": ".base", "ContinuousLaw": ".base", "NonlinearLaw": ".base", "SampledLTI": ".base",
    "CONTROLLERS": ".registry", "ControllerSpec": ".registry", "register": ".registry",
    "unregister": ".registry",
    "analysis_controllers": ".catalog", "for_plant": ".catalog", "resolve": ".catalog",
    "steady_input": ".base",
    "FSPSGovernor": ".governor", "VSPSSpeedGovernor": ".governor",
    "Playback": ".playback",
    "Settings": ".settings",
    "VIC": ".vic", "VICSettings": ".vic",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
