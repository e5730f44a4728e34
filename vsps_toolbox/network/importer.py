"""Import a single-bus grid equivalent from a full network case, through ANDES.

:func:`import_grid` loads a PSS/E case (``.raw`` with its ``.dyr``) or an ANDES case
(``.xlsx``, ``.json``) with ANDES (an optional dependency: ``pip install
"vsps-toolbox[grid]"``), solves its power flow and turns its synchronous machines and their
governors into the :class:`~vsps_toolbox.models.GridParameters` of the single-bus equivalent:

* every synchronous machine (ANDES's ``SynGen`` group: ``GENROU``, ``GENCLS``) keeps its
  inertia (``H`` on its MVA base ``Sn``) and its dispatch from the solved power flow;
* its governor (``TGOV1``, ``IEEEG1``, ``HYGOV``, ``GAST``) becomes a generation group of the
  same kind with the file's parameters, per unit of the governor's base (ANDES's ``Tn`` if
  nonzero, else the machine's ``Sn``; for ``IEEEG1`` without ``Tn`` the sum of both shafts'
  machines), which is the group's capacity;
* ``TGOV1N`` is imported as ``TGOV1`` (:data:`EQUIVALENT_GOVERNORS`: the same model while
  its references are constant);
* a machine without a governor, or with one the toolbox does not model (``IEESGO``,
  ``HYGOV4``, ...), holds its output (``frequency_response=False``) and keeps its inertia;
  one dispatched above its MVA base (ANDES's default ``Sn`` of 100 MVA where the case gives
  none) gets its dispatch as its capacity, with a note; converter-interfaced sources
  (``REGCA1``, ``PVD1``, ...) hold their output and have no inertia: they are reported,
  not modelled;
* a power flow that needs more than ANDES's default Newton-Raphson iterations is solved
  again with more (:func:`solve_power_flow`), with a note; ZIP loads are counted in the load
  at their power-flow value, with a note;
* the load damping ``d_sys`` is the machines' damping ``sum(D_i Sn_i) / 100`` (ANDES's
  constant-power loads have none) plus an optional ``load_damping``.

All powers of the result are in MW, inertia in MW s; ``d_sys`` and ``H_sys`` on the 100 MVA
system base (:data:`vsps_toolbox.params.bases.SYSTEM_BASE_MVA`).
"""

from __future__ import annotations

import logging
import math
import re
import warnings
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from ..errors import ParameterError, ParameterFileError
from ..models.grid import MODELS, GenerationGroup, GridParameters
from ..params.bases import SYSTEM_BASE_MVA

__all__ = ["GridImport", "import_grid", "load_case", "solve_power_flow", "captured_log",
           "MACHINE_MODELS", "SUPPORTED_GOVERNORS", "EQUIVALENT_GOVERNORS",
           "POWER_FLOW_ITERATIONS"]

#: ANDES governor models imported as the toolbox's kind of the same name.
SUPPORTED_GOVERNORS = ("TGOV1", "IEEEG1", "HYGOV", "GAST")
#: ANDES governor models imported as a supported one because they are the same model: ANDES's
#: ``TGOV1N`` sums ``pref`` and ``paux`` after the droop gain instead of before it, which
#: gives the same mechanical power while the references are constant (as in a load step).
EQUIVALENT_GOVERNORS = {"TGOV1N": "TGOV1"}
#: ANDES synchronous-machine models with an inertia the importer reads.
MACHINE_MODELS = ("GENROU", "GENCLS", "GENSAL")
#: ANDES groups of converter-interfaced sources (reported as fixed output, no inertia).
_CONVERTER_GROUPS = ("RenGen", "DG")


def _andes():
    """The ``andes`` module, quiet (log level CRITICAL, no log file); or a clear error."""
    try:
        import andes
    except ImportError:
        raise ParameterError('the grid import needs ANDES: pip install "vsps-toolbox[grid]"') \
            from None
    andes.config_logger(stream_level=50, file=False)
    return andes


