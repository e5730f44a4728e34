"""The SymPy derivation: derived forms of (3), (4), (7), (12), (13), and exact limits
against an independent phasor solver."""

import math

import numpy as np
import pytest
import sympy as sp

from vsps_toolbox.symbolic import Assumptions, derive, latex
from vsps_toolbox.symbolic import symbols as S
from vsps_toolbox.symbolic.derivation import inductance_substitution
from vsps_toolbox.symbolic.numeric import numeric_functions, parameter_values

from .reference import steady_state

SIGMA = 1 - S.L_m**2 / (S.L_s * S.L_r)
SLIP = S.omega_pcc - S.omega_r


def _same(a, b):
    """Symbolic equality after expressing sigma through the inductances."""
    fix = {S.sigma: SIGMA}
    return sp.simplify(sp.sympify(a).subs(fix) - sp.sympify(b).subs(fix)) == 0


def test_eq3_rotor_voltages_match_the_paper():
    d = derive()
    # the paper's (3), pu, with (1/omega_b) d/dt written as di_rd, di_rq
    u_rd = (S.R_r * S.i_rd + SIGMA * S.L_r * S.di_rd - SIGMA * S.L_r * SLIP * S.i_rq
            + S.L_m * SLIP * S.U_s / (S.L_s * S.omega_pcc))
    u_rq = S.R_r * S.i_rq + SIGMA * S.L_r * S.di_rq + SIGMA * S.L_r * SLIP * S.i_rd
    assert _same(d.equations["3_u_rd"].rhs, u_rd)
    assert _same(d.equations["3_u_rq"].rhs, u_rq)
    assert _same(d.equations["3_i_sd"].rhs, -S.L_m / S.L_s * S.i_rd)
    assert _same(d.equations["3_i_sq"].rhs, -S.L_m / S.L_s * S.i_rq - S.U_s / (S.L_s * S.omega_pcc))


def test_eq4_power_and_eq7_stator_current_derived_forms():
    d = derive()
    assert _same(d.equations["4_P_e"].rhs, S.L_m * S.U_s * S.omega_r * S.i_rd
                 / (S.L_s * S.omega_pcc))
    assert _same(d.equations["4_Q"].rhs, -S.L_m * S.U_s / S.L_s * S.i_rq
                 - S.U_s**2 / (S.L_s * S.omega_pcc))
    # (7): the printed form 2 P_e/(3 U_s omega_r) drops omega_pcc (and the sign of
    # motor convention); the derived form keeps both.
    assert _same(d.equations["7_i_sd"].rhs, -S.P_e * S.omega_pcc / (S.U_s * S.omega_r))
    assert d.equations["7_i_sq"].rhs == 0


def test_eq12_eq13_derived_forms():
    dyn = derive().dynamic
    k = S.L_m * S.U_s * S.omega_r / (S.R_r * S.L_s * S.omega_pcc)
    t_r = SIGMA * S.L_r / (S.R_r * S.omega_b)
    assert _same(dyn["K_Ur2P"], k)
    assert _same(dyn["T_r"], t_r)
    # (13): the peak scales with 1/K_Ur2P (the print has K_Ur2P)
    for tp, expected in ((0.05, t_r / (0.05 * k)), (0.5, 1 / k)):
        vals = {S.L_s: 4.464, S.L_r: 4.472, S.L_m: 4.362, S.R_r: 0.00607, S.T_P: tp,
                S.omega_b: 2 * math.pi * 60, S.U_s: 1.0, S.omega_pcc: 1.0, S.omega_r: 0.9}
        assert float(dyn["K_P2Ur"].subs(vals)) == pytest.approx(float(expected.subs(vals)))


def test_exact_limits_closed_form():
    lim = derive().limits
    expected_ir = sp.sqrt((S.L_s * S.omega_pcc * S.P_e / (S.L_m * S.U_s * S.omega_r))**2
                          + (S.U_s / (S.L_m * S.omega_pcc))**2)
    assert _same(lim["I_r"], expected_ir)
    assert _same(lim["C_rd"], S.L_r * S.U_s * SLIP / (S.L_m * S.omega_pcc))


