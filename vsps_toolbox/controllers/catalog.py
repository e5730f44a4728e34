"""Which controllers a plant gets, from the registry (:mod:`vsps_toolbox.controllers.registry`).

``for_plant(plant, NAME)`` gives the controller objects of a built plant for any registered
controller; :func:`~vsps_toolbox.controllers.analysis_controllers` is the factory
:func:`vsps_toolbox.linear.sweep` takes.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..errors import ParameterError
from ..models.plant import Plant
from . import registry
from .base import Controller
from .registry import CONTROLLERS, ControllerSpec
from .settings import Settings

__all__ = ["CONTROLLERS", "for_plant", "analysis_controllers", "resolve"]


def resolve(plant_kind: str, controller: str | ControllerSpec | None) -> ControllerSpec:
    """The registry entry a plant of ``plant_kind`` gets for ``controller``.

    A baseline asked for on units of the other kind gives that kind's baseline (``"governor"``
    on fixed-speed units gives their governors); None gives the kind's baseline.

    Parameters
    ----------
    plant_kind : {"vsps", "fsps"}
        The kind of the plant's units.
    controller : str, ControllerSpec or None
        A registered name, an entry, or None.

    Returns
    -------
    ControllerSpec
        The registry's entry of ``controller``, or the kind's default entry when it is None.

    Raises
    ------
    ParameterError
        If ``controller`` is not registered, or is not a baseline and controls the other kind
        of unit.

    Examples
    --------
    >>> from vsps_toolbox.controllers import resolve
    >>> resolve("fsps", "governor").name, resolve("vsps", None).name
    ('fsps', 'governor')
    """
    if controller is None:
        return registry.default_for(plant_kind)
    spec = controller if isinstance(controller, ControllerSpec) else registry.get(controller)
    if spec.plant_kind == plant_kind:
        return spec
    if spec.baseline:
        return registry.default_for(plant_kind)
    what = "variable-speed" if spec.plant_kind == "vsps" else "fixed-speed"
    raise ParameterError(f"controller = {spec.name!r} acts on {what} units; the plant's units "
                         f"are {plant_kind.upper()} (its controllers: "
                         f"{', '.join(registry.names(plant_kind))})",
                         parameter="controller", value=spec.name)


def for_plant(plant: Plant, controller: str | ControllerSpec | None = "governor", *,
              settings: Settings | Mapping | None = None, sample_time: float = 0.01
              ) -> list[Controller]:
    """The controllers of ``plant``.

    The registered entry (:func:`~vsps_toolbox.controllers.registry.get`) builds them: one per
    unit, or one for the whole plant. FSPS units get one
    :class:`~vsps_toolbox.controllers.FSPSGovernor` each for ``"governor"`` or ``"fsps"``;
    VSPS units one :class:`~vsps_toolbox.controllers.VSPSSpeedGovernor` (``"governor"``) or
    :class:`~vsps_toolbox.controllers.VIC` (``"vic"``) each, at the plant's steady-state power
    command ``P_ref[i]``, or one :class:`~vsps_toolbox.controllers.AMPC` for all units
    (``"ampc"``), or what a registered controller of your own builds.

    Parameters
    ----------
    plant : Plant
        A built plant (:class:`vsps_toolbox.models.Plant`).
    controller : str or ControllerSpec, optional
        A registered controller (:data:`vsps_toolbox.controllers.CONTROLLERS`), default
        ``"governor"`` (the baseline of either kind of unit; None too).
    settings : Settings or mapping, optional
        The controller's settings, or a mapping of some of their fields (default: the
        documented defaults). A controller without settings takes none (``None`` or an empty
        mapping).
    sample_time : float, optional
        Sample time of the governors and the VIC, s (the AMPC's is a setting). Default 0.01.

    Returns
    -------
    list of Controller
        One controller per unit, or the plant's one.

    Raises
    ------
    ParameterError
        If ``controller`` is not registered; if ``settings`` are given to a controller without
        settings, are of the wrong class or hold an invalid or unknown field; if the
        controller controls the other kind of unit; or if the controller refuses the plant
        or the sample time.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.controllers import for_plant
    >>> plant = ieee24("vsps").plant
    >>> vics = for_plant(plant, "vic", settings={"k_vi": 4.0})
    >>> [c.name for c in vics], vics[0].settings.k_vi
    (['vic[1]', 'vic[2]'], 4.0)
    >>> [c.name for c in for_plant(plant)]
    ['speed_governor[1]', 'speed_governor[2]']
    """
    asked = controller if isinstance(controller, ControllerSpec) or controller is None \
        else registry.get(controller)
    spec = resolve(plant.kind, asked)
    s = spec.make_settings(settings)
    if spec.scope == "plant":
        return [spec.build(plant, s, sample_time, None)]
    return [spec.build(plant, s, sample_time, i + 1) for i in range(plant.n_units)]


def analysis_controllers(plant: Plant, point) -> list[Controller]:
    """The controller factory of :func:`vsps_toolbox.linear.sweep`: the controllers of an
    :class:`~vsps_toolbox.linear.AnalysisPoint` (its ``controller`` with the settings in its
    ``gains``) on the point's plant.

    Parameters
    ----------
    plant : Plant
        The plant built at the point (:class:`vsps_toolbox.models.Plant`).
    point : AnalysisPoint
        The operating point: its ``controller_name`` and ``controller_settings`` are used.

    Returns
    -------
    list of Controller
        As :func:`~vsps_toolbox.controllers.for_plant` gives them, at its default sample time of 0.01 s.

    Raises
    ------
    ParameterError
        As :func:`~vsps_toolbox.controllers.for_plant`, e.g. for a setting the point's
        controller does not have.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.controllers import analysis_controllers
    >>> from vsps_toolbox.linear import AnalysisPoint
    >>> point = AnalysisPoint(power=0.8, controller="vic", gains={"k_vi": 4.0})
    >>> vics = analysis_controllers(ieee24("vsps").plant, point)
    >>> [(c.name, c.settings.k_vi) for c in vics]
    [('vic[1]', 4.0), ('vic[2]', 4.0)]
    """
    return for_plant(plant, point.controller_name, settings=point.controller_settings or None)
