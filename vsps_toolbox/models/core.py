"""Named-signal nonlinear models as CasADi expressions.

A :class:`Model` is built once with a :class:`ModelBuilder`: each block declares
its states, inputs, parameters and outputs by name and returns CasADi
expressions. From the model the toolbox generates every use: the simulator's
right-hand side and its Jacobian, outputs, and linearizations.

Naming convention (used everywhere): plant signals are ``omega_pcc``,
``P_load``; per-unit signals carry the unit index in brackets, ``omega_r[1]``,
``P_e[1]``, ``P_m[1]``, ``G[1]``, ``q[1]``, ``P_ref[1]``, ``G_ref[1]``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import ParameterError

__all__ = ["ModelBuilder", "Model"]


class ModelBuilder:
    """Collects named states, inputs, parameters, equations and outputs of a model.

    Each block of ``vsps_toolbox.models.blocks`` declares its signals here and returns
    CasADi expressions; :meth:`build` freezes the collection into a
    :class:`vsps_toolbox.models.Model`. States, inputs and parameters share one namespace (a
    name is declared once); outputs have their own (a state may also be an output of the
    same name). Values are in whatever units the declaring block uses (the toolbox's blocks:
    pu of the machine base inside a unit, pu of the 100 MVA system base in the grid).

    Parameters
    ----------
    name : str
        The model's name (used in error messages).

    Examples
    --------
    A first-order lag ``dx/dt = (u - x)/t`` with output ``y = 2 x``:

    >>> from vsps_toolbox.models import ModelBuilder
    >>> b = ModelBuilder("lag")
    >>> x = b.state("x", 0.0)
    >>> u = b.input("u", 1.0)
    >>> t = b.param("t", 0.5)
    >>> b.ode("x", (u - x) / t)
    >>> y = b.output("y", 2 * x)
    >>> m = b.build()
    >>> m.states, m.inputs, m.params, m.outputs
    (['x'], ['u'], ['t'], ['y'])
    >>> float(m.f(0.0, 1.0, m.p0))  # dx/dt at x = 0, u = 1
    2.0
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self._x: dict[str, ca.SX] = {}
        self._x0: dict[str, float] = {}
        self._xdot: dict[str, ca.SX] = {}
        self._u: dict[str, ca.SX] = {}
        self._u0: dict[str, float] = {}
        self._p: dict[str, ca.SX] = {}
        self._p0: dict[str, float] = {}
        self._y: dict[str, ca.SX] = {}

    def state(self, name: str, x0: float = 0.0) -> ca.SX:
        """Declare a state.

        Parameters
        ----------
        name : str
            The state's name (with its unit's tag, ``"omega_r[1]"``).
        x0 : float, optional
            Its initial value (the model's ``x0`` entry), default 0.

        Returns
        -------
        casadi.SX
            The state's symbol.

        Raises
        ------
        ParameterError
            If ``name`` is already a state, input or parameter.
        """
        self._unique(name)
        s = ca.SX.sym(name)
        self._x[name], self._x0[name] = s, float(x0)
        return s

    def input(self, name: str, u0: float = 0.0) -> ca.SX:
        """Declare an input (held constant between sample instants).

        Parameters
        ----------
        name : str
            The input's name (``"P_ref[1]"``).
        u0 : float, optional
            Its nominal value (the model's ``u0`` entry), default 0.

        Returns
        -------
        casadi.SX
            The input's symbol.

        Raises
        ------
        ParameterError
            If ``name`` is already a state, input or parameter.
        """
        self._unique(name)
        s = ca.SX.sym(name)
        self._u[name], self._u0[name] = s, float(u0)
        return s

    def param(self, name: str, value: float) -> ca.SX:
        """Declare a parameter with its value.

        Parameters
        ----------
        name : str
            The parameter's name (``"t_w"``, ``"P_e0[1]"``).
        value : float
            Its value (the model's ``p0`` entry; change it later with
            :meth:`vsps_toolbox.models.Model.params_with`).

        Returns
        -------
        casadi.SX
            The parameter's symbol.

        Raises
        ------
        ParameterError
            If ``name`` is already a state, input or parameter.
        """
        self._unique(name)
        s = ca.SX.sym(name)
        self._p[name], self._p0[name] = s, float(value)
        return s

    def ode(self, name: str, rhs: ca.SX) -> None:
        """Set ``d(name)/dt = rhs`` for a declared state.

        Parameters
        ----------
        name : str
            A state declared with :meth:`state`.
        rhs : casadi.SX
            Its time derivative, an expression of the declared symbols (per second).

        Raises
        ------
        ParameterError
            If ``name`` is not a declared state, or already has an equation.
        """
        if name not in self._x:
            raise ParameterError(f"ode for undeclared state {name!r}")
        if name in self._xdot:
            raise ParameterError(f"state {name!r} already has an equation")
        self._xdot[name] = rhs

    def output(self, name: str, expr: ca.SX) -> ca.SX:
        """Declare a named output.

        Parameters
        ----------
        name : str
            The output's name; it may equal a state's (``"G[1]"`` is both).
        expr : casadi.SX
            Its expression of the declared symbols.

        Returns
        -------
        casadi.SX
            ``expr``, unchanged.

        Raises
        ------
        ParameterError
            If an output ``name`` is already declared.
        """
        if name in self._y:
            raise ParameterError(f"output {name!r} declared twice")
        self._y[name] = expr
        return expr

    def get(self, name: str) -> ca.SX:
        """A declared output, input or state by name (looked up in that order).

        Parameters
        ----------
        name : str
            The signal's name; parameters are not searched.

        Returns
        -------
        casadi.SX
            The output's expression, or the input's or state's symbol.

        Raises
        ------
        ParameterError
            If no output, input or state has that name.
        """
        for d in (self._y, self._u, self._x):
            if name in d:
                return d[name]
        raise ParameterError(f"no signal {name!r} in model {self.name!r}")

    def _unique(self, name: str) -> None:
        if name in self._x or name in self._u or name in self._p:
            raise ParameterError(f"name {name!r} declared twice in model {self.name!r}")

    def build(self) -> Model:
        """Freeze the model and generate its functions.

        Returns
        -------
        Model
            The model, its signals in declaration order.

        Raises
        ------
        ParameterError
            If a declared state has no equation (:meth:`ode`).
        """
        missing = [n for n in self._x if n not in self._xdot]
        if missing:
            raise ParameterError(f"state {missing[0]!r} has no equation")
        return Model(self.name, list(self._x), list(self._u), list(self._p), list(self._y),
                     ca.vertcat(*self._x.values()), ca.vertcat(*self._u.values()),
                     ca.vertcat(*self._p.values()), ca.vertcat(*[self._xdot[n] for n in self._x]),
                     ca.vertcat(*self._y.values()),
                     np.array(list(self._x0.values())), np.array(list(self._u0.values())),
                     np.array(list(self._p0.values())))


