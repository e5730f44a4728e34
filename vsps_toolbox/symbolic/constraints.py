"""Equivalent constraints (6), (9), (11), (14): linear rows for a QP.

Each row reads ``sum(coefficient * variable) <= rhs`` over the deviations
``dP_e, domega_pcc, domega_r`` from the operating point (and ``dP_ref``, the
step of the power command, for the dynamic rotor-voltage rows), per unit on
the machine base: ``dP_e`` and ``dP_ref`` in pu of the rated apparent power, ``domega_r`` in
pu of synchronous speed, ``domega_pcc`` in pu of rated frequency; currents and voltages
in pu of their rated amplitudes. For the steady rows the coefficients are the gradient of the
exact limit function at the operating point and ``rhs = limit - value``: the
row is the first-order Taylor expansion of ``f(x) <= limit``.

Rows, in this fixed order (the QP keeps one sparsity pattern):

================================  ==================================================
``rotor_current``                 (6): ``I_r(P_e, omega_pcc, omega_r) <= i_r_max``
``stator_current``                (9): ``I_s <= i_s_max``
``rotor_voltage_steady``          (11): the branch valid at the operating point
``rotor_voltage_dynamic``         (14): the power-command direction that raises
                                  ``|u_rd|`` at the operating point
``rotor_voltage_steady_sub``      ``r_Ur C_rd <= u_r_max`` (sub-synchronous branch)
``rotor_voltage_steady_super``    ``-r_Ur C_rd <= u_r_max`` (super-synchronous)
``rotor_voltage_dynamic_up``      ``K_P2Ur dP_ref <= u_r_max - s U_r0``
``rotor_voltage_dynamic_down``    ``-K_P2Ur dP_ref <= u_r_max + s U_r0``
================================  ==================================================

with ``s = sign(u_rd0)``. ``|x| <= c`` is ``x <= c`` and ``-x <= c``, so both
branch rows and both direction rows hold everywhere; the first four names are the
ones the paper writes at the operating point, and each repeats one of the last four.

For a QP there are two views without repeated rows:

* :meth:`EquivalentConstraints.matrices`: ``A dx <= b`` with the six distinct one-sided rows
  :data:`MATRIX_ROWS` (rank 4);
* :meth:`EquivalentConstraints.rows`: the minimal set, four two-sided rows
  ``lower <= A dx <= upper`` of rank 4, named as the paper's four (:data:`QP_ROWS`): each
  branch pair and each direction pair is one row with two bounds. The controllers use this.

The columns are :data:`VARIABLES`, the rows of :meth:`EquivalentConstraints.at` are
:data:`ROW_NAMES` (without the two dynamic pairs when the derivation has no dynamic model).

Examples
--------
>>> from vsps_toolbox import EquivalentConstraints, load_unit
>>> from vsps_toolbox.symbolic import ROW_NAMES, VARIABLES
>>> VARIABLES
('dP_e', 'domega_pcc', 'domega_r', 'dP_ref')
>>> ROW_NAMES[:4]
('rotor_current', 'stator_current', 'rotor_voltage_steady', 'rotor_voltage_dynamic')
>>> cs = EquivalentConstraints(load_unit("paper-250MW")).at(P_e=0.8, omega_r=0.9)
>>> cs.names == list(ROW_NAMES)
True
>>> dict(zip(VARIABLES, cs["rotor_current"].coefficients.values()))["dP_e"] > 0
True
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..errors import AssumptionError, InfeasibleUnitError, OperatingPointError, ParameterError
from ..params import DFIMParameters, UnitParameters, specs_of
from .correction import CorrectionFactor, correction_factor, evaluate_grid
from .derivation import derive
from .dfim import Assumptions
from .numeric import numeric_functions, parameter_values
from .operating_point import OperatingPoint

__all__ = ["ConstraintRow", "ConstraintSet", "EquivalentConstraints", "LinearRows", "VARIABLES",
           "ROW_NAMES", "MATRIX_ROWS", "QP_ROWS", "check_rated_range"]

#: The variables of every row, in column order: ``("dP_e", "domega_pcc", "domega_r",
#: "dP_ref")``, the deviations from the operating point of the generated power (pu of the
#: machine base, i.e. of the rated apparent power), the grid frequency (pu), the rotor speed
#: (pu of synchronous speed) and the step of the power command (pu of the machine base).
VARIABLES = ("dP_e", "domega_pcc", "domega_r", "dP_ref")
#: Row names in the fixed order of :meth:`vsps_toolbox.EquivalentConstraints.at` (the names
#: of :attr:`vsps_toolbox.ConstraintSet.names`; the module docstring's table says what each
#: one is): the paper's four at the operating point (``"rotor_current"``,
#: ``"stator_current"``, ``"rotor_voltage_steady"``, ``"rotor_voltage_dynamic"``), then the two
#: branch rows and the two direction rows they repeat.
ROW_NAMES = ("rotor_current", "stator_current", "rotor_voltage_steady", "rotor_voltage_dynamic",
             "rotor_voltage_steady_sub", "rotor_voltage_steady_super",
             "rotor_voltage_dynamic_up", "rotor_voltage_dynamic_down")
_STEADY = ROW_NAMES[:3] + ROW_NAMES[4:6]
#: The distinct one-sided rows of :meth:`vsps_toolbox.EquivalentConstraints.matrices`: the
#: two current rows, both branch rows and both direction rows (six names).
MATRIX_ROWS = ROW_NAMES[:2] + ROW_NAMES[4:]
#: The minimal two-sided rows of :meth:`vsps_toolbox.EquivalentConstraints.rows` (with the
#: dynamic model): the first four names of :data:`ROW_NAMES`.
QP_ROWS = ROW_NAMES[:4]

_EQ = {"rotor_current": "(6)", "stator_current": "(9)", "rotor_voltage_steady": "(11)",
       "rotor_voltage_dynamic": "(14)", "rotor_voltage_steady_sub": "(11), sub-synchronous",
       "rotor_voltage_steady_super": "(11), super-synchronous",
       "rotor_voltage_dynamic_up": "(14), dP_ref >= 0",
       "rotor_voltage_dynamic_down": "(14), dP_ref <= 0"}


@dataclass(frozen=True)
class ConstraintRow:
    """One linear row ``sum_j coefficients[j] * dx[j] <= rhs``.

    Built by :meth:`vsps_toolbox.EquivalentConstraints.at`; per unit on the machine base.

    Parameters
    ----------
    name : str
        Row name (see :data:`vsps_toolbox.symbolic.constraints.ROW_NAMES`).
    coefficients : dict of str to float
        Coefficient of each of :data:`vsps_toolbox.symbolic.constraints.VARIABLES` (0 where
        absent), pu of the limited quantity per pu of the variable.
    rhs : float
        Right-hand side, ``limit - value``, pu.
    value : float
        The limited quantity at the operating point (as this row models it), pu.
    limit : float
        Its limit, pu.
    equation : str, optional
        The paper's equation number (``"(6)"``, ``"(11), sub-synchronous"``); default empty.

    Examples
    --------
    >>> from vsps_toolbox import EquivalentConstraints, load_unit
    >>> row = EquivalentConstraints(load_unit("paper-250MW")).at(P_e=0.8, omega_r=0.9)["rotor_current"]
    >>> row.equation, round(row.value, 4), row.limit, round(row.rhs, 4)
    ('(6)', 0.9381, 1.15, 0.2119)
    >>> row.holds(dP_e=0.05), row.holds(dP_e=0.5)  # a power step of 0.05 and 0.5 pu
    (True, False)
    """

    name: str
    coefficients: dict[str, float]
    rhs: float
    value: float
    limit: float
    equation: str = ""

    def lhs(self, **deviations: float) -> float:
        """``sum_j coefficients[j] * dx[j]`` for deviations given by variable name.

        Parameters
        ----------
        **deviations : float
            ``dP_e=...``, ``domega_pcc=...``, ``domega_r=...``, ``dP_ref=...`` (pu of the
            machine base, see :data:`vsps_toolbox.symbolic.constraints.VARIABLES`); the
            variables not given are 0.

        Returns
        -------
        float
            The left-hand side, pu.

        Raises
        ------
        ParameterError
            On a name that is not one of the variables.
        """
        unknown = set(deviations) - set(VARIABLES)
        if unknown:
            raise ParameterError(f"unknown variable {sorted(unknown)[0]!r}; valid: {VARIABLES}")
        return sum(self.coefficients[k] * v for k, v in deviations.items())

    def holds(self, **deviations: float) -> bool:
        """Whether the row holds at the deviation ``dx``.

        Parameters
        ----------
        **deviations : float
            The deviations by variable name, as for :meth:`lhs` (pu; absent ones are 0).

        Returns
        -------
        bool
            ``lhs(**deviations) <= rhs``.

        Raises
        ------
        ParameterError
            On a name that is not one of the variables.
        """
        return self.lhs(**deviations) <= self.rhs

    def to_dict(self) -> dict:
        """The JSON shape of the row.

        Returns
        -------
        dict
            ``name``, ``coefficients`` (a copy), ``rhs``, ``value``, ``limit``, ``equation``.
        """
        return {"name": self.name, "coefficients": dict(self.coefficients), "rhs": self.rhs,
                "value": self.value, "limit": self.limit, "equation": self.equation}


@dataclass(frozen=True)
class LinearRows:
    """The minimal set of rows for a QP: ``lower <= A dx <= upper``.

    Built by :meth:`vsps_toolbox.EquivalentConstraints.rows`; per unit on the machine base
    (deviations as in :data:`vsps_toolbox.symbolic.constraints.VARIABLES`).

    Parameters
    ----------
    names : tuple of str
        Row names (:data:`vsps_toolbox.symbolic.constraints.QP_ROWS`, without the dynamic row
        when the derivation has none).
    A : numpy.ndarray
        ``(len(names), 4)`` coefficients over :data:`vsps_toolbox.symbolic.constraints.VARIABLES`,
        independent rows (rank 4 with the dynamic row).
    lower, upper : numpy.ndarray
        Bounds, pu; ``-inf`` where a row is one-sided (the currents).
    value : numpy.ndarray
        The limited quantity at the operating point, as the row models it (``I_r``, ``I_s``,
        ``r_Ur C_rd``, ``u_rd``), so ``lower = -limit - value`` and ``upper = limit - value``
        for the two-sided rows.

    Examples
    --------
    >>> from vsps_toolbox import EquivalentConstraints, load_unit
    >>> rows = EquivalentConstraints(load_unit("paper-250MW")).rows(P_e=0.8, omega_r=0.9)
    >>> rows.names
    ('rotor_current', 'stator_current', 'rotor_voltage_steady', 'rotor_voltage_dynamic')
    >>> rows.A.shape, rows.lower[:2], [round(float(x), 4) for x in rows.upper]
    ((4, 4), array([-inf, -inf]), [0.2119, 0.2111, 0.0599, 0.0605])
    """

    names: tuple[str, ...]
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    value: np.ndarray


@dataclass(frozen=True)
class ConstraintSet:
    """All rows at one operating point.

    Built by :meth:`vsps_toolbox.EquivalentConstraints.at`; ``cs[name]`` is the row of that
    name (:class:`KeyError` if there is none). Per unit on the machine base.

    Parameters
    ----------
    unit : str
        Name of the unit.
    operating_point : OperatingPoint
        Where the rows are linearized (``P_e`` in pu of the machine base, i.e. of the rated
        apparent power).
    r_ur : float
        The correction factor ``r_Ur`` used in the steady rotor-voltage rows.
    r_ur_mode : str
        How it was obtained: ``"range"``, ``"pointwise"`` or ``"given"``.
    rows : tuple of ConstraintRow
        The rows, in the order of :data:`vsps_toolbox.symbolic.constraints.ROW_NAMES`
        (without the dynamic rows when the derivation has none).
    assumptions : Assumptions
        The derivation's assumptions.
    notes : tuple of str, optional
        Remarks (e.g. why the dynamic rows are left out); default empty.

    Examples
    --------
    >>> from vsps_toolbox import EquivalentConstraints, load_unit
    >>> cs = EquivalentConstraints(load_unit("paper-250MW")).at(P_e=0.8, omega_r=0.9)
    >>> round(cs.r_ur, 4), cs.r_ur_mode, len(cs.rows)
    (1.0743, 'range', 8)
    >>> A, b = cs.matrices()
    >>> A.shape, round(float(b[0]), 4)
    ((8, 4), 0.2119)
    """

    unit: str
    operating_point: OperatingPoint
    r_ur: float
    r_ur_mode: str
    rows: tuple[ConstraintRow, ...]
    assumptions: Assumptions
    notes: tuple[str, ...] = field(default_factory=tuple)

    def __getitem__(self, name: str) -> ConstraintRow:
        for row in self.rows:
            if row.name == name:
                return row
        raise KeyError(f"no row {name!r}; rows: {[r.name for r in self.rows]}")

    @property
    def names(self) -> list[str]:
        """Row names, in order."""
        return [r.name for r in self.rows]

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` with ``A dx <= b``, columns in ``VARIABLES`` order.

        Every row of :attr:`names` (the first four repeat one each of the last four; see
        :meth:`vsps_toolbox.EquivalentConstraints.matrices` for the distinct ones), columns in
        :data:`vsps_toolbox.symbolic.constraints.VARIABLES` order.

        Returns
        -------
        A : numpy.ndarray
            ``(len(rows), 4)`` coefficients, columns in
            :data:`vsps_toolbox.symbolic.constraints.VARIABLES` order.
        b : numpy.ndarray
            ``(len(rows),)`` right-hand sides, pu.
        """
        A = np.array([[r.coefficients[v] for v in VARIABLES] for r in self.rows])
        return A, np.array([r.rhs for r in self.rows])

    def to_dict(self) -> dict:
        """The documented JSON shape (see ``vsps derive --json``).

        Returns
        -------
        dict
            ``unit``, ``operating_point`` (pu), ``variables``, ``r_ur``, ``r_ur_mode``,
            ``per_unit`` (the bases, in words), ``assumptions`` (name -> on), ``constraints``
            (each row's :meth:`vsps_toolbox.ConstraintRow.to_dict`) and ``notes``.
        """
        op = self.operating_point
        return {
            "unit": self.unit,
            "operating_point": {"P_e": op.P_e, "omega_pcc": op.omega_pcc, "omega_r": op.omega_r,
                                "U_s": op.U_s, "Q": op.Q},
            "variables": list(VARIABLES),
            "r_ur": self.r_ur,
            "r_ur_mode": self.r_ur_mode,
            "per_unit": "pu on the machine base; speeds in pu of synchronous speed",
            "assumptions": {k: getattr(self.assumptions, k)
                            for k in self.assumptions.__dataclass_fields__},
            "constraints": [r.to_dict() for r in self.rows],
            "notes": list(self.notes),
        }

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text.

        Parameters
        ----------
        indent : int or None, optional
            Indentation of :func:`json.dumps` (default 2; ``None``: one line).

        Returns
        -------
        str
            The JSON text.
        """
        return json.dumps(self.to_dict(), indent=indent)

    def table(self) -> str:
        """A readable fixed-width table of the rows.

        Returns
        -------
        str
            A heading with the operating point (pu, machine base) and ``r_Ur``, then one line
            per row: its coefficients, ``rhs``, ``value``, ``limit`` and ``use %`` (value in
            percent of the limit), then the notes.
        """
        op = self.operating_point
        head = (f"unit {self.unit}: equivalent constraints at P_e = {op.P_e:g}, "
                f"omega_pcc = {op.omega_pcc:g}, omega_r = {op.omega_r:g}, U_s = {op.U_s:g}"
                + (f", Q = {op.Q:g}" if op.Q else "") + " (pu, machine base)\n"
                f"r_Ur = {self.r_ur:.4f} ({self.r_ur_mode}); each row: "
                "sum(coefficient * deviation) <= rhs\n")
        cols = ("row", *VARIABLES, "rhs", "value", "limit", "use %")
        w = (28, 10, 11, 10, 10, 10, 9, 8, 6)
        lines = ["  ".join(c.rjust(n) if i else c.ljust(n) for i, (c, n) in
                           enumerate(zip(cols, w, strict=True)))]
        lines.append("-" * len(lines[0]))
        for r in self.rows:
            use = 100.0 * r.value / r.limit if r.limit else math.nan
            vals = [f"{r.coefficients[v]:+.5f}" for v in VARIABLES]
            vals += [f"{r.rhs:+.5f}", f"{r.value:.4f}", f"{r.limit:.4f}", f"{use:.1f}"]
            lines.append("  ".join([r.name.ljust(w[0])] + [v.rjust(n) for v, n in
                                                          zip(vals, w[1:], strict=True)]))
        tail = "".join(f"\nnote: {n}" for n in self.notes)
        return head + "\n".join(lines) + tail

    def latex(self) -> str:
        """The rows as LaTeX inequalities (numbers at this operating point).

        Returns
        -------
        str
            For each row a comment line ``% name (equation)`` and the inequality, e.g.
            ``+1.10262\\,\\Delta P_e ... \\le 0.211883``; zero coefficients left out.
        """
        sym = {"dP_e": r"\Delta P_e", "domega_pcc": r"\Delta\omega_{PCC}",
               "domega_r": r"\Delta\omega_r", "dP_ref": r"\Delta P^*"}
        out = []
        for r in self.rows:
            terms = " ".join(f"{c:+.6g}\\,{sym[v]}" for v, c in r.coefficients.items() if c)
            out.append(f"% {r.name} {r.equation}\n{terms or '0'} \\le {r.rhs:.6g}")
        return "\n".join(out)


def check_rated_range(unit: UnitParameters, assumptions: Assumptions | None = None,
                      n: int = 31) -> None:
    """Raise ``InfeasibleUnitError`` if a limit is exceeded inside the rated range.

    The rated range is ``P_e in [0, rated_power_mw / rated_apparent_power_mva]`` (pu of the
    machine base, i.e. of the rated apparent power)
    at every ``omega_r in [speed_min, speed_max]``, ``omega_pcc = U_s = 1``,
    ``Q = 0``; the exact steady limit functions are evaluated on an ``n x n`` grid
    including the corners. :class:`vsps_toolbox.EquivalentConstraints` calls it on
    construction.

    Parameters
    ----------
    unit : UnitParameters
        The unit: its limits ``i_s_max``, ``i_r_max``, ``u_r_max`` and its rated range.
    assumptions : Assumptions, optional
        Derivation assumptions (default: the paper's, all on).
    n : int, optional
        Grid points per axis (default 31).

    Raises
    ------
    InfeasibleUnitError
        If the unit has no steady state somewhere in the rated range, or the stator current,
        the rotor current or the steady rotor voltage exceeds its limit there; the message
        gives the value needed and where.

    Examples
    --------
    >>> from vsps_toolbox import load_unit
    >>> from vsps_toolbox.symbolic import check_rated_range
    >>> unit = load_unit("paper-250MW")
    >>> check_rated_range(unit) is None  # the stock unit is feasible
    True
    >>> check_rated_range(unit.replace(i_r_max=1.0))
    Traceback (most recent call last):
    ...
    vsps_toolbox.errors.InfeasibleUnitError: [dfim] i_r_max = 1 makes the rated operating ...
    """
    d = unit.dfim
    grid = evaluate_grid(unit, np.linspace(0.0, unit.rated_power_pu, n),
                         np.linspace(d.speed_min, d.speed_max, n), assumptions)
    bad = ~np.isfinite(grid["I_r"]) | ~np.isfinite(grid["U_r"])
    if bad.any():
        k = np.unravel_index(int(np.argmax(bad)), bad.shape)
        raise InfeasibleUnitError(
            f"unit {unit.name!r} has no steady state at P_e = {grid['P_e'][k]:.4g} pu, "
            f"omega_r = {grid['omega_r'][k]:.4g} pu inside its rated range (the rotor circuit "
            "cannot carry that power with its losses): lower rated_power_mw or r_r")
    specs = specs_of(DFIMParameters)
    for key, fname, what in (("i_s_max", "I_s", "stator current"),
                             ("i_r_max", "I_r", "rotor current"),
                             ("u_r_max", "U_r", "steady rotor voltage")):
        f = grid[fname]
        k = np.unravel_index(int(np.argmax(f)), f.shape)
        need = float(f[k])
        if need > getattr(d, key):
            cap = specs[key].high
            hint = (f"valid range: {key} >= {need:.4g} (or narrow the speed range, or lower "
                    "rated_power_mw)" if need <= cap else
                    f"no valid {key} exists (its range is {specs[key].range_text()}): narrow "
                    "the speed range or lower rated_power_mw")
            raise InfeasibleUnitError(
                f"[dfim] {key} = {getattr(d, key):g} makes the rated operating range infeasible: "
                f"the {what} reaches {need:.4g} pu at P_e = {grid['P_e'][k]:.4g} pu, "
                f"omega_r = {grid['omega_r'][k]:.4g} pu; {hint}"
            )


class EquivalentConstraints:
    """The equivalent constraints of one unit, ready to evaluate at any operating point.

    Construction validates the unit against its rated range, generates (once,
    cached) the numeric functions and computes ``r_Ur``; :meth:`at` and
    :meth:`matrices` then cost microseconds per operating point.

    Parameters
    ----------
    unit : UnitParameters
        The unit.
    assumptions : Assumptions, optional
        Derivation assumptions; default the paper's.
    r_ur : {"range", "pointwise"} or float
        ``"range"`` (default): :func:`vsps_toolbox.correction_factor` over the rated
        range (available as ``correction``); ``"pointwise"``: ``U_r/|C_rd|`` at each
        operating point (the row's value then equals the exact ``U_r``; refused where the
        ratio leaves [0.5, 2], near synchronous speed); a number in [0.5, 2]: that value.
    r_ur_threshold : float, optional
        Threshold of the ``"range"`` characterization (fraction of ``u_r_max``, in (0, 1));
        default 0.7.

    Attributes
    ----------
    unit : UnitParameters
        The unit.
    assumptions : Assumptions
        The derivation's assumptions.
    r_ur_mode : str
        ``"range"``, ``"pointwise"`` or ``"given"`` (a number was passed).
    correction : CorrectionFactor or None
        The ``"range"`` characterization of ``r_Ur`` (``None`` in the other modes).

    Raises
    ------
    InfeasibleUnitError
        If the unit's limits make its rated range infeasible
        (:func:`vsps_toolbox.symbolic.check_rated_range`).
    ParameterError
        If ``r_ur`` is neither ``"range"``, ``"pointwise"`` nor a number in [0.5, 2], or
        ``r_ur_threshold`` is outside (0, 1) or the rotor voltage never reaches it
        (:func:`vsps_toolbox.correction_factor`).
    AssumptionError
        If the derivation cannot be solved under ``assumptions``.

    Examples
    --------
    >>> from vsps_toolbox import load_unit, EquivalentConstraints
    >>> from vsps_toolbox.symbolic import ROW_NAMES, VARIABLES
    >>> ec = EquivalentConstraints(load_unit("paper-250MW"))
    >>> cs = ec.at(P_e=0.8, omega_r=0.9)
    >>> round(cs["stator_current"].value, 4)
    0.8889
    >>> ec.row_names == ROW_NAMES, tuple(cs["stator_current"].coefficients) == VARIABLES
    (True, True)
    >>> A, b = ec.matrices(P_e=0.8, omega_r=0.9)  # the six distinct rows, columns VARIABLES
    >>> A.shape, ec.matrix_row_names[2:4]
    ((6, 4), ('rotor_voltage_steady_sub', 'rotor_voltage_steady_super'))
    """

    def __init__(self, unit: UnitParameters, assumptions: Assumptions | None = None, *,
                 r_ur: Literal["range", "pointwise"] | float = "range",
                 r_ur_threshold: float = 0.7) -> None:
        self.unit = unit
        self.assumptions = assumptions or Assumptions()
        check_rated_range(unit, self.assumptions)
        self._f = numeric_functions(self.assumptions)
        self._params = parameter_values(unit)
        self.correction: CorrectionFactor | None = None
        if isinstance(r_ur, str):
            if r_ur not in ("range", "pointwise"):
                raise ParameterError(f"r_ur = {r_ur!r}: expected 'range', 'pointwise' or a "
                                     "number in [0.5, 2]")
            self.r_ur_mode = r_ur
            if r_ur == "range":
                self.correction = correction_factor(unit, self.assumptions,
                                                    threshold=r_ur_threshold)
                self._r_fixed = self.correction.value
            else:
                self._r_fixed = math.nan
        else:
            if isinstance(r_ur, bool) or not isinstance(r_ur, int | float) \
                    or not 0.5 <= r_ur <= 2.0:
                raise ParameterError(f"r_ur = {r_ur!r} is outside the valid range [0.5, 2]")
            self.r_ur_mode = "given"
            self._r_fixed = float(r_ur)
        idx = self._f.index
        self._rows_of = [[idx[f"{n}"], idx[f"d{n}/dP_e"], idx[f"d{n}/domega_pcc"],
                          idx[f"d{n}/domega_r"]] for n in ("I_r", "I_s", "C_rd")]
        self._iU, self._iurd, self._iK = idx["U_r"], idx["u_rd"], idx["K_P2Ur"]
        d = unit.dfim
        self._limits = np.array([d.i_r_max, d.i_s_max, d.u_r_max, d.u_r_max,
                                 d.u_r_max, d.u_r_max, d.u_r_max, d.u_r_max])
        self._keep = [i for i, n in enumerate(ROW_NAMES)
                      if self._f.has_dynamic or n in _STEADY]
        self._distinct = [i for i in self._keep if ROW_NAMES[i] in MATRIX_ROWS]
        self._qp = [i for i in self._keep if ROW_NAMES[i] in QP_ROWS]

    @property
    def has_dynamic(self) -> bool:
        """Whether the dynamic rows (14) are available under these assumptions."""
        return self._f.has_dynamic

    def exact(self, op: OperatingPoint, theta_u: float = 0.0) -> dict[str, float]:
        """The exact limit functions and their partial derivatives at ``op``, by name.

        ``op`` is not checked against the valid ranges.

        Parameters
        ----------
        op : OperatingPoint
            The operating point (``P_e`` in pu of the machine base, i.e. of the rated
            apparent power).
        theta_u : float, optional
            Stator-voltage angle of the dq frame, rad (default 0; it matters only with the
            ``stator_voltage_orientation`` assumption off).

        Returns
        -------
        dict of str to float
            Every output of :class:`vsps_toolbox.symbolic.NumericFunctions` by name:
            ``"I_r"``, ``"dI_r/dP_e"``, ..., ``"K_Ur2P"``, ``"T_r"`` (s), ``"K_P2Ur"`` (pu
            unless a unit is given).

        Raises
        ------
        ValueError
            Where the point has no steady state (a math domain error of the generated code,
            or a :class:`ZeroDivisionError`; :meth:`at`, :meth:`matrices` and :meth:`rows`
            raise :class:`vsps_toolbox.OperatingPointError` instead).
        """
        out = self._f.scalar(op.P_e, op.omega_pcc, op.omega_r, op.U_s, op.Q, theta_u,
                             *self._params)
        return dict(zip(self._f.names, (float(v) for v in out), strict=True))

    def _evaluate(self, P_e: float, omega_pcc: float, omega_r: float, U_s: float, Q: float):
        try:
            v = self._f.scalar(P_e, omega_pcc, omega_r, U_s, Q, 0.0, *self._params)
        except (ValueError, ZeroDivisionError):
            raise OperatingPointError(
                f"no steady state at P_e = {P_e:g}, omega_pcc = {omega_pcc:g}, omega_r = "
                f"{omega_r:g} pu under {', '.join(self.assumptions.names_on()) or 'no assumptions'}"
                ": the rotor circuit cannot carry that power with its losses") from None
        g_ir, g_is, g_c = (np.array([v[i] for i in ix], float) for ix in self._rows_of)
        if self.r_ur_mode == "pointwise":
            r = v[self._iU] / abs(g_c[0]) if g_c[0] != 0.0 else math.inf
            if not 0.5 <= r <= 2.0:
                raise AssumptionError(
                    f"r_ur='pointwise' gives r_Ur = {r:.4g} at omega_r = {omega_r:g}, "
                    f"omega_pcc = {omega_pcc:g} (valid range [0.5, 2]): near synchronous speed "
                    "C_rd -> 0 and the ratio U_r/|C_rd| is meaningless; use r_ur='range' or a "
                    "number")
        else:
            r = self._r_fixed
        U0, s = v[self._iU], (1.0 if v[self._iurd] >= 0.0 else -1.0)
        K = v[self._iK]
        A = np.zeros((8, 4))
        val = np.empty(8)
        A[0, :3], val[0] = g_ir[1:], g_ir[0]
        A[1, :3], val[1] = g_is[1:], g_is[0]
        A[4, :3], val[4] = r * g_c[1:], r * g_c[0]
        A[5, :3], val[5] = -r * g_c[1:], -r * g_c[0]
        sub = g_c[0] >= 0.0
        A[2], val[2] = (A[4], val[4]) if sub else (A[5], val[5])
        A[6, 3], val[6] = K, s * U0
        A[7, 3], val[7] = -K, -s * U0
        A[3], val[3] = (A[6], val[6]) if s > 0 else (A[7], val[7])
        A += 0.0  # no negative zeros in the output
        return A, self._limits - val, val, r

    def _check_fast(self, P_e, omega_r, omega_pcc, U_s, Q) -> None:
        """The fast paths' check: the valid ranges of :meth:`at` (a fraction of a microsecond:
        chained comparisons; NaN fails every one)."""
        d = self.unit.dfim
        if (0.0 < P_e <= 1.5 and d.speed_min <= omega_r <= d.speed_max
                and 0.9 <= omega_pcc <= 1.1 and 0.8 <= U_s <= 1.2 and -1.0 <= Q <= 1.0):
            return
        OperatingPoint(P_e=P_e, omega_r=omega_r, omega_pcc=omega_pcc, U_s=U_s, Q=Q).check(
            self.unit)  # raises with the offending name, value and range
        raise OperatingPointError(f"P_e = {P_e!r}, omega_r = {omega_r!r}, omega_pcc = "
                                  f"{omega_pcc!r}, U_s = {U_s!r}, Q = {Q!r}: not a valid point")

    def matrices(self, P_e: float, omega_r: float, omega_pcc: float = 1.0, U_s: float = 1.0,
                 Q: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Fast path: ``(A, b)`` with ``A dx <= b`` over the distinct one-sided rows.

        No objects; the point is checked against the valid ranges of :meth:`at` (non-finite
        values included) and :class:`~vsps_toolbox.OperatingPointError` names what is
        out of range. The rows are :attr:`matrix_row_names` (the branch and direction rows of
        :data:`vsps_toolbox.symbolic.constraints.MATRIX_ROWS`, without the dynamic model the
        steady ones only): none repeats another, unlike the named view of :meth:`at`, whose
        first four rows are copies of the branch valid at the point.

        Parameters
        ----------
        P_e : float
            Generated active power, pu of the machine base (rated apparent power), in (0, 1.5].
        omega_r : float
            Rotor speed, pu of synchronous speed, in the unit's speed range.
        omega_pcc : float, optional
            Grid frequency, pu of rated frequency, in [0.9, 1.1] (default 1).
        U_s : float, optional
            Stator voltage amplitude, pu, in [0.8, 1.2] (default 1).
        Q : float, optional
            Generated stator reactive power, pu of the machine base, in [-1, 1] (default 0;
            ignored while the ``zero_reactive_power`` assumption is on).

        Returns
        -------
        A : numpy.ndarray
            ``(k, 4)`` coefficients over :data:`vsps_toolbox.symbolic.constraints.VARIABLES`
            (``k`` = 6, or 4 without the dynamic model).
        b : numpy.ndarray
            ``(k,)`` right-hand sides, pu.

        Raises
        ------
        OperatingPointError
            If the point is outside the valid ranges or has no steady state.
        AssumptionError
            With ``r_ur="pointwise"`` where ``r_Ur`` leaves [0.5, 2] (near synchronous speed).
        """
        self._check_fast(P_e, omega_r, omega_pcc, U_s, Q)
        A, b, _, _ = self._evaluate(P_e, omega_pcc, omega_r, U_s, Q)
        return A[self._distinct], b[self._distinct]

    def rows(self, P_e: float, omega_r: float, omega_pcc: float = 1.0, U_s: float = 1.0,
             Q: float = 0.0, *, check: bool = True) -> LinearRows:
        """Fast path for a controller: the minimal two-sided rows, ``lower <= A dx <= upper``.

        The rotor-voltage branch rows become one row ``|r_Ur C_rd| <= u_r_max`` linearized,
        the direction rows one row ``U_r0 + sign(u_rd0) K_P2Ur dP_ref <= u_r_max`` (the step
        of the command moves the rotor voltage along its d axis); the currents keep
        their one upper bound. Microseconds. The point is checked as in :meth:`matrices`;
        ``check=False`` skips the range check (a controller evaluating predicted points that
        may leave the speed range by a soft constraint's slack), and a point without a steady
        state still raises :class:`~vsps_toolbox.OperatingPointError`.

        Parameters
        ----------
        P_e : float
            Generated active power, pu of the machine base (rated apparent power), in (0, 1.5].
        omega_r : float
            Rotor speed, pu of synchronous speed, in the unit's speed range.
        omega_pcc : float, optional
            Grid frequency, pu of rated frequency, in [0.9, 1.1] (default 1).
        U_s : float, optional
            Stator voltage amplitude, pu, in [0.8, 1.2] (default 1).
        Q : float, optional
            Generated stator reactive power, pu of the machine base, in [-1, 1] (default 0;
            ignored while the ``zero_reactive_power`` assumption is on).
        check : bool, optional
            Check the point against the valid ranges (default ``True``); ``False`` checks only
            that ``P_e``, ``omega_r``, ``omega_pcc`` are finite.

        Returns
        -------
        LinearRows
            The rows of :attr:`qp_row_names`, ``lower <= A dx <= upper`` (pu).

        Raises
        ------
        OperatingPointError
            If the point is outside the valid ranges (with ``check``), not finite, or has no
            steady state.
        AssumptionError
            With ``r_ur="pointwise"`` where ``r_Ur`` leaves [0.5, 2] (near synchronous speed).
        """
        if check:
            self._check_fast(P_e, omega_r, omega_pcc, U_s, Q)
        elif not (math.isfinite(P_e) and math.isfinite(omega_r) and math.isfinite(omega_pcc)):
            raise OperatingPointError(f"P_e = {P_e!r}, omega_r = {omega_r!r}, omega_pcc = "
                                      f"{omega_pcc!r}: expected finite numbers")
        A, b, val, _ = self._evaluate(P_e, omega_pcc, omega_r, U_s, Q)
        k = self._qp
        lim = self._limits[k]
        two_sided = np.array([ROW_NAMES[i].startswith("rotor_voltage") for i in k])
        # the valid-branch copy reads A_valid dx <= lim - val_valid; its twin bounds -lim - val
        # from below on the same linear form
        return LinearRows(tuple(ROW_NAMES[i] for i in k), A[k], np.where(two_sided, -lim - val[k],
                                                                          -np.inf),
                          b[k], val[k])

    def rows_batch(self, P_e, omega_r, omega_pcc, U_s: float = 1.0
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`rows` at many points at once (NumPy, one call of the generated code).

        Parameters
        ----------
        P_e, omega_r, omega_pcc : array_like
            The points, one value per point (broadcast against each other): ``P_e`` in pu of
            the machine base (rated apparent power), ``omega_r`` in pu of synchronous speed,
            ``omega_pcc`` in pu of rated frequency; ``Q = 0``.
        U_s : float, optional
            Stator voltage amplitude at every point, pu (default 1).

        Returns
        -------
        A, lower, upper : ndarray
            ``(S, k, 4)``, ``(S, k)``, ``(S, k)``: the rows of :attr:`qp_row_names` at each
            point, equal to what :meth:`rows` gives there.

        Raises
        ------
        OperatingPointError
            If a point is not finite or has no steady state (a non-finite row). The ranges of
            :meth:`at` are not checked (a controller's predicted points).
        AssumptionError
            With ``r_ur="pointwise"`` where ``r_Ur`` leaves [0.5, 2] at a point.
        """
        P_e, omega_r, omega_pcc = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, float))
                                                        for a in (P_e, omega_r, omega_pcc)))
        S = P_e.shape[0]
        if not (np.all(np.isfinite(P_e)) and np.all(np.isfinite(omega_r))
                and np.all(np.isfinite(omega_pcc))):
            raise OperatingPointError("rows_batch: non-finite P_e, omega_r or omega_pcc")
        with np.errstate(all="ignore"):
            out = self._f.vector(P_e, omega_pcc, omega_r, np.full(S, U_s), np.zeros(S),
                                 np.zeros(S), *self._params)
        v = [np.broadcast_to(np.asarray(o, float), (S,)) for o in out]
        idx = self._f.index
        k = len(self._qp)
        A = np.zeros((S, k, 4))
        val = np.empty((S, k))
        wrt = ("P_e", "omega_pcc", "omega_r")
        for r, name in enumerate(("I_r", "I_s")):
            val[:, r] = v[idx[name]]
            for j, x in enumerate(wrt):
                A[:, r, j] = v[idx[f"d{name}/d{x}"]]
        c0 = v[idx["C_rd"]]
        if self.r_ur_mode == "pointwise":
            with np.errstate(all="ignore"):
                r_ur = v[self._iU] / np.abs(c0)
            if np.any(~((r_ur >= 0.5) & (r_ur <= 2.0))):
                raise AssumptionError("r_ur='pointwise' leaves [0.5, 2] at a point of the batch "
                                      "(near synchronous speed C_rd -> 0); use r_ur='range'")
        else:
            r_ur = np.full(S, self._r_fixed)
        branch = np.where(c0 >= 0.0, 1.0, -1.0) * r_ur
        val[:, 2] = branch * c0
        for j, x in enumerate(wrt):
            A[:, 2, j] = branch * v[idx[f"dC_rd/d{x}"]]
        if k == 4:
            A[:, 3, 3] = np.where(v[self._iurd] >= 0.0, 1.0, -1.0) * v[self._iK]
            val[:, 3] = v[self._iU]
        if not np.all(np.isfinite(A)) or not np.all(np.isfinite(val)):
            bad = int(np.argmax(~np.isfinite(val).all(axis=1) | ~np.isfinite(A).all(axis=(1, 2))))
            raise OperatingPointError(
                f"no steady state at P_e = {P_e[bad]:g}, omega_pcc = {omega_pcc[bad]:g}, "
                f"omega_r = {omega_r[bad]:g} pu: the rotor circuit cannot carry that power")
        lim = self._limits[self._qp]
        upper = lim[None] - val
        lower = np.where(np.arange(k) >= 2, -lim[None] - val, -np.inf)
        return A + 0.0, lower, upper

    @property
    def row_names(self) -> tuple[str, ...]:
        """Names of the rows of :meth:`at`, in order."""
        return tuple(ROW_NAMES[i] for i in self._keep)

    @property
    def matrix_row_names(self) -> tuple[str, ...]:
        """Names of the rows of :meth:`matrices`, in order."""
        return tuple(ROW_NAMES[i] for i in self._distinct)

    @property
    def qp_row_names(self) -> tuple[str, ...]:
        """Names of the rows of :meth:`rows`, in order."""
        return tuple(ROW_NAMES[i] for i in self._qp)

    def at(self, P_e: float | OperatingPoint, omega_r: float | None = None,
           omega_pcc: float = 1.0, U_s: float = 1.0, Q: float = 0.0) -> ConstraintSet:
        """All rows at an operating point, validated, as a :class:`ConstraintSet`.

        Parameters
        ----------
        P_e : float or OperatingPoint
            Generated active power, pu of the machine base (rated apparent power), in
            (0, 1.5]; or a whole :class:`vsps_toolbox.OperatingPoint` (the other arguments are
            then ignored).
        omega_r : float, optional
            Rotor speed, pu of synchronous speed, in the unit's speed range; required unless
            ``P_e`` is an operating point.
        omega_pcc : float, optional
            Grid frequency, pu of rated frequency, in [0.9, 1.1] (default 1).
        U_s : float, optional
            Stator voltage amplitude, pu, in [0.8, 1.2] (default 1).
        Q : float, optional
            Generated stator reactive power, pu of the machine base, in [-1, 1] (default 0;
            nonzero only with the ``zero_reactive_power`` assumption off).

        Returns
        -------
        ConstraintSet
            The rows of :attr:`row_names` at the point, with the point, ``r_Ur`` and notes.

        Raises
        ------
        OperatingPointError
            If the point is outside the valid ranges or the unit's speed range, or has no
            steady state.
        ParameterError
            If ``omega_r`` is missing.
        AssumptionError
            If ``Q != 0`` while the ``zero_reactive_power`` assumption is on, or with
            ``r_ur="pointwise"`` where ``r_Ur`` leaves [0.5, 2] (near synchronous speed).
        """
        if isinstance(P_e, OperatingPoint):
            op = P_e
        else:
            if omega_r is None:
                raise ParameterError("omega_r is required")
            op = OperatingPoint(P_e=P_e, omega_r=omega_r, omega_pcc=omega_pcc, U_s=U_s, Q=Q)
        op.check(self.unit)
        if self.assumptions.zero_reactive_power and op.Q != 0.0:
            raise AssumptionError(f"Q = {op.Q:g} is given, but the zero_reactive_power assumption "
                                  "is on; switch it off to linearize at Q != 0")
        A, b, val, r = self._evaluate(op.P_e, op.omega_pcc, op.omega_r, op.U_s, op.Q)
        notes = []
        names = self.row_names
        if not self.has_dynamic:
            A, b, val = A[self._keep], b[self._keep], val[self._keep]
            notes.append("dynamic rows (14) left out: "
                         + derive(self.assumptions).dynamic_unavailable)
        limits = dict(zip(ROW_NAMES, self._limits, strict=True))
        rows = tuple(
            ConstraintRow(n, {v: float(A[i, j]) for j, v in enumerate(VARIABLES)},
                          float(b[i]), float(val[i]), float(limits[n]), _EQ[n])
            for i, n in enumerate(names))
        return ConstraintSet(self.unit.name, op, float(r), self.r_ur_mode, rows,
                             self.assumptions, tuple(notes))
