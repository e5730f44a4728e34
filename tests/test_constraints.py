"""Equivalent constraints: each row is the first-order Taylor expansion of its exact limit."""

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from vsps_toolbox import (
    AssumptionError,
    EquivalentConstraints,
    OperatingPointError,
    ParameterError,
    UnitParameters,
)
from vsps_toolbox.symbolic import ROW_NAMES, VARIABLES, OperatingPoint, correction_factor
from vsps_toolbox.symbolic.constraints import MATRIX_ROWS, QP_ROWS

from .reference import gradient, rated_requirements, steady_state

OPS = [(0.8, 1.0, 0.9), (0.6, 1.0, 1.1), (0.85, 0.995, 0.87), (0.4, 1.004, 1.14),
       (0.7, 1.0, 0.97), (0.5, 1.0, 1.03)]


def _check_rows_are_taylor(ec, P_e, omega_pcc, omega_r, tol=2e-6):
    cs = ec.at(P_e, omega_r, omega_pcc)
    d = ec.unit.dfim
    ref = steady_state(ec.unit, P_e, omega_pcc, omega_r)
    sub = ref["C_rd"] >= 0
    branch = 1.0 if sub else -1.0
    r = cs.r_ur
    expected = {
        "rotor_current": (ref["I_r"], gradient(ec.unit, "I_r", P_e, omega_pcc, omega_r), d.i_r_max),
        "stator_current": (ref["I_s"], gradient(ec.unit, "I_s", P_e, omega_pcc, omega_r),
                           d.i_s_max),
        "rotor_voltage_steady": (branch * r * ref["C_rd"],
                                 branch * r * gradient(ec.unit, "C_rd", P_e, omega_pcc, omega_r),
                                 d.u_r_max),
    }
    for name, (value, grad, limit) in expected.items():
        row = cs[name]
        coef = [row.coefficients[v] for v in VARIABLES[:3]]
        np.testing.assert_allclose(coef, grad, atol=tol, rtol=1e-6, err_msg=name)
        assert row.value == pytest.approx(value, rel=1e-9)
        assert row.limit == limit
        assert row.rhs == pytest.approx(limit - value, rel=1e-9, abs=1e-12)
        assert row.coefficients["dP_ref"] == 0.0
    twin = cs["rotor_voltage_steady_sub" if sub else "rotor_voltage_steady_super"]
    assert cs["rotor_voltage_steady"].coefficients == twin.coefficients
    assert cs["rotor_voltage_steady"].rhs == twin.rhs
    return cs


@pytest.mark.parametrize(("P_e", "omega_pcc", "omega_r"), OPS)
def test_rows_equal_the_taylor_expansion_of_the_exact_limits(ec, P_e, omega_pcc, omega_r):
    _check_rows_are_taylor(ec, P_e, omega_pcc, omega_r)


def test_branches_and_directions(ec):
    sub, sup = ec.at(0.8, 0.9), ec.at(0.8, 1.1)
    assert sub["rotor_voltage_steady"].name == "rotor_voltage_steady"
    assert sub["rotor_voltage_steady"].coefficients == sub["rotor_voltage_steady_sub"].coefficients
    assert sup["rotor_voltage_steady"].coefficients == sup["rotor_voltage_steady_super"].coefficients
    # sub-synchronous: raising the power command raises u_rd > 0, the up direction binds
    assert sub["rotor_voltage_dynamic"].coefficients == sub["rotor_voltage_dynamic_up"].coefficients
    assert sup["rotor_voltage_dynamic"].coefficients == \
        sup["rotor_voltage_dynamic_down"].coefficients
    for cs in (sub, sup):
        assert cs.names == list(ROW_NAMES)
        up, down = cs["rotor_voltage_dynamic_up"], cs["rotor_voltage_dynamic_down"]
        assert up.coefficients["dP_ref"] == -down.coefficients["dP_ref"] > 0
        assert up.rhs + down.rhs == pytest.approx(2 * ec.unit.dfim.u_r_max)
        for row in cs.rows:  # every row reads coefficients . dx <= limit - value
            assert row.rhs == pytest.approx(row.limit - row.value)
    # both branch rows together are |r C_rd| <= u_r_max: the off-branch row is slack
    assert sub["rotor_voltage_steady_super"].rhs > sub["rotor_voltage_steady_sub"].rhs


