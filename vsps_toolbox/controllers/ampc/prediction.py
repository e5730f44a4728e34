"""The AMPC's prediction model: the plant's own CasADi model, linearized and discretized.

At a point ``(x_bar, u_bar)`` the model ``dx/dt = f(x, u)`` is linearized exactly (the model's
cached :attr:`~vsps_toolbox.models.Model.taylor` function) and discretized for a
zero-order hold over one sample ``T`` with its affine term, by one matrix exponential::

    expm([[A, B, f], [0, 0, 0]] T) = [[A_d, B_d, g], [0, I, 0], [0, 0, 1]]
    x(t + T) = x_bar + A_d (x(t) - x_bar) + B_d (u - u_bar) + g

exact for the linearized model (``g = int_0^T exp(A s) ds f(x_bar, u_bar)``). Along a trajectory
(``"ltv"``) every stage is linearized with one mapped CasADi call and discretized with one
stacked ``expm``.

The servo's rate limit and the converter's power limits are constraints of the QP, not of the
prediction: the point of linearization puts the gate command inside the servo's linear band
and the power command inside the converter's range, so the prediction keeps the command's full
authority (a saturated clip has a zero derivative).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ...models.core import Model

__all__ = ["StageModels", "Predictor", "zoh"]


def zoh(A: np.ndarray, B: np.ndarray, f: np.ndarray, T: float):
    """Exact ZOH discretization with the affine term, for one or a stack of points.

    By one matrix exponential per point, ``expm([[A, B, f], [0, 0, 0]] T)``: ``A_d = exp(A T)``,
    ``B_d = int_0^T exp(A s) ds B`` and ``g = int_0^T exp(A s) ds f``.

    Parameters
    ----------
    A : ndarray, ``(..., n, n)``
        State Jacobians ``df/dx`` at the points, 1/s.
    B : ndarray, ``(..., n, m)``
        Input Jacobians ``df/du`` at the points.
    f : ndarray, ``(..., n)``
        ``f(x_bar, u_bar)``, the state derivatives at the points.
    T : float
        Sample time, s.

    Returns
    -------
    Ad : ndarray, ``(..., n, n)``
        Discrete state matrices.
    Bd : ndarray, ``(..., n, m)``
        Discrete input matrices.
    g : ndarray, ``(..., n)``
        Affine terms: the state's change over one sample from the point with the inputs held.

    Examples
    --------
    The lag ``dx/dt = -x + u`` at a point where ``f = 0.5``, over 0.1 s:

    >>> import numpy as np
    >>> from vsps_toolbox.controllers.ampc import zoh
    >>> Ad, Bd, g = zoh(np.array([[-1.0]]), np.array([[1.0]]), np.array([0.5]), 0.1)
    >>> round(float(Ad[0, 0]), 4), round(float(Bd[0, 0]), 4), round(float(g[0]), 4)
    (0.9048, 0.0952, 0.0476)
    """
    n, m = B.shape[-2:]
    lead = A.shape[:-2]
    M = np.zeros((*lead, n + m + 1, n + m + 1))
    M[..., :n, :n] = A
    M[..., :n, n:n + m] = B
    M[..., :n, -1] = f
    E = expm(M * T)
    return E[..., :n, :n], E[..., :n, n:n + m], E[..., :n, -1]


@dataclass
class StageModels:
    """Linearized, discretized models at ``S`` points (``S = 1`` for the LTI prediction).

    Stage ``s`` predicts ``x(t + T) = xbar[s] + Ad[s] (x - xbar[s]) + Bd[s] (u - ubar[s]) +
    g[s]`` and ``y = h[s] + C[s] (x - xbar[s])``, in the prediction model's signals and units
    (pu on each block's base).

    Parameters
    ----------
    xbar : ndarray, ``(S, nx)``
        States at the points.
    ubar : ndarray, ``(S, nu)``
        All model inputs at the points.
    Ad : ndarray, ``(S, nx, nx)``
        Discrete state matrices.
    Bd : ndarray, ``(S, nx, nu)``
        Discrete input matrices, all input columns (zero but for the predictor's
        ``columns``).
    g : ndarray, ``(S, nx)``
        Affine terms of the discretization (see :func:`~vsps_toolbox.controllers.ampc.zoh`).
    h : ndarray, ``(S, ny)``
        Outputs at the points.
    C : ndarray, ``(S, ny, nx)``
        Output Jacobians ``dh/dx`` at the points.
    A, B, f : ndarray, optional
        The continuous model at the points: ``df/dx`` ``(S, nx, nx)``, ``df/du``
        ``(S, nx, nu)`` and ``f`` ``(S, nx)`` (what the settled terminal rows read; None where
        not kept).

    Examples
    --------
    The stage model at the AMPC's steady state:

    >>> from vsps_toolbox.cases import ieee24
    >>> ampc = ieee24("vsps", "ampc").controllers[0]
    >>> mp = ampc.model_plant
    >>> st = ampc.predictor.at(mp.x0, mp.u0)
    >>> st.Ad.shape, st.Bd.shape, st.C.shape
    ((1, 22, 22), (1, 22, 7), (1, 29, 22))
    >>> bool(abs(st.g).max() < 1e-12)  # a steady state: no drift
    True
    """

    xbar: np.ndarray
    ubar: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    g: np.ndarray
    h: np.ndarray
    C: np.ndarray
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    f: np.ndarray | None = None


class Predictor:
    """Linearize and discretize ``model`` at sample time ``T``.

    Parameters
    ----------
    model : Model
        The prediction model (:class:`vsps_toolbox.models.Model`, e.g. a reduced plant's).
    T : float
        Sample time, s.
    gate : list of tuple
        Per unit ``(i_G_ref, i_G_state, band)``: the gate command's input index, the gate
        position's state index and the half-width of the servo's linear band
        (``rate_max / k_a``).
    power : list of tuple
        Per unit ``(i_P_ref, p_min, p_max)``.
    columns : sequence of int, optional
        The inputs whose columns of ``B_d`` are needed (the commands and the disturbance);
        the others are held and their columns left zero, which keeps the matrix exponential
        small. Default all.

    Examples
    --------
    The AMPC's predictor; a gate command 0.1 pu above the gate is moved into the servo's
    linear band (0.02 pu) for the linearization:

    >>> from vsps_toolbox.cases import ieee24
    >>> ampc = ieee24("vsps", "ampc").controllers[0]
    >>> pr, mp = ampc.predictor, ampc.model_plant
    >>> pr.T, [round(band, 4) for _, _, band in pr.gate]
    (0.1, [0.02, 0.02])
    >>> i = mp.model.index("input", "G_ref[1]")
    >>> u = mp.u0.copy()
    >>> u[i] += 0.1
    >>> round(float(pr.linearization_input(mp.x0, u)[i] - mp.u0[i]), 4)
    0.02
    """

    #: Fraction of the linear band (and of the converter range) used at the linearization
    #: point: strictly inside, where the clips' derivatives are those of their linear part.
    INSIDE = 0.999

    def __init__(self, model: Model, T: float, gate, power, columns=None) -> None:
        self.model, self.T = model, float(T)
        self.gate, self.power = list(gate), list(power)
        n_in = len(model.inputs)
        self.columns = np.arange(n_in) if columns is None else np.asarray(columns, int)

    def linearization_input(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``u`` with each gate command moved into its servo's linear band around the gate
        position ``x`` and each power command into the converter's range.

        Both strictly inside (by the factor ``INSIDE``), where the clips' derivatives are
        those of their linear part.

        Parameters
        ----------
        x : ndarray
            A state of the model, ``(nx,)`` (its gate positions are read), or one per row,
            ``(S, nx)``.
        u : ndarray
            All model inputs, ``(nu,)``, or one row per state, ``(S, nu)``.

        Returns
        -------
        ndarray
            A copy of ``u`` with the gate and power commands moved (row by row).
        """
        u = np.array(u, float)
        x = np.asarray(x, float)
        for iu, ix, band in self.gate:
            b = self.INSIDE * band
            u[..., iu] = np.minimum(np.maximum(u[..., iu], x[..., ix] - b), x[..., ix] + b)
        for iu, lo, hi in self.power:
            margin = (1.0 - self.INSIDE) * (hi - lo)
            u[..., iu] = np.minimum(np.maximum(u[..., iu], lo + margin), hi - margin)
        return u

    def linearize(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, ...]:
        """Values and Jacobians at the rows of ``X``, ``U`` (``(S, nx)``, ``(S, nu)``):
        ``(X, U, f, h, A, B, C)`` stacked over the points; one CasADi call (mapped for
        ``S > 1``).

        Parameters
        ----------
        X : ndarray
            States, ``(S, nx)`` (or ``(nx,)`` for one point).
        U : ndarray
            All model inputs, ``(S, nu)`` (or ``(nu,)``), used as given.

        Returns
        -------
        tuple of ndarray
            ``(X, U, f, h, A, B, C)``: the points (2-D), the state derivatives ``(S, nx)``,
            the outputs ``(S, ny)`` and the Jacobians ``(S, nx, nx)``, ``(S, nx, nu)``,
            ``(S, ny, nx)``.
        """
        X, U = np.atleast_2d(X), np.atleast_2d(U)
        f, h, A, B, C, _ = self.model.evaluator(len(X))(X, U)
        return X, U, f, h, A, B, C

    def discretize(self, lin: tuple[np.ndarray, ...]) -> StageModels:
        """The stage models of a :meth:`linearize` result (one stacked ``expm``).

        Parameters
        ----------
        lin : tuple of ndarray
            What :meth:`linearize` returned.

        Returns
        -------
        StageModels
            One stage per point, discretized at ``T`` by :func:`~vsps_toolbox.controllers.ampc.zoh`.
        """
        X, U, f, h, A, B, C = lin
        Ad, Bk, g = zoh(A, B[..., self.columns], f, self.T)
        Bd = np.zeros(B.shape)
        Bd[..., self.columns] = Bk
        return StageModels(X.copy(), U.copy(), Ad, Bd, g, h, C, A, B, f)

    def at(self, x: np.ndarray, u: np.ndarray) -> StageModels:
        """The stage model at one point (``u`` used as given).

        Parameters
        ----------
        x : ndarray
            State, ``(nx,)``.
        u : ndarray
            All model inputs, ``(nu,)`` (apply :meth:`linearization_input` first to linearize
            inside the clips).

        Returns
        -------
        StageModels
            With ``S = 1``.
        """
        return self.discretize(self.linearize(x[None], u[None]))
