"""The AMPC's QP condensed: the states eliminated with the stage models, for PIQP's dense backend.

The sparse QP of :class:`~vsps_toolbox.controllers.ampc.qp.MPCProblem` carries every state of
the horizon as a variable, tied to the commands by the dynamics' equalities. Condensed, the
variables are only the free ones ``y``:

* the commands of the move steps (``layout.moves``; a blocked step's command is its move's),
* the tracking variables: ``t_1`` alone with the peak objective (``t_m = t_{m+1}``), else
  every ``t_m``,
* the slacks: ``s_1`` alone with slacks shared over the horizon
  (``layout.shared_slacks``), else every ``s_m``;

and every variable of the sparse problem is affine in them, ``z = z_0 + Z y``: the states by
the recursion ``x_{m+1} = Ad_m x_m + Bd_m u_m + b_m`` from ``x_0 = 0`` (the estimate), the
others by selection. The dense problem is then

    min 1/2 y' (Z' P Z) y + (Z' (P z_0 + c))' y
    s.t. h_l - G z_0 <= G Z y <= h_u - G z_0,  y_l <= y <= y_u

with the bounds of a blocked command (or a chained ``t``, ``s``) folded into its free
variable's. It is the same problem: its solution mapped back, ``z_0 + Z y``, solves the sparse
QP (tested: the same first move and objective). It pays when ``y`` is small: the dense
backend's work per iteration grows with ``rows * len(y)^2``, the multistage one's with
``N * stage^3``; with a slack per step ``y`` grows by ``N`` slacks per unit and kind and the
sparse form is the faster (measured in ``benchmarks/ampc.py``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ...errors import ParameterError
from .qp import MPCLayout

__all__ = ["Condenser", "dense_cost", "sparse_cost", "prefer_condensed", "SPEED_RATIO",
           "SCREENED_ROWS"]

#: How much faster PIQP's dense backend runs a multiply-add of its cost model than the sparse
#: multistage backend one of its own, measured by benchmarks/ampc.py (per iteration): 1.7 to
#: 3.4 at N = 10-50 with 10 moves on one and two units, 3.5 to 4.8 at the shipped sizes
#: (N = 60, 20 moves, two units, shared slacks). Every size measured with a cost ratio below
#: 4 solved faster condensed (or as fast); with a slack per step the ratio is about 47.
SPEED_RATIO = 4.0

#: The share of the condensed QP's inequality rows that row screening hands PIQP (the working
#: set, ``AMPCSettings.screening`` > 0), for the cost model: measured in closed loop on the
#: validation set's stock dispatch (the first 3 s after the step, mean rows per QP): 0.20 on
#: two units (248 of 1,260), 0.23 on three (436 of 1,860), 0.17 on four (428 of 2,460). With
#: every row counted the model picked the sparse form for three and four units, whose QP then
#: solved about three times slower (98 against 34 ms on three units, 147 against 53 on four).
SCREENED_ROWS = 0.25


def dense_cost(layout: MPCLayout, n_in: int | None = None) -> float:
    """Work per PIQP iteration of the condensed problem, in multiply-adds (its model).

    Forming and factoring the reduced KKT matrix: ``rows * n_y^2 + n_y^3 / 3`` with
    ``n_y`` the free variables and ``rows`` the inequality rows.

    Parameters
    ----------
    layout : MPCLayout
        The QP's layout.
    n_in : int, optional
        Inequality rows; default the layout's.

    Returns
    -------
    float
        Multiply-adds per iteration.

    Examples
    --------
    >>> from vsps_toolbox.controllers.ampc.qp import MPCLayout
    >>> from vsps_toolbox.controllers.ampc.condensed import dense_cost
    >>> L = MPCLayout(N=20, Nc=4, nx=22, n=2, peak=True, shared_slacks=True)
    >>> dense_cost(L) == L.n_in * 21 ** 2 + 21 ** 3 / 3
    True
    """
    ny = Condenser.free_count(layout)
    rows = layout.n_in if n_in is None else n_in
    return float(rows * ny ** 2 + ny ** 3 / 3.0)


def sparse_cost(layout: MPCLayout) -> float:
    """Work per PIQP iteration of the sparse multistage problem, in multiply-adds (its
    model): ``N`` stages of ``stage`` variables, each factored (``stage^3``) after its
    inequality rows are folded in (``rows * stage^2``).

    Parameters
    ----------
    layout : MPCLayout
        The QP's layout.

    Returns
    -------
    float
        Multiply-adds per iteration.

    Examples
    --------
    >>> from vsps_toolbox.controllers.ampc.qp import MPCLayout
    >>> from vsps_toolbox.controllers.ampc.condensed import sparse_cost
    >>> L = MPCLayout(N=20, Nc=4, nx=22, n=2)
    >>> sparse_cost(L) == 20 * (L.stage ** 3 + (L.rx + L.ru) * L.stage ** 2)
    True
    """
    L = layout
    return float(L.N * (L.stage ** 3 + (L.rx + L.ru) * L.stage ** 2))


def prefer_condensed(layout: MPCLayout, screened: bool = False) -> bool:
    """Whether the condensed problem is expected faster than the sparse one.

    ``dense_cost(layout, rows) < SPEED_RATIO * sparse_cost(layout)``: the cost models of both
    backends, weighted by their measured speeds (:data:`SPEED_RATIO`), the dense one with
    every inequality row or, with row screening, the share :data:`SCREENED_ROWS` of them.

    Parameters
    ----------
    layout : MPCLayout
        The QP's layout.
    screened : bool, optional
        Whether the condensed QP's rows are screened (``AMPCSettings.screening`` > 0);
        default False.

    Returns
    -------
    bool
        True if the condensed problem is expected faster.

    Examples
    --------
    Shared slacks make the condensed problem small; a slack per step, large:

    >>> from vsps_toolbox.controllers.ampc.qp import MPCLayout, spread_moves
    >>> from vsps_toolbox.controllers.ampc.condensed import prefer_condensed
    >>> kw = dict(N=60, Nc=20, nx=22, n=2, moves=spread_moves(60, 20), peak=True)
    >>> prefer_condensed(MPCLayout(**kw, shared_slacks=True)), prefer_condensed(MPCLayout(**kw))
    (True, False)

    Four units, 32 states: all rows counted, the sparse form; screened, the condensed one
    (measured the faster, :data:`SCREENED_ROWS`):

    >>> four = MPCLayout(N=60, Nc=20, nx=32, n=4, moves=spread_moves(60, 20), peak=True,
    ...                  shared_slacks=True)
    >>> prefer_condensed(four), prefer_condensed(four, screened=True)
    (False, True)
    """
    rows = layout.n_in * (SCREENED_ROWS if screened else 1.0)
    return dense_cost(layout, rows) < SPEED_RATIO * sparse_cost(layout)


class Condenser:
    """Condenses the AMPC's sparse QP (:meth:`MPCProblem.assemble`'s result) for a layout.

    Parameters
    ----------
    layout : MPCLayout
        The sparse QP's variables and rows.

    Attributes
    ----------
    free : ndarray of int
        The sparse problem's index of each free variable ``y_j``.
    ny : int
        Number of free variables.

    Examples
    --------
    >>> from vsps_toolbox.controllers.ampc.qp import MPCLayout
    >>> from vsps_toolbox.controllers.ampc.condensed import Condenser
    >>> L = MPCLayout(N=20, Nc=4, nx=22, n=2, peak=True, shared_slacks=True)
    >>> Condenser(L).ny  # 4 moves of 4 commands, one t, 4 slacks
    21
    """

    def __init__(self, layout: MPCLayout) -> None:
        L = self.L = layout
        N, nu, ns = L.N, L.nu, L.ns
        moves = np.asarray(L.moves)
        nmv = len(moves)
        ju, js = np.arange(nu), np.arange(ns)
        nt = 1 if L.peak else N
        nsl = 1 if L.shared_slacks else N
        self.ny = self.free_count(L)
        self._yt = nmv * nu  # first t column
        self._ys = self._yt + nt  # first slack column
        #: the move each input step takes its command from
        self.move_of = np.searchsorted(moves, np.arange(N), side="right") - 1
        self.free = np.concatenate([(L.iu[moves][:, None] + ju).ravel(), L.it[:nt],
                                    (L.isl[:nsl, None] + js).ravel()])
        # every variable but the states is one free variable: col[k] (the states: -1)
        col = np.full(L.nz, -1)
        col[L.iu[:, None] + ju] = self.move_of[:, None] * nu + ju
        col[L.it] = self._yt + (0 if L.peak else np.arange(N))
        col[L.isl[:, None] + js] = self._ys + (0 if L.shared_slacks else
                                               np.arange(N)[:, None] * ns) + js
        self._col = col
        self._sel = np.nonzero(col >= 0)[0]
        self._xrows = L.ix[:, None] + np.arange(L.nx)  # (N, nx)
        # Z, preallocated: the selection rows set here, the states' rows at each condense
        self._Z = np.zeros((L.nz, self.ny))
        self._Z[self._sel, col[self._sel]] = 1.0
        self._r: np.ndarray | None = None
        self._r_pattern = -1

    def _cost_rows(self, Pu: sp.csc_matrix) -> np.ndarray:
        """The variables the cost touches (its pattern is fixed: found once)."""
        if self._r is None or self._r_pattern != Pu.nnz:
            cols = np.repeat(np.arange(Pu.shape[1]), np.diff(Pu.indptr))
            self._r = np.unique(np.concatenate([Pu.indices, cols]))
            self._r_pattern = Pu.nnz
        return self._r

    @staticmethod
    def free_count(layout: MPCLayout) -> int:
        """The number of free variables of ``layout``'s condensed problem.

        Parameters
        ----------
        layout : MPCLayout
            The sparse QP's layout.

        Returns
        -------
        int
            The moves' commands, the tracking variables and the slacks kept.
        """
        nt = 1 if layout.peak else layout.N
        nsl = 1 if layout.shared_slacks else layout.N
        return len(layout.moves) * layout.nu + nt + nsl * layout.ns

    def states(self, Ad: np.ndarray, Bd: np.ndarray, b: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """The states as affine functions of the free variables: ``x_m = x0_m + X_m y``.

        Parameters
        ----------
        Ad, Bd : ndarray
            The stage models, ``(N, nx, nx)`` and ``(N, nx, nu)`` (``Ad[0]`` is not used:
            ``x_0`` is the estimate, the origin).
        b : ndarray
            The dynamics' constants, ``(N, nx)``.

        Returns
        -------
        x0 : ndarray
            ``(N, nx)``, the states with every free variable zero.
        X : ndarray
            ``(N, nx, ny)``.
        """
        L = self.L
        N, nx, nu = L.N, L.nx, L.nu
        X = np.zeros((N, nx, self.ny))
        x0 = np.empty((N, nx))
        x = np.zeros(nx)
        Xm = np.zeros((nx, self.ny))
        for m in range(N):  # the recursion is sequential: one small product per stage
            c = self.move_of[m] * nu
            if m:
                x = Ad[m] @ x
                # only the moves made so far act on x_m: the other columns stay zero
                Xm[:, :c + nu] = Ad[m] @ Xm[:, :c + nu]
            x = x + b[m]
            Xm[:, c:c + nu] += Bd[m]
            X[m], x0[m] = Xm, x
        return x0, X

    def condense(self, qp: dict) -> tuple[dict, np.ndarray, np.ndarray]:
        """The dense QP of a sparse one.

        Parameters
        ----------
        qp : dict
            :meth:`MPCProblem.assemble`'s result (``P`` upper triangle, ``c``, ``b``, ``G``,
            ``h_l``, ``h_u``, ``x_l``, ``x_u``, ``const``, ``Ad``, ``Bd``).

        Returns
        -------
        dense : dict
            For PIQP's dense backend: ``P`` (full, symmetric), ``c``, ``G``, ``h_l``,
            ``h_u``, ``x_l``, ``x_u`` (numpy) and ``const``: the objective's constant term,
            so that ``1/2 y'Py + c'y + const`` is the sparse problem's objective at
            ``z_0 + Z y``.
        z0 : ndarray
            ``(nz,)``.
        Z : ndarray
            ``(nz, ny)`` (the condenser's own array, overwritten at the next call).

        Raises
        ------
        ParameterError
            If a state variable is bounded (the AMPC's QP bounds none: its state limits are
            rows).
        """
        L = self.L
        xr = self._xrows.ravel()
        if np.isfinite(qp["x_l"][xr]).any() or np.isfinite(qp["x_u"][xr]).any():
            raise ParameterError("[Condenser] a state variable is bounded: the condensed "
                                 "problem takes state limits as rows only")
        x0, X = self.states(qp["Ad"], qp["Bd"], qp["b"][:L.N * L.nx].reshape(L.N, L.nx))
        z0 = np.zeros(L.nz)
        z0[xr] = x0.ravel()
        Z = self._Z
        Z[xr] = X.reshape(L.N * L.nx, self.ny)
        # the cost: only the variables P touches (the tracked outputs' states, t, s, u)
        Pu = qp["P"]
        r = self._cost_rows(Pu)
        Pr = Pu[r][:, r]  # the upper triangle on those variables
        Zr = Z[r]
        W = Zr.T @ (Pr @ Zr)  # Z' U Z, U the upper triangle: Z'PZ = W + W' - Z'diag(P)Z
        Pc = W + W.T - (Zr.T * Pr.diagonal()) @ Zr
        zr = z0[r]
        Pz0 = np.zeros(L.nz)
        Pz0[r] = Pr @ zr + Pr.T @ zr - Pr.diagonal() * zr
        cc = Z.T @ (Pz0 + qp["c"])
        const = float(qp["const"] + 0.5 * z0 @ Pz0 + qp["c"] @ z0)
        Gc = qp["G"] @ Z
        g0 = qp["G"] @ z0
        # bounds: the free variables' own, tightened by every variable they stand for
        yl = np.full(self.ny, -np.inf)
        yu = np.full(self.ny, np.inf)
        cols = self._col[self._sel]
        np.maximum.at(yl, cols, qp["x_l"][self._sel])
        np.minimum.at(yu, cols, qp["x_u"][self._sel])
        dense = {"P": Pc, "c": cc, "G": Gc, "h_l": qp["h_l"] - g0, "h_u": qp["h_u"] - g0,
                 "x_l": yl, "x_u": yu, "const": const}
        return dense, z0, Z