@dataclass
class Model:
    """A continuous-time model ``dx/dt = f(x, u, p)``, ``y = h(x, u, p)`` with named signals.

    Made by :meth:`vsps_toolbox.models.ModelBuilder.build` (not by hand). The model's
    derivatives come from one function, :attr:`taylor` (generated once, on first use, and
    kept): the steady-state solvers, the linearization, the Kalman filter and the MPC all call
    it. Signal values are in the units of the blocks that declared them (in a
    :class:`vsps_toolbox.models.Plant`: pu of each machine's base inside a unit, pu of the
    100 MVA system base in the grid; time in s).

    Parameters
    ----------
    name : str
        The model's name.
    states, inputs, params, outputs : list of str
        Signal names, in vector order.
    x, u, p : casadi.SX
        Column vectors of the state, input and parameter symbols.
    xdot, y : casadi.SX
        Column vectors of the state derivatives and of the outputs, expressions of ``x``,
        ``u``, ``p``.
    x0, u0, p0 : ndarray
        Initial guess of the states, nominal inputs, parameter values.

    Attributes
    ----------
    f, h : casadi.Function
        ``f(x, u, p) -> dx/dt`` and ``h(x, u, p) -> y``, generated on construction.

    Examples
    --------
    >>> from vsps_toolbox.models import ModelBuilder
    >>> b = ModelBuilder("lag")
    >>> x, u, t = b.state("x"), b.input("u", 1.0), b.param("t", 0.5)
    >>> b.ode("x", (u - x) / t)
    >>> _ = b.output("y", 2 * x)
    >>> m = b.build()
    >>> f, h, A, B, C, D = m.linearization([0.0], [1.0])
    >>> A, B, C
    (array([[-2.]]), array([[2.]]), array([[2.]]))
    >>> m.outputs_of([0.5], [1.0])
    {'y': 1.0}
    """

    name: str
    states: list[str]
    inputs: list[str]
    params: list[str]
    outputs: list[str]
    x: ca.SX
    u: ca.SX
    p: ca.SX
    xdot: ca.SX
    y: ca.SX
    x0: np.ndarray
    u0: np.ndarray
    p0: np.ndarray
    f: ca.Function = field(init=False)
    h: ca.Function = field(init=False)

    def __post_init__(self) -> None:
        self.f = ca.Function("f", [self.x, self.u, self.p], [self.xdot], ["x", "u", "p"], ["xdot"])
        self.h = ca.Function("h", [self.x, self.u, self.p], [self.y], ["x", "u", "p"], ["y"])

    @functools.cached_property
    def taylor(self) -> ca.Function:
        """``(x, u, p) -> (f, h, A, B, C, D)``: values and exact Jacobians (automatic
        differentiation), ``A = df/dx``, ``B = df/du``, ``C = dh/dx``, ``D = dh/du``.

        The one place the model's derivatives are generated; built on first use and cached.
        """
        jac = [ca.jacobian(self.xdot, self.x), ca.jacobian(self.xdot, self.u),
               ca.jacobian(self.y, self.x), ca.jacobian(self.y, self.u)]
        return ca.Function("taylor", [self.x, self.u, self.p],
                           [self.xdot, self.y, *(ca.densify(j) for j in jac)],
                           ["x", "u", "p"], ["f", "h", "A", "B", "C", "D"])

    @functools.cached_property
    def jacobian_sparsity(self) -> dict[str, np.ndarray]:
        """Structural patterns (boolean arrays) of ``A, B, C, D``: where a Jacobian can be
        nonzero at any point."""
        out = {}
        for name, (e, v) in {"A": (self.xdot, self.x), "B": (self.xdot, self.u),
                             "C": (self.y, self.x), "D": (self.y, self.u)}.items():
            sp = ca.jacobian(e, v).sparsity()
            pat = np.zeros(sp.shape, bool)
            r, c = sp.get_triplet()
            pat[r, c] = True
            out[name] = pat
        return out

    def evaluator(self, points: int = 1) -> TaylorEvaluator:
        """A fast evaluator of :attr:`taylor` at ``points`` points at once (cached).

        Parameters
        ----------
        points : int, optional
            Number of points ``S`` per call, default 1.

        Returns
        -------
        TaylorEvaluator
            Kept per ``points``: called with states ``X`` of shape ``(S, nx)`` and inputs
            ``U`` of shape ``(S, nu)``, it returns ``f`` ``(S, nx)``, ``h`` ``(S, ny)`` and
            ``A, B, C, D`` ``(S, rows, cols)`` at the parameters ``p0`` of the call time.
        """
        cache = self.__dict__.setdefault("_evaluators", {})
        if points not in cache:
            cache[points] = TaylorEvaluator(self, points)
        return cache[points]

    def linearization(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None
                      ) -> tuple[np.ndarray, ...]:
        """Values and Jacobians ``(f, h, A, B, C, D)`` at one point, as dense arrays.

        Parameters
        ----------
        x : ndarray
            The states, shape ``(nx,)``.
        u : ndarray
            The inputs, shape ``(nu,)``.
        p : ndarray, optional
            The parameters; default (``None``) the model's current ``p0`` (through the
            cached :meth:`evaluator`).

        Returns
        -------
        tuple of ndarray
            ``f`` ``(nx,)``, ``h`` ``(ny,)``, ``A = df/dx`` ``(nx, nx)``, ``B = df/du``
            ``(nx, nu)``, ``C = dh/dx`` ``(ny, nx)``, ``D = dh/du`` ``(ny, nu)``.
        """
        if p is not None:
            out = self.taylor(x, u, p)
            f, h, *mats = (np.asarray(v) for v in out)
            return (f.ravel(), h.ravel(), *mats)
        return tuple(a[0] for a in self.evaluator(1)(np.atleast_2d(x), np.atleast_2d(u)))

    def index(self, kind: str, name: str) -> int:
        """Position of a named state, input, param or output in its vector.

        Parameters
        ----------
        kind : {"state", "input", "param", "output"}
            Which vector.
        name : str
            The signal's name.

        Returns
        -------
        int
            Its 0-based index.

        Raises
        ------
        ParameterError
            If the vector has no such name (the message lists the names it has).
        KeyError
            If ``kind`` is not one of the four.
        """
        names = {"state": self.states, "input": self.inputs, "param": self.params,
                 "output": self.outputs}[kind]
        try:
            return names.index(name)
        except ValueError:
            raise ParameterError(f"no {kind} {name!r} in model {self.name!r}; "
                                 f"{kind}s: {', '.join(names)}") from None

    def params_with(self, **values: float) -> np.ndarray:
        """A copy of ``p0`` with some parameters replaced, by name.

        Parameters
        ----------
        **values : float
            New values, by parameter name (``t_w=1.5``); ``p0`` itself is not changed.

        Returns
        -------
        ndarray
            The parameter vector.

        Raises
        ------
        ParameterError
            If a name is not a parameter of the model.
        """
        p = self.p0.copy()
        for k, v in values.items():
            p[self.index("param", k)] = v
        return p

    def outputs_of(self, x: np.ndarray, u: np.ndarray, p: np.ndarray | None = None) -> dict:
        """Outputs at one point, by name.

        Parameters
        ----------
        x : ndarray
            The states, shape ``(nx,)``.
        u : ndarray
            The inputs, shape ``(nu,)``.
        p : ndarray, optional
            The parameters; default (``None``) ``p0``.

        Returns
        -------
        dict of str to float
            Every output's value, in output order.
        """
        y = np.asarray(self.h(x, u, self.p0 if p is None else p)).ravel()
        return dict(zip(self.outputs, y.tolist(), strict=True))


