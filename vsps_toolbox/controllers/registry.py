"""The one registry of controllers: every command, study, tuner and plot reads it.

A controller is one module: its class (on the :class:`~vsps_toolbox.controllers.Controller`
contract), its settings class (:class:`~vsps_toolbox.controllers.Settings`) and one
:class:`ControllerSpec`, registered with :func:`register` when the module is imported. The
toolbox's own controllers register on first use of the registry; a package of your own adds
its controllers to every command through the entry-point group ``vsps_toolbox.controllers``
(an entry point names a :class:`ControllerSpec`, a callable returning one or several, or a
module that calls :func:`register` on import)::

    [project.entry-points."vsps_toolbox.controllers"]
    droop = "my_package.droop:SPEC"

This module imports nothing heavy: the CLI reads the registry only in the commands that use it.
"""

from __future__ import annotations

import importlib
import tomllib
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Literal

from ..errors import ParameterError

__all__ = ["ControllerSpec", "register", "unregister", "get", "names", "specs",
           "default_for", "CONTROLLERS", "ENTRY_POINT_GROUP"]

#: The entry-point group through which installed packages add controllers.
ENTRY_POINT_GROUP = "vsps_toolbox.controllers"

#: The toolbox's own controller modules (each registers its entry on import).
_BUILTIN_MODULES = ("vsps_toolbox.controllers.governor", "vsps_toolbox.controllers.vic",
                    "vsps_toolbox.controllers.ampc.controller",
                    "vsps_toolbox.controllers.ampc.nmpc")

_REGISTRY: dict[str, ControllerSpec] = {}
_SEQUENCE: dict[str, int] = {}
_loaded = False


def _rank(name: str) -> tuple[int, int]:
    """The toolbox's own controllers first, in the order of their modules, then the others
    in registration order (whichever module was imported first)."""
    module = getattr(_REGISTRY[name].build, "__module__", "")
    own = _BUILTIN_MODULES.index(module) if module in _BUILTIN_MODULES else len(_BUILTIN_MODULES)
    return own, _SEQUENCE[name]


def _ordered() -> list[str]:
    _load()
    return sorted(_REGISTRY, key=_rank)


