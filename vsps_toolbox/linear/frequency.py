"""Exact frequency responses from one decomposition per system, and loop margins refined on them.

A state-space system's response ``G(s) = C (s I - A)^-1 B + D`` (``s = j omega``, or
``z = exp(j omega dt)`` in discrete time) is evaluated at every frequency at once from one
complex Schur decomposition of ``A`` (:class:`FrequencyResponse`). The margins refine what the
grid brackets on the exact response at single frequencies: crossovers by Brent's method, the
stability and disk margins by bounded scalar minimization. No transfer-function polynomials
(a plant of forty states turned into polynomials loses its accuracy) and no interpolated
frequency data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
import scipy.optimize

from ..errors import ParameterError

_ztrtrs = scipy.linalg.lapack.ztrtrs

__all__ = ["FrequencyResponse", "margins"]

class FrequencyResponse:
    """The exact frequency response of a linear system, all frequencies at once.

    One complex Schur decomposition ``A = Z T Z^*`` (``T`` upper triangular, backward stable
    also where ``A`` has repeated or nearly defective eigenvalues, as identical units and
    chains of equal lags give); then ``(s I - T) x = Z^* B`` for all frequencies together by
    back substitution vectorized over the frequencies, ``G = C Z x + D``. One frequency (the
    margins' refinement) is one triangular solve (:meth:`at`).

    Parameters
    ----------
    sys : control.StateSpace
        Continuous (``dt = 0``) or discrete (``dt > 0``) system; any number of inputs and
        outputs.

    Raises
    ------
    ParameterError
        If the system's matrices are not finite.

    Examples
    --------
    >>> import control
    >>> import numpy as np
    >>> from vsps_toolbox.linear.frequency import FrequencyResponse
    >>> G = control.ss(control.tf([1.0], [1.0, 0.4, 1.0]))   # omega_n = 1 rad/s, zeta = 0.2
    >>> resp = FrequencyResponse(G)
    >>> np.round(resp([0.0, 1.0]), 6) + 0.0                   # DC gain 1, 1/(2 zeta) at omega_n
    array([1.+0.j , 0.-2.5j])
    >>> w = np.logspace(-2, 2, 50)
    >>> bool(np.allclose(resp(w), G(1j * w), rtol=1e-12))
    True
    """

    def __init__(self, sys) -> None:
        A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))
                and np.all(np.isfinite(D))):
            raise ParameterError("the system's matrices are not finite")
        self.dt = float(sys.dt or 0.0)
        self.shape = (C.shape[0], B.shape[1])
        self._A, self._B, self._C, self._D = A, B, C, D.astype(complex)
        n = A.shape[0]
        if n:
            T, Z = scipy.linalg.schur(A, output="complex")
            self._T, self._ZB, self._CZ = T, Z.conj().T @ B, C @ Z
            self.poles = np.diag(T).copy()
        else:
            self.poles = np.zeros(0, complex)

    def at(self, omega: float) -> complex:
        """The response of a SISO system at one frequency (one triangular solve).

        Parameters
        ----------
        omega : float
            Angular frequency, rad/s.

        Returns
        -------
        complex
            ``G(j omega)`` (or at ``exp(j omega dt)``); ``inf`` exactly on a pole.
        """
        s = complex(np.exp(1j * omega * self.dt)) if self.dt else 1j * omega
        n = self._A.shape[0]
        if n == 0:
            return complex(self._D[0, 0])
        M = -self._T  # (s I - T) x = Z^* B: upper triangular, LAPACK's ztrtrs
        M.flat[:: n + 1] += s
        x, info = _ztrtrs(M, self._ZB[:, 0])
        if info != 0:  # exactly singular: s is a pole
            return complex(np.inf)
        return complex(self._CZ[0] @ x + self._D[0, 0])

    def _variable(self, omega: np.ndarray) -> np.ndarray:
        return np.exp(1j * omega * self.dt) if self.dt else 1j * omega

    def _solve(self, s: np.ndarray) -> np.ndarray:
        """``C (s I - A)^-1 B + D`` for each ``s``, shape ``(len(s), outputs, inputs)``."""
        n = self._A.shape[0]
        if n == 0:
            return np.broadcast_to(self._D, (len(s), *self.shape)).copy()
        T, ZB = self._T, self._ZB
        F, m = len(s), ZB.shape[1]
        X = np.empty((n, F * m), complex)  # row i: x_i at every frequency (and input)
        X3 = X.reshape(n, F, m)
        d = s[None, :] - np.diag(T)[:, None]  # (n, F)
        for i in range(n - 1, -1, -1):
            if i < n - 1:
                X3[i] = (ZB[i] + (T[i, i + 1:] @ X[i + 1:]).reshape(F, m)) / d[i][:, None]
            else:
                X3[i] = ZB[i] / d[i][:, None]
        Y = self._CZ @ X  # (outputs, F * inputs)
        return Y.reshape(self.shape[0], F, m).transpose(1, 0, 2) + self._D

    def __call__(self, omega) -> np.ndarray:
        """The response at angular frequencies ``omega`` (rad/s).

        Parameters
        ----------
        omega : float or array_like
            Angular frequencies, rad/s (for a discrete system, up to ``pi / dt``).

        Returns
        -------
        numpy.ndarray
            Complex, shape ``omega.shape`` for a SISO system, ``omega.shape + (outputs,
            inputs)`` otherwise; ``inf``/``nan`` exactly on a pole.
        """
        w = np.asarray(omega, float)
        with np.errstate(divide="ignore", invalid="ignore"):  # on a pole: inf or nan
            out = self._solve(self._variable(w.ravel()))
        if self.shape == (1, 1):
            return out[:, 0, 0].reshape(w.shape)
        return out.reshape(*w.shape, *self.shape)


def default_grid(resp: FrequencyResponse, points: int = 600) -> np.ndarray:
    """A logarithmic grid over the system's dynamics, denser at its lightly damped modes.

    Parameters
    ----------
    resp : FrequencyResponse
        The system's response (its poles and sample time).
    points : int
        Points of the logarithmic part.

    Returns
    -------
    numpy.ndarray
        Increasing angular frequencies, rad/s: ``1e-4`` to ``1e3`` (or ``pi / dt``), with 40
        extra points within +-10 % of each lightly damped (damping ratio below 0.3) mode's
        frequency.
    """
    top = math.pi / resp.dt if resp.dt else 1e3
    grid = [np.logspace(-4.0, math.log10(top), points), [top]]
    poles = resp.poles
    if resp.dt and len(poles):
        with np.errstate(divide="ignore", invalid="ignore"):
            poles = np.log(poles.astype(complex)) / resp.dt
    for p in poles:
        wn = abs(p)
        if p.imag > 1e-9 and wn > 0 and -p.real / wn < 0.3 and abs(p.imag) < top:
            grid.append(np.linspace(0.9 * p.imag, min(1.1 * p.imag, top), 40))
    w = np.unique(np.concatenate(grid))
    return w[(w > 0) & (w <= top)]


@dataclass(frozen=True)
class Margins:
    """Margins of a SISO loop gain with their frequencies (rad/s).

    Parameters
    ----------
    gm : float
        Gain margin, a factor (inf without a phase crossover).
    pm_deg : float
        Phase margin, degrees (inf without a gain crossover).
    sm : float
        Stability margin ``min |1 + L|``.
    disk : float
        Balanced (skew 0) disk margin ``alpha = 1 / max |S - 1/2|``, ``S = 1 / (1 + L)``.
    wpc, wgc, wsm, wdisk : float
        Phase crossover (of the gain margin), gain crossover (of the phase margin), and the
        frequencies of the stability and the disk margin; nan where there is none.
    """

    gm: float
    pm_deg: float
    sm: float
    disk: float
    wpc: float
    wgc: float
    wsm: float
    wdisk: float


def _brackets(f: np.ndarray) -> np.ndarray:
    return np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)


def _roots(f, w: np.ndarray, brackets) -> np.ndarray:
    """Brent's method on each bracket ``[w[i], w[i + 1]]`` where ``f`` changes sign (a sign
    the grid saw but the exact evaluation does not confirm, at rounding level, is skipped)."""
    out = []
    for i in brackets:
        a, b = w[i], w[i + 1]
        fa, fb = f(a), f(b)
        if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:
            continue
        out.append(a if fa == 0 else b if fb == 0 else
                   scipy.optimize.brentq(f, a, b, xtol=1e-14, rtol=1e-13))
    return np.array(out, float)


def margins(L, omega=None) -> Margins:
    """Gain, phase, stability and balanced disk margins of a SISO loop gain, refined.

    The response is computed exactly on a grid (:func:`default_grid` unless given); each
    gain crossover (``|L| = 1``) and phase crossover (``Im L = 0`` with ``Re L < 0``) the grid
    brackets is refined by Brent's method on the exact response; the stability margin
    (``min |1 + L|``) and the disk margin (``1 / max |S - 1/2|``) by bounded minimization
    around the grid's best point. As python-control's :func:`control.stability_margins`: of
    several crossovers, the gain margin closest to 1 (in log) and the phase margin smallest
    in magnitude; a phase margin is ``angle(L) + 180`` deg in ``[-180, 180)``.

    Parameters
    ----------
    L : control.StateSpace or FrequencyResponse
        SISO loop gain, negative-feedback convention (continuous or discrete).
    omega : array_like, optional
        Increasing grid, rad/s (for a discrete loop, up to ``pi / dt``).

    Returns
    -------
    Margins
        The margins and their frequencies.

    Raises
    ------
    ParameterError
        If the loop gain is not SISO or its matrices are not finite.

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.linear.frequency import margins
    >>> m = margins(control.ss(control.tf([2.0], [1.0, 1.0, 0.0])))  # L = 2 / (s (s + 1))
    >>> round(m.pm_deg, 6), round(m.wgc, 6), m.gm
    (38.668282, 1.249621, inf)
    """
    resp = L if isinstance(L, FrequencyResponse) else FrequencyResponse(L)
    if resp.shape != (1, 1):
        raise ParameterError(f"loop gain must be SISO, got {resp.shape[0]}x{resp.shape[1]}")
    w = default_grid(resp) if omega is None else np.asarray(omega, float)
    if resp.dt:
        w = w[w <= math.pi / resp.dt]
    Lw = resp(w)
    at = resp.at

    finite = np.isfinite(Lw)
    # gain crossovers
    mag1 = np.where(finite, np.abs(Lw) - 1.0, np.nan)
    wgc = _roots(lambda x: abs(at(x)) - 1.0, w, _brackets(mag1))
    # phase crossovers: Im L changes sign on the negative real axis
    nyquist = bool(resp.dt) and w[-1] == math.pi / resp.dt
    im = np.where(finite, Lw.imag, np.nan)
    if nyquist:  # Im L is zero there up to rounding: not a bracket end
        im = im[:-1]
    cand = [i for i in _brackets(im) if Lw[i].real + Lw[i + 1].real < 0]
    wpc = _roots(lambda x: at(x).imag, w, cand)
    if nyquist and Lw[-1].real < 0:
        # at the Nyquist frequency a real loop's response is real: on the negative axis it is
        # a phase crossover the grid cannot bracket
        wpc = np.append(wpc, w[-1])
    on_axis = [(x, at(x)) for x in wpc]  # each crossover evaluated once
    on_axis = [(x, v) for x, v in on_axis if v.real < 0]
    wpc = np.array([x for x, _ in on_axis])
    with np.errstate(divide="ignore"):
        gms = np.array([1.0 / abs(v) for _, v in on_axis])
    pms = np.array([np.remainder(np.degrees(np.angle(at(x))), 360.0) - 180.0 for x in wgc])
    if len(gms) and not np.all(np.isinf(gms)):
        k = int(np.argmin(np.abs(np.log(gms))))
        gm, w_gm = float(gms[k]), float(wpc[k])
    else:
        gm, w_gm = math.inf, math.nan
    if len(pms):
        k = int(np.argmin(np.abs(pms)))
        pm, w_pm = float(pms[k]), float(wgc[k])
    else:
        pm, w_pm = math.inf, math.nan
    sm, wsm = _refined_min(w, np.abs(1.0 + Lw), lambda x: abs(1.0 + at(x)))
    inv, wdisk = _refined_min(w, -np.abs(1.0 / (1.0 + Lw) - 0.5),
                              lambda x: -abs(1.0 / (1.0 + at(x)) - 0.5))
    disk = 1.0 / -inv if inv < 0 else math.inf
    return Margins(gm, pm, float(sm), float(disk), w_gm, w_pm, float(wsm), float(wdisk))


def _refined_min(w: np.ndarray, values: np.ndarray, f) -> tuple[float, float]:
    """The smallest value of ``f`` near the grid's smallest values (up to three local minima)."""
    v = np.where(np.isfinite(values), values, np.inf)
    interior = np.flatnonzero((v[1:-1] <= v[:-2]) & (v[1:-1] <= v[2:])) + 1
    candidates = sorted(set(interior.tolist()) | {int(np.argmin(v))}, key=lambda i: v[i])[:3]
    best, w_best = float(v[candidates[0]]), float(w[candidates[0]])
    for i in candidates:
        lo, hi = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
        if hi <= lo:
            continue
        # at a smooth minimum the value's error is quadratic in the abscissa's: 1e-7 of the
        # frequency gives the margin to about 1e-14
        r = scipy.optimize.minimize_scalar(f, bounds=(lo, hi), method="bounded",
                                           options={"xatol": 1e-7 * max(hi, 1e-12)})
        if r.fun < best:
            best, w_best = float(r.fun), float(r.x)
    return best, w_best