class BufferedFunction:
    """A CasADi function called on numpy vectors through its buffer interface.

    A call by keywords converts every argument and result to CasADi matrices (about 0.15 ms
    a call from Python, as much as a short integration); through ``Function.buffer()`` the
    function reads and writes numpy arrays in place (about a microsecond). Only the named
    arguments are passed (the others are zero) and only the named results are computed.

    Parameters
    ----------
    fn : casadi.Function
        The function; the arguments and results used must be dense.
    args : sequence of str
        The arguments passed, in the order of :meth:`__call__`'s.
    results : sequence of str
        The results returned, in order.

    Raises
    ------
    ParameterError
        If an argument or result is not one of ``fn``'s, or is not dense.

    Examples
    --------
    >>> import casadi as ca, numpy as np
    >>> from vsps_toolbox.models.core import BufferedFunction
    >>> x = ca.SX.sym("x", 2)
    >>> f = ca.Function("f", [x], [2 * x, ca.sumsqr(x)], ["x"], ["y", "n"])
    >>> BufferedFunction(f, ["x"], ["n", "y"])(np.array([1.0, 2.0]))
    [array([5.]), array([2., 4.])]
    """

    def __init__(self, fn, args, results) -> None:
        self._buf, self._run = fn.buffer()
        self._args, self._res = [], []
        for names, index, sparsity, store, setter in (
                (args, fn.index_in, fn.sparsity_in, self._args, self._buf.set_arg),
                (results, fn.index_out, fn.sparsity_out, self._res, self._buf.set_res)):
            for name in names:
                try:
                    i = index(name)
                except RuntimeError:
                    raise ParameterError(f"BufferedFunction: {fn.name()} has no {name!r}") from None
                sp_ = sparsity(i)
                if not sp_.is_dense():
                    raise ParameterError(f"BufferedFunction: {fn.name()}'s {name!r} is not dense")
                a = np.zeros(sp_.numel())
                setter(i, memoryview(a))
                store.append(a)

    def __call__(self, *values) -> list[np.ndarray]:
        """Evaluate at ``values`` (one array per argument, in order).

        Parameters
        ----------
        *values : array_like
            The arguments' values (flattened in CasADi's column-major order).

        Returns
        -------
        list of ndarray
            The results (copies), in order.
        """
        for a, v in zip(self._args, values, strict=True):
            a[...] = np.ravel(v, order="F")
        self._run()
        return [r.copy() for r in self._res]


