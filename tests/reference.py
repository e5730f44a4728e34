"""An independent steady-state DFIM solver with complex phasors, for cross-checks.

It shares no code with :mod:`vsps_toolbox.symbolic`: the machine is written
in phasor form (motor convention, synchronous frame) and the rotor current is
found by Newton iteration (``scipy.optimize.fsolve``) on the power balance.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import fsolve


def steady_state(unit, P_e, omega_pcc, omega_r, U_s=1.0, Q=0.0, *, theta=0.0,
                 keep_r_s=False, keep_rotor_loss=False):
    """Exact steady state of the DFIM delivering ``P_e``, ``Q`` (pu, generated).

    Returns a dict with I_r, I_s, U_r, C_rd (coupling term along the stator voltage),
    u_rd (rotor voltage along the stator voltage).
    """
    d = unit.dfim
    L_s, L_r, L_m = d.l_ls + d.l_m, d.l_lr + d.l_m, d.l_m
    R_s = d.r_s if keep_r_s else 0.0
    u_s = U_s * np.exp(1j * theta)
    slip = omega_pcc - omega_r

    def parts(i_r):
        i_s = (u_s - 1j * omega_pcc * L_m * i_r) / (R_s + 1j * omega_pcc * L_s)
        psi_r = L_m * i_s + L_r * i_r
        emf = 1j * slip * psi_r
        u_r = d.r_r * i_r + emf
        return i_s, u_r, emf

    def residual(x):
        i_r = complex(x[0], x[1])
        i_s, u_r, emf = parts(i_r)
        u_r_power = emf if not keep_rotor_loss else u_r
        p = -(u_s * np.conj(i_s)).real - (u_r_power * np.conj(i_r)).real
        q = -(u_s * np.conj(i_s)).imag
        return [p - P_e, q - Q]

    # start from the textbook loss-free estimate, rotated into the frame
    guess = (P_e * L_s * omega_pcc / (L_m * U_s * omega_r)
             - 1j * (U_s / (L_m * omega_pcc))) * np.exp(1j * theta)
    x, info, ier, msg = fsolve(residual, [guess.real, guess.imag], full_output=True,
                               xtol=1e-14)
    if max(abs(r) for r in residual(x)) > 1e-11:
        raise RuntimeError(msg)
    i_r = complex(*x)
    i_s, u_r, emf = parts(i_r)
    along = np.exp(-1j * theta)
    return {"I_r": abs(i_r), "I_s": abs(i_s), "U_r": abs(u_r),
            "C_rd": (emf * along).real, "u_rd": (u_r * along).real}


def gradient(unit, name, P_e, omega_pcc, omega_r, h=1e-6, **kw):
    """Central finite differences of ``steady_state(...)[name]`` in (P_e, omega_pcc, omega_r)."""
    x0 = np.array([P_e, omega_pcc, omega_r], float)
    g = np.zeros(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fp = steady_state(unit, *(x0 + e), **kw)[name]
        fm = steady_state(unit, *(x0 - e), **kw)[name]
        g[k] = (fp - fm) / (2 * h)
    return g


def rated_requirements(unit_like, n=7):
    """Largest I_s, I_r, U_r over the rated range (independent of the package's check)."""
    worst = {"I_s": 0.0, "I_r": 0.0, "U_r": 0.0}
    d = unit_like.dfim
    for p in np.linspace(0.0, unit_like.rated_power_pu, n):
        for w in np.linspace(d.speed_min, d.speed_max, n):
            ss = steady_state(unit_like, p, 1.0, w)
            for k in worst:
                worst[k] = max(worst[k], ss[k])
    return worst


