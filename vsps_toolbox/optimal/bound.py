"""The performance bound: the best peak a local NLP solver (IPOPT) finds for any controller on a
case, with perfect foresight or causally.

A nonlinear optimal-control problem over the case's plant (the simulator's own CasADi model,
every grid group and limit in it), with the known disturbance, in the units' inputs ``P_ref[i]``
and ``G_ref[i]`` held over intervals of ``interval_s``::

    minimize      z + w_move * mean_k |u_k - u_{k-1}|^2 / scale
    subject to    dx/dt = f(x, u_k, P_load(t))                 (Radau collocation, degree d)
                  -z <= omega_pcc(t) - 1 <= z                  (the epigraph of the peak)
                  I_r(t) <= I_r,max, I_s(t) <= I_s,max, U_r(t) <= U_r,max   (the exact limits)
                  speed_min <= omega_r(t) <= speed_max
                  g_min <= G(t) <= g_max,  |dG/dt| <= rate_max
                  p_min <= P_ref,k <= p_max,  g_min <= G_ref,k <= g_max

at every collocation point of ``[0, horizon_s]``. The DFIM limits are the plant's outputs
``I_r[i]``, ``I_s[i]``, ``U_r[i]`` (the derivation's exact expressions), not the linearized
rows an AMPC uses. IPOPT solves it (CasADi ``nlpsol``), started from a closed-loop run.

With ``hold_s`` it is the **causal bound**: the units' inputs stay at their steady-state
values until ``hold_s`` after the disturbance (the whole intervals before then), as for a
controller that samples every ``T_s`` and needs ``tau`` to compute (``hold_s = T_s + tau``):
the best IPOPT finds for such a controller, knowing the disturbance from its first informed
sample on. Without it (``hold_s = 0``) the inputs may move from ``t = 0`` on (perfect
foresight). The problem is non-convex: IPOPT returns a local optimum from its one start, so
a controller can come out below it (the validation set records such a case).

It is a bound for controllers whose inputs change every ``interval_s`` at most (finer
intervals can only lower it); replayed open loop through
:class:`~vsps_toolbox.controllers.Playback` in the simulator, its inputs reproduce its
trajectory (tested).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..cases.ieee24 import Case
from ..controllers.settings import Settings
from ..errors import ParameterError, VSPSError
from ..models.signals import signal
from ..params.specs import Spec, param

__all__ = ["BoundSettings", "BoundResult", "performance_bound", "BoundError"]


class BoundError(VSPSError):
    """The optimal-control problem could not be solved.

    Raised by :func:`performance_bound` when IPOPT does not report success (its status and
    iteration count are in the message). A subclass of
    :class:`~vsps_toolbox.errors.VSPSError`, so of :class:`ValueError`.

    Examples
    --------
    >>> from vsps_toolbox.optimal.bound import BoundError
    >>> from vsps_toolbox.errors import VSPSError
    >>> issubclass(BoundError, VSPSError), issubclass(BoundError, ValueError)
    (True, True)
    """


@dataclass(frozen=True)
class BoundSettings(Settings):
    """Settings of the performance bound's optimal-control problem.

    Every field is checked on creation against its valid range (a
    :class:`~vsps_toolbox.controllers.Settings` subclass: ``from_mapping``, ``replace``,
    ``to_dict``).

    Parameters
    ----------
    horizon_s : float, optional
        Time covered, s, in (1, 600) (default 30.0; the controllers' runs are measured over
        the same span). A whole number of intervals.
    interval_s : float, optional
        Inputs are held over intervals of this length, s, in (0.001, 1) (default 0.1).
    degree : int, optional
        Radau collocation points per interval, 1 to 9 (default 3).
    w_move : float, optional
        Weight of the input moves, in [0, 1) (default 1e-4): a regularization that makes the
        optimum unique and smooth, small next to the peak deviation (pu).
    tol : float, optional
        IPOPT's tolerance, in (1e-12, 0.01) (default 1e-8).
    max_iter : int, optional
        IPOPT's iteration limit, in [1, 100000) (default 3000).
    smoothing : float, optional
        Width of the smoothed corners of the plant's limits in the problem, pu, in [0, 0.1)
        (default 1e-4): IPOPT needs continuous derivatives. The replay runs on the exact
        plant.
    hold_s : float, optional
        The causal bound: the units' inputs are held at their pre-disturbance values (the
        steady state's) from the first event of the scenario for this long, s, in [0, 60)
        (default 0: perfect foresight). A controller sampled every ``T_s`` with a computation
        delay ``tau`` acts first ``T_s + tau`` after a disturbance: with ``hold_s = T_s +
        tau`` the problem holds the whole intervals that end before then
        (``floor(hold_s / interval_s)`` of them), so the result stays a bound for that
        controller.
    epigraph : {"chained", "shared"}, optional
        How the peak ``z`` enters the problem: ``"chained"`` (default) one copy per interval,
        constrained equal to the next, so every row couples neighbouring intervals only;
        ``"shared"`` one variable in every epigraph row (a dense column of IPOPT's KKT
        matrix). The same problem and optimum (to the solver's tolerance and the local
        optimum it finds); the chained one solves faster (measured, with the ratio:
        ``benchmarks/bound.py``).
    reserve_fraction : float, optional
        The bound for controllers held to the validation bar's reserve, in [0, 1] (default 0:
        none): each rotor's speed at
        :data:`~vsps_toolbox.simulation.metrics.RESERVE_AFTER_S` (30 s) after the first
        event is at least its floor plus this fraction of its margin above the floor at the
        steady state (the bar's is
        :data:`~vsps_toolbox.simulation.metrics.RESERVE_FRACTION`, 0.5). A constraint at
        that instant's interval boundary; the horizon must reach it (a :class:`ParameterError`
        on solving otherwise). A controller that keeps the reserve satisfies it, so the result
        stays a bound for those controllers, and is higher than without it wherever the
        optimum spends the rotors to their floor.
    ordering : {"auto", "metis"}, optional
        The fill-reducing ordering of IPOPT's linear solver (MUMPS, ``mumps_pivot_order``):
        ``"auto"`` (default, MUMPS's own choice) or ``"metis"`` (METIS nested dissection,
        what the validation set solves its bounds with). The same problem; with METIS, IPOPT
        took fewer iterations on the bounds measured (the ratio: ``benchmarks/bound.py``).
        IPOPT's path, so the local optimum it ends in, can differ between the two within its
        tolerance (the case study's records keep the default's).

    Raises
    ------
    ParameterError
        If a field is outside its range, or ``horizon_s`` is not a whole number of
        intervals of ``interval_s``.

    Examples
    --------
    >>> from vsps_toolbox.optimal.bound import BoundSettings
    >>> s = BoundSettings(horizon_s=10.0)
    >>> s.interval_s, s.degree, round(s.horizon_s / s.interval_s)
    (0.1, 3, 100)
    >>> BoundSettings(horizon_s=10.05)
    Traceback (most recent call last):
    ...
    vsps_toolbox.errors.ParameterError: BoundSettings: horizon_s = 10.05 must be a whole number ...
    """

    horizon_s: float = param(Spec("s", "time covered by the problem", 1.0, 600.0), 30.0)
    interval_s: float = param(Spec("s", "interval over which inputs are held", 1e-3, 1.0), 0.1)
    degree: int = param(Spec("", "collocation points per interval", 1, 9, low_open=False,
                                high_open=False, kind=int), 3)
    w_move: float = param(Spec("pu", "weight of input moves", 0.0, 1.0, low_open=False), 1e-4)
    tol: float = param(Spec("", "IPOPT tolerance", 1e-12, 1e-2), 1e-8)
    max_iter: int = param(Spec("", "IPOPT iteration limit", 1, 100000, low_open=False,
                                  kind=int), 3000)
    smoothing: float = param(Spec("pu", "width of the limits' smoothed corners", 0.0, 0.1,
                                  low_open=False), 1e-4)
    hold_s: float = param(Spec("s", "inputs held at their pre-disturbance values after the "
                               "first event", 0.0, 60.0, low_open=False), 0.0)
    epigraph: str = param(Spec("", "the peak's variable: one per interval, or one shared",
                               kind=str, choices=("chained", "shared")), "chained")
    reserve_fraction: float = param(Spec("", "share of each rotor's speed margin kept 30 s "
                                         "after the first event", 0.0, 1.0, low_open=False,
                                         high_open=False), 0.0)
    ordering: str = param(Spec("", "the linear solver's fill-reducing ordering", kind=str,
                               choices=("auto", "metis")), "auto")

    def validate(self) -> None:
        """Check that the horizon is a whole number of intervals (called on creation).

        Raises
        ------
        ParameterError
            If ``horizon_s / interval_s`` is not an integer (within 1e-6).
        """
        k = self.horizon_s / self.interval_s
        if abs(k - round(k)) > 1e-6:
            raise ParameterError(f"BoundSettings: horizon_s = {self.horizon_s:g} must be a "
                                 f"whole number of intervals of {self.interval_s:g} s")


@dataclass
class BoundResult:
    """The bound's solution, as :func:`performance_bound` returns it.

    ``res["omega_pcc"]`` is a state's trajectory at the interval boundaries.

    Parameters
    ----------
    t : ndarray
        Interval boundaries, s (``K + 1`` values, from 0 to the horizon).
    states : ndarray
        States at the boundaries, ``(K + 1, nx)``, in the plant model's order (model units,
        pu).
    state_names : list of str
        The states' names, the columns of ``states``.
    inputs : dict of str to ndarray
        The optimal input schedule, ``K`` values per input: ``P_ref[i]`` in pu of the unit's
        machine base, ``G_ref[i]`` in pu of full opening.
    interval_s : float
        The interval over which each input value is held, s.
    max_deviation_pu : float
        The bound's peak ``|omega_pcc - 1|`` over the collocation points, pu of the rated
        frequency.
    max_deviation_hz : float
        The same in Hz.
    max_deviation_time_s : float
        The collocation time of the peak, s.
    status : str
        IPOPT's return status (``"Solve_Succeeded"``).
    iterations : int
        IPOPT's iterations.
    wall_time_s : float
        Wall-clock time of the solve, with building the problem and the initial run, s.
    settings : BoundSettings, optional
        The settings it was solved with (default ``BoundSettings()``).

    Examples
    --------
    A hand-made result (:func:`performance_bound` returns one after a solve of many seconds):

    >>> import numpy as np
    >>> from vsps_toolbox.optimal.bound import BoundResult
    >>> b = BoundResult(np.array([0.0, 0.1, 0.2]), np.array([[1.0], [0.999], [0.998]]),
    ...                 ["omega_pcc"], {"P_ref[1]": np.array([0.72, 0.75])}, 0.1,
    ...                 0.002, 0.12, 0.2, "Solve_Succeeded", 12, 3.5)
    >>> float(b["omega_pcc"][-1]), b.metrics()["max_deviation_hz"]
    (0.998, 0.12)
    >>> pb = b.playback()
    >>> pb.name, pb.outputs, pb.sample_time
    ('bound', ('P_ref[1]',), 0.1)
    """

    t: np.ndarray
    states: np.ndarray
    state_names: list[str]
    inputs: dict[str, np.ndarray]
    interval_s: float
    max_deviation_pu: float
    max_deviation_hz: float
    max_deviation_time_s: float
    status: str
    iterations: int
    wall_time_s: float
    settings: BoundSettings = field(default_factory=BoundSettings)

    def __getitem__(self, name: str) -> np.ndarray:
        """A state's trajectory at the interval boundaries."""
        return self.states[:, self.state_names.index(name)]

    def playback(self):
        """The optimal inputs as a controller, for an open-loop replay in the simulator.

        Returns
        -------
        Playback
            A :class:`~vsps_toolbox.controllers.Playback` named ``"bound"`` that writes
            :attr:`inputs` every ``interval_s`` (the last value held after the horizon).
        """
        from ..controllers import Playback

        return Playback(self.inputs, self.interval_s, name="bound")

    def metrics(self) -> dict:
        """The bound in the shape of :func:`~vsps_toolbox.simulation.metrics.frequency_metrics`'
        keys it shares (``max_deviation_hz``, ``max_deviation_pu``, ``max_deviation_time_s``,
        ``time_s``), with the solver's outcome.

        Returns
        -------
        dict
            ``max_deviation_hz`` (Hz), ``max_deviation_pu`` (pu of the rated frequency),
            ``max_deviation_time_s`` and ``time_s`` (the same time, s), ``status``,
            ``iterations``, ``wall_time_s`` (s).
        """
        return {"max_deviation_hz": self.max_deviation_hz,
                "max_deviation_pu": self.max_deviation_pu,
                "max_deviation_time_s": self.max_deviation_time_s,
                "time_s": self.max_deviation_time_s, "status": self.status,
                "iterations": self.iterations, "wall_time_s": self.wall_time_s}