class TaylorEvaluator:
    """:attr:`Model.taylor` at ``S`` points per call through CasADi's buffer interface (no
    conversion of CasADi matrices: about a microsecond of call overhead).

    Calling it with ``X`` ``(S, nx)`` and ``U`` ``(S, nu)`` returns ``f`` ``(S, nx)``, ``h``
    ``(S, ny)`` and ``A, B, C, D`` ``(S, rows, cols)``, new arrays each call; the parameters are
    the model's ``p0`` at call time.
    """

    def __init__(self, model: Model, points: int) -> None:
        self.model, self.S = model, int(points)
        fn = model.taylor if self.S == 1 else model.taylor.map(self.S)
        self._buf, self._run = fn.buffer()
        nx, nu, ny = len(model.states), len(model.inputs), len(model.outputs)
        S = self.S
        self._x = np.zeros((S, nx))
        self._u = np.zeros((S, nu))
        self._p = np.zeros((S, len(model.params)))
        self._shapes = [(nx,), (ny,), (nx, nx), (nx, nu), (ny, nx), (ny, nu)]
        self._res = [np.zeros(S * int(np.prod(sh))) for sh in self._shapes]
        for i, a in enumerate((self._x, self._u, self._p)):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, ...]:
        self._x[...] = X
        self._u[...] = U
        self._p[...] = self.model.p0
        self._run()
        out = []
        for r, sh in zip(self._res, self._shapes, strict=True):
            if len(sh) == 1:
                out.append(r.reshape(self.S, sh[0]).copy())
            else:  # column-major matrices, side by side over the points
                out.append(r.reshape(self.S, sh[1], sh[0]).transpose(0, 2, 1).copy())
        return tuple(out)