def test_rows_without_the_dynamic_model_agree_between_at_and_matrices(stock):
    from vsps_toolbox.symbolic import Assumptions

    ec = EquivalentConstraints(stock, Assumptions(steady_stator_flux=False))
    A, b = ec.matrices(0.8, 0.9)
    cs = ec.at(0.8, 0.9)
    assert cs.names == list(ec.row_names) and len(ec.row_names) == 5
    assert ec.matrix_row_names == ("rotor_current", "stator_current", "rotor_voltage_steady_sub",
                                   "rotor_voltage_steady_super")
    for k, name in enumerate(ec.matrix_row_names):
        row = cs[name]
        np.testing.assert_array_equal(A[k], [row.coefficients[v] for v in VARIABLES])
        assert b[k] == row.rhs
    assert np.all(np.isfinite(A)) and np.all(np.isfinite(b))
    qp = ec.rows(0.8, 0.9)
    assert qp.names == ("rotor_current", "stator_current", "rotor_voltage_steady")
    assert np.linalg.matrix_rank(qp.A) == 3


def test_a_unit_without_steady_state_in_its_range_is_refused(stock):
    from vsps_toolbox import InfeasibleUnitError
    from vsps_toolbox.symbolic import Assumptions

    lossy = stock.replace(r_r=0.2, i_r_max=5.0, i_s_max=5.0, u_r_max=2.0)
    with pytest.raises(InfeasibleUnitError, match="has no steady state at P_e"):
        EquivalentConstraints(lossy, Assumptions(lossless_rotor_power=False), r_ur=1.0)
    # and where a point has none, evaluating it is an OperatingPointError, not a NaN
    ok = stock.replace(r_r=0.15, i_r_max=5.0, i_s_max=5.0, u_r_max=2.0)
    ec = EquivalentConstraints(ok, Assumptions(lossless_rotor_power=False), r_ur=1.0)
    with pytest.raises(OperatingPointError, match="no steady state"):
        ec.at(1.4, 0.85)


def test_fast_matrices_are_the_distinct_rows(ec):
    A, b = ec.matrices(0.75, 0.93, 1.002)
    cs = ec.at(0.75, 0.93, 1.002)
    assert A.shape == (6, len(VARIABLES)) and ec.matrix_row_names == MATRIX_ROWS
    for k, name in enumerate(MATRIX_ROWS):
        assert list(A[k]) == [cs[name].coefficients[v] for v in VARIABLES]
        assert b[k] == cs[name].rhs
    # no row repeats another (the named view's first four repeat four of these)
    assert len({tuple(r) + (c,) for r, c in zip(A, b, strict=True)}) == 6
    assert np.linalg.matrix_rank(A) == 4
    assert np.linalg.matrix_rank(cs.matrices()[0]) == 4 and len(cs.rows) == 8