#: MUMPS's ``ICNTL(7)`` for each :attr:`BoundSettings.ordering` (5: METIS, 7: automatic).
_MUMPS_ORDERING = {"metis": 5, "auto": 7}


def _load_inputs(case: Case, times: np.ndarray) -> np.ndarray:
    """The plant inputs the scenario sets, at the start of each interval ``(nu, K)``."""
    m = case.plant.model
    events = sorted(case.scenario.events, key=lambda e: e.t)
    out = np.zeros((len(m.inputs), len(times)))
    for k, t in enumerate(times):
        u = dict(zip(m.inputs, case.plant.u0.tolist(), strict=True))
        for e in events:
            if e.t <= t + 1e-9:
                e.apply(u)
        out[:, k] = [u[n] for n in m.inputs]
    return out


def _held_intervals(case: Case, s: BoundSettings, K: int) -> int:
    """How many intervals the causal bound holds: those that end by the first event plus
    ``hold_s`` (0 without ``hold_s`` or without events)."""
    if s.hold_s <= 0.0 or not case.scenario.events:
        return 0
    t_end = min(e.t for e in case.scenario.events) + s.hold_s
    return int(min(np.floor(t_end / s.interval_s + 1e-9), K))


def _reserve_rows(case: Case, s: BoundSettings, LX: np.ndarray, m, x0: np.ndarray) -> None:
    """Raise the rotors' lower speed bounds at the reserve's instant, in place (nothing for
    ``reserve_fraction`` 0): the floor plus ``reserve_fraction`` of each margin at ``x0``."""
    from ..simulation.metrics import RESERVE_AFTER_S

    if s.reserve_fraction <= 0.0:
        return
    t_ev = min((e.t for e in case.scenario.events), default=0.0)
    k = int(round((t_ev + RESERVE_AFTER_S) / s.interval_s))
    if k > LX.shape[1] - 1 + 1e-9:
        raise ParameterError(f"BoundSettings: reserve_fraction = {s.reserve_fraction:g} "
                             f"needs a horizon of at least {t_ev + RESERVE_AFTER_S:g} s (the "
                             f"reserve is read {RESERVE_AFTER_S:g} s after the first event); "
                             f"horizon_s = {s.horizon_s:g}", parameter="horizon_s",
                             value=s.horizon_s)
    for i, u in enumerate(case.plant.units):
        j = m.index("state", signal("omega_r", i + 1))
        floor = u.dfim.speed_min
        LX[j, k] = max(LX[j, k], floor + s.reserve_fraction * max(x0[j] - floor, 0.0))