@contextmanager
def captured_log() -> Iterator[list[str]]:
    """Collect ANDES's warning and error messages while the block runs, and silence the
    numerical warnings of its generated code (``invalid value encountered in sqrt``).

    Yields
    ------
    list of str
        The messages of level WARNING and above logged by ``andes`` inside the block (filled
        as they are logged).

    Examples
    --------
    >>> import logging
    >>> from vsps_toolbox.network.importer import captured_log
    >>> with captured_log() as log:
    ...     logging.getLogger("andes").warning("GGOV1 read as TGOV1")
    >>> log
    ['GGOV1 read as TGOV1']
    """
    messages: list[str] = []

    class _Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            messages.append(record.getMessage())

    handler = _Keep(level=logging.WARNING)
    logger = logging.getLogger("andes")
    logger.addHandler(handler)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            warnings.filterwarnings("ignore", module=r"andes(\.|$)")  # its pandas deprecations
            yield messages
    finally:
        logger.removeHandler(handler)


def _dyr_records(path: Path) -> list[str]:
    """The model names of a PSS/E ``.dyr`` file's records (``'GENROU'``, ``'GGOV1'``)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise ParameterFileError(f"{path}: cannot read it ({exc})") from None
    return re.findall(r"^\s*\d+\s+'\s*([A-Za-z0-9_]+)\s*'", text, flags=re.MULTILINE)


def load_case(case, dyr=None, *, setup: bool = True):
    """Load a network case with ANDES, quietly, writing no file.

    Parameters
    ----------
    case : str or os.PathLike
        A PSS/E ``.raw`` file, or an ANDES ``.xlsx`` or ``.json`` case.
    dyr : str or os.PathLike, optional
        The PSS/E ``.dyr`` file of a ``.raw`` case (default None).
    setup : bool, optional
        Set the system up (default True); ``False`` leaves it open for devices to be added
        (ANDES's ``Alter`` events).

    Returns
    -------
    tuple of (andes.System, list of str)
        The system and notes on what ANDES skipped or mapped (records it does not support,
        ``GGOV1`` read as ``TGOV1``).

    Raises
    ------
    ParameterError
        If ANDES is not installed, or a ``.dyr`` is given with a case that is not ``.raw``.
    ParameterFileError
        If a file does not exist, its format is unknown, or ANDES cannot read it (for a
        ``.dyr``: not one machine record in it is read).

    Examples
    --------
    >>> import andes
    >>> from vsps_toolbox.network.importer import load_case
    >>> ss, notes = load_case(andes.get_case("ieee14/ieee14.raw"), andes.get_case("ieee14/ieee14.dyr"))
    >>> ss.Bus.n, ss.GENROU.n
    (14, 5)
    """
    andes = _andes()
    path = Path(case)
    files = [path] + ([Path(dyr)] if dyr is not None else [])
    for p in files:
        if not p.is_file():
            raise ParameterFileError(f"{p}: no such file")
    suffix = path.suffix.lower()
    if suffix not in (".raw", ".xlsx", ".json"):
        raise ParameterFileError(f"{path}: unknown case format {path.suffix!r}; valid: a PSS/E "
                                 ".raw (with its .dyr), an ANDES .xlsx or .json")
    if dyr is not None and suffix != ".raw":
        raise ParameterError(f"dyr = {str(dyr)!r}: a .dyr file goes with a PSS/E .raw case, "
                             f"not with {path.name}")
    notes: list[str] = []
    records = _dyr_records(Path(dyr)) if dyr is not None else []
    if "GGOV1" in records:
        notes.append("ANDES reads a .dyr GGOV1 as TGOV1 with only R copied (the other "
                     "parameters take ANDES's defaults)")
    with captured_log() as log:
        try:
            ss = andes.load(str(path), addfile=str(dyr) if dyr is not None else None,
                            setup=setup, no_output=True, default_config=True)
        except Exception as exc:  # ANDES's parsers raise anything on a malformed file
            name = path.name if dyr is None else f"{path.name} + {Path(dyr).name}"
            raise ParameterFileError(f"{name}: ANDES cannot read it ({type(exc).__name__}: "
                                     f"{exc})") from None
    if ss is None:
        why = "; ".join(m for m in log if m) or "unknown format"
        raise ParameterFileError(f"{path}: ANDES cannot read it ({why})")
    skipped = [m for m in log if "not yet supported" in m]
    notes += [f"ANDES skipped records: {m.split(':', 1)[-1].strip()}" for m in skipped]
    if dyr is not None and not any(ss.models[m].n for m in ss.SynGen.models):
        why = "; ".join(skipped) or "no record read"
        raise ParameterFileError(f"{dyr}: ANDES reads no machine record from it ({why})")
    return ss, notes


#: ANDES's Newton-Raphson iteration limits tried in turn: its default (25), then more for
#: a case that converges slowly (NORDIC 44 needs 26).
POWER_FLOW_ITERATIONS = (25, 200)


def solve_power_flow(ss, name: str) -> list[str]:
    """Solve a loaded case's power flow with ANDES, retrying a slow case with more
    Newton-Raphson iterations (:data:`POWER_FLOW_ITERATIONS`).

    Parameters
    ----------
    ss : andes.System
        A case set up by :func:`load_case`.
    name : str
        The case's name, for the messages.

    Returns
    -------
    list of str
        A note when the case needed more than ANDES's default iterations (how many), else
        empty.

    Raises
    ------
    ParameterFileError
        If the power flow does not converge within the largest limit.

    Examples
    --------
    .. skip: start if(__import__("importlib.util").util.find_spec("andes") is None, reason="needs ANDES")

    >>> import andes
    >>> from vsps_toolbox.network.importer import load_case, solve_power_flow
    >>> ss, _ = load_case(andes.get_case("ieee14/ieee14.raw"), andes.get_case("ieee14/ieee14.dyr"))
    >>> solve_power_flow(ss, "ieee14.raw")  # within ANDES's default iterations: no note
    []
    >>> ss.PFlow.converged
    True

    .. skip: end
    """
    cfg = ss.PFlow.config
    default = cfg.max_iter
    limits = [int(default)] + [n for n in POWER_FLOW_ITERATIONS[1:] if n > int(default)]
    try:
        for limit in limits:
            cfg.max_iter = limit
            with captured_log():
                converged = ss.PFlow.run()
            # ANDES can report a diverged Newton-Raphson (a singular Jacobian, NaN mismatch)
            # as converged: the solution must be finite
            if converged and ss.PFlow.converged and _finite(ss.dae.y):
                return [] if limit == limits[0] else [
                    f"{name}: the power flow converged in {ss.PFlow.niter} Newton-Raphson "
                    f"iterations, more than ANDES's default {limits[0]} (retried with a "
                    f"limit of {limit})"]
    finally:
        cfg.max_iter = default
    raise ParameterFileError(f"{name}: the power flow does not converge (ANDES, "
                             f"{ss.PFlow.niter} Newton-Raphson iterations, limit {limits[-1]})")


def _finite(values) -> bool:
    return all(math.isfinite(float(v)) for v in values)


def _zip_notes(ss) -> list[str]:
    """ZIP loads (ANDES ``ZIP`` on a ``PQ``): counted, as constant power, in the load."""
    if "ZIP" not in ss.models or not ss.ZIP.n:
        return []
    on = [(ss.ZIP.idx.v[i], ss.ZIP.pq.v[i]) for i in range(ss.ZIP.n) if ss.ZIP.u.v[i]]
    if not on:
        return []
    return [f"ZIP load{'s' if len(on) > 1 else ''} "
            + ", ".join(f"{z} (on {pq})" for z, pq in on)
            + ": counted in the load at their power-flow value; the single-bus equivalent "
              "has no voltage, so their voltage dependence is not modelled"]


def _py(x):
    """A numpy scalar as the Python value (idx values are int, float or str)."""
    if hasattr(x, "item"):
        x = x.item()
    if isinstance(x, float) and x.is_integer():
        return int(x)
    return x


def _missing(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def _value(mdl, name: str, i: int) -> float:
    """Parameter ``name`` of device ``i`` as given in the file (ANDES's ``vin``, else ``v``)."""
    p = getattr(mdl, name)
    arr = p.vin if getattr(p, "vin", None) is not None else p.v
    return float(arr[i])


def _group_name(model: str, idx) -> str:
    """A signal-tag-safe name from a machine's idx (``GENROU_3``)."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", str(idx))
    return s if s and not s.isdigit() and s[0].isalpha() else f"{model}_{s}"


@dataclass
class _Unit:
    """One governed unit (a machine, or an IEEEG1's two shafts) before aggregation."""

    machines: list[dict]
    kind: str              # our kind; TGOV1 (unused parameters) for a fixed-output unit
    capacity_mw: float
    params: dict[str, float]
    responds: bool
    reason: str            # governor model, "none" (no governor) or the unsupported model

    @property
    def dispatch_mw(self) -> float:
        return sum(m["dispatch_mw"] for m in self.machines)

    @property
    def inertia_mws(self) -> float:
        return sum(m["h_s"] * m["mva"] for m in self.machines)

    @property
    def buses(self) -> tuple[int, ...]:
        out = []
        for m in self.machines:
            try:
                out.append(int(m["bus"]))
            except (TypeError, ValueError):
                pass
        return tuple(sorted(set(out)))

    @property
    def key(self) -> tuple:
        if self.responds:
            return (self.kind, tuple(sorted(self.params.items())), True)
        return ("fixed", self.reason, False)

    def group(self, name: str) -> GenerationGroup:
        return GenerationGroup(name, self.kind, self.capacity_mw, self.dispatch_mw,
                               h_s=self.inertia_mws / self.capacity_mw, buses=self.buses,
                               params=dict(self.params) if self.responds else {},
                               frequency_response=self.responds)


@dataclass(frozen=True)
class GridImport:
    """A network case imported as a single-bus grid equivalent (:func:`import_grid`).

    Parameters
    ----------
    grid : GridParameters
        The single-bus equivalent: one group per governor model and parameter set (or per
        machine), ``d_sys`` on the 100 MVA system base.
    machines : list of dict
        Per synchronous machine: ``idx`` (ANDES's), ``bus``, ``model`` (``GENROU``, ...),
        ``governor`` (ANDES model or None), ``governor_idx``, ``mva`` (``Sn``, MVA),
        ``h_s`` (``H``, s on ``Sn``), ``d`` (``D``, pu on ``Sn``), ``dispatch_mw`` (the solved
        power flow's, MW) and ``group`` (the group it is in).
    unsupported : list of dict
        Machines whose governor the toolbox does not model: ``machine``, ``model`` (the
        governor's), ``governor_idx``, ``mva``, ``dispatch_mw``; each held at its output.
    converters : list of dict
        Sources without an imported model: converter-interfaced (``RenGen``, ``DG``) and
        static generators without a dynamic model: ``idx``, ``model``, ``bus``, ``mva``,
        ``dispatch_mw``; all held at their output, without inertia.
    nominal_hz : float
        The case's nominal frequency, Hz (ANDES's ``config.freq``).
    total_load_mw : float
        The constant-power loads (ANDES ``PQ``), MW.
    total_generation_mw : float
        All generators' output in the solved power flow, MW (load plus losses).
    inertia_mws : float
        ``sum(H_i Sn_i)`` of the synchronous machines, MW s.
    source : tuple of str
        The case's file names.
    notes : tuple of str, optional
        What ANDES skipped or mapped, and how the import treated special cases.

    Examples
    --------
    .. skip: start if(__import__("importlib.util").util.find_spec("andes") is None, reason="needs ANDES")

    >>> import andes
    >>> from vsps_toolbox.network.importer import import_grid
    >>> imp = import_grid(andes.get_case("ieee14/ieee14.raw"), andes.get_case("ieee14/ieee14.dyr"))
    >>> [g.name for g in imp.grid.groups], imp.grid.h_sys  # H_sys in s on 100 MVA
    (['TGOV1_1', 'IEEEG1_1'], 25.5)
    >>> print(imp.summary())  # doctest: +ELLIPSIS
    ieee14.raw + ieee14.dyr: 5 synchronous machines (GENROU 5), 60 Hz
    ...

    .. skip: end
    """

    grid: GridParameters
    machines: list[dict]
    unsupported: list[dict]
    converters: list[dict]
    nominal_hz: float
    total_load_mw: float
    total_generation_mw: float
    inertia_mws: float
    source: tuple[str, ...]
    notes: tuple[str, ...] = field(default=())

    @property
    def h_sys(self) -> float:
        """Inertia constant of the machines, s on the 100 MVA system base."""
        return self.inertia_mws / SYSTEM_BASE_MVA

    def summary(self) -> str:
        """A few lines for a user: counts, MW, inertia, ``H_sys``, ``d_sys``, groups.

        Returns
        -------
        str
            The summary, one fact per line.
        """
        models = Counter(m["model"] for m in self.machines)
        govs = Counter(m["governor"] or "none" for m in self.machines)
        lines = [
            f"{' + '.join(self.source)}: {len(self.machines)} synchronous machines ("
            + ", ".join(f"{k} {v}" for k, v in models.items()) + f"), {self.nominal_hz:g} Hz",
            f"load {self.total_load_mw:.2f} MW, generation {self.total_generation_mw:.2f} MW "
            f"(losses {self.total_generation_mw - self.total_load_mw:.2f} MW)",
            f"inertia {self.inertia_mws:.6g} MW s: H_sys = {self.h_sys:.4g} s on 100 MVA; "
            f"d_sys = {self.grid.d_sys:.4g} pu on 100 MVA",
            "governors: " + ", ".join(f"{k} {v}" for k, v in govs.items()),
            "groups: " + "; ".join(
                f"{g.name} ({g.model if g.frequency_response else 'fixed output'}, "
                f"{g.capacity_mw:.6g} MW, dispatch {g.dispatch_mw:.6g} MW, h_s {g.h_s:.4g} s)"
                for g in self.grid.groups),
        ]
        if self.unsupported:
            lines.append("unsupported governors (held at their output): " + ", ".join(
                f"{u['model']} on {u['machine']} ({u['mva']:g} MVA)" for u in self.unsupported))
        if self.converters:
            lines.append("without inertia or response (held at their output): " + ", ".join(
                f"{c['model']} {c['idx']} at bus {c['bus']} ({c['dispatch_mw']:.4g} MW)"
                for c in self.converters))
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def import_grid(case, dyr=None, *, aggregate: Literal["model", "machine"] = "model",
                unsupported: Literal["fixed", "error"] = "fixed",
                load_damping: float = 0.0) -> GridImport:
    """Import a network case as the single-bus grid equivalent, through ANDES.

    Loads the case (:func:`load_case`), solves its power flow and builds one
    :class:`~vsps_toolbox.models.GenerationGroup` per governor model and parameter set
    (``aggregate="model"``: capacity the sum of the governor bases, dispatch the sum of the
    dispatches, ``h_s = sum(H_i Sn_i) / capacity``) or per machine (``"machine"``). The
    governors' parameters are the file's, by their ANDES names, per unit of the governor's
    base (the group's capacity), limits absolute on it. An ``IEEEG1`` driving a second
    (low-pressure) machine (``syn2``) makes one group of both: its capacity is the governor's
    base and both shafts' power and inertia are the group's.

    Parameters
    ----------
    case : str or os.PathLike
        A PSS/E ``.raw`` file (with ``dyr``), or an ANDES ``.xlsx`` or ``.json`` case.
    dyr : str or os.PathLike, optional
        The PSS/E ``.dyr`` file of a ``.raw`` case (default None).
    aggregate : {"model", "machine"}, optional
        One group per (model, parameter set, frequency response), named ``TGOV1_1``,
        ``IEEEG1_1``, ``nogov_1`` (machines without a governor), ``IEESGO_1`` (an
        unsupported governor); or one group per machine, named from its idx (``GENROU_3``).
        Default ``"model"``.
    unsupported : {"fixed", "error"}, optional
        What to do with a governor the toolbox does not model: hold the machine at its
        output (``"fixed"``, the default: ``frequency_response=False``, inertia kept), or
        raise.
    load_damping : float, optional
        Frequency dependence of the load added to the machines' damping, pu power per pu
        frequency on the 100 MVA base (>= 0; default 0: ANDES's constant-power loads).

    Returns
    -------
    GridImport
        The grid, per-machine data, what was not modelled, and the case's totals.

    Raises
    ------
    ParameterError
        If ANDES is not installed, an option is not one of its values, ``load_damping`` is
        negative, the case has no synchronous machine, a governor is unsupported and
        ``unsupported="error"`` (naming the model, the machine and its MVA), or a machine's
        dispatch is outside what its group's model accepts (naming the machine).
    ParameterFileError
        If a file does not exist or ANDES cannot read it, or the power flow does not
        converge.

    Examples
    --------
    .. skip: start if(__import__("importlib.util").util.find_spec("andes") is None, reason="needs ANDES")

    >>> import andes
    >>> from vsps_toolbox.network.importer import import_grid
    >>> imp = import_grid(andes.get_case("kundur/kundur.raw"),
    ...                   andes.get_case("kundur/kundur_full.dyr"), aggregate="machine")
    >>> [(g.name, g.kind, g.capacity_mw, round(g.dispatch_mw, 1)) for g in imp.grid.groups][:2]
    [('GENROU_1', 'TGOV1', 900.0, 726.8), ('GENROU_2', 'TGOV1', 900.0, 700.0)]
    >>> round(imp.inertia_mws), round(imp.total_load_mw, 1)  # MW s, MW
    (22815, 2734.0)

    .. skip: end
    """
    if aggregate not in ("model", "machine"):
        raise ParameterError(f"aggregate = {aggregate!r}; valid: 'model', 'machine'")
    if unsupported not in ("fixed", "error"):
        raise ParameterError(f"unsupported = {unsupported!r}; valid: 'fixed', 'error'")
    if not (isinstance(load_damping, int | float) and 0 <= load_damping < math.inf):
        raise ParameterError(f"load_damping = {load_damping!r}: valid range [0, inf) pu on "
                             "100 MVA")
    ss, notes = load_case(case, dyr)
    source = tuple(Path(p).name for p in (case, dyr) if p is not None)
    notes += solve_power_flow(ss, " + ".join(source))
    notes += _zip_notes(ss)
    sb = float(ss.config.mva)
    machines, others = _machines(ss, sb)
    if not machines:
        raise ParameterError(f"{' + '.join(source)}: no synchronous machine (GENROU, GENCLS) "
                             "is in service" + ("; a PSS/E .raw needs its .dyr" if dyr is None
                                                and Path(case).suffix.lower() == ".raw" else ""))
    units, bad, unit_notes = _units(ss, machines)
    notes += unit_notes
    if bad and unsupported == "error":
        raise ParameterError("unsupported governor" + ("s" if len(bad) > 1 else "") + ": "
                             + ", ".join(f"{u['model']} on machine {u['machine']} "
                                         f"({u['mva']:g} MVA)" for u in bad)
                             + "; supported: " + ", ".join(SUPPORTED_GOVERNORS)
                             + " (unsupported='fixed' holds them at their output)")
    for u in units:  # each machine's dispatch against its own model's limits, before lumping
        try:
            u.group("check")
        except ParameterError as exc:
            names = ", ".join(str(m["idx"]) for m in u.machines)
            raise ParameterError(f"machine {names} ({u.reason}, {u.capacity_mw:g} MW base, "
                                 f"dispatch {u.dispatch_mw:.4g} MW): "
                                 f"{str(exc).split(': ', 1)[-1]}") from None
    groups = _aggregate(units, aggregate)
    d_sys = sum(m["d"] * m["mva"] for m in machines) / SYSTEM_BASE_MVA + float(load_damping)
    gen_mw = sum(float(mdl.p.v[i]) * float(mdl.u.v[i]) for mdl in ss.StaticGen.models.values()
                 for i in range(mdl.n)) * sb
    load_mw = float((ss.PQ.p0.v * ss.PQ.u.v).sum()) * sb if ss.PQ.n else 0.0
    return GridImport(
        grid=GridParameters(tuple(groups), d_sys=d_sys, frequency_hz=float(ss.config.freq)),
        machines=machines, unsupported=bad, converters=others,
        nominal_hz=float(ss.config.freq), total_load_mw=load_mw, total_generation_mw=gen_mw,
        inertia_mws=sum(m["h_s"] * m["mva"] for m in machines), source=source,
        notes=tuple(notes))


def _machines(ss, sb: float) -> tuple[list[dict], list[dict]]:
    """The in-service synchronous machines, and the other sources (converters, static)."""
    machines: list[dict] = []
    others: list[dict] = []
    covered: dict[Any, float] = {}
    for name, mdl in ss.SynGen.models.items():
        for i in range(mdl.n):
            gen = _py(mdl.gen.v[i])
            share = float(mdl.gammap.v[i]) if hasattr(mdl, "gammap") else 1.0
            covered[gen] = covered.get(gen, 0.0) + share
            if not mdl.u.v[i]:
                continue
            p_mw = float(ss.StaticGen.get(src="p", idx=gen, attr="v")) * share * sb
            if name not in MACHINE_MODELS:  # e.g. PLBVFU1, a playback source
                others.append(dict(idx=_py(mdl.idx.v[i]), model=name, bus=_py(mdl.bus.v[i]),
                                   mva=float(mdl.Sn.v[i]), dispatch_mw=p_mw))
                continue
            machines.append(dict(
                idx=_py(mdl.idx.v[i]), bus=_py(mdl.bus.v[i]), model=name, governor=None,
                governor_idx=None, mva=float(mdl.Sn.v[i]), h_s=float(mdl.M.vin[i]) / 2.0,
                d=float(mdl.D.vin[i]), dispatch_mw=p_mw, group=None))
    for gname in _CONVERTER_GROUPS:
        if gname not in ss.groups:
            continue
        for name, mdl in ss.groups[gname].models.items():
            for i in range(mdl.n):
                gen = _py(mdl.gen.v[i])
                share = float(mdl.gammap.v[i]) if hasattr(mdl, "gammap") else 1.0
                covered[gen] = covered.get(gen, 0.0) + share
                if mdl.u.v[i]:
                    p_mw = float(ss.StaticGen.get(src="p", idx=gen, attr="v")) * share * sb
                    others.append(dict(idx=_py(mdl.idx.v[i]), model=name,
                                       bus=_py(mdl.bus.v[i]), mva=float(mdl.Sn.v[i]),
                                       dispatch_mw=p_mw))
    for name, mdl in ss.StaticGen.models.items():  # generators without a dynamic model
        for i in range(mdl.n):
            idx = _py(mdl.idx.v[i])
            rest = 1.0 - covered.get(idx, 0.0)
            if mdl.u.v[i] and rest > 1e-6:
                others.append(dict(idx=idx, model=f"{name} (no dynamic model)",
                                   bus=_py(mdl.bus.v[i]), mva=float(mdl.Sn.v[i]),
                                   dispatch_mw=float(mdl.p.v[i]) * rest * sb))
    return machines, others


def _units(ss, machines: list[dict]) -> tuple[list[_Unit], list[dict], list[str]]:
    """Pair machines with their governors: governed units, unsupported governors, notes."""
    by_idx = {m["idx"]: m for m in machines}
    units: list[_Unit] = []
    bad: list[dict] = []
    notes: list[str] = []
    taken: dict[Any, str] = {}
    for name, mdl in ss.TurbineGov.models.items():
        for i in range(mdl.n):
            syn = _py(mdl.syn.v[i])
            if not mdl.u.v[i] or syn not in by_idx:
                continue
            gidx = _py(mdl.idx.v[i])
            shafts = [syn]
            syn2 = _py(mdl.syn2.v[i]) if "syn2" in mdl.params else None
            if not _missing(syn2) and syn2 in by_idx:
                shafts.append(syn2)
            for s in shafts:
                if s in taken:
                    raise ParameterError(f"machine {s} has two governors ({taken[s]} and "
                                         f"{name} {gidx}); the import needs one per machine")
                taken[s] = f"{name} {gidx}"
                by_idx[s]["governor"], by_idx[s]["governor_idx"] = name, gidx
            members = [by_idx[s] for s in shafts]
            kind = EQUIVALENT_GOVERNORS.get(name, name)
            if kind in SUPPORTED_GOVERNORS:
                params = {k: _value(mdl, k, i) for k in MODELS[kind]}
                units.append(_Unit(members, kind, float(mdl.Sn.v[i]), params, True, name))
                if kind != name:
                    notes.append(f"{name} {gidx}: imported as {kind}, the same model while its "
                                 "references are constant (ANDES sums them after the gain)")
                if name == "IEEEG1" and abs(float(mdl.Sn.v[i]) - float(ss.config.mva)) > 1e-9:
                    notes.append(f"IEEEG1 {gidx}: ANDES applies UO, UC (pu/s) on its "
                                 f"{float(ss.config.mva):g} MVA system base, not on the "
                                 f"governor's {float(mdl.Sn.v[i]):g} MVA: its valve rate limits "
                                 f"are {float(mdl.Sn.v[i]) / float(ss.config.mva):g} times "
                                 "tighter than the file's (imported as the file gives them)")
                if len(shafts) > 1:
                    notes.append(f"{name} {gidx} drives {shafts[0]} (HP) and {shafts[1]} (LP): "
                                 f"one group of {float(mdl.Sn.v[i]):g} MW (the governor's "
                                 "base), both shafts' power and inertia")
            else:
                bad.append(dict(machine=syn, model=name, governor_idx=gidx,
                                mva=sum(m["mva"] for m in members),
                                dispatch_mw=sum(m["dispatch_mw"] for m in members)))
                units.append(_Unit(members, "TGOV1", sum(m["mva"] for m in members), {},
                                   False, name))
    for m in machines:
        if m["idx"] not in taken:
            units.append(_Unit([m], "TGOV1", m["mva"], {}, False, "none"))
    for u in units:  # a held machine above its MVA base (e.g. ANDES's default Sn = 100)
        if not u.responds and u.dispatch_mw > u.capacity_mw:
            names = ", ".join(str(m["idx"]) for m in u.machines)
            notes.append(f"machine {names} (governor: {u.reason}) is dispatched at "
                         f"{u.dispatch_mw:.4g} MW, above its {u.capacity_mw:g} MVA base: it "
                         "holds its output, so its group's capacity is taken as its dispatch")
            u.capacity_mw = u.dispatch_mw
    order = {id(m): k for k, m in enumerate(machines)}
    units.sort(key=lambda u: order[id(u.machines[0])])  # in the case's order of machines
    return units, bad, notes


def _aggregate(units: list[_Unit], aggregate: str) -> list[GenerationGroup]:
    """Lump the units into groups (by key, or one per unit) and name them."""
    if aggregate == "machine":
        names: set[str] = set()
        groups = []
        for u in units:
            first = u.machines[0]
            name = base = _group_name(first["model"], first["idx"])
            k = 2
            while name in names:
                name, k = f"{base}_{k}", k + 1
            names.add(name)
            for m in u.machines:
                m["group"] = name
            groups.append(u.group(name))
        return groups
    lumps: dict[tuple, list[_Unit]] = {}
    for u in units:
        lumps.setdefault(u.key, []).append(u)
    count: Counter[str] = Counter()
    groups = []
    for key, members in lumps.items():
        prefix = key[0] if key[2] else ("nogov" if key[1] == "none" else key[1])
        count[prefix] += 1
        name = f"{prefix}_{count[prefix]}"
        first = members[0]
        lump = _Unit([m for u in members for m in u.machines], first.kind,
                     sum(u.capacity_mw for u in members), first.params, first.responds,
                     first.reason)
        for m in lump.machines:
            m["group"] = name
        try:
            groups.append(lump.group(name))
        except ParameterError as exc:  # each unit passed alone: should not happen
            raise ParameterError(f"group {name} (machines "
                                 f"{', '.join(str(m['idx']) for m in lump.machines)}): "
                                 f"{exc}") from None
    return groups
