"""Numeric code generated once from the SymPy expressions, and cached.

:func:`numeric_functions` turns a :class:`~.derivation.Derivation` into two
plain Python functions (``lambdify`` with common-subexpression elimination):
``scalar`` (the ``math`` module, for one operating point: a few microseconds,
no SymPy in the call) and ``vector`` (NumPy, for grids). Both return, for each
limit function, its value and its gradient with respect to
``(P_e, omega_pcc, omega_r)``, then the dynamic quantities of (12)-(13).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import sympy as sp

from . import symbols as S
from .derivation import LIMITS, derive, inductance_substitution
from .dfim import Assumptions

__all__ = ["NumericFunctions", "numeric_functions", "casadi_limits", "X", "ARGS"]

#: The variables of the linearization.
X = (S.P_e, S.omega_pcc, S.omega_r)
#: Arguments of the generated functions, in order.
ARGS = (*S.OP, S.theta_u, *S.PARAMS)
#: Dynamic outputs, after the limits.
DYNAMIC = ("K_Ur2P", "T_r", "K_P2Ur")


@dataclass(frozen=True)
class NumericFunctions:
    """Generated functions and the index of each output.

    ``scalar(*args)`` and ``vector(*args)`` take :data:`ARGS` in order and return
    a tuple; ``index[name]`` is the position of a value (``"I_r"``) or of a partial
    derivative (``"dI_r/dP_e"``, ``"dI_r/domega_pcc"``, ``"dI_r/domega_r"``).
    """

    scalar: Callable[..., tuple[float, ...]]
    vector: Callable[..., tuple]
    index: dict[str, int]
    names: tuple[str, ...]
    has_dynamic: bool


def numeric_functions(assumptions: Assumptions | None = None) -> NumericFunctions:
    """Generate (once per set of assumptions) the numeric functions of all rows."""
    return _numeric_functions(assumptions or Assumptions())


@functools.lru_cache(maxsize=32)
def _numeric_functions(assumptions: Assumptions) -> NumericFunctions:
    d = derive(assumptions)
    ind = inductance_substitution()
    exprs: list[sp.Expr] = []
    names: list[str] = []
    for name in LIMITS:
        f = d.limits[name].subs(ind)
        exprs.append(f)
        names.append(name)
        for x in X:
            exprs.append(sp.diff(f, x))
            names.append(f"d{name}/d{x.name}")
    has_dynamic = bool(d.dynamic)
    for name in DYNAMIC:
        exprs.append(d.dynamic[name].subs(ind) if has_dynamic else sp.nan)
        names.append(name)
    scalar = sp.lambdify(ARGS, exprs, modules=["math"], cse=True)
    vector = sp.lambdify(ARGS, exprs, modules=["numpy"], cse=True)
    return NumericFunctions(scalar, vector, {n: i for i, n in enumerate(names)},
                            tuple(names), has_dynamic)


def parameter_values(unit) -> tuple[float, ...]:
    """The values of :data:`~.symbols.PARAMS` for a unit, in order."""
    p = unit.dfim
    return (p.r_s, p.r_r, p.l_ls, p.l_lr, p.l_m, 2.0 * math.pi * unit.unit.frequency_hz, p.t_p)


#: SymPy functions in CasADi, for :func:`casadi_limits`.
_CASADI = {"sqrt": ca.sqrt, "Abs": ca.fabs, "Max": ca.fmax, "Min": ca.fmin, "sin": ca.sin,
           "cos": ca.cos, "sign": ca.sign}


def casadi_limits(assumptions: Assumptions | None = None,
                  names: tuple[str, ...] = ("I_r", "I_s", "U_r")) -> Callable[..., dict]:
    """The exact limit functions as a generator of CasADi expressions.

    Returns ``f(P_e, omega_pcc, omega_r, U_s, Q, unit) -> {name: SX}``: the same SymPy
    expressions as the rows, printed once into code that builds CasADi graphs, so the plant
    model's ``I_r[i]``, ``I_s[i]``, ``U_r[i]`` outputs are the derivation's, not a copy.
    """
    return _casadi_limits(assumptions or Assumptions(), names)


@functools.lru_cache(maxsize=8)
def _casadi_limits(assumptions: Assumptions, names: tuple[str, ...]):
    d = derive(assumptions)
    ind = inductance_substitution()
    exprs = [d.limits[n].subs(ind) for n in names]
    fn = sp.lambdify(ARGS, exprs, modules=[_CASADI, "math"], cse=True)

    def build(P_e, omega_pcc, omega_r, U_s, Q, unit) -> dict:
        out = fn(P_e, omega_pcc, omega_r, U_s, Q, 0.0, *parameter_values(unit))
        return dict(zip(names, out, strict=True))

    return build
