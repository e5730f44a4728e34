"""The full-network reference: ANDES's time-domain simulation against the single-bus equivalent.

:func:`andes_load_step` runs ANDES's own simulation of a network case (every machine, exciter,
line and governor) for a load step; :func:`single_bus_load_step` runs the toolbox's
single-bus equivalent of a grid (no pumped-storage unit) for the same step; :func:`compare`
imports the case (:func:`vsps_toolbox.network.importer.import_grid`), runs both and
tabulates the nadir, its time and the deviation at the end. Frequencies are in Hz, times in
s, steps in MW. ANDES is an optional dependency (``pip install "vsps-toolbox[grid]"``).

In ANDES the loads are made constant-power (``PQ`` with ``p2p = q2q = 1``: ANDES's default
turns them into constant impedances for the simulation, which would make the step at
``Ppf`` do nothing), and the events shipped with the case (``Toggle``, ``Fault``,
``Alter``) are disabled: the load step is the only disturbance. The step is an ANDES
``Alter`` on the loads' ``Ppf``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import ParameterError, ParameterFileError
from ..models import build_plant
from ..models.grid import GridParameters
from ..simulation import LoadStep, Scenario, SimulationError, simulate
from .importer import (
    MACHINE_MODELS,
    GridImport,
    captured_log,
    import_grid,
    load_case,
    solve_power_flow,
)

__all__ = ["NetworkResponse", "Comparison", "andes_load_step", "single_bus_load_step",
           "compare"]

#: The idx prefix of the load-step events this module adds to an ANDES case.
_STEP_IDX = "vsps_step_"


@dataclass(frozen=True, eq=False)
class NetworkResponse:
    """A frequency response to a load step: the centre-of-inertia frequency and each machine's.

    Parameters
    ----------
    t : ndarray
        Times, s.
    f_coi_hz : ndarray
        Centre-of-inertia frequency, Hz: the machines' speeds weighted by their ``2 H Sn``
        (ANDES), or the single-bus equivalent's grid frequency.
    nominal_hz : float
        Nominal frequency, Hz.
    machine_f_hz : dict, optional
        Per machine (by its ANDES idx), its speed as a frequency, Hz; empty for the
        single-bus equivalent.
    label : str, optional
        What was simulated, for tables and legends.
    delivered_mw : float, optional
        How much more the machines delivered at the end than before the step, MW (ANDES: the
        step plus the change of the network's losses); None for the single-bus equivalent,
        which has no network (it delivers the step).

    Examples
    --------
    >>> import numpy as np
    >>> from vsps_toolbox.network.reference import NetworkResponse
    >>> t = np.linspace(0.0, 10.0, 101)
    >>> r = NetworkResponse(t, 60.0 - 0.1 * t * np.exp(1.0 - t), 60.0)
    >>> round(r.nadir_hz, 4), round(r.t_nadir, 1), round(r.deviation_at(2.0), 4)
    (-0.1, 1.0, -0.0736)
    """

    t: np.ndarray
    f_coi_hz: np.ndarray
    nominal_hz: float
    machine_f_hz: dict = field(default_factory=dict)
    label: str = ""
    delivered_mw: float | None = None

    @property
    def deviation_hz(self) -> np.ndarray:
        """``f_coi_hz - nominal_hz``, Hz."""
        return np.asarray(self.f_coi_hz, float) - self.nominal_hz

    @property
    def _k_nadir(self) -> int:
        return int(np.argmax(np.abs(self.deviation_hz)))

    @property
    def nadir_hz(self) -> float:
        """The largest deviation of the COI frequency from nominal, Hz, signed (negative for
        a load increase: the nadir)."""
        return float(self.deviation_hz[self._k_nadir])

    @property
    def t_nadir(self) -> float:
        """When the COI frequency reaches :attr:`nadir_hz`, s."""
        return float(self.t[self._k_nadir])

    def deviation_at(self, t: float) -> float:
        """The COI frequency's deviation from nominal at time ``t`` (interpolated), Hz.

        Parameters
        ----------
        t : float
            Time, s, within the simulated span.

        Returns
        -------
        float
            ``f_coi(t) - nominal``, Hz.

        Raises
        ------
        ParameterError
            If ``t`` is outside the simulated span.
        """
        t0, t1 = float(self.t[0]), float(self.t[-1])
        if not t0 - 1e-9 <= t <= t1 + 1e-9:
            raise ParameterError(f"t = {t!r} s is outside the simulated span [{t0:g}, {t1:g}] s")
        return float(np.interp(t, self.t, self.deviation_hz))


def _check_step(step_mw, t_step, t_end) -> None:
    if not (isinstance(step_mw, int | float) and math.isfinite(step_mw)):
        raise ParameterError(f"step_mw = {step_mw!r} must be a finite number of MW")
    if not (isinstance(t_end, int | float) and 0 < t_end < math.inf):
        raise ParameterError(f"t_end = {t_end!r}: valid range (0, inf) s")
    if not (isinstance(t_step, int | float) and 0 <= t_step < t_end):
        raise ParameterError(f"t_step = {t_step!r}: valid range [0, t_end = {t_end:g}) s")


def _step_targets(ss, step_mw: float, bus) -> list[tuple]:
    """The PQ loads (idx) and their share of the step, pu on ANDES's system base."""
    pq = ss.PQ
    on = [i for i in range(pq.n) if pq.u.v[i]]
    if bus is not None:
        on = [i for i in on if pq.bus.v[i] == bus or str(pq.bus.v[i]) == str(bus)]
        if not on:
            buses = sorted({pq.bus.v[i] for i in range(pq.n) if pq.u.v[i]}, key=str)
            raise ParameterError(f"bus = {bus!r} has no load (PQ) in service; buses with "
                                 f"loads: {', '.join(str(b) for b in buses)}")
    if not on:
        raise ParameterError("the case has no load (PQ) in service to step")
    p = np.array([float(pq.p0.v[i]) for i in on])
    w = p / p.sum() if p.sum() > 0 else np.full(len(on), 1.0 / len(on))
    dp = step_mw / float(ss.config.mva)
    return [(pq.idx.v[i], float(dp * wk)) for i, wk in zip(on, w, strict=True)]


def andes_load_step(case, dyr=None, *, step_mw: float, bus=None, t_step: float = 1.0,
                    t_end: float = 20.0) -> NetworkResponse:
    """ANDES's time-domain simulation of a network case after a load step.

    The loads are constant power, the case's own events are disabled, and the step of
    ``step_mw`` is added at ``t_step`` to the load(s) at ``bus`` (all loads if None, in
    proportion to their power), through ANDES's ``Alter`` on ``PQ.Ppf``. ANDES's default
    integration (implicit trapezoid, fixed step 1/30 s) is kept. Nothing is printed or
    written.

    Parameters
    ----------
    case : str or os.PathLike
        A PSS/E ``.raw`` file (with ``dyr``), or an ANDES ``.xlsx`` or ``.json`` case.
    dyr : str or os.PathLike, optional
        The PSS/E ``.dyr`` file of a ``.raw`` case (default None).
    step_mw : float
        The load step, MW (positive: more load).
    bus : int or str, optional
        The bus (ANDES's idx, the PSS/E bus number) of the load(s) to step; default None:
        every load, in proportion to its power.
    t_step : float, optional
        When the step happens, s (default 1).
    t_end : float, optional
        The simulated time, s (default 20).

    Returns
    -------
    NetworkResponse
        The COI frequency (the machines' speeds weighted by ``M = 2 H Sn``) and each
        machine's, Hz.

    Raises
    ------
    ParameterError
        If ANDES is not installed, an argument is out of range, or ``bus`` has no load.
    ParameterFileError
        If the case cannot be read, set up, or its power flow does not converge.
    SimulationError
        If ANDES's simulation stops before ``t_end``.

    Examples
    --------
    .. skip: start if(__import__("importlib.util").util.find_spec("andes") is None, reason="needs ANDES")

    >>> import andes
    >>> from vsps_toolbox.network.reference import andes_load_step
    >>> r = andes_load_step(andes.get_case("ieee14/ieee14.raw"), andes.get_case("ieee14/ieee14.dyr"),
    ...                     step_mw=11.185, bus=3)
    >>> round(r.nadir_hz, 4), round(r.t_nadir, 2), sorted(r.machine_f_hz)[:2]
    (-0.1174, 3.03, ['GENROU_1', 'GENROU_2'])

    .. skip: end
    """
    _check_step(step_mw, t_step, t_end)
    ss, _ = load_case(case, dyr, setup=False)
    name = Path(case).name
    if not any(ss.models[m].n for m in MACHINE_MODELS if m in ss.models):
        raise ParameterError(f"{name}: no synchronous machine (GENROU, GENCLS) to simulate"
                             + ("; a PSS/E .raw needs its .dyr" if dyr is None else ""))
    if "ZIP" in ss.models and any(ss.ZIP.u.v[i] for i in range(ss.ZIP.n)):
        zips = [f"{ss.ZIP.idx.v[i]} on {ss.ZIP.pq.v[i]}" for i in range(ss.ZIP.n)
                if ss.ZIP.u.v[i]]
        raise ParameterError(f"{name}: ZIP loads ({', '.join(zips)}) are voltage-dependent; "
                             "the reference simulation makes every load constant power to "
                             "compare with the single-bus equivalent: remove the ZIP records")
    for k, (pq, dp) in enumerate(_step_targets(ss, float(step_mw), bus)):
        ss.add("Alter", dict(idx=f"{_STEP_IDX}{k}", t=float(t_step), model="PQ", dev=pq,
                             src="Ppf", attr="v", method="+", amount=dp))
    with captured_log() as log:
        ok = ss.setup()
    if not ok:
        raise ParameterFileError(f"{name}: ANDES cannot set the case up ({'; '.join(log)})")
    for ev in ("Toggle", "Fault", "Alter"):  # the case's own events: off
        mdl = ss.models[ev]
        for i in range(mdl.n):
            if not str(mdl.idx.v[i]).startswith(_STEP_IDX):
                mdl.u.v[i] = 0
    cfg = ss.PQ.config
    cfg.p2p, cfg.p2i, cfg.p2z, cfg.q2q, cfg.q2i, cfg.q2z = 1.0, 0.0, 0.0, 1.0, 0.0, 0.0
    solve_power_flow(ss, name)
    ss.TDS.config.tf = float(t_end)
    ss.TDS.config.no_tqdm = 1
    with captured_log() as log:
        ss.TDS.run()
    t_reached = float(ss.dae.t)
    # ANDES's exit code can flag a run that did reach tf (a last time of tf - 1 ulp), and a
    # failed initialization leaves t at 0: judge by the time reached
    if not t_reached >= float(t_end) - 1e-6:
        why = "; ".join(m for m in log if m)[:300] or f"exit code {ss.exit_code}"
        raise SimulationError(f"{name}: ANDES's simulation stopped at t = {t_reached:.4g} s "
                              f"of {t_end:g} s ({why})", t=t_reached)
    t = np.asarray(ss.dae.ts.t, float)
    x = np.asarray(ss.dae.ts.x, float)
    f0 = float(ss.config.freq)
    y = np.asarray(ss.dae.ts.y, float)
    before = max(int(np.searchsorted(t, t_step)) - 1, 0)  # the last sample before the step
    num = np.zeros(len(t))
    den = 0.0
    delivered = 0.0
    machines: dict = {}
    for mdl in ss.SynGen.models.values():
        if not mdl.n or not hasattr(mdl, "omega") or not hasattr(mdl, "M"):
            continue
        if hasattr(mdl, "Pe"):  # system-base pu
            pe = y[:, mdl.Pe.a] * np.asarray(mdl.u.v, float)
            delivered += float(np.sum(pe[-1] - pe[before])) * float(ss.config.mva)
        w = x[:, mdl.omega.a]
        m = np.asarray(mdl.M.v, float) * np.asarray(mdl.u.v, float)
        num += w @ m
        den += m.sum()
        for j in range(mdl.n):
            if mdl.u.v[j]:
                machines[mdl.idx.v[j]] = w[:, j] * f0
    if not den > 0:
        raise ParameterError(f"{name}: no synchronous machine in service to weigh the "
                             "centre-of-inertia frequency")
    return NetworkResponse(t, num / den * f0, f0, machines, label=f"ANDES {name}",
                           delivered_mw=delivered)


def single_bus_load_step(grid: GridParameters, *, step_mw: float, t_step: float = 1.0,
                         t_end: float = 20.0, nominal_hz: float = 60.0) -> NetworkResponse:
    """The toolbox's single-bus equivalent of ``grid`` (no pumped-storage unit) after a load
    step.

    Builds the plant with no unit (:func:`vsps_toolbox.models.build_plant`) and simulates it
    (:func:`vsps_toolbox.simulation.simulate`) with a :class:`~vsps_toolbox.simulation.LoadStep`
    of ``step_mw`` at ``t_step``.

    Parameters
    ----------
    grid : GridParameters
        The grid (``h_sys > 0``).
    step_mw : float
        The load step, MW (positive: more load).
    t_step : float, optional
        When the step happens, s (default 1).
    t_end : float, optional
        The simulated time, s (default 20).
    nominal_hz : float, optional
        Nominal frequency, Hz, to express the grid frequency (pu) in Hz (default 60).

    Returns
    -------
    NetworkResponse
        The grid frequency as ``f_coi_hz``; ``machine_f_hz`` empty.

    Raises
    ------
    ParameterError
        If an argument is out of range or the grid cannot be built (``h_sys <= 0``, a
        group's parameters).
    SimulationError
        If the integration fails.

    Examples
    --------
    >>> from vsps_toolbox.network.reference import single_bus_load_step
    >>> from vsps_toolbox.models import GenerationGroup, GridParameters
    >>> grid = GridParameters((GenerationGroup("steam", "TGOV1", 1000.0, 800.0, h_s=5.0),),
    ...                       d_sys=0.0)
    >>> r = single_bus_load_step(grid, step_mw=50.0, t_end=30.0)
    >>> round(r.deviation_at(30.0), 3)  # about -50/(1000/0.05) pu, Hz
    -0.15
    """
    _check_step(step_mw, t_step, t_end)
    if not (isinstance(nominal_hz, int | float) and 0 < nominal_hz < math.inf):
        raise ParameterError(f"nominal_hz = {nominal_hz!r}: valid range (0, inf) Hz")
    plant = build_plant(grid, [], [])
    res = simulate(plant, [], Scenario("load step", (LoadStep(float(t_step), float(step_mw)),)),
                   float(t_end), progress=False)
    df = res.to_pandas()
    return NetworkResponse(df.index.to_numpy(dtype=float),
                           df["omega_pcc"].to_numpy(dtype=float) * nominal_hz,
                           float(nominal_hz), {}, label="single-bus equivalent")


@dataclass(frozen=True, eq=False)
class Comparison:
    """ANDES's network against the single-bus equivalent for one load step (:func:`compare`).

    Parameters
    ----------
    network : NetworkResponse
        ANDES's simulation of the full network.
    equivalent : NetworkResponse
        The toolbox's single-bus equivalent.
    imported : GridImport
        The import the equivalent was built from.
    step_mw : float
        The load step, MW.
    bus : int or str or None
        The bus stepped (None: every load).
    t_step : float
        When the step happened, s.
    t_end : float
        The simulated time, s.

    Examples
    --------
    Kundur's two-area system, 5 % more load at bus 8 (the receiving end of the tie lines,
    where the step also raises the losses, which the equivalent leaves out):

    .. skip: start if(__import__("importlib.util").util.find_spec("andes") is None, reason="needs ANDES")

    >>> import andes
    >>> from vsps_toolbox.network.reference import compare
    >>> c = compare(andes.get_case("kundur/kundur.raw"), andes.get_case("kundur/kundur_full.dyr"),
    ...             step_mw=136.7, bus=8)
    >>> c.table.round(3)  # Hz, s, Hz; the equivalent's relative error
                      network  equivalent  relative_error
    nadir_hz           -0.300      -0.273           0.089
    t_nadir_s           3.300       3.910           0.265
    deviation_end_hz   -0.129      -0.115           0.107

    .. skip: end
    """

    network: NetworkResponse
    equivalent: NetworkResponse
    imported: GridImport
    step_mw: float
    bus: object
    t_step: float
    t_end: float

    @property
    def table(self) -> pd.DataFrame:
        """Nadir (Hz, deviation from nominal), its time (s), and the deviation at ``t_end``
        (Hz), for the network and the equivalent, with the equivalent's relative error
        (``(equivalent - network) / |network|``; for the time, of the time after the step).

        Returns
        -------
        pandas.DataFrame
            Index ``nadir_hz``, ``t_nadir_s``, ``deviation_end_hz``; columns ``network``,
            ``equivalent``, ``relative_error``.
        """
        rows = {}
        for key, fn in (("nadir_hz", lambda r: r.nadir_hz), ("t_nadir_s", lambda r: r.t_nadir),
                        ("deviation_end_hz", lambda r: r.deviation_at(self.t_end))):
            a, b = fn(self.network), fn(self.equivalent)
            off = self.t_step if key == "t_nadir_s" else 0.0
            rel = (b - a) / abs(a - off) if a - off != 0 else math.nan
            rows[key] = {"network": a, "equivalent": b, "relative_error": rel}
        return pd.DataFrame.from_dict(rows, orient="index")

    def summary(self) -> str:
        """A few lines for a user: the step, then the table in words.

        Returns
        -------
        str
            The summary.
        """
        tb = self.table
        where = "every load" if self.bus is None else f"bus {self.bus}"
        f0 = self.network.nominal_hz
        n, e = tb["network"], tb["equivalent"]
        r = tb["relative_error"]
        return "\n".join([
            f"{' + '.join(self.imported.source)}: load step of {self.step_mw:g} MW at {where}, "
            f"t = {self.t_step:g} s",
            f"nadir: network {f0 + n['nadir_hz']:.4f} Hz ({n['nadir_hz']:+.4f}) at "
            f"{n['t_nadir_s']:.2f} s; equivalent {f0 + e['nadir_hz']:.4f} Hz "
            f"({e['nadir_hz']:+.4f}) at {e['t_nadir_s']:.2f} s",
            f"relative error: nadir {r['nadir_hz']:+.1%}, time after the step "
            f"{r['t_nadir_s']:+.1%}",
            f"deviation at {self.t_end:g} s: network {n['deviation_end_hz']:+.4f} Hz, "
            f"equivalent {e['deviation_end_hz']:+.4f} Hz ({r['deviation_end_hz']:+.1%})",
            *([] if self.network.delivered_mw is None else [
                f"the network's machines delivered {self.network.delivered_mw:+.2f} MW at "
                f"{self.t_end:g} s for the {self.step_mw:g} MW step: its losses changed by "
                f"{self.network.delivered_mw - self.step_mw:+.2f} MW, which the single bus "
                "(no network, no losses) leaves out"]),
        ])

    def plot(self) -> Figure:
        """The COI frequency of ANDES, each machine's (thin, grey) and the equivalent's,
        with the nadirs marked.

        Returns
        -------
        matplotlib.figure.Figure
            One axes: frequency (Hz) against time (s).
        """
        fig = Figure(figsize=(7.0, 4.0), layout="constrained")
        ax = fig.add_subplot()
        net, eq = self.network, self.equivalent
        for k, f in enumerate(net.machine_f_hz.values()):
            ax.plot(net.t, f, color="0.6", lw=0.6, label="machines (ANDES)" if k == 0 else None)
        ax.plot(net.t, net.f_coi_hz, color="C0", lw=1.6, label="centre of inertia (ANDES)")
        ax.plot(eq.t, eq.f_coi_hz, color="C1", lw=1.6, ls="--", label="single-bus equivalent")
        for r, c in ((net, "C0"), (eq, "C1")):
            ax.plot(r.t_nadir, r.nominal_hz + r.nadir_hz, "o", color=c, ms=5)
            ax.annotate(f"{r.nominal_hz + r.nadir_hz:.3f} Hz", (r.t_nadir, r.nominal_hz + r.nadir_hz),
                        textcoords="offset points", xytext=(6, -12 if c == "C0" else 6),
                        color=c, fontsize=8)
        where = "every load" if self.bus is None else f"bus {self.bus}"
        ax.set(xlabel="time (s)", ylabel="frequency (Hz)",
               title=f"{' + '.join(self.imported.source)}: {self.step_mw:g} MW at {where}")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        return fig


def compare(case, dyr=None, *, step_mw: float, bus=None,
            aggregate: Literal["model", "machine"] = "model",
            unsupported: Literal["fixed", "error"] = "fixed", t_step: float = 1.0,
            t_end: float = 20.0, load_damping: float = 0.0) -> Comparison:
    """Compare ANDES's full network with the toolbox's single-bus equivalent for a load step.

    Imports the case (:func:`vsps_toolbox.network.importer.import_grid`), simulates it in
    ANDES (:func:`andes_load_step`) and its equivalent (:func:`single_bus_load_step`, at the
    case's nominal frequency).

    Parameters
    ----------
    case : str or os.PathLike
        A PSS/E ``.raw`` file (with ``dyr``), or an ANDES ``.xlsx`` or ``.json`` case.
    dyr : str or os.PathLike, optional
        The PSS/E ``.dyr`` file of a ``.raw`` case (default None).
    step_mw : float
        The load step, MW (positive: more load).
    bus : int or str, optional
        The bus of the load(s) stepped in ANDES (default None: every load). The equivalent
        has one bus.
    aggregate : {"model", "machine"}, optional
        Passed to :func:`~vsps_toolbox.network.importer.import_grid` (default ``"model"``).
    unsupported : {"fixed", "error"}, optional
        Passed to :func:`~vsps_toolbox.network.importer.import_grid` (default ``"fixed"``:
        ANDES simulates those governors, the equivalent holds their machines' output).
    t_step : float, optional
        When the step happens, s (default 1).
    t_end : float, optional
        The simulated time, s (default 20).
    load_damping : float, optional
        Load damping of the equivalent, pu power per pu frequency on 100 MVA (default 0: ANDES
        runs the loads at constant power, so 0 compares like with like).

    Returns
    -------
    Comparison
        Both responses, the import, the :attr:`~Comparison.table`, :meth:`~Comparison.summary`
        and :meth:`~Comparison.plot`.

    Raises
    ------
    ParameterError, ParameterFileError, SimulationError
        As :func:`~vsps_toolbox.network.importer.import_grid`, :func:`andes_load_step` and
        :func:`single_bus_load_step` raise them.

    Examples
    --------
    .. skip: start if(__import__("importlib.util").util.find_spec("andes") is None, reason="needs ANDES")

    >>> import andes
    >>> from vsps_toolbox.network.reference import compare
    >>> c = compare(andes.get_case("ieee14/ieee14.raw"), andes.get_case("ieee14/ieee14.dyr"),
    ...             step_mw=11.185, bus=3)
    >>> print(c.summary())  # doctest: +ELLIPSIS
    ieee14.raw + ieee14.dyr: load step of 11.185 MW at bus 3, t = 1 s
    nadir: network 59.8826 Hz (-0.1174) at 3.03 s; equivalent ...
    >>> len(c.plot().axes)
    1

    .. skip: end
    """
    imported = import_grid(case, dyr, aggregate=aggregate, unsupported=unsupported,
                           load_damping=load_damping)
    network = andes_load_step(case, dyr, step_mw=step_mw, bus=bus, t_step=t_step, t_end=t_end)
    equivalent = single_bus_load_step(imported.grid, step_mw=step_mw, t_step=t_step,
                                      t_end=t_end, nominal_hz=imported.nominal_hz)
    return Comparison(network, equivalent, imported, float(step_mw), bus, float(t_step),
                      float(t_end))
