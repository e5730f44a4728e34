"""Equivalent synchronous-machine grid with its generation groups (paper ref. [8]).

On the 100 MVA system base::

    2 H_sys d omega_pcc/dt = sum_j dP_j + sum_i (S_i/100)(P_e[i] - P_e0[i]) - P_load - D_sys (omega_pcc - 1)

``dP_j`` is the response of generation group ``j`` (its governor and turbine, or a battery's
droop), scaled from the group's capacity to the system base; wind and solar at MPPT give none.
``S_i`` is pumped-storage unit ``i``'s rated apparent power (MVA) and ``P_e[i]`` its power in
pu of that machine base; ``H_sys`` (s) and ``D_sys`` (pu power per pu frequency) are on the
100 MVA base, ``P_load`` in pu of 100 MVA.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import tomli_w

from ..errors import ParameterError, ParameterFileError
from ..params import write_atomic
from ..params.bases import SYSTEM_BASE_MVA
from .blocks import converter_droop, gast, hygov, ieeeg1, low_order_reheat, tgov1
from .core import ModelBuilder
from .signals import tag as signal_tag

__all__ = ["GenerationGroup", "GridParameters", "GridChange", "apply_change", "add_group_response"]

GroupKind = Literal["TGOV1", "IEEEG1", "HYGOV", "GAST", "DROOP", "wind", "solar",
                    "low_order_reheat", "steam_reheat", "steam", "ieeeg1", "hydro", "battery"]

#: The standard models (PSS/E and ANDES names; every parameter per unit of the governor's
#: base, the group's capacity) with their default values (sources: docs/models.md,
#: "Sources": TGOV1 typical values, RTS-96 data for IEEEG1 and HYGOV, PSS/E's typical GAST,
#: a battery-like droop for DROOP).
MODELS: dict[str, dict[str, float]] = {
    "TGOV1": {"R": 0.05, "T1": 0.5, "T2": 3.0, "T3": 10.0, "VMAX": 1.0, "VMIN": 0.0,
              "Dt": 0.0},
    "IEEEG1": {"K": 20.0, "T1": 0.0, "T2": 0.0, "T3": 0.1, "UO": 0.1, "UC": -0.1,
               "PMAX": 1.0, "PMIN": 0.0, "T4": 0.4, "K1": 0.3, "K2": 0.0, "T5": 9.0,
               "K3": 0.4, "K4": 0.0, "T6": 0.5, "K5": 0.3, "K6": 0.0, "T7": 0.0, "K7": 0.0,
               "K8": 0.0},
    "HYGOV": {"R": 0.05, "r": 0.3, "Tr": 5.0, "Tf": 0.05, "Tg": 0.5, "VELM": 0.2,
              "GMAX": 0.9, "GMIN": 0.0, "Tw": 1.25, "At": 1.2, "Dt": 0.2, "qNL": 0.08},
    "GAST": {"R": 0.05, "T1": 0.4, "T2": 0.1, "T3": 3.0, "AT": 1.0, "KT": 2.0, "VMAX": 1.0,
             "VMIN": 0.0, "Dt": 0.0},
    "DROOP": {"Ddn": 20.0, "Dup": 20.0, "fdbd1": 0.0, "fdbd2": 0.0, "Tlag": 0.1,
              "Pmax": 1.0, "Pmin": 0.0},
    "low_order_reheat": {"r": 0.05, "k_m": 0.95, "f_h": 0.3, "t_r": 8.0},  # Anderson-Mirheydar
    "wind": {}, "solar": {},
}

#: Valid ranges of the standard models' parameters: (low, high, low_open); None: unbounded.
_RANGES: dict[str, tuple] = {
    "R": (0.0, None, True), "K": (0.0, None, True), "r": (0.0, None, True),
    "Tf": (0.0, None, True), "Tg": (0.0, None, True), "Tw": (0.0, None, True),
    "At": (0.0, None, True), "Tr": (0.0, None, True), "Tlag": (0.0, None, True),
    "Dt": (0.0, None, False), "qNL": (0.0, 1.0, False), "VELM": (0.0, None, True),
    "Ddn": (0.0, None, False), "Dup": (0.0, None, False), "fdbd1": (None, 0.0, False),
    "fdbd2": (0.0, None, False), "KT": (0.0, None, False),
    **{f"T{i}": (0.0, None, False) for i in range(1, 8)},
    **{f"K{i}": (0.0, None, False) for i in range(1, 9)},
}
#: Time constants that must be positive, by model.
_POSITIVE_T = {"TGOV1": ("T1", "T3"), "IEEEG1": ("T3",), "GAST": ("T1", "T2", "T3")}

#: The toolbox's earlier kind names, kept as aliases: (standard model, parameter names as
#: the alias spells them -> standard names, defaults of the alias in standard names).
ALIASES: dict[str, tuple[str, dict[str, str], dict[str, float]]] = {
    "steam_reheat": ("TGOV1", {"r": "R", "t1": "T1", "t2": "T2", "t3": "T3"}, {}),
    "steam": ("TGOV1", {"r": "R", "t1": "T1", "t2": "T2", "t3": "T3"}, {"T2": 0.0, "T3": 0.1}),
    "ieeeg1": ("IEEEG1", {"k": "K", "t3": "T3", "u_o": "UO", "u_c": "UC", "t4": "T4",
                          "k1": "K1", "t5": "T5", "k3": "K3", "t6": "T6", "k5": "K5"}, {}),
    "hydro": ("HYGOV", {"r": "R", "r_t": "r", "t_r": "Tr", "t_f": "Tf", "t_g": "Tg",
                        "velm": "VELM", "g_max": "GMAX", "g_min": "GMIN", "t_w": "Tw",
                        "a_t": "At", "d_turb": "Dt", "q_nl": "qNL"}, {}),
    # the droop r (pu frequency per pu power) is Dup = Ddn = 1/r; the lag t_b is Tlag
    "battery": ("DROOP", {"r": "1/r", "t_b": "Tlag"},
                {"Ddn": 50.0, "Dup": 50.0, "Tlag": 0.02, "Pmax": 1.0, "Pmin": -1.0}),
}


def _alias_defaults(kind: str) -> dict[str, float]:
    model, names, extra = ALIASES[kind]
    std = {**MODELS[model], **extra}
    out = {}
    for old, new in names.items():
        out[old] = 1.0 / std["Dup"] if new == "1/r" else std[new]
    return out


#: Parameters and defaults per kind, as each kind spells them: the standard models' own,
#: and the aliases' (lower-case names, e.g. ``steam_reheat``: ``r, t1, t2, t3``).
DEFAULTS: dict[str, dict[str, float]] = {**MODELS, **{k: _alias_defaults(k) for k in ALIASES}}


@dataclass(frozen=True)
class GenerationGroup:
    """A group of like generators lumped into one response.

    The group's response to the frequency deviation ``domega`` (pu of the nominal frequency),
    in pu of the group's capacity (the governor's base; :func:`vsps_toolbox.models.grid.add_group_response`
    scales it to the 100 MVA system base), by its model: the standard models under their
    PSS/E and ANDES names and parameters, limits absolute on the governor's base::

        TGOV1    steam governor and reheat turbine (vsps_toolbox.models.blocks.tgov1):
                 -domega/R -> [1/(T1 s+1), VMIN..VMAX] -> [(1+T2 s)/(1+T3 s)] - Dt domega
        IEEEG1   steam governor, four turbine stages on two shafts (blocks.ieeeg1):
                 -K (1+T2 s)/(1+T3 s) -> valve [1/T3, rate UC..UO, PMIN..PMAX] ->
                 T4, T5, T6, T7 stages, dP = sum (K1..K8 normalized to sum 1) x
        HYGOV    hydro governor and turbine (blocks.hygov): filter Tf, PI (temporary droop
                 r, reset Tr) with the gate command's velocity VELM and travel GMIN..GMAX,
                 permanent droop R on the gate command, servo Tg, water column Tw,
                 P = At h (q - qNL) - Dt g domega
        GAST     gas turbine (blocks.gast): droop R, a low-value gate with the exhaust
                 temperature limit AT + KT (AT - x3), fuel valve T1 in VMIN..VMAX, turbine
                 T2, load limit T3, - Dt domega
        DROOP    converter-interfaced plant's frequency droop, WECC REPC_A's frequency path
                 (blocks.converter_droop): Dup / Ddn outside the deadband fdbd1..fdbd2,
                 lag Tlag, power Pmin..Pmax
        low_order_reheat  (blocks.low_order_reheat): -(k_m/r)(1 + f_h t_r s)/(1 + t_r s)
        wind, solar       at MPPT: dP = 0

    The toolbox's earlier kind names stay as aliases, with their own parameter names:
    ``steam_reheat`` (TGOV1: ``r, t1, t2, t3``), ``steam`` (TGOV1 without reheat: ``T2 = 0``,
    ``T3 = 0.1``), ``ieeeg1`` (IEEEG1: ``k, t3, u_o, u_c, t4, k1, t5, k3, t6, k5``), ``hydro``
    (HYGOV: ``r`` is ``R``, ``r_t`` is ``r``, ``t_r, t_f, t_g, velm, g_max, g_min, t_w, a_t,
    d_turb, q_nl``), ``battery`` (DROOP: ``r`` is ``1/Dup = 1/Ddn``, ``t_b`` is ``Tlag``,
    limits -1..1). The parameters and defaults of every kind are in
    ``vsps_toolbox.models.grid.DEFAULTS`` (``MODELS`` for the standard ones, ``ALIASES`` for
    the translation).

    Parameters
    ----------
    name : str
        Group name (``"nuclear"``); it tags the group's signals (``dP[nuclear]``).
    kind : str
        A standard model (``TGOV1``, ``IEEEG1``, ``HYGOV``, ``GAST``, ``DROOP``), ``wind``,
        ``solar``, ``low_order_reheat``, or an alias (``steam_reheat``, ``steam``, ``ieeeg1``,
        ``hydro``, ``battery``).
    capacity_mw : float
        Installed capacity, MW (MVA of the machines: the governor's base).
    dispatch_mw : float
        Output before the disturbance, MW, in ``[0, capacity_mw]`` (within the model's
        valve or gate limits).
    h_s : float, optional
        Inertia constant on the group's capacity, s; default 0 (converter-fed groups).
    buses : tuple of int, optional
        Where the group's units stand (documentation and the test system's table); default
        none.
    params : dict of str to float, optional
        Model parameters overriding the kind's defaults, by the kind's names (time constants
        in s, droops in pu speed per pu of capacity); default none.
    frequency_response : bool, optional
        ``False`` for a group that holds its output whatever the frequency (a base-loaded
        nuclear plant with its governor blocked, a battery in energy-arbitrage mode): its
        inertia stays, it has no governor states and no droop. Default ``True``.

    Raises
    ------
    ParameterError
        If ``kind`` is unknown, ``dispatch_mw`` is outside ``[0, capacity_mw]`` or outside the
        model's limits, ``params`` holds a key the kind does not have, or a parameter is
        outside its valid range (each message names the group, the parameter, its value and
        the range).

    Examples
    --------
    >>> from vsps_toolbox.models import GenerationGroup
    >>> g = GenerationGroup("nuclear", "TGOV1", 800.0, 700.0, h_s=5.0, params={"T3": 10.0})
    >>> g.value("T3"), g.power_droop, g.droop_share  # droop share on 100 MVA
    (10.0, 0.05, 160.0)
    >>> old = GenerationGroup("nuclear", "steam_reheat", 800.0, 700.0, h_s=5.0)
    >>> old.model, old.standard_params() == g.standard_params()
    ('TGOV1', True)
    """

    name: str
    kind: GroupKind
    capacity_mw: float
    dispatch_mw: float
    h_s: float = 0.0
    buses: tuple[int, ...] = ()
    params: dict[str, float] = field(default_factory=dict)
    frequency_response: bool = True

    def __post_init__(self) -> None:
        if self.kind not in DEFAULTS:
            raise ParameterError(f"group {self.name!r}: kind = {self.kind!r}; valid: "
                                 + ", ".join(DEFAULTS))
        if not (self.capacity_mw > 0 and self.capacity_mw < float("inf")):
            raise ParameterError(f"group {self.name!r}: capacity_mw = {self.capacity_mw!r}: "
                                 "valid range (0, inf)")
        if not 0.0 <= self.dispatch_mw <= self.capacity_mw:
            raise ParameterError(f"group {self.name!r}: dispatch_mw = {self.dispatch_mw:g} "
                                 f"outside [0, {self.capacity_mw:g}] MW")
        if not self.h_s >= 0:
            raise ParameterError(f"group {self.name!r}: h_s = {self.h_s!r} s: valid range "
                                 "[0, inf)")
        unknown = set(self.params) - set(DEFAULTS[self.kind])
        if unknown:
            raise ParameterError(f"group {self.name!r}: unknown parameter {sorted(unknown)[0]!r}"
                                 f" for kind {self.kind}; valid: {', '.join(DEFAULTS[self.kind])}")
        for k, v in self.params.items():
            if not (isinstance(v, int | float) and not isinstance(v, bool)
                    and abs(float(v)) < float("inf")):
                raise ParameterError(f"group {self.name!r}: {k} = {v!r} must be a finite number")
        if self.model in MODELS and self.model not in ("low_order_reheat", "wind", "solar"):
            self._check(self.standard_params())

    def _check(self, p: dict[str, float]) -> None:
        where = f"group {self.name!r} ({self.model})"
        for k, v in p.items():
            lo, hi, open_lo = _RANGES.get(k, (None, None, False))
            bad = (lo is not None and (v <= lo if open_lo else v < lo)) or \
                (hi is not None and v > hi)
            if bad:
                rng = (("(" if open_lo else "[") + ("-inf" if lo is None else f"{lo:g}") + ", "
                       + ("inf)" if hi is None else f"{hi:g}]"))
                raise ParameterError(f"{where}: {self._spelled(k)} = {v:g}: valid range {rng}")
        for k in _POSITIVE_T.get(self.model, ()):
            if not p[k] > 0:
                raise ParameterError(f"{where}: {self._spelled(k)} = {p[k]:g} s: valid range "
                                     "(0, inf)")
        p0 = self.dispatch_mw / self.capacity_mw
        lim = {"TGOV1": ("VMIN", "VMAX"), "IEEEG1": ("PMIN", "PMAX"), "GAST": ("VMIN", "VMAX"),
               "DROOP": ("Pmin", "Pmax")}.get(self.model)
        if lim and not p[lim[0]] <= p0 <= p[lim[1]]:
            raise ParameterError(f"{where}: the dispatch {p0:.4g} pu of capacity is outside "
                                 f"{self._spelled(lim[0])}..{self._spelled(lim[1])} = "
                                 f"[{p[lim[0]]:g}, {p[lim[1]]:g}]")
        if self.model == "HYGOV":
            g0 = p0 / p["At"] + p["qNL"]
            if not p["GMIN"] <= g0 <= p["GMAX"]:
                raise ParameterError(f"{where}: the dispatch needs a gate of {g0:.4g} pu, "
                                     f"outside GMIN..GMAX = [{p['GMIN']:g}, {p['GMAX']:g}]")
        if self.model == "IEEEG1":
            if p["T1"] <= 0 and p["T2"] != 0:
                raise ParameterError(f"{where}: T2 = {p['T2']:g} with T1 = 0: a lead needs "
                                     "T1 > 0")
            if not sum(p[f"K{i}"] for i in range(1, 9)) > 0:
                raise ParameterError(f"{where}: K1 + ... + K8 = 0: valid range (0, inf)")
            if not p["UC"] < 0 < p["UO"]:
                raise ParameterError(f"{where}: UC = {p['UC']:g}, UO = {p['UO']:g}: need "
                                     "UC < 0 < UO")
        if self.model == "GAST" and not p0 <= p["AT"]:
            raise ParameterError(f"{where}: the dispatch {p0:.4g} pu of capacity is above the "
                                 f"load limit AT = {p['AT']:g}")

    def _spelled(self, std: str) -> str:
        """A standard parameter's name as the group's kind spells it."""
        if self.kind in ALIASES:
            for old, new in ALIASES[self.kind][1].items():
                if new == std or (new == "1/r" and std in ("Dup", "Ddn")):
                    return old
        return std

    @property
    def model(self) -> str:
        """The standard model the kind stands for (an alias's, or the kind itself)."""
        return ALIASES[self.kind][0] if self.kind in ALIASES else self.kind

    def value(self, key: str) -> float:
        """A model parameter (override or default), by the kind's name for it.

        Parameters
        ----------
        key : str
            The parameter's name as the kind spells it (``"R"``, ``"T1"``; an alias's
            ``"r"``, ``"t1"``, ...).

        Returns
        -------
        float
            The override in ``params`` if there is one, else the kind's default (s for time
            constants, pu of the group's capacity otherwise).

        Raises
        ------
        KeyError
            If the kind has no parameter ``key``.
        """
        return self.params.get(key, DEFAULTS[self.kind][key])

    def standard_params(self) -> dict[str, float]:
        """Every parameter of the group's standard model by its standard name.

        Returns
        -------
        dict of str to float
            The model's defaults, the alias's defaults and the overrides of ``params``
            translated to the standard names (``battery``'s ``r`` as ``Dup = Ddn = 1/r``).
        """
        if self.kind not in ALIASES:
            return {**MODELS[self.kind], **self.params}
        model, names, extra = ALIASES[self.kind]
        out = {**MODELS[model], **extra}
        for old, v in self.params.items():
            new = names[old]
            if new == "1/r":
                out["Dup"] = out["Ddn"] = 1.0 / v
            else:
                out[new] = v
        return out

    @property
    def responds(self) -> bool:
        """Whether the group answers a frequency deviation (governor or droop)."""
        return self.frequency_response and self.kind not in ("wind", "solar")

    @property
    def synchronous(self) -> bool:
        """Whether the group contributes rotating inertia (not converter-interfaced)."""
        return self.model not in ("DROOP", "wind", "solar")

    @property
    def power_droop(self) -> float:
        """Permanent droop in power terms, ``-domega / dP`` in steady state, pu of capacity
        (inf: none).

        TGOV1 and GAST ``1 / (1/R + Dt)``; IEEEG1 ``1/K`` (its stage fractions sum to 1);
        HYGOV ``1 / (At/R + Dt g_0)`` (the droop ``R`` acts on the gate; ``g_0`` the gate at
        the dispatch); DROOP ``1/Dup`` (under-frequency, outside the deadband);
        low_order_reheat ``r / k_m``.
        """
        if not self.responds:
            return float("inf")
        if self.model == "low_order_reheat":
            return self.value("r") / self.value("k_m")
        p = self.standard_params()
        if self.model in ("TGOV1", "GAST"):
            return 1.0 / (1.0 / p["R"] + p["Dt"])
        if self.model == "IEEEG1":
            return 1.0 / p["K"]
        if self.model == "HYGOV":
            g0 = self.dispatch_mw / self.capacity_mw / p["At"] + p["qNL"]
            return 1.0 / (p["At"] / p["R"] + p["Dt"] * g0)
        return 1.0 / p["Dup"] if p["Dup"] > 0 else float("inf")  # DROOP

    @property
    def droop_share(self) -> float:
        """``S_j / delta_j`` on the system base (0 without frequency response), eq. (1)."""
        return self.capacity_mw / SYSTEM_BASE_MVA / self.power_droop


@dataclass(frozen=True)
class GridParameters:
    """The grid seen by the plant: inertia, load damping, generation groups (100 MVA base).

    The constructor does not check the values; :meth:`from_toml` does (at least one group,
    ``d_sys >= 0``), and :func:`vsps_toolbox.models.build_plant` needs ``h_sys > 0``.

    Parameters
    ----------
    groups : tuple of GenerationGroup
        The generation groups (without the pumped-storage plant).
    d_sys : float, optional
        Load damping ``D_sys``, pu power per pu frequency on the 100 MVA system base;
        default 0.2.
    h_extra : float, optional
        Inertia constant added to the groups', s on the 100 MVA system base; default 0.
    frequency_hz : float, optional
        Rated frequency, Hz; default None: the pumped-storage units' (``[unit]
        frequency_hz``; 60 Hz for a grid studied without units). A plant whose units are
        rated for another frequency is refused.

    Examples
    --------
    >>> from vsps_toolbox.models import GenerationGroup, GridParameters
    >>> grid = GridParameters((GenerationGroup("nuclear", "steam_reheat", 800.0, 700.0, h_s=5.0),
    ...                        GenerationGroup("hydro", "hydro", 300.0, 262.5, h_s=3.5),
    ...                        GenerationGroup("wind", "wind", 400.0, 400.0)))
    >>> grid.h_sys, round(grid.droop_sum, 2)  # s and S_j/delta_j, on 100 MVA
    (50.5, 232.49)
    >>> path = grid.to_toml("grid.toml")
    >>> GridParameters.from_toml(path) == grid
    True
    """

    groups: tuple[GenerationGroup, ...]
    d_sys: float = 0.2
    h_extra: float = 0.0
    frequency_hz: float | None = None

    @property
    def h_sys(self) -> float:
        """Inertia constant of the grid without the plant, s on 100 MVA."""
        return self.h_extra + sum(g.h_s * g.capacity_mw for g in self.groups
                                  if g.synchronous) / SYSTEM_BASE_MVA

    @property
    def droop_sum(self) -> float:
        """``sum_j S_j/delta_j`` of the grid's groups, system base."""
        return sum(g.droop_share for g in self.groups)

    def to_toml(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
        """Write the grid as TOML (``d_sys``, ``h_extra`` and a ``[[group]]`` array), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write.
        overwrite : bool, optional
            Replace an existing file; default ``False``.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        ParameterFileError
            If the file exists and ``overwrite`` is false, it is not a regular file, or the
            folder cannot be written.
        """
        doc = {"d_sys": self.d_sys, "h_extra": self.h_extra,
               **({} if self.frequency_hz is None else {"frequency_hz": self.frequency_hz}),
               "group": [{"name": g.name, "kind": g.kind, "capacity_mw": g.capacity_mw,
                          "dispatch_mw": g.dispatch_mw, "h_s": g.h_s, "buses": list(g.buses),
                          "params": dict(g.params), "frequency_response": g.frequency_response}
                         for g in self.groups]}
        return write_atomic(path, tomli_w.dumps(doc).encode(), overwrite=overwrite)

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> GridParameters:
        """Read a grid written by :meth:`to_toml` (or by hand), validating every group.

        Keys: ``d_sys`` (default 0.2) and ``h_extra`` (default 0), both on the 100 MVA base,
        ``frequency_hz`` (optional), and a ``[[group]]`` array with the
        :class:`vsps_toolbox.models.GenerationGroup` fields (``name``, ``kind``,
        ``capacity_mw``, ``dispatch_mw`` required).

        Parameters
        ----------
        path : str or os.PathLike
            The TOML file.

        Returns
        -------
        GridParameters
            The grid.

        Raises
        ------
        ParameterFileError
            If the file cannot be read or is not valid TOML.
        ParameterError
            On an unknown key, a group missing a required key or invalid (the group's own
            checks), a ``frequency_response`` that is not a boolean, no group at all, or
            ``d_sys < 0``.
        """
        try:
            doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ParameterFileError(f"{path}: cannot read a grid ({exc})") from None
        unknown = set(doc) - {"d_sys", "h_extra", "frequency_hz", "group"}
        if unknown:
            raise ParameterError(f"{path}: unknown key {sorted(unknown)[0]!r}; valid: d_sys, "
                                 "h_extra, frequency_hz, [[group]]")
        groups = []
        keys = {"name", "kind", "capacity_mw", "dispatch_mw", "h_s", "buses", "params",
                "frequency_response"}
        for k, g in enumerate(doc.get("group", [])):
            bad = set(g) - keys
            if bad:
                raise ParameterError(f"{path}: [[group]] {k + 1} has unknown key "
                                     f"{sorted(bad)[0]!r}; valid: {', '.join(sorted(keys))}")
            try:
                groups.append(GenerationGroup(
                    g["name"], g["kind"], float(g["capacity_mw"]), float(g["dispatch_mw"]),
                    float(g.get("h_s", 0.0)), tuple(g.get("buses", ())), dict(g.get("params", {})),
                    _flag(g.get("frequency_response", True), path, k)))
            except KeyError as exc:
                raise ParameterError(f"{path}: [[group]] {k + 1} is missing {exc}") from None
            except ParameterError as exc:
                raise ParameterError(f"{path}: [[group]] {k + 1}: {exc}") from None
        if not groups:
            raise ParameterError(f"{path}: a grid needs at least one [[group]]")
        d_sys = float(doc.get("d_sys", 0.2))
        if d_sys < 0:
            raise ParameterError(f"{path}: d_sys = {d_sys:g} must be >= 0")
        f = doc.get("frequency_hz")
        if f is not None and not (isinstance(f, int | float) and 0 < f <= 400):
            raise ParameterError(f"{path}: frequency_hz = {f!r}: valid range (0, 400] Hz")
        h_extra = float(doc.get("h_extra", 0.0))
        if not h_extra >= 0:
            raise ParameterError(f"{path}: h_extra = {h_extra:g} s: valid range [0, inf)")
        return cls(tuple(groups), d_sys=d_sys, h_extra=h_extra,
                   frequency_hz=None if f is None else float(f))


@dataclass(frozen=True)
class GridChange:
    """One changed assumption of a grid.

    :func:`apply_change` applies it to a grid; :func:`~vsps_toolbox.cases.ieee24` takes one
    as ``grid_change``; the test system's calibrated variant is one
    (:data:`vsps_toolbox.cases.ieee24.CALIBRATED`), and
    :data:`vsps_toolbox.studies.strength.GRID_CHANGES` holds the ones
    :func:`~vsps_toolbox.studies.strength.grid_strength` varies.

    Parameters
    ----------
    key : str
        Short name (``"battery_primary"``).
    label : str
        What changes, for a table.
    groups : mapping, optional
        Per group name, the :class:`~vsps_toolbox.models.GenerationGroup` fields to replace
        (``{"battery": {"params": {"r": 0.05}}}``; ``params`` are merged into the group's
        own); default none.
    d_sys : float, optional
        Load damping to use instead, pu on the 100 MVA system base (default None: the
        grid's).
    inertia_factor : float, optional
        The grid's inertia constant (without the plant) is multiplied by this (> 0, default
        1.0: unchanged).

    Examples
    --------
    >>> from vsps_toolbox.models.grid import GridChange
    >>> change = GridChange("bat5", "battery at 5 % droop", {"battery": {"params": {"r": 0.05}}})
    >>> change.key, change.d_sys, change.inertia_factor
    ('bat5', None, 1.0)
    """

    key: str
    label: str
    groups: Mapping[str, Mapping] = field(default_factory=dict)
    d_sys: float | None = None
    inertia_factor: float = 1.0


def apply_change(grid: GridParameters, change: GridChange) -> GridParameters:
    """The grid with ``change`` applied (a new object; ``grid`` is not modified).

    Parameters
    ----------
    grid : GridParameters
        The grid (e.g. :func:`~vsps_toolbox.cases.ieee24_grid`'s).
    change : GridChange
        What to change.

    Returns
    -------
    GridParameters
        A copy with the groups' fields replaced (their ``params`` merged), ``d_sys`` replaced
        if given, and ``h_extra`` shifted so that ``h_sys`` (s on 100 MVA) is
        ``inertia_factor`` times the original.

    Raises
    ------
    ParameterError
        If ``change`` names a group the grid does not have, ``inertia_factor <= 0``, or a
        replaced group field is invalid (:class:`~vsps_toolbox.models.GenerationGroup`
        checks it).

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24_grid
    >>> from vsps_toolbox.studies.strength import GRID_CHANGES
    >>> from vsps_toolbox.models.grid import apply_change
    >>> grid = ieee24_grid()
    >>> changes = {c.key: c for c in GRID_CHANGES}
    >>> round(grid.h_sys, 3), round(apply_change(grid, changes["inertia_half"]).h_sys, 3)
    (54.39, 27.195)
    >>> round(grid.droop_sum, 2), round(apply_change(grid, changes["battery_droop_5"]).droop_sum, 2)
    (410.49, 320.49)
    """
    names = {g.name for g in grid.groups}
    unknown = set(change.groups) - names
    if unknown:
        raise ParameterError(f"change {change.key!r}: no group {sorted(unknown)[0]!r} in the "
                             f"grid; groups: {', '.join(sorted(names))}",
                             parameter="groups", value=sorted(unknown)[0])
    if not change.inertia_factor > 0:
        raise ParameterError(f"change {change.key!r}: inertia_factor = "
                             f"{change.inertia_factor!r} must be > 0")
    groups = []
    for g in grid.groups:
        kw = dict(change.groups.get(g.name, {}))
        if "params" in kw:
            kw["params"] = {**g.params, **kw["params"]}
        groups.append(dataclasses.replace(g, **kw) if kw else g)
    new = dataclasses.replace(grid, groups=tuple(groups))
    if change.d_sys is not None:
        new = dataclasses.replace(new, d_sys=float(change.d_sys))
    if change.inertia_factor != 1.0:
        h = new.h_sys
        new = dataclasses.replace(new, h_extra=new.h_extra + (change.inertia_factor - 1.0) * h)
    return new


def _flag(value, path, k: int) -> bool:
    if not isinstance(value, bool):
        raise ParameterError(f"{path}: [[group]] {k + 1}: frequency_response = {value!r} must be "
                             "true or false")
    return value


def add_group_response(b: ModelBuilder, g: GenerationGroup, domega):
    """Add group ``g``'s governor/turbine states; return its power deviation on the system base.

    Builds the group's model (the diagrams are in
    :class:`vsps_toolbox.models.GenerationGroup`) with its standard parameters
    (:meth:`GenerationGroup.standard_params`), started at the dispatch (``p0 =
    dispatch/capacity``; the absolute limits, e.g. TGOV1's ``VMIN .. VMAX``, become
    deviations from it), and declares the output ``dP[name]``. A group that does not respond
    (wind, solar, or ``frequency_response=False``) adds nothing.

    Parameters
    ----------
    b : ModelBuilder
        The model being built.
    g : GenerationGroup
        The group.
    domega : casadi.SX
        The grid's frequency deviation ``omega_pcc - 1``, pu.

    Returns
    -------
    casadi.SX or float
        ``dP_j``: the group's power deviation from its dispatch, pu of the 100 MVA system
        base (its capacity/100 times the block's output); ``0.0`` for a group that does not
        respond.

    Examples
    --------
    >>> import numpy as np
    >>> from vsps_toolbox.models import GenerationGroup, ModelBuilder
    >>> from vsps_toolbox.models.grid import add_group_response
    >>> b = ModelBuilder("group")
    >>> g = GenerationGroup("nuclear", "steam_reheat", 800.0, 700.0)
    >>> dp = add_group_response(b, g, b.input("domega"))
    >>> m = b.build()
    >>> m.states, m.outputs
    (['tgov_v[nuclear]', 'tgov_z[nuclear]'], ['dP[nuclear]'])
    >>> _, _, A, B, C, D = m.linearization(m.x0, m.u0)
    >>> round((D - C @ np.linalg.solve(A, B)).item(), 4)  # -(800/100)/r on 100 MVA
    -160.0
    """
    scale = g.capacity_mw / SYSTEM_BASE_MVA
    tag = signal_tag(g.name)
    p0 = g.dispatch_mw / g.capacity_mw
    if not g.responds:
        return 0.0
    if g.model == "low_order_reheat":
        dp = low_order_reheat(b, tag, domega, g.value("r"), g.value("k_m"), g.value("f_h"),
                              g.value("t_r"))
    else:
        block = {"TGOV1": tgov1, "IEEEG1": ieeeg1, "HYGOV": hygov, "GAST": gast,
                 "DROOP": converter_droop}[g.model]
        dp = block(b, tag, domega, p0=p0, **g.standard_params())
        if g.model == "HYGOV":
            dp = dp - p0  # HYGOV gives the absolute mechanical power
    b.output(f"dP{tag}", dp * scale)
    return dp * scale