@dataclass(frozen=True)
class ControllerSpec:
    """One registered controller: what every command needs to know of it.

    Parameters
    ----------
    name : str
        The controller's name on every command (``--controller NAME``), a lower-case
        identifier (letters, digits, ``_``, ``-``).
    description : str
        One line: what it does (``vsps controllers`` lists it).
    build : callable
        Makes the controller objects of a built plant: ``build(plant, settings, sample_time,
        unit)``. With ``scope="unit"`` it is called once per unit with ``unit`` the unit's
        number (1-based) and returns that unit's controller; with ``scope="plant"`` once, with
        ``unit=None``, and returns the plant's one controller. ``settings`` is an instance of
        ``settings`` (None if the controller has none); ``sample_time`` the case's sample time
        of sampled laws, s (a controller whose settings hold its own may ignore it).
    settings : type of Settings, optional
        The settings class (a frozen dataclass of :class:`~vsps_toolbox.controllers.Settings`
        whose fields carry their :class:`~vsps_toolbox.params.Spec`), or None for a controller
        without settings (default).
    scope : {"unit", "plant"}, optional
        One controller per unit (default), or one for the whole plant.
    discrete : bool, optional
        Whether its linear equivalent is discrete (``dt = sample_time``: analysed in discrete
        time), default False (a continuous law).
    plant_kind : {"vsps", "fsps"}, optional
        The units it controls: variable-speed (default) or fixed-speed.
    baseline : bool, optional
        The baseline law of its ``plant_kind`` (what a plant gets without a choice): a
        baseline asked for on a plant of the other kind gives that kind's baseline (the
        governors of either kind). Default False.
    tuning_space : tuple of Dimension, optional
        The coordinates ``vsps tune`` searches (:class:`vsps_toolbox.search.Dimension`, named
        as settings fields); empty (default): not tunable.
    tuned : mapping, optional
        The settings shipped per test-system variant (``"rts"``, ``"calibrated"``): a mapping
        of settings fields, or the path of a TOML file with a ``[NAME]`` table (as ``vsps
        tune`` writes). A variant without an entry gets the settings' defaults.
    label : str, optional
        The label of its curves and rows on figures (default the name in upper case).
    color : str, optional
        Its matplotlib colour (default ``"C4"``).
    title : str, optional
        How a case title names it (``"VIC"``; default ``label``).
    paper_pct : mapping of str to float, optional
        The paper's improvement of the maximum frequency deviation over other configurations,
        %, by their names (``{"fsps": 35.28}``), shown next to ours; default none.
    case_study : bool, optional
        Whether it is one of the paper's comparison (the default of ``vsps case-study
        --controllers``), default False.
    small_signal : mapping, optional
        Settings under which its ``linear_equivalent`` describes the nonlinear closed loop
        for small signals (the AMPC's: the unconstrained quadratic objective on a fixed
        model); the registry's check of every controller's linear equivalent against a
        small-signal simulation uses them. Default none: the defaults.
    reference : bool, optional
        A reference design rather than a contender (the nonlinear MPC): the validation set
        shows its row, but the judged controller is not held to beat it. Default False.

    Raises
    ------
    ParameterError
        If ``name`` is not a lower-case identifier, ``scope`` or ``plant_kind`` is not one of
        its values, ``build`` is not callable, ``settings`` is not a Settings class, or a
        tuning coordinate is not a settings field.

    Examples
    --------
    >>> from vsps_toolbox.controllers import registry
    >>> spec = registry.get("vic")
    >>> spec.settings.__name__, spec.scope, spec.discrete, spec.label
    ('VICSettings', 'unit', False, 'VSPS + VIC')
    >>> [d.name for d in spec.tuning_space]
    ['k_vi', 'k_d']
    >>> spec.tuned_settings("rts")
    VICSettings(k_vi=7.5, k_d=3.0, t_f=0.03, guard_band=0.02)
    """

    name: str
    description: str
    build: Callable[..., Any]
    settings: type | None = None
    scope: Literal["unit", "plant"] = "unit"
    discrete: bool = False
    plant_kind: Literal["vsps", "fsps"] = "vsps"
    baseline: bool = False
    tuning_space: tuple = ()
    tuned: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""
    color: str = "C4"
    title: str = ""
    paper_pct: Mapping[str, float] = field(default_factory=dict)
    case_study: bool = False
    small_signal: Mapping[str, Any] = field(default_factory=dict)
    reference: bool = False

    def __post_init__(self) -> None:
        from .settings import Settings

        n = self.name
        if not (isinstance(n, str) and n and n[0].isalpha() and n == n.lower()
                and all(c.isalnum() or c in "_-" for c in n)):
            raise ParameterError(f"ControllerSpec name = {n!r}: expected a lower-case "
                                 "identifier (letters, digits, '_', '-'), starting with a letter")
        if self.scope not in ("unit", "plant"):
            raise ParameterError(f"ControllerSpec {n!r}: scope = {self.scope!r}; valid: 'unit', "
                                 "'plant'")
        if self.plant_kind not in ("vsps", "fsps"):
            raise ParameterError(f"ControllerSpec {n!r}: plant_kind = {self.plant_kind!r}; "
                                 "valid: 'vsps', 'fsps'")
        if not callable(self.build):
            raise ParameterError(f"ControllerSpec {n!r}: build = {self.build!r} is not callable")
        if self.settings is not None and not (isinstance(self.settings, type)
                                              and issubclass(self.settings, Settings)):
            raise ParameterError(f"ControllerSpec {n!r}: settings = {self.settings!r} is not a "
                                 "subclass of vsps_toolbox.controllers.Settings")
        fields = self.settings.field_names() if self.settings is not None else ()
        for d in self.tuning_space:
            if d.name not in fields:
                raise ParameterError(f"ControllerSpec {n!r}: tuning coordinate {d.name!r} is "
                                     f"not a setting; valid: {', '.join(fields) or 'none'}")
        object.__setattr__(self, "tuning_space", tuple(self.tuning_space))
        object.__setattr__(self, "tuned", dict(self.tuned))
        object.__setattr__(self, "paper_pct", dict(self.paper_pct))
        object.__setattr__(self, "small_signal", dict(self.small_signal))
        if not self.label:
            object.__setattr__(self, "label", n.upper())
        if not self.title:
            object.__setattr__(self, "title", self.label)

    def make_settings(self, settings: Any = None):
        """The controller's settings from ``settings``: None (the defaults), an instance of
        the settings class, or a mapping of some of its fields.

        Parameters
        ----------
        settings : Settings, mapping or None, optional
            What was given (default None).

        Returns
        -------
        Settings or None
            Validated settings; None for a controller without settings.

        Raises
        ------
        ParameterError
            If settings are given to a controller that has none (an empty mapping is
            accepted), are of another class, or hold an unknown or invalid field.
        """
        cls = self.settings
        if settings is None:
            return cls() if cls is not None else None
        if cls is None:
            if isinstance(settings, Mapping) and not settings:
                return None
            raise ParameterError(f"controller {self.name!r} takes no settings, got {settings!r}")
        if isinstance(settings, Mapping):
            return cls.from_mapping(settings)
        if not isinstance(settings, cls):
            raise ParameterError(f"settings for {self.name!r}: expected {cls.__name__} or a "
                                 f"mapping, got {type(settings).__name__}")
        return settings

    def tuned_settings(self, system: str = "rts"):
        """The settings shipped for ``system`` (the defaults where none are shipped).

        Parameters
        ----------
        system : str, optional
            The test system's variant (default ``"rts"``).

        Returns
        -------
        Settings or None
            The shipped settings (validated), the defaults, or None without settings.

        Raises
        ------
        ParameterError
            If the shipped file has no ``[NAME]`` table or an invalid field.
        """
        data = self.tuned.get(system)
        if data is None or self.settings is None:
            return self.make_settings(None)
        if not isinstance(data, Mapping):
            path = Path(str(data)) if not hasattr(data, "read_text") else data
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
            if self.name not in doc:
                raise ParameterError(f"{path}: no [{self.name}] table; tables: "
                                     + ", ".join(doc))
            data = doc[self.name]
        return self.settings.from_mapping(data)