def performance_bound(case: Case, settings: BoundSettings | None = None, *,
                      initial=None, progress: bool | None = None) -> BoundResult:
    """Solve the performance bound of a VSPS case (see the module docstring).

    The problem is built on a copy of the case's plant with the limits' corners smoothed
    (``settings.smoothing``); the scenario's inputs (its load steps) are held at their values
    at the start of each interval.

    Parameters
    ----------
    case : Case
        A variable-speed case on the reduced plant (``ieee24("vsps", ...)``); its controllers
        serve only for the initial guess (when ``initial`` is None), not in the problem.
    settings : BoundSettings, optional
        The problem's settings (default ``BoundSettings()``: a 30 s horizon of 0.1 s
        intervals).
    initial : SimulationResult, optional
        A closed-loop run of the case, at least ``horizon_s`` long, to start from (default:
        one with the case's controllers over the horizon).
    progress : bool, optional
        Print what is being done on stderr (default: when stderr is a terminal).

    Returns
    -------
    BoundResult
        The optimal input schedule, the states at the interval boundaries and the peak
        frequency deviation (pu and Hz) with its time.

    Raises
    ------
    ParameterError
        For a fixed-speed or detailed plant (the bound is over the reduced VSPS plant).
    BoundError
        If IPOPT does not converge.
    SimulationError
        Let through from the initial closed-loop run (when ``initial`` is None) if it fails.

    Examples
    --------
    The solve is not run here: it takes about 15 s already on a 2 s horizon, more on the case
    study's 10 s. It returns a :class:`BoundResult` whose ``max_deviation_hz`` is a lower
    bound on any controller's over that horizon:

    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.optimal.bound import BoundSettings, performance_bound
    >>> case = ieee24("vsps")
    >>> settings = BoundSettings(horizon_s=10.0)
    >>> round(settings.horizon_s / settings.interval_s), case.plant.level
    (100, 'reduced')
    >>> bound = performance_bound(case, settings, progress=False)  # doctest: +SKIP
    >>> bound.status, bound.playback().name  # doctest: +SKIP
    ('Solve_Succeeded', 'bound')
    """
    s = settings or BoundSettings()
    plant = case.plant
    if plant.kind != "vsps" or plant.level != "reduced":
        raise ParameterError(f"performance_bound: the case's plant is {plant.kind}/"
                             f"{plant.level}; the bound is over the reduced VSPS plant")
    from ..models.plant import build_plant

    m = build_plant(plant.grid, plant.units, plant.dispatch_mw, "vsps", "reduced",
                    smoothing=s.smoothing).model
    show = sys.stderr.isatty() if progress is None else progress
    wall0 = time.perf_counter()
    n = plant.n_units
    K = int(round(s.horizon_s / s.interval_s))
    h = s.interval_s
    d = s.degree
    nx, nu = len(m.states), len(m.inputs)
    ctrl = [signal(k, i + 1) for i in range(n) for k in ("P_ref", "G_ref")]
    ci = [m.index("input", c) for c in ctrl]
    t_nodes = np.arange(K + 1) * h
    U_fixed = _load_inputs(case, t_nodes[:-1])

    tau = ca.collocation_points(d, "radau")
    C, D, _ = (np.asarray(v) for v in ca.collocation_coeff(tau))
    tc = (t_nodes[:-1, None] + h * np.asarray(tau)[None, :]).ravel()  # collocation times

    # initial guess: a closed-loop run of the case
    if initial is None:
        from ..simulation import simulate

        if show:
            print(f"bound: initial guess from a {s.horizon_s:g} s closed-loop run",
                  file=sys.stderr)
        initial = simulate(plant, case.controllers, case.scenario, s.horizon_s, progress=False)
    tr = np.asarray(initial.t)
    Xr = np.column_stack([np.interp(np.concatenate([t_nodes, tc]), tr, initial[name])
                          for name in m.states])
    X0g, Z0g = Xr[:K + 1], Xr[K + 1:]
    U0g = np.column_stack([np.interp(t_nodes[:-1], tr, initial[c]) for c in ctrl])

    X = ca.MX.sym("X", nx, K + 1)
    Z = ca.MX.sym("Z", nx, K * d)
    Uc = ca.MX.sym("U", len(ci), K)
    # the peak: chained, one variable per interval constrained equal to the next (the
    # epigraph's rows couple neighbouring intervals only), or one shared by every row (a
    # dense column of the KKT matrix, whose fill-in took most of IPOPT's time)
    nz = K if s.epigraph == "chained" else 1
    zeta = ca.MX.sym("z", 1, nz)
    zcol = ca.horzcat(*[ca.repmat(zeta[min(k, nz - 1)], 1, d) for k in range(K)])
    # full input matrix at every collocation point: the scenario's inputs, the controls
    sel = np.zeros((nu, len(ci)))
    sel[ci, range(len(ci))] = 1.0
    keep = np.ones(nu)
    keep[ci] = 0.0
    Ufull = ca.DM(keep[:, None] * U_fixed) + ca.mtimes(sel, Uc)
    Ucol = ca.horzcat(*[ca.repmat(Ufull[:, k], 1, d) for k in range(K)])
    P = ca.repmat(ca.DM(m.p0), 1, K * d)
    F = m.f.map(K * d, "serial")
    Hm = m.h.map(K * d, "serial")
    fz = F(Z, Ucol, P)
    yz = Hm(Z, Ucol, P)
    dyn, cont = [], []
    for k in range(K):
        Zk = Z[:, k * d:(k + 1) * d]
        poly = ca.horzcat(X[:, k], Zk)
        dyn.append(h * fz[:, k * d:(k + 1) * d] - ca.mtimes(poly, C))
        cont.append(ca.mtimes(poly, D) - X[:, k + 1])
    # path constraints at every collocation point
    w_pcc = Z[m.index("state", "omega_pcc"), :]
    path = [zcol - (w_pcc - 1.0), zcol + (w_pcc - 1.0)]
    chain = zeta[:, 1:] - zeta[:, :-1]
    lim_rows, lim_ub = [], []
    for i, u in enumerate(plant.units):
        dm = u.dfim
        for name, ub in (("I_r", dm.i_r_max), ("I_s", dm.i_s_max), ("U_r", dm.u_r_max)):
            lim_rows.append(yz[m.index("output", signal(name, i + 1)), :])
            lim_ub.append(ub)
    g = ca.vertcat(*[ca.vec(v) for v in dyn], *[ca.vec(v) for v in cont], ca.vec(chain),
                   *[ca.vec(v) for v in path], *[ca.vec(v) for v in lim_rows])
    n_eq = nx * K * d + nx * K + nz - 1
    lbg = np.concatenate([np.zeros(n_eq), np.zeros(2 * K * d), np.full(len(lim_rows) * K * d,
                                                                        -np.inf)])
    ubg = np.concatenate([np.zeros(n_eq), np.full(2 * K * d, np.inf),
                          np.repeat(lim_ub, K * d)])

    # bounds on states (speed, gate, gate velocity) and inputs
    lx = np.full(nx, -np.inf)
    ux = np.full(nx, np.inf)
    lu = np.full(len(ci), -np.inf)
    uu = np.full(len(ci), np.inf)
    for i, u in enumerate(plant.units):
        t = i + 1
        dm, sv, cv = u.dfim, u.servo, u.converter
        k_w, k_g, k_v = (m.index("state", signal(x, t)) for x in ("omega_r", "G", "gv"))
        lx[k_w], ux[k_w] = dm.speed_min, dm.speed_max
        lx[k_g], ux[k_g] = sv.g_min, sv.g_max
        lx[k_v], ux[k_v] = -sv.rate_max, sv.rate_max
        lu[2 * i], uu[2 * i] = cv.p_min, cv.p_max
        lu[2 * i + 1], uu[2 * i + 1] = sv.g_min, sv.g_max
    LU = np.tile(lu[:, None], (1, K))
    UU = np.tile(uu[:, None], (1, K))
    held = _held_intervals(case, s, K)
    LU[:, :held] = UU[:, :held] = plant.u0[ci][:, None]  # the causal bound's wait
    x0 = plant.x0
    LX = np.tile(lx[:, None], (1, K + 1))
    UX = np.tile(ux[:, None], (1, K + 1))
    LX[:, 0] = UX[:, 0] = x0
    _reserve_rows(case, s, LX, m, x0)
    w = ca.vertcat(ca.vec(X), ca.vec(Z), ca.vec(Uc), ca.vec(zeta))
    lbw = np.concatenate([LX.ravel(order="F"), np.tile(lx, K * d), LU.ravel(order="F"),
                          np.zeros(nz)])
    ubw = np.concatenate([UX.ravel(order="F"), np.tile(ux, K * d), UU.ravel(order="F"),
                          np.full(nz, np.inf)])
    u_prev = ca.horzcat(ca.DM(plant.u0[ci]), Uc[:, :-1])
    moves = ca.sumsqr(Uc - u_prev) / K
    J = zeta[0] + s.w_move * moves
    z0 = float(np.max(np.abs(Xr[:, m.index("state", "omega_pcc")] - 1.0)))
    w0 = np.concatenate([X0g.T.ravel(order="F"), Z0g.T.ravel(order="F"),
                         U0g.T.ravel(order="F"), np.full(nz, z0)])
    w0 = np.clip(w0, lbw, ubw)
    solver = ca.nlpsol("bound", "ipopt", {"x": w, "f": J, "g": g},
                       {"expand": True,  # SX graph: the same problem, about 2x faster
                        "ipopt.tol": s.tol, "ipopt.max_iter": s.max_iter,
                        "ipopt.print_level": 0, "print_time": False,
                        "ipopt.mu_strategy": "adaptive", "ipopt.sb": "yes",
                        "ipopt.mumps_pivot_order": _MUMPS_ORDERING[s.ordering]})
    if show:
        print(f"bound: IPOPT on {w.numel()} variables, {g.numel()} constraints "
              f"({K} intervals of {h:g} s, {d} collocation points each)", file=sys.stderr)
    sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    if not stats["success"]:
        raise BoundError(f"the bound's optimal-control problem was not solved: IPOPT "
                         f"{stats['return_status']} after {stats['iter_count']} iterations")
    wv = np.asarray(sol["x"]).ravel()
    Xs = wv[:nx * (K + 1)].reshape(K + 1, nx)
    Zs = wv[nx * (K + 1):nx * (K + 1) + nx * K * d].reshape(K * d, nx)
    Us = wv[nx * (K + 1) + nx * K * d:-nz].reshape(K, len(ci))
    dev = Zs[:, m.index("state", "omega_pcc")] - 1.0
    k = int(np.argmax(np.abs(dev)))
    f0 = plant.frequency_hz
    return BoundResult(t_nodes, Xs, list(m.states), {c: Us[:, j] for j, c in enumerate(ctrl)},
                       h, float(abs(dev[k])), float(abs(dev[k]) * f0), float(tc[k]),
                       stats["return_status"], int(stats["iter_count"]),
                       time.perf_counter() - wall0, s)