def test_every_derived_expression_has_latex():
    tex = derive().latex()
    for key in ("3_u_rd", "4_P_e", "7_i_sd", "10_U_r", "12_tf", "13_K_P2Ur", "limit_I_r"):
        assert tex[key] and "\\" in tex[key] or "=" in tex[key]
    assert r"\omega_{PCC}" in latex(derive().limits["I_s"])


CASES = [
    (Assumptions(), {}),
    (Assumptions(zero_reactive_power=False), {"Q": 0.2}),
    (Assumptions(zero_stator_resistance=False), {"keep_r_s": True}),
    (Assumptions(lossless_rotor_power=False), {"keep_rotor_loss": True}),
    # all three relaxed at once: the slowest derivation (about 30 s), in the slow tier
    # (each relaxation alone is above)
    pytest.param(Assumptions(zero_stator_resistance=False, lossless_rotor_power=False,
                             zero_reactive_power=False),
                 {"keep_r_s": True, "keep_rotor_loss": True, "Q": -0.15}, marks=pytest.mark.slow,
                 id="all-relaxed"),
]


@pytest.mark.parametrize(("assumptions", "ref_kw"), CASES)
@pytest.mark.parametrize(("P_e", "omega_pcc", "omega_r"),
                         [(0.8, 1.0, 0.9), (0.5, 0.99, 1.12), (0.9, 1.01, 0.86), (0.3, 1.0, 1.0)])
def test_exact_limits_equal_an_independent_phasor_solution(stock, assumptions, ref_kw, P_e,
                                                           omega_pcc, omega_r):
    f = numeric_functions(assumptions)
    Q = ref_kw.get("Q", 0.0)
    out = f.scalar(P_e, omega_pcc, omega_r, 1.0, Q, 0.0, *parameter_values(stock))
    ref = steady_state(stock, P_e, omega_pcc, omega_r, 1.0, **ref_kw)
    for name in ("I_r", "I_s", "U_r", "C_rd", "u_rd"):
        assert out[f.index[name]] == pytest.approx(ref[name], rel=1e-9, abs=1e-12), name


@pytest.mark.parametrize("theta", [0.0, 0.4, -2.0])
def test_limits_do_not_depend_on_the_frame(stock, theta):
    """With orientation off, a general stator-voltage angle gives the same limits."""
    on = numeric_functions(Assumptions())
    off = numeric_functions(Assumptions(stator_voltage_orientation=False))
    args = (0.7, 1.0, 0.88, 1.0, 0.0)
    a = on.scalar(*args, 0.0, *parameter_values(stock))
    b = off.scalar(*args, theta, *parameter_values(stock))
    for name in on.names:
        if name in ("K_Ur2P", "T_r", "K_P2Ur") or name.startswith("du_rq") or name == "u_rq":
            continue  # u_rq is a frame component; K's are defined in the oriented frame
        assert b[off.index[name]] == pytest.approx(a[on.index[name]], rel=1e-9, abs=1e-12), name


def test_stator_flux_transients_switch_off_the_dynamic_model():
    d = derive(Assumptions(steady_stator_flux=False))
    assert not d.dynamic and "steady_stator_flux" in d.dynamic_unavailable
    # the steady limits are the same: flux is steady in steady state by definition
    a, b = derive().limits, d.limits
    for k in a:
        assert sp.simplify(a[k] - b[k]) == 0
    assert S.dpsi_sd in d.equations["3_u_rd"].rhs.free_symbols


def test_derivation_is_cached():
    assert derive() is derive(Assumptions())


def test_inductance_substitution():
    sub = inductance_substitution()
    assert sub[S.L_s] == S.L_ls + S.L_m
    assert np.isclose(float(sub[S.L_r].subs({S.L_lr: 0.11, S.L_m: 4.362})), 4.472)