def register(spec: ControllerSpec, *, replace: bool = False) -> ControllerSpec:
    """Add a controller to the registry (every command, study, tuner and plot then has it).

    Parameters
    ----------
    spec : ControllerSpec
        The controller's entry.
    replace : bool, optional
        Replace an entry of the same name (default False: an error).

    Returns
    -------
    ControllerSpec
        ``spec`` (so a module can write ``SPEC = register(ControllerSpec(...))``).

    Raises
    ------
    ParameterError
        If ``spec`` is not a :class:`ControllerSpec`, or its name is taken by another entry
        and ``replace`` is False (registering an equal entry again does nothing).

    Examples
    --------
    >>> import dataclasses
    >>> from vsps_toolbox.controllers import registry
    >>> mine = dataclasses.replace(registry.get("vic"), label="my VIC")
    >>> try:
    ...     registry.register(mine)
    ... except registry.ParameterError as exc:
    ...     print(exc)
    controller 'vic' is registered already (by vsps_toolbox.controllers.vic); pass replace=True to replace it
    """
    if not isinstance(spec, ControllerSpec):
        raise ParameterError(f"register: expected a ControllerSpec, got {type(spec).__name__}")
    old = _REGISTRY.get(spec.name)
    if old is not None and old != spec and not replace:
        where = getattr(old.build, "__module__", "?")
        raise ParameterError(f"controller {spec.name!r} is registered already (by {where}); "
                             "pass replace=True to replace it")
    _REGISTRY[spec.name] = spec
    _SEQUENCE.setdefault(spec.name, len(_SEQUENCE))
    return spec


def unregister(name: str) -> None:
    """Remove a controller from the registry (a test's own controller, after the test).

    Parameters
    ----------
    name : str
        A registered name.

    Raises
    ------
    ParameterError
        If ``name`` is not registered.

    Examples
    --------
    >>> from dataclasses import replace
    >>> from vsps_toolbox.controllers import register, registry, unregister
    >>> spec = register(replace(registry.get("governor"), name="governor_copy"))
    >>> "governor_copy" in registry.names()
    True
    >>> unregister("governor_copy")
    >>> "governor_copy" in registry.names()
    False
    """
    _load()
    if name not in _REGISTRY:
        raise ParameterError(f"controller = {name!r} is not registered; registered: "
                             + ", ".join(_ordered()), parameter="controller", value=name)
    del _REGISTRY[name]
    del _SEQUENCE[name]


