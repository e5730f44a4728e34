"""Sampled-data simulation: a continuous plant, controllers at their own sample times.

Between breakpoints (controller samples, delayed outputs, events) the plant is integrated by
CasADi's CVODES (BDF, variable step, with the model's exact Jacobian) with the inputs held
(zero-order hold). The time-scaled form ``dx/ds = T f(x, u, p)``, ``s in [0, 1]``, lets one
integrator object serve every interval length.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import casadi as ca
import numpy as np
from tqdm.auto import tqdm

from ..controllers.base import Controller
from ..errors import ParameterError, VSPSError
from ..models.core import BufferedFunction
from ..models.plant import Plant
from .events import Scenario
from .results import SimulationResult

__all__ = ["simulate", "Noise", "SimulationError"]


class SimulationError(VSPSError):
    """The integration failed (an unstable closed loop, a chattering limit).

    Raised by :func:`simulate` when CVODES fails on an interval; a subclass of
    :class:`~vsps_toolbox.errors.VSPSError` (and so of :class:`ValueError`).

    Parameters
    ----------
    message : str
        What failed, and where.
    t : float, optional
        The simulated time at which it failed, s (default None: unknown); kept as the
        attribute ``t`` (:func:`simulate` sets it to the start of the failed interval).

    Examples
    --------
    >>> from vsps_toolbox.simulation import SimulationError
    >>> err = SimulationError("the integrator failed", t=1.5)
    >>> err.t, isinstance(err, ValueError)
    (1.5, True)
    """

    def __init__(self, message: str, t: float | None = None) -> None:
        super().__init__(message)
        self.t = t


class Noise:
    """White measurement noise: Gaussian, standard deviation ``std[name]`` (the signal's unit),
    seeded.

    The simulator draws it once per sample instant and signal: every controller reading a
    sensor at one instant sees the same value. Calling the object on a dict of measurements
    returns a copy with the noise added to the signals in ``std`` (others unchanged); it
    raises :class:`~vsps_toolbox.errors.ParameterError` if one of them is missing. The
    recorded result holds the plant's true signals, not the noisy ones.

    Parameters
    ----------
    std : dict of str to float
        Standard deviation per plant output, in that output's model unit (e.g.
        ``{"omega_pcc": 1e-4}``: pu of the rated frequency; ``P_e[i]``: pu of the unit's
        machine base); each finite and >= 0.
    seed : int, optional
        Seed of the random generator (:func:`numpy.random.default_rng`), default 0: the same
        seed gives the same noise sequence.

    Raises
    ------
    ParameterError
        If a standard deviation is not a finite number >= 0.

    Examples
    --------
    >>> from vsps_toolbox.simulation import Noise
    >>> noise = Noise({"omega_pcc": 1e-4}, seed=1)
    >>> y = noise({"omega_pcc": 1.0, "P_e[1]": 0.7})
    >>> round(y["omega_pcc"], 8), y["P_e[1]"]
    (1.00003456, 0.7)
    """

    def __init__(self, std: dict[str, float], seed: int = 0) -> None:
        for k, v in std.items():
            if not (isinstance(v, int | float) and np.isfinite(v) and v >= 0):
                raise ParameterError(f"Noise: std[{k!r}] = {v!r} must be a finite number >= 0")
        self.std = dict(std)
        self.rng = np.random.default_rng(seed)

    def __call__(self, y: dict[str, float]) -> dict[str, float]:
        out = dict(y)
        for k, s in self.std.items():
            if k not in out:
                raise ParameterError(f"noise on unknown signal {k!r}")
            out[k] = out[k] + s * self.rng.standard_normal()
        return out


class _Integrated:
    """The system CVODES integrates: the plant, and the continuous laws of the controllers
    folded into it (:meth:`~vsps_toolbox.controllers.Controller.continuous_law`).

    Its state is the plant's followed by the laws' states; its input vector is the plant's,
    of which the entries a folded law writes are replaced by the law's output
    (``u_eff``). Without folded laws it is the plant's model itself.
    """

    def __init__(self, plant: Plant, folded: Sequence[tuple[Controller, object]]) -> None:
        m = plant.model
        self.plant, self.n = plant, len(m.states)
        self.x, self.u, self.p, self.xdot, self.y = m.x, m.u, m.p, m.xdot, m.y
        self.u_eff = m.u
        self.names = [c.name for c, _ in folded]
        if not folded:
            return
        written = ca.vertcat(*[m.u[m.index("input", n)] for c, _ in folded for n in c.outputs])
        subs: dict[int, ca.SX] = {}
        states, rates = [], []
        for c, law in folded:
            yc = ca.vertcat(*[m.y[m.outputs.index(n)] for n in c.measurements])
            if ca.depends_on(yc, written):
                raise ParameterError(
                    f"laws = 'continuous': controller {c.name} reads a signal that depends on an "
                    "input a folded law writes (an algebraic loop); use laws = 'sampled'")
            xi = ca.SX.sym(f"xi_{c.name}", law.nstates)
            states.append(xi)
            rates.append(law.derivative(xi, yc))
            out = law.output(xi, yc)
            for k, n in enumerate(c.outputs):
                subs[m.index("input", n)] = out[k]
        self.u_eff = ca.vertcat(*[subs.get(i, m.u[i]) for i in range(m.u.numel())])
        self.x = ca.vertcat(m.x, *states)
        self.xdot = ca.vertcat(ca.substitute(m.xdot, m.u, self.u_eff), *rates)
        self.y = ca.substitute(m.y, m.u, self.u_eff)

    def functions(self) -> tuple[ca.Function, ca.Function]:
        """``h(x, u, p) -> y`` and ``u_eff(x, u, p)`` on the integrated state."""
        return (ca.Function("h", [self.x, self.u, self.p], [self.y], ["x", "u", "p"], ["y"]),
                ca.Function("u_eff", [self.x, self.u, self.p], [self.u_eff],
                            ["x", "u", "p"], ["u_eff"]))


def _integrator(system: _Integrated, rtol: float, atol: float,
                grid: tuple[float, ...] = (1.0,)) -> ca.Function:
    """CVODES on the time-scaled model over ``s in [0, 1]``, its state returned at ``grid``
    (fractions of the interval, the last 1): the interval's length is the last parameter.
    Inside one call CVODES does not restart at the grid's points: it interpolates its own
    dense output there."""
    T = ca.SX.sym("T")
    dae = {"x": system.x, "u": system.u, "p": ca.vertcat(system.p, T), "ode": T * system.xdot}
    return ca.integrator("plant", "cvodes", dae, 0.0, list(grid),
                         {"abstol": atol, "reltol": rtol, "max_num_steps": 100000,
                          # a sparse LU of the Newton matrix: the same steps, 0.8 of the time
                          "linear_solver": "csparse",
                          "disable_internal_warnings": True})


class _Integrators:
    """One buffered integrator per pattern of recording instants inside an interval."""

    def __init__(self, system: _Integrated, rtol: float, atol: float) -> None:
        self.system, self.rtol, self.atol = system, rtol, atol
        self._cache: dict[tuple[float, ...], BufferedFunction] = {}

    def __call__(self, grid: tuple[float, ...]) -> BufferedFunction:
        F = self._cache.get(grid)
        if F is None:
            F = BufferedFunction(_integrator(self.system, self.rtol, self.atol, grid),
                                 ("x0", "u", "p"), ("xf",))
            self._cache[grid] = F
        return F


def simulate(plant: Plant, controllers: Sequence[Controller], scenario: Scenario,
             duration: float, *, noise: Noise | None = None, progress: bool | None = None,
             rtol: float = 1e-7, atol: float = 1e-9, record_dt: float | None = None,
             laws: str = "sampled") -> SimulationResult:
    """Simulate ``plant`` in closed loop with ``controllers`` under ``scenario``.

    The plant starts at its steady state (``plant.x0``, ``plant.u0``); every controller is
    reset there first (:meth:`~vsps_toolbox.controllers.Controller.reset`), so the same
    controller objects can serve several runs. At each breakpoint (recording instants,
    controller samples and their delayed outputs, event times) the due events are applied,
    the controllers that sample then read their measurements and the outputs that are due
    reach the plant; the plant is then integrated to the next breakpoint with its inputs held.

    Parameters
    ----------
    plant : Plant
        Built plant (:func:`vsps_toolbox.models.build_plant`, or a case's ``plant``); it
        starts at its steady state.
    controllers : sequence of Controller
        Each writes some plant inputs and reads only the signals it declares in its
        ``measurements``; an input no controller writes stays at its steady-state value (or at
        what an event sets). Their per-step ``diagnostics`` are collected into the result.
        Names must be unique.
    scenario : Scenario
        Events (load steps, input steps, unit trips), applied at their times.
    duration : float
        Simulated time, s (> 0).
    noise : Noise, optional
        Measurement noise on what controllers read, drawn once per sample instant and signal
        (default None: none).
    progress : bool, optional
        Show a progress bar; default when stderr is a terminal.
    rtol : float, optional
        Relative tolerance of the integrator (CVODES), default 1e-7.
    atol : float, optional
        Absolute tolerance of the integrator, in the states' units (pu), default 1e-9.
    record_dt : float, optional
        Recording interval, s, in ``(0, duration]``; default the smallest of the controllers'
        sample times, 0.01 s and the plant's :attr:`~vsps_toolbox.models.Plant.record_dt` (the
        detailed DFIM's 1 ms, which resolves its stator-flux mode near the grid frequency
        instead of aliasing it into sample-to-sample chatter).
    laws : {"sampled", "continuous"}, optional
        ``"sampled"`` (default): every controller runs at its sample instants, as on a
        digital controller. ``"continuous"``: the controllers that have a continuous form
        (:meth:`~vsps_toolbox.controllers.Controller.continuous_law`: the FSPS governor,
        the speed governor at constant power and VIC with its speed guard, clip and
        tabulated optimizer; not the AMPC) and no computation delay are integrated with the plant
        instead, so CVODES no longer restarts at their samples; the others stay sampled.
        The difference from the sampled run is the sampling's own effect
        (``benchmarks/simulate.py`` records it). An event on an input a folded law writes
        has no effect (a sampled law overwrites it at its next sample).

    Returns
    -------
    SimulationResult
        Every state, input and output of the plant model at the recording instants (and at
        ``duration``), in model units (pu; see :class:`SimulationResult`); ``diagnostics``
        of the controllers that report any; ``meta`` with the keys ``model``, ``scenario``,
        ``kind`` (``"vsps"`` or ``"fsps"``), ``plant`` (``"reduced"`` or ``"detailed"``),
        ``controllers`` (names), ``duration_s``, ``wall_time_s``, ``realtime_factor``
        (simulated s per wall-clock s), ``continuous_laws`` (the controllers integrated in
        continuous time, empty unless ``laws="continuous"``), ``units`` (unit parameter names),
        ``unit_bases_mva`` (each unit's machine base) and ``frequency_hz`` (the rated
        frequency).

    Raises
    ------
    ParameterError
        Before the run: if ``duration <= 0`` or ``record_dt`` is outside ``(0, duration]``;
        if two controllers share a name, or write the same input; if a controller writes an
        input or reads a signal the plant does not have; if ``noise`` is on an unknown
        signal; if an event targets an unknown input. During the run: if a controller's
        step returns an input it does not declare in its ``outputs``.
    SimulationError
        If the integrator fails (an unstable closed loop, a chattering limit, a stalled
        rotor); its ``t`` is the start of the failed interval, s.
    ParameterError
        Also if ``laws`` is not one of the two, or a folded law reads a signal with
        measurement noise (white noise on a continuous law is not what a sampled one sees)
        or one that depends on an input a folded law writes.

    Examples
    --------
    Two seconds of the case study's VSPS with virtual inertia control after its 300 MW step:

    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.simulation import simulate
    >>> case = ieee24("vsps", "vic")
    >>> res = simulate(case.plant, case.controllers, case.scenario, 2.0, progress=False)
    >>> len(res.t), res.meta["kind"], res.meta["controllers"]
    (201, 'vsps', ['vic[1]', 'vic[2]'])
    >>> round(float(res["omega_pcc"].min()), 4)  # pu of the rated frequency
    0.9863
    """
    from ..linear.sweep import _one_blas_thread

    # the plant's and the controllers' matrices are small (tens of states): BLAS threads
    # only synchronize (measured: the tuned AMPC's step took 215 ms with OpenBLAS on two
    # threads, 85 ms on one); the caller's own setting is restored afterwards
    with _one_blas_thread():
        return _simulate(plant, controllers, scenario, duration, noise=noise,
                         progress=progress, rtol=rtol, atol=atol, record_dt=record_dt,
                         laws=laws)


def _simulate(plant: Plant, controllers: Sequence[Controller], scenario: Scenario,
              duration: float, *, noise: Noise | None, progress: bool | None, rtol: float,
              atol: float, record_dt: float | None, laws: str) -> SimulationResult:
    if not duration > 0:
        raise ParameterError(f"duration = {duration!r} must be > 0 s")
    m = plant.model
    written: dict[str, str] = {}
    names: set[str] = set()
    for c in controllers:
        if c.name in names:
            raise ParameterError(f"two controllers are named {c.name!r}: names key the "
                                 "diagnostics and must be unique in a run")
        names.add(c.name)
        for name in c.outputs:
            m.index("input", name)
            if name in written:
                raise ParameterError(f"input {name!r} written by two controllers "
                                     f"({written[name]} and {c.name})")
            written[name] = c.name
        for name in c.measurements:
            if name not in m.outputs:
                raise ParameterError(f"controller {c.name} reads unknown signal {name!r}; "
                                     f"outputs: {', '.join(m.outputs)}")
    for k in (noise.std if noise else {}):
        if k not in m.outputs:
            raise ParameterError(f"noise on unknown signal {k!r}; outputs: {', '.join(m.outputs)}")
    for e in scenario.events:  # every event's target must exist before the run starts
        for name in getattr(e, "targets", lambda: [])():
            m.index("input", name)
    if record_dt is not None and not (np.isfinite(record_dt) and 0 < record_dt <= duration):
        raise ParameterError(f"record_dt = {record_dt!r}: valid range (0, duration = "
                             f"{duration:g}] s")
    if laws not in ("sampled", "continuous"):
        raise ParameterError(f"laws = {laws!r}: valid 'sampled' or 'continuous'")
    dt_rec = record_dt or min([c.sample_time for c in controllers] + [0.01]
                              + ([plant.record_dt] if plant.record_dt else []))
    x = plant.x0.copy()
    u = dict(zip(m.inputs, plant.u0.tolist(), strict=True))
    y0 = plant.outputs_at(x, plant.u0)
    for c in controllers:
        c.reset({k: y0[k] for k in c.measurements}, {k: u[k] for k in c.outputs})
    folded = []  # (controller, its continuous law) integrated with the plant
    if laws == "continuous":
        for c in controllers:
            law = c.continuous_law() if c.delay == 0 else None
            if law is None:
                continue
            noisy = [k for k in c.measurements if noise and k in noise.std]
            if noisy:
                raise ParameterError(
                    f"laws = 'continuous': controller {c.name} reads {noisy} with measurement "
                    "noise, which a continuous law cannot sample; use laws = 'sampled'")
            folded.append((c, law))
    sampled = [c for c in controllers if all(c is not f for f, _ in folded)]
    # breakpoints: where the inputs may change (the sampled controllers' samples and their
    # delayed outputs, events, the end); the recording instants between them come from the
    # integrator's dense output, without a restart
    pts = [np.array([0.0])]
    for c in sampled:
        k = np.arange(0.0, duration + 1e-12, c.sample_time)
        pts += [k, k + c.delay]
    pts.append(np.array(scenario.times + [duration]))
    grid = np.unique(np.round(np.concatenate(pts), 9))
    grid = grid[(grid >= 0) & (grid <= duration + 1e-12)]
    records = np.unique(np.round(np.concatenate([np.arange(0.0, duration + 1e-12, dt_rec),
                                                 [duration]]), 9))
    records = records[records <= duration + 1e-12]
    is_record = np.isin(grid, records)

    # the integrator and the outputs through CasADi's buffer interface: a call by keywords
    # costs as much as a 10 ms integration in conversions
    system = _Integrated(plant, folded)
    integrators = _Integrators(system, rtol, atol)
    h_sys, u_eff = system.functions() if folded else (m.h, None)
    H = BufferedFunction(h_sys, ("x", "u", "p"), ("y",))
    p_int = np.concatenate([m.p0, [0.0]])  # the model's parameters and the interval length
    x = np.concatenate([x, *[law.x0 for _, law in folded]])
    diagnostics: dict[str, list[dict]] = {c.name: [] for c in controllers}
    events = sorted(scenario.events, key=lambda e: e.t)
    pending: list[tuple[float, dict[str, float]]] = []
    n_samples = {id(c): 0 for c in sampled}  # integer counts: no drift in long runs
    rec_t, rec_x, rec_u = [], [], []
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=float(duration), disable=not show, unit="s", desc=f"simulate {m.name}",
               bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]")
    wall0 = time.perf_counter()
    ie = 0
    for k, t in enumerate(grid):
        while ie < len(events) and events[ie].t <= t + 1e-9:
            events[ie].apply(u)
            ie += 1
        uvec = np.array([u[n] for n in m.inputs])
        y = None  # the measured outputs, once per instant at which any controller samples
        for c in sampled:
            if t + 1e-9 >= n_samples[id(c)] * c.sample_time:
                if y is None:
                    y = dict(zip(m.outputs, H(x, uvec, m.p0)[0].tolist(), strict=True))
                    y = noise(y) if noise else y
                out = c.step(float(t), {k: y[k] for k in c.measurements})
                if not out.keys() <= set(c.outputs):
                    bar.close()
                    raise ParameterError(f"controller {c.name} wrote {sorted(set(out) - set(c.outputs))}"
                                         f", which it does not declare in its outputs")
                if c.diagnostics:
                    diagnostics[c.name].append({"t": float(t), **c.diagnostics})
                pending.append((t + c.delay, out))
                n_samples[id(c)] += 1
        due = [p for p in pending if p[0] <= t + 1e-9]
        pending = [p for p in pending if p[0] > t + 1e-9]
        for _, out in due:
            u.update(out)
        uvec = np.array([u[n] for n in m.inputs])
        if is_record[k] or k + 1 == len(grid):
            rec_t.append(float(t))
            rec_x.append(x.copy())
            rec_u.append(uvec.copy())
        if k + 1 < len(grid):
            h = float(grid[k + 1] - t)
            p_int[-1] = h
            lo, hi = np.searchsorted(records, [t + 1e-9, grid[k + 1] - 1e-9])
            inside = records[lo:hi]  # recording instants strictly inside the interval
            frac = tuple(np.round((inside - t) / h, 12).tolist()) + (1.0,)
            try:
                # the inputs held over every piece of the interval
                xs = integrators(frac)(x, np.tile(uvec, len(frac)), p_int)[0].reshape(
                    len(frac), -1)
                x = xs[-1].copy()
            except RuntimeError as exc:
                bar.close()
                raise SimulationError(
                    f"the integrator failed between t = {t:.6g} and {t + h:.6g} s "
                    f"({str(exc).splitlines()[-1].strip()}); the closed loop is probably "
                    "unstable or a limit chatters", t=float(t)) from None
            for tr, xr in zip(inside, xs[:-1], strict=True):
                rec_t.append(float(tr))
                rec_x.append(xr.copy())
                rec_u.append(uvec.copy())
            bar.update(h)
    bar.close()
    wall = time.perf_counter() - wall0
    X, U = np.array(rec_x), np.array(rec_u)
    if folded:  # the inputs the laws wrote, and the plant's own states
        U = np.asarray(u_eff.map(len(rec_t))(X.T, U.T, np.tile(m.p0[:, None], len(rec_t)))).T
        X = X[:, :system.n]
    Y = np.asarray(m.h.map(len(rec_t))(X.T, U.T, np.tile(m.p0[:, None], len(rec_t)))).T
    return SimulationResult.from_arrays(
        np.array(rec_t), m.states, X, m.inputs, U, m.outputs, Y,
        diagnostics={k: v for k, v in diagnostics.items() if v},
        meta={"model": m.name, "scenario": scenario.name, "kind": plant.kind,
              "plant": plant.level, "controllers": [c.name for c in controllers],
              "continuous_laws": system.names,
              "duration_s": float(duration), "wall_time_s": wall,
              "realtime_factor": float(duration) / wall if wall > 0 else float("inf"),
              "units": [u_.name for u_ in plant.units],
              "unit_bases_mva": [u_.unit.rated_apparent_power_mva for u_ in plant.units],
              "frequency_hz": plant.frequency_hz})
