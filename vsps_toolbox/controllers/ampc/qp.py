"""The AMPC's quadratic program, in PIQP's form, with a sparsity pattern fixed at set-up.

Decision variables, stage by stage (the order PIQP's multistage backend needs)::

    z = [u_0 | x_1 t_1 s_1 u_1 | ... | x_{N-1} t_{N-1} s_{N-1} u_{N-1} | x_N t_N s_N]

``x_m`` the state at step ``m``, ``u_m`` the commands ``(P_ref[i], G_ref[i])`` of every unit
over step ``m``, both as deviations from the estimate ``x_hat`` and from the point of
linearization ``u_lin``; ``t_m >= 0`` the frequency's shortfall below its target (the one-sided
tracking); ``s_m >= 0`` the slacks of the softened constraints of every unit, two per unit
(:data:`~vsps_toolbox.controllers.ampc.qp.SLACKS`): one shared by its DFIM limits, one by its
rotor-speed and gate ranges (a stage of few variables keeps PIQP's multistage factorization
cheap: its cost grows with the cube of the stage size).

Problem (PIQP: ``min 1/2 z'Pz + c'z`` s.t. ``Az = b``, ``h_l <= Gz <= h_u``, ``x_l <= z <= x_u``)::

    min  sum_{m=1}^{N} [ 1/2 p_pcc (t_m^2 + overshoot_weight (e_m + t_m)^2)
                         + sum_i 1/2 p_i (omega_r,i,m - omega_r,i*)^2
                         + sum_i (slack_linear s_m,i + 1/2 slack_quadratic s_m,i^2) ]
       + sum_{m=0}^{N-1} sum_i 1/2 [ r_p dP_ref,i,m^2 + r_g dG_ref,i,m^2 ]
       + sum_{m=0}^{N-1} [ 1/2 plan_weight |u_m - u_m^prev|^2
                           + sum_i 1/2 p_share (P_ref,i,m - P_ref,i*)^2 ]
    s.t. x_{m+1} = A_d,m x_m + B_d,m u_m + c_m                     (dynamics)
         u_m = u_{m-1}, m >= Nc                                     (move blocking)
         t_m + e_m >= 0,  e_m = omega_pcc,m - 1 - domega*_PCC       (one-sided tracking)
         per unit i, step m = 1..N (soft):
           rotor_current, stator_current (6), (9):  a . dy_m <= upper + s
           rotor_voltage_steady (11):  lower - s <= a . dy_m <= upper + s
           rotor_speed:     speed_min - s <= omega_r,i,m <= speed_max + s
           gate_position:   g_min - s <= G_i,m <= g_max + s
         per unit i, step m = 0..N-1 (hard):
           gate_rate:       |k_a (G_ref,i,m - G_i,m)| <= rate_max
           rotor_voltage_dynamic (14):  min(lower, 0) <= K_P2Ur (P_ref,i,m - P_ref,i,m-1)
                                        <= max(upper, 0)
           converter_power: p_min <= P_ref,i,m <= p_max     (bounds)
           gate no-reverse: G_ref,i,m >= min(G_ref,i,set, G_ref,i,last)  (bounds, with a load
                            increase; <= max(...) with a decrease; AMPCSettings.gate_no_reverse),
                            >= G_ref,i,last from gate_hold s after the event on

with ``d`` the move from the previous step (the first move from the applied command),
``u^prev`` the previous plan shifted one step (absent at the first step), ``P_ref,i*`` unit
``i``'s share of the imbalance by eq. (1), ``overshoot_weight = 1`` for the
literal eq. (2) (the cost is then ``1/2 p_pcc e_m^2``) and the setting ``overshoot_weight``
for the one-sided form, and ``dy_m`` the deviations of
``(P_e,i, omega_pcc, omega_r,i)`` from the point where the rows were evaluated. The soft rows'
slacks carry the exact penalty ``slack_linear s + slack_quadratic s^2 / 2``: with
``slack_linear`` above the hard problem's
multipliers the solution is the hard one whenever that is feasible, and the QP is always
feasible. ``P`` is kept as its upper triangle (what PIQP reads).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ...errors import ParameterError
from ...symbolic.constraints import ROW_NAMES
from .pattern import FixedPattern
from .prediction import StageModels

__all__ = ["MPCLayout", "MPCProblem", "TerminalRows", "spread_moves", "SoftRow", "HardRow", "SOFT",
           "HARD", "SOFT_ROWS", "HARD_ROWS", "SLACKS", "SLACK_OF"]

@dataclass(frozen=True)
class SoftRow:
    """One softened inequality row of the QP, per unit and state step.

    Parameters
    ----------
    name : str
        The constraint (an equivalent-constraint row's name of
        :data:`vsps_toolbox.symbolic.constraints.ROW_NAMES`, or a range's).
    side : {"upper", "lower"}
        Which side it bounds (the slack relaxes that side).
    slack : str
        The slack it shares (one of :data:`SLACKS`).
    bounds : str
        What it bounds: ``"dfim"`` (the equivalent-constraint row ``name`` over
        ``(P_e, omega_pcc, omega_r)``), ``"omega_r"`` or ``"G"`` (the unit's output, between
        the :class:`UnitLimits` fields ``limit``).
    limit : str, optional
        The :class:`UnitLimits` field of a range row's bound (``"speed_max"``).

    Examples
    --------
    >>> from vsps_toolbox.controllers.ampc.qp import SOFT, SOFT_POS
    >>> SOFT_POS[("rotor_speed", "lower")], SOFT[SOFT_POS[("rotor_speed", "lower")]].limit
    (5, 'speed_min')
    """

    name: str
    side: str
    slack: str
    bounds: str
    limit: str = ""


@dataclass(frozen=True)
class HardRow:
    """One hard inequality row of the QP, per unit and input step.

    Parameters
    ----------
    name : str
        The constraint (``"gate_rate"``, ``"rotor_voltage_dynamic"``).

    Examples
    --------
    >>> from vsps_toolbox.controllers.ampc.qp import HARD, HARD_POS
    >>> [r.name for r in HARD], HARD_POS["rotor_voltage_dynamic"]
    (['gate_rate', 'rotor_voltage_dynamic'], 1)
    """

    name: str


#: The slacks per unit and step: one for its DFIM limits, one for its speed and gate ranges.
SLACKS = ("electrical", "mechanical")
#: The softened rows per unit and step, in the order of the QP's rows: the one declaration
#: every index of the soft rows, their slacks and their sides is derived from.
SOFT = (SoftRow("rotor_current", "upper", "electrical", "dfim"),
        SoftRow("stator_current", "upper", "electrical", "dfim"),
        SoftRow("rotor_voltage_steady", "upper", "electrical", "dfim"),
        SoftRow("rotor_voltage_steady", "lower", "electrical", "dfim"),
        SoftRow("rotor_speed", "upper", "mechanical", "omega_r", "speed_max"),
        SoftRow("rotor_speed", "lower", "mechanical", "omega_r", "speed_min"),
        SoftRow("gate_position", "upper", "mechanical", "G", "g_max"),
        SoftRow("gate_position", "lower", "mechanical", "G", "g_min"))
#: The hard rows per unit and input step, in the order of the QP's rows (kind by kind, each
#: over the units).
HARD = (HardRow("gate_rate"), HardRow("rotor_voltage_dynamic"))
#: Softened rows per unit and step, in order: (constraint, side).
SOFT_ROWS = tuple((r.name, r.side) for r in SOFT)
#: Which slack each softened constraint uses.
SLACK_OF = {r.name: r.slack for r in SOFT}
#: Hard rows per unit and input step.
HARD_ROWS = tuple(r.name for r in HARD)
#: Soft rows per unit and step.
N_SOFT = len(SOFT)
#: The position of each (constraint, side) among a unit's soft rows.
SOFT_POS = {(r.name, r.side): k for k, r in enumerate(SOFT)}
#: The position of each hard row's block among a step's hard rows (times the units).
HARD_POS = {r.name: k for k, r in enumerate(HARD)}
_SLACK_OF = np.array([SLACKS.index(r.slack) for r in SOFT])
_SIGN = np.array([-1.0 if r.side == "upper" else 1.0 for r in SOFT])


def spread_moves(N: int, Nc: int) -> tuple[int, ...]:
    """``Nc`` move steps spread geometrically over a horizon of ``N`` steps.

    Step ``k`` of the ``Nc`` is at ``round(N^(k / Nc)) - 1`` (at least one after the previous):
    dense where the plan acts first, sparse towards the horizon's end, so that few moves
    shape a plan over a long horizon.

    Parameters
    ----------
    N : int
        Prediction horizon, steps (``>= 1``).
    Nc : int
        Number of moves, ``1 <= Nc <= N``.

    Returns
    -------
    tuple of int
        Increasing steps, the first 0, all below ``N``.

    Examples
    --------
    >>> from vsps_toolbox.controllers.ampc.qp import spread_moves
    >>> spread_moves(100, 6), spread_moves(5, 5), spread_moves(40, 1)
    ((0, 1, 4, 9, 21, 45), (0, 1, 2, 3, 4), (0,))
    """
    out = [0]
    for k in range(1, Nc):
        out.append(max(out[-1] + 1, int(round(N ** (k / Nc))) - 1))
    # the last ones may run past the horizon when Nc is close to N: pack them at its end
    for j in range(len(out) - 1, 0, -1):
        out[j] = min(out[j], N - (len(out) - j))
    return tuple(out)


@dataclass(frozen=True)
class UnitLimits:
    """What the QP needs of one unit (pu).

    ``speed_min`` and ``speed_max`` are the rows' speed range (narrowed by the margin);
    ``speed_floor`` and ``speed_ceiling`` the machine's own (default: the same).
    """

    speed_min: float
    speed_max: float
    g_min: float
    g_max: float
    band: float  # rate_max / k_a: |G_ref - G| that drives the gate at its rate limit
    p_min: float
    p_max: float
    speed_floor: float | None = None
    speed_ceiling: float | None = None

    def widened(self, speed: float) -> "UnitLimits":
        """The limits with the rows' speed range widened to ``speed`` where it lies between
        that range and the machine's limits (never past them), pu.

        A unit dispatched at its speed limit (the hill chart's optimum speed capped at
        ``speed_min`` or ``speed_max``) starts outside the narrowed range: widened to its
        steady speed, the range lets it hold its dispatch, where the narrowed one would make
        the QP spend the converter's power on pulling the rotor inside the margin with nothing
        disturbing it (:meth:`restored` narrows it again as the rotor moves inside).
        """
        floor = self.speed_min if self.speed_floor is None else self.speed_floor
        ceiling = self.speed_max if self.speed_ceiling is None else self.speed_ceiling
        lo = min(self.speed_min, max(speed, floor))
        hi = max(self.speed_max, min(speed, ceiling))
        if (lo, hi) == (self.speed_min, self.speed_max):
            return self
        return dataclasses.replace(self, speed_min=lo, speed_max=hi)

    def restored(self, narrowed: "UnitLimits", speed: float) -> "UnitLimits":
        """Widened limits (:meth:`widened`) moved back towards the ``narrowed`` ones as far
        as the estimated ``speed`` (pu) allows: once the rotor is inside the narrowed range,
        the margin is whole again; the range never widens here."""
        lo = max(self.speed_min, min(narrowed.speed_min, speed))
        hi = min(self.speed_max, max(narrowed.speed_max, speed))
        if (lo, hi) == (self.speed_min, self.speed_max):
            return self
        return dataclasses.replace(self, speed_min=lo, speed_max=hi)


@dataclass
class MPCLayout:
    """Indices of the variables and rows of the QP.

    The variables are ordered stage by stage (see the module docstring):
    ``z = [u_0 | x_1 t_1 s_1 u_1 | ... | x_N t_N s_N]``.

    Parameters
    ----------
    N : int
        Prediction horizon, steps.
    Nc : int
        Control horizon, steps (``1 <= Nc <= N``).
    nx : int
        Number of states of the prediction model.
    n : int
        Number of units (two commands and ``len(SLACKS)`` slacks each).
    moves : tuple of int, optional
        The input steps where the commands may move (increasing, the first 0, all below
        ``N``); the others equal their previous step's. Default: the first ``Nc`` steps.
    peak : bool, optional
        The peak objective's layout: ``t_m = t_{m+1}`` over the horizon (one epigraph
        variable of the deviation), ``N - 1`` more equalities. Default False.
    shared_slacks : bool, optional
        One set of slacks for the whole horizon (``s_m = s_{m+1}``, ``(N - 1) ns`` more
        equalities): a slack then bounds the largest violation of its rows over the horizon,
        and the condensed problem keeps ``ns`` slack variables instead of ``N ns``. Default
        False (a slack per step).

    Attributes
    ----------
    nu, ns : int
        Commands (``2 n``) and slacks (``len(SLACKS) n``) per step.
    stage : int
        Variables per full stage, ``nx + 1 + ns + nu``.
    ix, it, isl : ndarray of int
        Start of ``x_m``, index of ``t_m`` and start of ``s_m`` in ``z``, ``m = 1..N``.
    iu : ndarray of int
        Start of ``u_m`` in ``z``, ``m = 0..N-1``.
    nz : int
        Number of variables.
    n_eq : int
        Number of equality rows (dynamics and move blocking).
    rx, ru : int
        Inequality rows per state step (the soft rows and the tracking row) and per input
        step (the hard rows).
    n_in : int
        Number of inequality rows.

    Examples
    --------
    The size of the default AMPC's QP on two units (22 states):

    >>> from vsps_toolbox.controllers.ampc import MPCLayout
    >>> L = MPCLayout(N=40, Nc=10, nx=22, n=2)
    >>> L.nz, L.n_eq, L.n_in, L.stage
    (1240, 1000, 840, 31)
    >>> L.iu[:2].tolist(), L.ix[:2].tolist()
    ([0, 31], [4, 35])
    """

    N: int
    Nc: int
    nx: int
    n: int
    moves: tuple = ()
    peak: bool = False
    shared_slacks: bool = False

    def __post_init__(self) -> None:
        N, nx, n = self.N, self.nx, self.n
        self.moves = tuple(int(m) for m in self.moves) or tuple(range(self.Nc))
        if (self.moves[0] != 0 or len(set(self.moves)) != len(self.moves)
                or list(self.moves) != sorted(self.moves) or self.moves[-1] >= N):
            raise ValueError(f"moves = {self.moves}: expected increasing steps from 0, < N = {N}")
        #: the input steps whose command equals the previous step's (move blocking)
        self.blocked = np.setdiff1d(np.arange(1, N), self.moves)
        self.nu = 2 * n
        self.ns = len(SLACKS) * n
        self.stage = nx + 1 + self.ns + self.nu
        m = np.arange(1, N + 1)
        #: start of x_m, t_m, s_m (m = 1..N), of u_m (m = 0..N-1)
        self.ix = self.nu + (m - 1) * self.stage
        self.it = self.ix + nx
        self.isl = self.it + 1
        self.iu = np.concatenate([[0], self.isl[:-1] + self.ns])
        self.nz = self.nu + (N - 1) * self.stage + nx + 1 + self.ns
        self.n_eq = (N * nx + len(self.blocked) * self.nu + (N - 1 if self.peak else 0)
                     + ((N - 1) * self.ns if self.shared_slacks else 0))
        self.rx = N_SOFT * n + 1  # soft rows and the tracking row, per state step
        self.ru = len(HARD_ROWS) * n  # hard rows per input step
        self.n_in = N * self.rx + N * self.ru

    def x(self, z: np.ndarray) -> np.ndarray:
        """The states of steps 1..N in a solution.

        Parameters
        ----------
        z : ndarray
            A vector of the QP's variables, ``(nz,)``.

        Returns
        -------
        ndarray
            ``(N, nx)``, deviations from the estimate.
        """
        return z[self.ix[:, None] + np.arange(self.nx)]

    def u(self, z: np.ndarray) -> np.ndarray:
        """The commands of steps 0..N-1 in a solution.

        Parameters
        ----------
        z : ndarray
            A vector of the QP's variables, ``(nz,)``.

        Returns
        -------
        ndarray
            ``(N, nu)``, ordered ``P_ref[1], G_ref[1], P_ref[2], ...``, deviations from the
            point of linearization.
        """
        return z[self.iu[:, None] + np.arange(self.nu)]

    def s(self, z: np.ndarray) -> np.ndarray:
        """The slacks of steps 1..N in a solution.

        Parameters
        ----------
        z : ndarray
            A vector of the QP's variables, ``(nz,)``.

        Returns
        -------
        ndarray
            ``(N, len(SLACKS), n)``, pu of violation.
        """
        return z[self.isl[:, None] + np.arange(self.ns)].reshape(self.N, len(SLACKS), self.n)


@dataclass(frozen=True)
class TerminalRows:
    """The form of the AMPC's terminal speed rows (one per unit, at the horizon's last step,
    softened by the unit's mechanical slack of that step).

    Each row reads ``sign (domega_r/dt + lambda (omega_r - omega_lim)) >= 0`` at step ``N``:
    with ``sign = +1`` (a load increase) the rotor's speed margin above its floor
    ``omega_lim`` decays no faster than at the rate ``lambda``; with ``lambda = 0`` the
    rotor no longer gives up speed at all (a decrease: the same towards the ceiling).

    Parameters
    ----------
    form : {"step", "settled"}
        How ``domega_r/dt`` is read: ``"step"``, the speed's last step over ``T_s``;
        ``"settled"``, the rotor's acceleration at step ``N`` with the ``fast`` states at
        their steady state (:meth:`MPCProblem.settled_rotor_rows`).
    fast : tuple of int
        The state indices that settle (``"settled"``): each unit's servo, water column and
        converter.
    speed : tuple of int
        The rotor speeds' state indices, one per unit (``"settled"``).
    sample_time : float
        ``T_s``, s.
    decay : float
        ``lambda``, 1/s (default 0).

    Examples
    --------
    >>> from vsps_toolbox.controllers.ampc.qp import TerminalRows
    >>> TerminalRows().form, TerminalRows().decay
    ('step', 0.0)
    """

    form: str = "step"
    fast: tuple = ()
    speed: tuple = ()
    sample_time: float = 0.1
    decay: float = 0.0

    def __post_init__(self) -> None:
        if self.form not in ("step", "settled"):
            raise ParameterError(f"form = {self.form!r}: expected 'step' or 'settled'")
        object.__setattr__(self, "fast", np.asarray(self.fast, int))
        object.__setattr__(self, "speed", np.asarray(self.speed, int))


class MPCProblem:
    """Builds the QP's matrices every step on a pattern fixed once.

    The sparsity patterns of ``P`` (upper triangle), ``A`` and ``G`` are fixed here, from the
    layout and the structure of ``C``; :meth:`assemble` fills their values at every step.

    Parameters
    ----------
    layout : MPCLayout
        The variables and rows.
    outputs : dict
        Indices in the model's outputs: ``"pcc"`` (int), ``"P_e"``, ``"omega_r"``, ``"G"`` (one
        per unit).
    c_pattern : ndarray of bool, ``(ny, nx)``
        Structural pattern of the output Jacobian ``C``.
    controls : ndarray of int
        The model-input index of each command of ``u`` (``P_ref[1], G_ref[1], ...``).
    limits : list of UnitLimits
        Per unit (pu): its speed range (``speed_min``, ``speed_max``), gate range (``g_min``,
        ``g_max``), the servo's linear band ``band = rate_max / k_a`` and the converter's
        power range (``p_min``, ``p_max``).
    weights : dict
        By the settings' names: ``p_pcc``, ``overshoot_weight`` (the weight above the
        frequency target as a fraction of ``p_pcc``; 1 for the literal objective), ``p_i``,
        ``r_p``, ``r_g``, ``slack_linear``, ``slack_quadratic``, optionally ``plan_weight``
        and ``p_share`` (absent: 0); see
        :class:`~vsps_toolbox.controllers.AMPCSettings`.
    has_dynamic : bool
        Whether the rotor-voltage dynamic row (14) exists.
    terminal : TerminalRows, optional
        The form of the terminal speed rows (:class:`TerminalRows`); default the rotor
        speed's last step, with no decay.

    Attributes
    ----------
    A, G, P : FixedPattern
        The patterns of the equalities, the inequalities and the cost's upper triangle.
    row_name, row_unit, row_step : ndarray
        Per inequality row: the constraint's name (``""`` for the tracking row), the unit
        (1-based; 0 for the tracking row) and the step.

    Examples
    --------
    The default AMPC's QP, and the constraints active after a 300 MW imbalance:

    >>> from vsps_toolbox.cases import ieee24
    >>> ampc = ieee24("vsps", "ampc").controllers[0]
    >>> prob = ampc.problem
    >>> prob.A.shape, prob.G.shape, prob.P.shape
    ((1775, 1860), (1260, 1860), (1860, 1860))
    >>> ampc.plan_for(ampc.model_plant.x0, d_hat=3.0)["status"]
    'solved'
    >>> qp = ampc.last_qp
    >>> prob.active(qp, qp["x"])[:2]
    [('gate_rate', 1, 0), ('gate_rate', 2, 0)]
    """

    def __init__(self, layout: MPCLayout, outputs: dict, c_pattern: np.ndarray,
                 controls: np.ndarray, limits: list[UnitLimits], weights: dict,
                 has_dynamic: bool, terminal: TerminalRows | None = None) -> None:
        L = self.L = layout
        self.terminal = terminal if terminal is not None else TerminalRows()
        self.limits, self.w = limits, dict(weights)
        self.controls = np.asarray(controls)
        self.has_dynamic = has_dynamic
        n = L.n
        # outputs each row combines: soft rows of unit i and the tracking row
        self.sel = np.array([outputs["pcc"], *outputs["P_e"], *outputs["omega_r"],
                             *outputs["G"]])
        self.i_pcc = 0
        self.i_pe = 1 + np.arange(n)
        self.i_wr = 1 + n + np.arange(n)
        self.i_g = 1 + 2 * n + np.arange(n)
        cpat = np.asarray(c_pattern, bool)[self.sel]  # (n_sel, nx)
        # the columns of x each soft/tracking row touches (fixed, from C's structure)
        row_out = []  # outputs combined by each row of a stage, in row order
        for i in range(n):
            row_out += [self._row_outputs(row, i) for row in SOFT]
        row_out.append([self.i_pcc])
        self._xcols = [np.nonzero(cpat[o].any(axis=0))[0] for o in row_out]
        rr = np.concatenate([np.full(len(c), r) for r, c in enumerate(self._xcols)])
        cc = np.concatenate(self._xcols)
        self._gx_r, self._gx_c = rr, cc
        # cost pattern of the state block: outer products of the tracked outputs' columns
        tracked = np.nonzero(cpat[[self.i_pcc, *self.i_wr]].any(axis=0))[0]
        pr, pc = np.meshgrid(tracked, tracked, indexing="ij")
        up = pr <= pc
        self._pxx = (pr[up], pc[up])
        self._pcc_cols = np.nonzero(cpat[self.i_pcc])[0]
        self._build_patterns()
        self._meta()

    # -- set-up ------------------------------------------------------------------------
    def _row_outputs(self, row: SoftRow, i: int) -> list[int]:
        """The selected outputs soft row ``row`` of unit ``i`` combines."""
        if row.bounds == "dfim":
            return [self.i_pe[i], self.i_pcc, self.i_wr[i]]
        return [self.i_wr[i] if row.bounds == "omega_r" else self.i_g[i]]

    def _build_patterns(self) -> None:
        L = self.L
        N, nx, nu, n = L.N, L.nx, L.nu, L.n
        jx, ju = np.arange(nx), np.arange(nu)
        # equalities
        A = FixedPattern((L.n_eq, L.nz))
        dyn = np.arange(N)[:, None] * nx + jx  # (N, nx) row of x_{m+1}'s equation
        A.add("I", dyn, L.ix[:, None] + jx, 1.0)
        A.add("Ad", dyn[1:, :, None], (L.ix[:-1, None] + jx)[:, None, :])
        A.add("Bd", dyn[:, :, None], (L.iu[:, None] + ju)[:, None, :])
        nb = len(L.blocked)
        if nb:
            blk = N * nx + np.arange(nb)[:, None] * nu + ju
            A.add("blk+", blk, L.iu[L.blocked, None] + ju, 1.0)
            A.add("blk-", blk, L.iu[L.blocked - 1, None] + ju, -1.0)
        if L.peak:  # the peak deviation: one value over the horizon, t_m = t_{m+1}
            chain = N * nx + nb * nu + np.arange(N - 1)
            A.add("peak+", chain, L.it[:-1], 1.0)
            A.add("peak-", chain, L.it[1:], -1.0)
        if L.shared_slacks:  # one set of slacks over the horizon, s_m = s_{m+1}
            first = N * nx + nb * nu + (N - 1 if L.peak else 0)
            js = np.arange(L.ns)
            chain = first + np.arange(N - 1)[:, None] * L.ns + js
            A.add("slack+", chain, L.isl[:-1, None] + js, 1.0)
            A.add("slack-", chain, L.isl[1:, None] + js, -1.0)
        A.freeze()
        self.A = A
        # inequalities
        G = FixedPattern((L.n_in, L.nz))
        rx0 = np.arange(N)[:, None] * L.rx
        G.add("x", rx0 + self._gx_r, L.ix[:, None] + self._gx_c)
        soft = np.arange(N_SOFT * n)  # unit by unit, each unit's rows in SOFT's order
        slack = _SLACK_OF[soft % N_SOFT] * n + soft // N_SOFT
        G.add("s", rx0 + soft, L.isl[:, None] + slack, _SIGN[soft % N_SOFT])
        G.add("t", rx0[:, 0] + N_SOFT * n, L.it, 1.0)
        ru0 = N * L.rx + np.arange(N)[:, None] * L.ru
        units = np.arange(n)
        rate, dyn = HARD_POS["gate_rate"] * n, HARD_POS["rotor_voltage_dynamic"] * n
        G.add("rate_u", ru0 + rate + units, L.iu[:, None] + 2 * units + 1, 1.0)
        gcols = [np.nonzero(self._gate_pattern()[i])[0] for i in range(n)]
        gr = np.concatenate([np.full(len(c), i) for i, c in enumerate(gcols)])
        gc = np.concatenate(gcols)
        G.add("rate_x", ru0[1:] + rate + gr, L.ix[:-1, None] + gc)
        if self.has_dynamic:
            G.add("dyn_u", ru0 + dyn + units, L.iu[:, None] + 2 * units)
            G.add("dyn_prev", ru0[1:] + dyn + units, L.iu[:-1, None] + 2 * units)
        G.freeze()
        self.G = G
        self._gate_cols = (gr, gc)
        # cost, upper triangle
        P = FixedPattern((L.nz, L.nz))
        P.add("xx", L.ix[:, None] + self._pxx[0], L.ix[:, None] + self._pxx[1])
        w = self.w
        r = np.tile([w["r_p"], w["r_g"]], n)
        # the peak: one value over the horizon, its weight shared by the N stages
        P.add("tt", L.it, L.it, w["p_pcc"] / L.N if L.peak else
              w["p_pcc"] * (1.0 + w["overshoot_weight"]))
        P.add("tx", L.ix[:, None] + self._pcc_cols, L.it[:, None])
        # shared slacks: one value over the horizon, its weight shared by the N stages
        self._slack_share = 1.0 / N if L.shared_slacks else 1.0
        P.add("ss", L.isl[:, None] + np.arange(L.ns), L.isl[:, None] + np.arange(L.ns),
              w["slack_quadratic"] * self._slack_share)
        P.add("uu", L.iu[:, None] + ju, L.iu[:, None] + ju)
        P.add("uu-", L.iu[:-1, None] + ju, L.iu[1:, None] + ju, -r)
        P.freeze()
        self.P = P

    def _gate_pattern(self) -> np.ndarray:
        cols = np.zeros((self.L.n, self.L.nx), bool)
        for i in range(self.L.n):
            cols[i, self._xcols[N_SOFT * i + SOFT_POS["gate_position", "upper"]]] = True
        return cols

    def _meta(self) -> None:
        """Name, unit and step of every inequality row (for the active-constraint report)."""
        L = self.L
        names, units, steps = [], [], []
        for m in range(1, L.N + 1):
            for i in range(L.n):
                for name, _ in SOFT_ROWS:
                    names.append(name)
                    units.append(i + 1)
                    steps.append(m)
            names.append("")  # the tracking row is part of the objective
            units.append(0)
            steps.append(m)
        for m in range(L.N):
            for kind in HARD_ROWS:
                for i in range(L.n):
                    names.append(kind)
                    units.append(i + 1)
                    steps.append(m)
        self.row_name = np.array(names, dtype=object)
        self.row_unit = np.array(units)
        self.row_step = np.array(steps)

    # -- each step ---------------------------------------------------------------------
    def assemble(self, stages: StageModels, x_hat: np.ndarray, u_lin: np.ndarray,
                 u_prev: np.ndarray, dw_target: float, wr_target: np.ndarray,
                 rows_A: np.ndarray, rows_lo: np.ndarray, rows_up: np.ndarray,
                 p_bounds: tuple[np.ndarray, np.ndarray] | None = None,
                 g_bounds: tuple[np.ndarray, np.ndarray] | None = None,
                 u_plan: np.ndarray | None = None, p_target: np.ndarray | None = None,
                 peak_floor: float = 0.0, peak_sign: float = 1.0,
                 terminal_sign: float = 0.0, terminal_decay: float | None = None) -> dict:
        """The QP's data for this step.

        Parameters
        ----------
        stages : StageModels
            One point (LTI) or ``N + 1`` points along the trajectory: point ``m`` linearizes
            the dynamics of step ``m`` (``m < N``) and the outputs at step ``m`` (``m >= 1``).
        x_hat : ndarray
            The estimate (the origin of the state variables).
        u_lin : ndarray
            All model inputs at the linearization (the origin of the command variables is its
            control part).
        u_prev : ndarray
            The commands applied over the last step (``nu``).
        dw_target : float
            ``domega*_PCC`` of eq. (1), pu.
        wr_target : ndarray
            Each unit's ``omega_r*``.
        rows_A, rows_lo, rows_up : ndarray
            The equivalent-constraint rows at each point, ``(S, n, k, 4)``, ``(S, n, k)``.
        p_bounds : tuple of ndarray, optional
            Each unit's bounds on its power command, tighter than the converter's range
            (the no-reverse constraint); default the converter's range.
        g_bounds : tuple of ndarray, optional
            Each unit's bounds on its gate command (the gate's no-reverse constraint);
            default none (the gate's range bounds its position, softly).
        u_plan : ndarray, optional
            ``(N, nu)``: the previous plan's commands, shifted one step; with the weight
            ``plan_weight`` the plan is kept close to it (a proximal term).
        p_target : ndarray, optional
            Each unit's steady-state power command (its share of eq. (1)); with the weight
            ``p_share`` the power commands are drawn towards it.
        peak_floor, peak_sign : float, optional
            With the peak objective (``layout.peak``): the largest deviation so far,
            ``peak_sign (1 - omega_pcc)``, pu (the peak variable's lower bound: a future
            deviation up to it costs nothing more), and the side the frequency is driven to
            (``+1``, a load increase: below 1 pu; ``-1``: above). Default 0 and ``+1``.
        terminal_sign : float, optional
            With ``+1`` (a load increase) or ``-1`` (a decrease), the terminal speed rows are
            appended (one per unit, after the hard rows): ``terminal_sign (omega_r,i,N -
            omega_r,i,N-1) + s_i >= 0`` with ``s_i`` the unit's mechanical slack of step
            ``N``, or another form (:class:`TerminalRows`); ``0`` (the default) for none.
        terminal_decay : float, optional
            The decay ``lambda`` of the terminal rows, 1/s (default None:
            :attr:`terminal`'s).

        Returns
        -------
        dict
            ``P`` (upper triangle), ``c``, ``A``, ``b``, ``G``, ``h_l``, ``h_u``, ``x_l``,
            ``x_u``, ``const`` (the objective's constant term) and the stage models the
            dynamics rows hold, ``Ad`` ``(N, nx, nx)`` and ``Bd`` ``(N, nx, nu)`` (step ``m``:
            ``x_{m+1} = Ad[m] x_m + Bd[m] u_m + b_m``; what
            :class:`~vsps_toolbox.controllers.ampc.condensed.Condenser` eliminates the states
            with).
        """
        L, w = self.L, self.w
        N, n, nx = L.N, L.n, L.nx
        S = len(stages.xbar)
        dyn_pt = np.minimum(np.arange(N), S - 1)
        out_pt = np.minimum(np.arange(1, N + 1), S - 1)
        uc = self.controls
        ulc = u_lin[uc]
        # dynamics: delta x_{m+1} = Ad delta x_m + Bd delta u_m + c_m
        Ad, Bd = stages.Ad, stages.Bd[:, :, uc]
        dx = x_hat - stages.xbar  # (S, nx)
        du = u_lin[None] - stages.ubar
        cst = (-dx + np.einsum("sij,sj->si", Ad, dx) + np.einsum("sij,sj->si", stages.Bd, du)
               + stages.g)
        b = np.concatenate([cst[dyn_pt].ravel(), np.zeros(L.n_eq - N * nx)])
        A = self.A.matrix({"Ad": -Ad[dyn_pt[1:]], "Bd": -Bd[dyn_pt]})
        # outputs: y_m = ybase_m + Cs_m delta x_m
        Cs = stages.C[:, self.sel, :]  # (S, n_sel, nx)
        ybase = stages.h[:, self.sel] + np.einsum("sij,sj->si", Cs, dx)
        rA = rows_A[..., :3]  # steady coefficients over (dP_e, domega_pcc, domega_r)
        # soft rows: coefficients over the selected outputs, and bounds
        track = N_SOFT * n  # the tracking row, after every unit's soft rows
        coef = np.zeros((S, track + 1, len(self.sel)))
        lo = np.full((S, track + 1), -np.inf)
        hi = np.full((S, track + 1), np.inf)
        off = ybase - stages.h[:, self.sel]  # deviation of the origin from each row's point
        for i, lim in enumerate(self.limits):
            for k, row in enumerate(SOFT):
                rr = N_SOFT * i + k
                cols = self._row_outputs(row, i)
                if row.bounds == "dfim":
                    r = ROW_NAMES.index(row.name)
                    a = rA[:, i, r]  # (S, 3)
                    coef[:, rr, cols] = a
                    shift = np.einsum("sj,sj->s", a, off[:, cols])
                    if row.side == "upper":
                        hi[:, rr] = rows_up[:, i, r] - shift
                    else:
                        lo[:, rr] = rows_lo[:, i, r] - shift
                else:
                    coef[:, rr, cols[0]] = 1.0
                    bound = getattr(lim, row.limit) - ybase[:, cols[0]]
                    if row.side == "upper":
                        hi[:, rr] = bound
                    else:
                        lo[:, rr] = bound
        e0 = ybase[:, self.i_pcc] - 1.0 - dw_target  # frequency error at the origin
        if L.peak:  # t_m >= peak_sign (1 - omega_pcc,m): the deviation's epigraph
            coef[:, track, self.i_pcc] = peak_sign
            lo[:, track] = -peak_sign * (ybase[:, self.i_pcc] - 1.0)
        else:  # t_m >= -e_m: the shortfall below the target
            coef[:, track, self.i_pcc] = 1.0
            lo[:, track] = -e0
        Wx = np.einsum("srk,skj->srj", coef, Cs)  # (S, rows, nx)
        gx = Wx[:, self._gx_r, self._gx_c][out_pt]
        # hard rows
        gr, gc = self._gate_cols
        gate_c = Cs[:, self.i_g, :]  # (S, n, nx)
        rate_x = -gate_c[:, gr, gc][out_pt[:-1]]
        band = np.array([lim.band for lim in self.limits]) * (1.0 - 1e-6)
        # the gate position at the start of each input step (step 0: the estimate's)
        g_at = np.vstack([ybase[:1, self.i_g], ybase[out_pt[:-1]][:, self.i_g]])
        ru_lo = np.zeros((N, L.ru))
        ru_hi = np.zeros((N, L.ru))
        g_lin = ulc[1::2]
        rate = slice(HARD_POS["gate_rate"] * n, (HARD_POS["gate_rate"] + 1) * n)
        dyn = slice(HARD_POS["rotor_voltage_dynamic"] * n,
                    (HARD_POS["rotor_voltage_dynamic"] + 1) * n)
        ru_lo[:, rate] = -band - g_lin + g_at
        ru_hi[:, rate] = band - g_lin + g_at
        vals = {"x": gx, "rate_x": rate_x}
        if self.has_dynamic:
            r = ROW_NAMES.index("rotor_voltage_dynamic")
            K = rows_A[:, :, r, 3][dyn_pt]  # (N, n): its coefficient of the power command
            vals["dyn_u"] = K
            vals["dyn_prev"] = -K[1:]
            first = K[0] * (ulc[0::2] - u_prev[0::2])
            # (14) limits the step a move adds to |u_rd|; holding the command is always
            # allowed (beyond the limit the steady rows bring the voltage back)
            ru_lo[:, dyn] = np.minimum(rows_lo[:, :, r][dyn_pt], 0.0)
            ru_hi[:, dyn] = np.maximum(rows_up[:, :, r][dyn_pt], 0.0)
            ru_lo[0, dyn] -= first
            ru_hi[0, dyn] -= first
        G = self.G.matrix(vals)
        h_l = np.concatenate([lo[out_pt].ravel(), ru_lo.ravel()])
        h_u = np.concatenate([hi[out_pt].ravel(), ru_hi.ravel()])
        if terminal_sign:
            lam = self.terminal.decay if terminal_decay is None else float(terminal_decay)
            got = (self._settled_rows(stages, x_hat, u_lin, out_pt[-1], terminal_sign, lam)
                   if self.terminal.form == "settled" else None)
            T, lo_t = got if got is not None else self._terminal_rows(Cs, ybase, out_pt,
                                                                      terminal_sign, lam)
            G = sp.vstack([G, T], format="csc")
            h_l = np.concatenate([h_l, lo_t])
            h_u = np.concatenate([h_u, np.full(n, np.inf)])
        # bounds
        x_l = np.full(L.nz, -np.inf)
        x_u = np.full(L.nz, np.inf)
        x_l[L.it] = max(float(peak_floor), 0.0) if L.peak else 0.0
        x_l[L.isl[:, None] + np.arange(L.ns)] = 0.0
        if p_bounds is None:
            pmin = np.array([lim.p_min for lim in self.limits])
            pmax = np.array([lim.p_max for lim in self.limits])
        else:
            pmin, pmax = p_bounds
        x_l[L.iu[:, None] + 2 * np.arange(n)] = pmin - ulc[0::2]
        x_u[L.iu[:, None] + 2 * np.arange(n)] = pmax - ulc[0::2]
        if g_bounds is not None:
            x_l[L.iu[:, None] + 2 * np.arange(n) + 1] = g_bounds[0] - ulc[1::2]
            x_u[L.iu[:, None] + 2 * np.arange(n) + 1] = g_bounds[1] - ulc[1::2]
        # cost
        p, rho = w["p_pcc"], w["overshoot_weight"]  # rho: the overshoot weight
        cp = Cs[:, self.i_pcc, :]  # (S, nx)
        cw = Cs[:, self.i_wr, :]  # (S, n, nx)
        Hxx = p * rho * np.einsum("si,sj->sij", cp, cp) + w["p_i"] * np.einsum(
            "ski,skj->sij", cw, cw)
        bw = ybase[:, self.i_wr] - wr_target[None]  # (S, n)
        gxv = p * rho * e0[:, None] * cp + w["p_i"] * np.einsum("sk,ski->si", bw, cw)
        r = np.tile([w["r_p"], w["r_g"]], n)
        uu = np.tile(2.0 * r, (N, 1))
        uu[-1] = r
        c = np.zeros(L.nz)
        hxx = Hxx[:, self._pxx[0], self._pxx[1]][out_pt]
        cx = gxv[out_pt]
        wt = w.get("reserve_weight", 0.0)
        if wt > 0.0:  # the terminal cost: each rotor's speed back at its target at step N
            last = out_pt[-1]
            cwl = cw[last]  # (n, nx)
            hxx = hxx.copy()
            hxx[-1] += wt * np.einsum("ki,kj->ij", cwl, cwl)[self._pxx[0], self._pxx[1]]
            cx = cx.copy()
            cx[-1] += wt * bw[last] @ cwl
        c[L.ix[:, None] + np.arange(nx)] = cx
        if not L.peak:  # one-sided: p/2 (t^2 + rho (e + t)^2); peak: p/2 (t^2 + rho e^2)
            c[L.it] = p * rho * e0[out_pt]
        c[L.isl[:, None] + np.arange(L.ns)] = w["slack_linear"] * self._slack_share
        c[L.iu[0] + np.arange(L.nu)] += r * (ulc - u_prev)
        const = float(0.5 * np.sum(p * rho * e0[out_pt] ** 2)
                      + 0.5 * w["p_i"] * np.sum(bw[out_pt] ** 2)
                      + 0.5 * w.get("reserve_weight", 0.0) * np.sum(bw[out_pt[-1]] ** 2)
                      + 0.5 * np.sum(r * (ulc - u_prev) ** 2))
        if p_target is not None and w.get("p_share", 0.0) > 0.0:
            bp = ulc[0::2] - p_target  # each unit's command from its share, at the origin
            uu[:, 0::2] += w["p_share"]
            c[L.iu[:, None] + 2 * np.arange(n)] += w["p_share"] * bp
            const += float(0.5 * w["p_share"] * N * np.sum(bp ** 2))
        if u_plan is not None and w.get("plan_weight", 0.0) > 0.0:
            dev = u_plan - ulc[None]  # the previous plan in the command variables
            uu = uu + w["plan_weight"]
            c[L.iu[:, None] + np.arange(L.nu)] -= w["plan_weight"] * dev
            const += float(0.5 * w["plan_weight"] * np.sum(dev ** 2))
        P = self.P.matrix({"xx": hxx,
                           "tx": (0.0 if L.peak else p * rho) * cp[:, self._pcc_cols][out_pt],
                           "uu": uu})

        return {"P": P, "c": c, "A": A, "b": b, "G": G, "h_l": h_l, "h_u": h_u, "x_l": x_l,
                "x_u": x_u, "const": const, "Ad": Ad[dyn_pt], "Bd": Bd[dyn_pt]}

    def _terminal_rows(self, Cs: np.ndarray, ybase: np.ndarray, out_pt: np.ndarray,
                       sign: float, lam: float) -> tuple[sp.csc_matrix, np.ndarray]:
        """The terminal speed rows ``(T, lo)``, ``T z >= lo`` in their ``"step"`` form, one
        per unit: ``sign ((omega_r,i,N - omega_r,i,N-1) + lambda T_s (omega_r,i,N -
        omega_lim,i)) + s_i >= 0`` with ``s_i`` the unit's mechanical slack of step ``N``
        (with ``lambda = 0``: each rotor no longer giving up speed at the horizon's end, for
        a load increase; not taking it up, for a decrease)."""
        L, n, nx = self.L, self.L.n, self.L.nx
        last, prev = out_pt[-1], out_pt[-2]
        cw = Cs[:, self.i_wr, :]  # (S, n, nx): each rotor speed's row of the outputs
        mech = SLACKS.index("mechanical")
        jx = np.arange(nx)
        rows = np.repeat(np.arange(n), 2 * nx + 1)
        cols = np.concatenate([np.concatenate([L.ix[-1] + jx, L.ix[-2] + jx,
                                               [L.isl[-1] + mech * n + i]])
                               for i in range(n)])
        a = 1.0 + lam * self.terminal.sample_time  # 1 + lambda T_s
        vals = np.concatenate([np.concatenate([sign * a * cw[last, i], -sign * cw[prev, i],
                                               [1.0]]) for i in range(n)])
        yw = ybase[:, self.i_wr]  # (S, n): the speeds at the origin
        lo = -sign * (a * yw[last] - yw[prev] - (a - 1.0) * self._speed_limit(sign))
        return sp.csc_matrix((vals, (rows, cols)), shape=(n, L.nz)), lo

    def _speed_limit(self, sign: float) -> np.ndarray:
        """Each unit's speed limit the rotor moves towards: its floor with a load increase
        (``sign > 0``), its ceiling with a decrease."""
        return np.array([lim.speed_min if sign > 0 else lim.speed_max for lim in self.limits])

    def settled_rotor_rows(self, stages: StageModels, x_hat: np.ndarray, u_lin: np.ndarray,
                           point: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each rotor's acceleration once the settling states have settled, linear in the
        horizon's last state and command: ``domega_r/dt = c + M_x dx + M_u du``.

        The continuous model at stage ``point`` (``stages.A``, ``B``, ``f``), with ``dx``
        the state's deviation from ``x_hat`` and ``du`` the commands' from ``u_lin``, gives
        ``dx/dt = c0 + A dx + B du``. The settling states ``F`` (:attr:`TerminalRows.fast`:
        each unit's servo, water column and converter) are put at their steady state with the others
        ``R`` held, ``dx_F = -A_FF^-1 (c0_F + A_FR dx_R + B_F du)``, and the rotor speeds'
        rows ``w`` then read ``c = c0_w - K c0_F``, ``M_x = A_wR - K A_FR`` (zero on ``F``),
        ``M_u = B_w - K B_F`` with ``K = A_wF A_FF^-1``: the gate at its last command, the
        water column accelerated to the flow that gate passes at the head it then has, the
        converter at its power command. Where the servo rests on a stop (``A_FF``
        singular), ``None`` is returned.

        Parameters
        ----------
        stages : StageModels
            With the continuous model kept (:meth:`Predictor.discretize` keeps it).
        x_hat, u_lin : ndarray
            The origins of the state and of all model inputs.
        point : int
            The stage whose linearization is used (the horizon's last state's).

        Returns
        -------
        tuple of ndarray or None
            ``(c, M_x, M_u)``: ``(n,)``, ``(n, nx)``, ``(n, nu)`` in 1/s (pu/s per pu).
        """
        if stages.A is None:
            raise ParameterError("stages: the settled terminal rows need the stages' "
                                 "continuous model (StageModels.A, B, f), which these lack")
        F, w = self.terminal.fast, self.terminal.speed
        A, B = stages.A[point], stages.B[point][:, self.controls]
        c0 = (stages.f[point] + A @ (x_hat - stages.xbar[point])
              + stages.B[point] @ (u_lin - stages.ubar[point]))
        R = np.setdiff1d(np.arange(A.shape[0]), F)
        AFF = A[np.ix_(F, F)]
        if np.linalg.cond(AFF) > 1e12:
            return None
        K = np.linalg.solve(AFF.T, A[np.ix_(w, F)].T).T  # A_wF A_FF^-1
        Mx = np.zeros((len(w), A.shape[0]))
        Mx[:, R] = A[np.ix_(w, R)] - K @ A[np.ix_(F, R)]
        return c0[w] - K @ c0[F], Mx, B[w] - K @ B[F]

    def _settled_rows(self, stages: StageModels, x_hat: np.ndarray, u_lin: np.ndarray,
                      point: int, sign: float, lam: float
                      ) -> tuple[sp.csc_matrix, np.ndarray] | None:
        """The settled terminal rows ``(T, lo)``, ``T z >= lo``, one per unit:
        ``sign T_s (domega_r,i/dt + lambda (omega_r,i,N - omega_lim,i)) + s_i >= 0`` at step
        ``N`` with the settling states at their steady state (:meth:`settled_rotor_rows`; the
        commands those of step ``N - 1``, the last the plan holds): with ``lambda = 0`` the
        rotor's speed no longer falling once the unit's gate has reached its last command and
        the water column has followed it (for a load increase; not rising, for a decrease);
        None where the servo rests on a stop (the caller then uses the speed's last step,
        :meth:`_terminal_rows`)."""
        L, n = self.L, self.L.n
        got = self.settled_rotor_rows(stages, x_hat, u_lin, point)
        if got is None:
            return None
        c, Mx, Mu = got
        Ts = self.terminal.sample_time
        mech = SLACKS.index("mechanical")
        jx, ju = np.arange(L.nx), np.arange(L.nu)
        dense = np.zeros((n, L.nz))
        w = self.terminal.speed
        dense[:, L.ix[-1] + jx] = sign * Ts * Mx
        dense[np.arange(n), L.ix[-1] + w] += sign * Ts * lam
        dense[:, L.iu[-1] + ju] = sign * Ts * Mu
        dense[np.arange(n), L.isl[-1] + mech * n + np.arange(n)] = 1.0
        margin = x_hat[w] - self._speed_limit(sign)
        return sp.csc_matrix(dense), -sign * Ts * (c + lam * margin)

    def active(self, qp: dict, z: np.ndarray, tol: float = 1e-6) -> list[tuple[str, int, int]]:
        """The constraints at their bounds (or violated, for the soft ones) in solution ``z``,
        as ``(name, unit, step)``; ``step`` counts from the current sample (``k + step``).

        Parameters
        ----------
        qp : dict
            The QP's data (:meth:`assemble`'s result, or
            :attr:`vsps_toolbox.controllers.AMPC.last_qp`): ``G``, ``h_l``, ``h_u``, ``x_l``,
            ``x_u`` are read.
        z : ndarray
            A solution, ``(nz,)``.
        tol : float, optional
            Relative tolerance of "at the bound" (scaled by ``1 + |bound|``). Default 1e-6.

        Returns
        -------
        list of tuple
            ``(name, unit, step)``, sorted by step, unit and name; the names as in
            :data:`~vsps_toolbox.controllers.ampc.qp.SOFT_ROWS` and
            :data:`~vsps_toolbox.controllers.ampc.qp.HARD_ROWS`, and ``"converter_power"``
            for the power-command bounds; the unit 1-based.
        """
        gz = qp["G"] @ z
        scale = tol * (1.0 + np.abs(np.where(np.isfinite(qp["h_u"]), qp["h_u"], 0.0)))
        at_hi = np.isfinite(qp["h_u"]) & (gz >= qp["h_u"] - scale)
        scale = tol * (1.0 + np.abs(np.where(np.isfinite(qp["h_l"]), qp["h_l"], 0.0)))
        at_lo = np.isfinite(qp["h_l"]) & (gz <= qp["h_l"] + scale)
        L = self.L
        names, units, steps = self.row_name, self.row_unit, self.row_step
        extra = len(gz) - len(names)
        if extra:  # the terminal rows, one per unit at step N
            names = np.concatenate([names, np.full(extra, "terminal_speed", dtype=object)])
            units = np.concatenate([units, np.arange(1, extra + 1)])
            steps = np.concatenate([steps, np.full(extra, L.N)])
        hit = (at_hi | at_lo) & (names != "")
        out = {(names[k], int(units[k]), int(steps[k])) for k in np.nonzero(hit)[0]}
        up = L.u(z)[:, 0::2]
        lo_b = qp["x_l"][L.iu[:, None] + 2 * np.arange(L.n)]
        hi_b = qp["x_u"][L.iu[:, None] + 2 * np.arange(L.n)]
        conv = (up <= lo_b + tol) | (up >= hi_b - tol)
        for m, i in zip(*np.nonzero(conv), strict=True):
            out.add(("converter_power", int(i) + 1, int(m)))
        return sorted(out, key=lambda a: (a[2], a[1], a[0]))

    @staticmethod
    def full_P(P_upper: sp.csc_matrix) -> sp.csc_matrix:
        """The full symmetric ``P`` of an upper-triangular one.

        Parameters
        ----------
        P_upper : scipy.sparse.csc_matrix
            The upper triangle (diagonal included), as PIQP reads it.

        Returns
        -------
        scipy.sparse.csc_matrix
            ``P_upper`` plus the transpose of its strict upper triangle.
        """
        return (P_upper + sp.triu(P_upper, k=1).T).tocsc()