def _load() -> None:
    """Register the toolbox's own controllers, then the installed packages' (once)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in _BUILTIN_MODULES:
        # registered on import; registered again (no-op) if the module was imported before
        for obj in list(vars(importlib.import_module(module)).values()):
            if isinstance(obj, ControllerSpec) and obj.build.__module__ == module:
                register(obj)
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
            if isinstance(obj, ControllerSpec):
                found = [obj]
            elif callable(obj) and not isinstance(obj, type):
                out = obj()
                found = [out] if isinstance(out, ControllerSpec) else list(out or ())
            else:
                found = []  # a module: it registered on import
            for spec in found:
                if _REGISTRY.get(spec.name) is not spec:
                    register(spec)
        except Exception as exc:  # noqa: BLE001 - one broken plugin must not stop every command
            warnings.warn(f"entry point {ep.name!r} = {ep.value!r} of group "
                          f"{ENTRY_POINT_GROUP!r} not loaded: {type(exc).__name__}: {exc}",
                          RuntimeWarning, stacklevel=2)


def get(name: str) -> ControllerSpec:
    """The registered controller ``name``.

    Parameters
    ----------
    name : str
        A registered name (:func:`names`).

    Returns
    -------
    ControllerSpec
        Its entry: the settings class, the builder, the tuned settings, the plot style.

    Raises
    ------
    ParameterError
        If ``name`` is not registered (the message lists the registered names); its
        ``parameter`` is ``"controller"``.

    Examples
    --------
    >>> from vsps_toolbox.controllers import registry
    >>> registry.get("ampc").scope
    'plant'
    >>> registry.get("lqr")
    Traceback (most recent call last):
    ...
    vsps_toolbox.errors.ParameterError: controller = 'lqr' is not registered; registered: fsps,
    governor, vic, ampc, nmpc
    """
    _load()
    spec = _REGISTRY.get(name)
    if spec is None:
        raise ParameterError(f"controller = {name!r} is not registered; registered: "
                             + ", ".join(_ordered()), parameter="controller", value=name)
    return spec


def names(plant_kind: str | None = None) -> list[str]:
    """The registered names, in registration order (the toolbox's own first).

    Parameters
    ----------
    plant_kind : {"vsps", "fsps"}, optional
        Only the controllers of this kind of unit (default None: all).

    Returns
    -------
    list of str
        The names, the toolbox's own first, then the others in the order they were
        registered.

    Examples
    --------
    >>> from vsps_toolbox.controllers import registry
    >>> registry.names()
    ['fsps', 'governor', 'vic', 'ampc', 'nmpc']
    >>> registry.names("vsps")
    ['governor', 'vic', 'ampc', 'nmpc']
    """
    return [n for n in _ordered() if plant_kind in (None, _REGISTRY[n].plant_kind)]


def specs() -> list[ControllerSpec]:
    """Every registered :class:`ControllerSpec`, in registration order.

    Returns
    -------
    list of ControllerSpec
        One entry per registered controller, in the order of :func:`names`.

    Examples
    --------
    >>> from vsps_toolbox.controllers import registry
    >>> [(s.name, s.plant_kind, s.scope) for s in registry.specs()][:2]
    [('fsps', 'fsps', 'unit'), ('governor', 'vsps', 'unit')]
    """
    return [_REGISTRY[n] for n in _ordered()]


def default_for(plant_kind: str) -> ControllerSpec:
    """The baseline controller of a kind of unit (what a plant gets without a choice).

    Parameters
    ----------
    plant_kind : {"vsps", "fsps"}
        The kind of unit.

    Returns
    -------
    ControllerSpec
        The first registered baseline of that kind.

    Raises
    ------
    ParameterError
        If no baseline of that kind is registered.

    Examples
    --------
    >>> from vsps_toolbox.controllers import registry
    >>> registry.default_for("fsps").name, registry.default_for("vsps").name
    ('fsps', 'governor')
    """
    for s in specs():
        if s.baseline and s.plant_kind == plant_kind:
            return s
    raise ParameterError(f"no baseline controller of kind {plant_kind!r} is registered")


class _Names(Mapping):
    """The registered controllers' descriptions by name (a live view of the registry)."""

    def __getitem__(self, name: str) -> str:
        _load()
        return _REGISTRY[name].description

    def __iter__(self) -> Iterator[str]:
        return iter(_ordered())

    def __len__(self) -> int:
        _load()
        return len(_REGISTRY)

    def __repr__(self) -> str:
        return repr(dict(self))


#: The registered controllers and what each is, by name (a live view of the registry).
CONTROLLERS: Mapping[str, str] = _Names()