@pytest.mark.parametrize(("P_e", "omega_pcc", "omega_r"), OPS)
def test_minimal_rows_are_independent_and_bound_what_the_named_rows_bound(ec, P_e, omega_pcc,
                                                                         omega_r):
    """The controllers' minimal set: 4 two-sided rows of rank 4; each two-sided row is the pair
    of one-sided rows of the named view (branch and direction twins)."""
    q = ec.rows(P_e, omega_r, omega_pcc)
    cs = ec.at(P_e, omega_r, omega_pcc)
    assert q.names == QP_ROWS and q.A.shape == (4, 4)
    assert np.linalg.matrix_rank(q.A) == 4
    for k, name in enumerate(QP_ROWS):
        row = cs[name]
        assert list(q.A[k]) == [row.coefficients[v] for v in VARIABLES]
        assert q.upper[k] == pytest.approx(row.rhs, abs=1e-15)
        assert q.value[k] == pytest.approx(row.value, rel=1e-15)
    assert q.lower[0] == q.lower[1] == -np.inf
    # the lower bounds are the twins': -A_valid dx <= rhs_twin  <=>  A_valid dx >= -rhs_twin
    sub = cs["rotor_voltage_steady_sub"]
    twin = cs["rotor_voltage_steady_super"] if cs["rotor_voltage_steady"].coefficients == \
        sub.coefficients else sub
    assert q.lower[2] == pytest.approx(-twin.rhs, rel=1e-12)
    up, down = cs["rotor_voltage_dynamic_up"], cs["rotor_voltage_dynamic_down"]
    other = down if cs["rotor_voltage_dynamic"].coefficients == up.coefficients else up
    assert q.lower[3] == pytest.approx(-other.rhs, rel=1e-12)
    # a point between the bounds satisfies all eight named rows, one outside violates one
    rng = np.random.default_rng(3)
    for _ in range(200):
        dx = rng.normal(scale=0.05, size=4)
        lhs = q.A @ dx
        inside = bool(np.all(lhs <= q.upper) and np.all(lhs >= q.lower))
        assert inside == all(r.holds(**dict(zip(VARIABLES, dx, strict=True))) for r in cs.rows)
    # the batch path gives the same rows
    A, lo, hi = ec.rows_batch([P_e, P_e], [omega_r, omega_r], [omega_pcc, omega_pcc])
    np.testing.assert_allclose(A[1], q.A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(hi[1], q.upper, rtol=1e-12)
    np.testing.assert_allclose(lo[1, 2:], q.lower[2:], rtol=1e-12)


@pytest.mark.parametrize("t_p", [0.02, 0.05, 0.2, 0.5])
def test_dynamic_row_peak_equals_the_step_response_of_the_rotor_circuit(stock, t_p):
    """K_P2Ur = max(du_rd)/|dP*| for a power step through 1/(t_p s + 1), two ways."""
    unit = stock.replace(t_p=t_p)
    ec = EquivalentConstraints(unit)
    P0, w_r = 0.7, 0.9
    ex = ec.exact(OperatingPoint(P0, w_r))
    k_u2p, t_r, k_p2u = ex["K_Ur2P"], ex["T_r"], ex["K_P2Ur"]
    assert ec.at(P0, w_r)["rotor_voltage_dynamic_up"].coefficients["dP_ref"] == k_p2u
    # (1) python-control: du_rd/dP* = (T_r s + 1) / (K_Ur2P (T_P s + 1))
    t = np.linspace(0, 40 * max(t_r, t_p), 40001)
    resp = control.step_response(control.tf([t_r, 1.0], [k_u2p * t_p, k_u2p]), T=t)
    assert np.max(np.abs(resp.outputs)) == pytest.approx(k_p2u, rel=1e-6)
    # (2) integrate the d-axis rotor circuit of (3) driven by that u_rd(t): P_e follows the
    # closed power loop, which closes the loop on the derivation of (12).
    d = unit.dfim
    L = d.sigma * d.l_r / unit.omega_b
    dP = 0.1
    du = lambda tt: dP / k_u2p * (1 + (t_r / t_p - 1) * np.exp(-tt / t_p))  # noqa: E731
    sol = solve_ivp(lambda tt, i: [(du(tt) - d.r_r * i[0]) / L], (0, 0.5), [0.0],
                    t_eval=np.linspace(0, 0.5, 51), rtol=1e-10, atol=1e-12, method="LSODA")
    p_e = sol.y[0] * k_u2p * d.r_r
    np.testing.assert_allclose(p_e, dP * (1 - np.exp(-sol.t / t_p)), atol=1e-7)


def test_correction_factor_is_conservative_where_it_counts(stock):
    cf = correction_factor(stock)
    g = cf.grid
    approx = cf.value * np.abs(g["C_rd"])
    assert np.all(approx[cf.region] >= g["U_r"][cf.region] * (1 - 1e-12))
    # the stock unit's |C_rd| characterizes 0.93-1.03 of U_r (paper's own unit: 0.95-1)
    lo, hi = cf.characterization
    assert 0.9 < lo < 0.95 and 1.0 < hi < 1.05
    assert cf.value == pytest.approx(1 / lo)
    assert 1.05 < cf.value < 1.1


def test_pointwise_r_ur_reproduces_the_exact_voltage(stock):
    ec = EquivalentConstraints(stock, r_ur="pointwise")
    for P_e, w_pcc, w_r in OPS:
        cs = ec.at(P_e, w_r, w_pcc)
        ref = steady_state(stock, P_e, w_pcc, w_r)
        assert cs["rotor_voltage_steady"].value == pytest.approx(ref["U_r"], rel=1e-9)
    for w in (1.0, 1.0 + 1e-12, 1.0001):  # C_rd -> 0: the ratio is refused, not returned
        with pytest.raises(AssumptionError, match="r_ur='pointwise' gives r_Ur"):
            ec.at(0.5, w)
    assert ec.correction is None  # no range characterization is needed in this mode


def _agreement(ec, op, row, exact_fn, limit, n=4000, seed=0):
    rng = np.random.default_rng(seed)
    dx = rng.uniform([-0.06, -0.005, -0.03], [0.06, 0.005, 0.03], size=(n, 3))
    cs = ec.at(*op)
    r = cs[row]
    a = np.array([r.coefficients[v] for v in VARIABLES[:3]])
    lin = dx @ a <= r.rhs
    x = np.array([op[0], op[2], op[1]]) + dx  # (P_e, omega_pcc, omega_r)
    exact = np.array([exact_fn(*xi) <= limit for xi in x])
    return np.mean(lin == exact), np.mean(exact), np.mean(lin)


@pytest.mark.parametrize(("row", "name", "op"), [
    ("rotor_current", "I_r", (0.97, 0.9, 1.0)),
    ("stator_current", "I_s", (0.95, 0.87, 1.0)),
])
def test_linear_rows_classify_nearby_points_like_the_exact_limits(ec, row, name, op):
    limit = ec.unit.dfim.i_r_max if name == "I_r" else ec.unit.dfim.i_s_max
    f = ec._f  # the generated exact function, checked against the phasor solver elsewhere
    from vsps_toolbox.symbolic.numeric import parameter_values

    pv = parameter_values(ec.unit)
    agree, frac_exact, frac_lin = _agreement(
        ec, op, row, lambda P, wp, wr: f.scalar(P, wp, wr, 1.0, 0.0, 0.0, *pv)[f.index[name]],
        limit)
    # the box straddles the limit: both classes are well populated ...
    assert 0.2 < frac_exact < 0.8
    # ... and the linear row classifies (measured) 99.5 % of the points like the exact limit
    assert agree >= 0.99, (agree, frac_exact, frac_lin)


def test_steady_voltage_row_classifies_like_the_exact_voltage(stock):
    """Against the exact U_r (with R_r, sigma), the r_Ur row errs on the safe side only."""
    ec = EquivalentConstraints(stock.replace(u_r_max=0.17))
    op = (0.8, 0.865, 1.0)
    agree, frac_exact, frac_lin = _agreement(
        ec, op, "rotor_voltage_steady",
        lambda P, wp, wr: steady_state(stock, P, wp, wr)["U_r"], 0.17, n=1500)
    assert 0.2 < frac_exact < 0.9
    assert frac_lin <= frac_exact + 1e-12  # conservative: never admits an infeasible point...
    assert agree >= 0.9, (agree, frac_exact, frac_lin)  # ... and costs little (measured 0.96)


def test_operating_point_errors(ec):
    with pytest.raises(OperatingPointError, match=r"omega_r = 0.8 is outside the speed range"):
        ec.at(0.8, 0.8)
    with pytest.raises(OperatingPointError, match=r"P_e = 250 is outside the valid range \(0, 1.5\]"):
        ec.at(250.0, 0.9)
    with pytest.raises(OperatingPointError, match=r"P_e = 0 is outside"):
        ec.at(0.0, 0.9)
    with pytest.raises(OperatingPointError, match=r"omega_pcc = 1.2 is outside"):
        ec.at(0.8, 0.9, omega_pcc=1.2)
    with pytest.raises(AssumptionError, match="zero_reactive_power assumption is on"):
        ec.at(0.8, 0.9, Q=0.1)
    with pytest.raises(ParameterError, match="r_ur = 3"):
        EquivalentConstraints(ec.unit, r_ur=3.0)


# -- random valid units ---------------------------------------------------------------

@st.composite
def units(draw):
    base = {
        "unit": {"name": "random", "frequency_hz": draw(st.sampled_from([50.0, 60.0])),
                 "rated_power_mw": draw(st.floats(80.0, 100.0)), "rated_apparent_power_mva": 100.0,
                 "rated_voltage_kv": 15.0, "pole_pairs": draw(st.integers(3, 12))},
        "dfim": {"r_s": draw(st.floats(0.001, 0.02)), "r_r": draw(st.floats(0.001, 0.02)),
                 "l_ls": draw(st.floats(0.05, 0.25)), "l_lr": draw(st.floats(0.05, 0.25)),
                 "l_m": draw(st.floats(2.0, 8.0)), "i_s_max": 5.0, "i_r_max": 5.0,
                 "u_r_max": 2.0, "t_p": draw(st.floats(0.01, 0.3)),
                 "speed_min": draw(st.floats(0.75, 0.93)), "speed_max": draw(st.floats(1.07, 1.25))},
    }
    unit = UnitParameters.from_dict(base)
    need = rated_requirements(unit)
    m = [draw(st.floats(1.02, 1.3)) for _ in range(3)]
    return unit.replace(i_s_max=need["I_s"] * m[0], i_r_max=need["I_r"] * m[1],
                        u_r_max=need["U_r"] * m[2])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(unit=units(), p=st.floats(0.1, 1.0), w=st.floats(0.0, 1.0), wp=st.floats(0.99, 1.01),
       sup=st.booleans())
def test_random_units_rows_equal_the_taylor_expansion(unit, p, w, wp, sup):
    ec = EquivalentConstraints(unit)
    d = unit.dfim
    # a speed in the sub- or super-synchronous part of the range, away from omega_pcc
    omega_r = (1.02 + w * (d.speed_max - 1.02)) if sup else (d.speed_min + w * (0.98 - d.speed_min))
    P_e = p * unit.rated_power_pu
    cs = _check_rows_are_taylor(ec, P_e, wp, omega_r, tol=1e-5)
    # (14) in the direction that raises |u_rd|: the sign of the independent solver's u_rd,
    # and the row's value is |u_rd| = U_r there
    ref = steady_state(unit, P_e, wp, omega_r)
    dyn = cs["rotor_voltage_dynamic"]
    assert np.sign(dyn.coefficients["dP_ref"]) == (1.0 if ref["u_rd"] >= 0 else -1.0)
    assert dyn.value == pytest.approx(ref["U_r"], rel=1e-6)
    assert abs(dyn.coefficients["dP_ref"]) == cs["rotor_voltage_dynamic_up"].coefficients["dP_ref"]


def test_the_fast_paths_check_their_point(ec):
    """matrices() and rows() refuse what at() refuses (non-finite, out of range), naming the
    value and the range; rows(check=False) evaluates a controller's predicted points beyond
    the speed range but still refuses non-finite ones."""
    for bad, match in (((float("nan"), 0.9), "P_e = nan: expected a finite number"),
                       ((5.0, 0.9), r"P_e = 5 is outside the valid range \(0, 1.5\]"),
                       ((0.8, 0.0), r"omega_r = 0 is outside the speed range"),
                       ((0.8, float("inf")), "omega_r = inf"),
                       ((0.8, 0.9, 1.3), r"omega_pcc = 1.3 is outside the valid range")):
        for fn in (ec.matrices, ec.rows):
            with pytest.raises(OperatingPointError, match=match):
                fn(*bad)
    below = ec.rows(0.8, ec.unit.dfim.speed_min - 0.01, check=False)
    assert np.all(np.isfinite(below.A))
    with pytest.raises(OperatingPointError, match="finite"):
        ec.rows(float("nan"), 0.9, check=False)
    with pytest.raises(OperatingPointError, match="non-finite"):
        ec.rows_batch([0.8, float("nan")], [0.9, 0.9], [1.0, 1.0])
