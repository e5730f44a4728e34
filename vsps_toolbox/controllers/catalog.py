"""Which controllers a plant gets: the one list the simulator's cases and the linear analysis
share.

``for_plant(plant, "governor" | "vic" | "ampc")`` gives the controller objects of a built plant;
:func:`analysis_controllers` is the factory :func:`vsps_toolbox.linear.sweep` takes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

from ..errors import ParameterError
from ..models.plant import Plant
from ..models.signals import signal
from .ampc import AMPC, AMPCSettings
from .base import Controller
from .governor import FSPSGovernor, VSPSSpeedGovernor
from .names import CONTROLLERS
from .settings import Settings
from .vic import VIC, VICSettings

__all__ = ["CONTROLLERS", "for_plant", "analysis_controllers"]

ControllerName = Literal["governor", "vic", "ampc"]
_SETTINGS: dict[str, type[Settings]] = {"vic": VICSettings, "ampc": AMPCSettings}


def _settings(controller: str, settings) -> Settings | None:
    cls = _SETTINGS.get(controller)
    if settings is None:
        return cls() if cls else None
    if cls is None:
        if isinstance(settings, Mapping) and not settings:
            return None
        raise ParameterError(f"controller {controller!r} takes no settings, got {settings!r}")
    if isinstance(settings, Mapping):
        return cls.from_mapping(settings)
    if not isinstance(settings, cls):
        raise ParameterError(f"settings for {controller!r}: expected {cls.__name__} or a "
                             f"mapping, got {type(settings).__name__}")
    return settings


def for_plant(plant: Plant, controller: ControllerName = "governor", *,
              settings: Settings | Mapping | None = None, sample_time: float = 0.01
              ) -> list[Controller]:
    """The controllers of ``plant``.

    Parameters
    ----------
    plant : Plant
    controller : {"governor", "vic", "ampc"}
        For VSPS units (see :data:`CONTROLLERS`); FSPS units always have their governors.
    settings : VICSettings, AMPCSettings or mapping, optional
        The controller's settings (default: the documented defaults).
    sample_time : float
        Sample time of the governors and the VIC, s (the AMPC's is a setting).

    Returns
    -------
    list of Controller
    """
    if controller not in CONTROLLERS:
        raise ParameterError(f"controller = {controller!r}; valid: {', '.join(CONTROLLERS)}")
    s = _settings(controller, settings)
    if plant.kind == "fsps":
        if controller != "governor":
            raise ParameterError(f"controller = {controller!r} acts on the power command of "
                                 "variable-speed units; fixed-speed units have their governors")
        return [FSPSGovernor(u, i + 1, sample_time) for i, u in enumerate(plant.units)]
    if controller == "ampc":
        return [AMPC(plant, s)]
    p_ref = [float(plant.u0[plant.model.index("input", signal("P_ref", i + 1))])
             for i in range(plant.n_units)]
    if controller == "vic":
        return [VIC(u, i + 1, p_ref[i], s, sample_time) for i, u in enumerate(plant.units)]
    return [VSPSSpeedGovernor(u, i + 1, p_ref[i], sample_time) for i, u in enumerate(plant.units)]


def analysis_controllers(plant: Plant, point) -> list[Controller]:
    """The controller factory of :func:`vsps_toolbox.linear.sweep`: the controllers of an
    :class:`~vsps_toolbox.linear.AnalysisPoint` (its ``controller`` with the settings in its
    ``gains``) on the point's plant."""
    return for_plant(plant, point.controller_name, settings=point.controller_settings or None)
