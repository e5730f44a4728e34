"""Modal analysis: eigenvalues, frequencies, damping, participation factors, mode tracking."""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from scipy.linalg import eig
from scipy.optimize import linear_sum_assignment

__all__ = ["Mode", "modes", "track_modes"]


@dataclass(frozen=True)
class Mode:
    """One eigenvalue with its frequency, damping and the states that participate most.

    Made by :func:`vsps_toolbox.linear.modes`; for a discrete system the eigenvalue is the
    continuous equivalent ``log(z) / dt``.

    Parameters
    ----------
    eigenvalue : complex
        The eigenvalue, 1/s (real part) and rad/s (imaginary part).
    frequency_hz : float
        ``|imag| / (2 pi)``, Hz.
    damping : float
        Damping ratio ``-real / |eigenvalue|`` (1 for a real stable pole, 0 for a pure
        oscillation, negative for an unstable mode).
    participation : dict of str to float
        Normalized participation factor of each state, by state name (they sum to 1).

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.linear import modes
    >>> sys = control.ss([[-1.0, 2.0], [-2.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]],
    ...                  states=["x", "v"])
    >>> m = modes(sys)[0]  # the pair -1 +- 2j
    >>> round(float(m.frequency_hz), 4), round(m.damping, 4), m.dominant_states()
    (0.3183, 0.4472, ['v', 'x'])
    """

    eigenvalue: complex
    frequency_hz: float
    damping: float
    participation: dict[str, float]

    @property
    def real(self) -> float:
        """Real part, 1/s."""
        return float(self.eigenvalue.real)

    @property
    def imag(self) -> float:
        """Imaginary part, rad/s."""
        return float(self.eigenvalue.imag)

    def dominant_states(self, n: int = 3, threshold: float = 0.05) -> list[str]:
        """The ``n`` states with the largest participation above ``threshold``.

        Parameters
        ----------
        n : int, optional
            At most this many states (default 3).
        threshold : float, optional
            Smallest participation factor that counts, in [0, 1] (default 0.05).

        Returns
        -------
        list of str
            State names, largest participation first; if none reaches ``threshold``, the one
            state with the largest participation.
        """
        # equal factors (identical units) in name order, whatever the rounding
        ranked = sorted(self.participation.items(), key=lambda kv: (-round(kv[1], 9), kv[0]))
        return [k for k, v in ranked[:n] if v >= threshold] or [ranked[0][0]]

    def to_dict(self) -> dict:
        """The mode as a plain dict (the JSON shape of the sweeps).

        Returns
        -------
        dict
            ``real`` (1/s), ``imag`` (rad/s), ``frequency_hz`` (Hz), ``damping``,
            ``dominant_states`` (list of str, from
            :meth:`vsps_toolbox.linear.Mode.dominant_states` with its defaults).
        """
        return {"real": self.real, "imag": self.imag, "frequency_hz": self.frequency_hz,
                "damping": self.damping, "dominant_states": self.dominant_states()}


def modes(sys: control.StateSpace, *, upper_half: bool = True) -> list[Mode]:
    """The modes of ``sys``, sorted by real part, slowest (closest to instability) first.

    Participation factors ``p_ki = |l_ki r_ki| / sum_k |l_ki r_ki|`` from the left and right
    eigenvectors (``l_i^T r_i = 1``). With ``upper_half``, of a complex pair only the member with
    positive imaginary part is listed. For a discrete system (``dt > 0``) each eigenvalue ``z``
    is reported as its continuous equivalent ``log(z) / dt`` (so frequency, damping and the
    sign of the real part read as for a continuous system; a pole at ``z = 0`` has real part
    ``-inf``).

    Parameters
    ----------
    sys : control.StateSpace
        A continuous or discrete system with named states (e.g. a closed loop from
        :func:`vsps_toolbox.linear.closed_loop`).
    upper_half : bool, optional
        List only one member of each complex pair, the one with positive imaginary part
        (default True); False: every eigenvalue.

    Returns
    -------
    list of Mode
        Sorted by real part, largest (slowest, or unstable) first.

    Examples
    --------
    >>> from vsps_toolbox.cases import ieee24
    >>> from vsps_toolbox.linear import load_to_frequency, modes
    >>> case = ieee24("vsps", "vic")
    >>> ms = modes(load_to_frequency(case.plant, case.controllers))
    >>> len(ms), ms[0].real < 0
    (20, True)
    >>> least = min((m for m in ms if m.imag > 0), key=lambda m: m.damping)
    >>> round(least.damping, 3), least.dominant_states(n=2)
    (0.561, ['omega_r[1]', 'omega_r[2]'])
    """
    w, P = _eigen(sys)
    names = list(sys.state_labels)
    out = []
    for i, lam in enumerate(w):
        if upper_half and lam.imag < -1e-12:
            continue
        out.append(Mode(complex(lam), abs(lam.imag) / (2 * np.pi), _damping(lam),
                        dict(zip(names, P[:, i].tolist(), strict=True))))
    return sorted(out, key=lambda m: -m.real)


def _eigen(sys) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (continuous equivalents for a discrete system) and the normalized
    participation factors, one column per eigenvalue."""
    w, vl, vr = eig(sys.A, left=True, right=True)
    if sys.dt:
        with np.errstate(divide="ignore"):
            w = np.log(w.astype(complex)) / float(sys.dt)
    prod = vl.conj() * vr
    scale = prod.sum(axis=0)
    ok = np.abs(scale) > 0
    P = np.where(ok, np.abs(prod / np.where(ok, scale, 1.0)), np.abs(vr))
    return w, P / P.sum(axis=0)


def _damping(lam: complex) -> float:
    mag = abs(lam)
    return float(-lam.real / mag) if 0 < mag < np.inf else 1.0


def _mode_rows(sys, participation: bool = True) -> tuple[list[dict], list[dict]]:
    """:func:`modes` as the plain rows of a sweep, at once for every eigenvalue.

    Returns the upper-half modes as :meth:`Mode.to_dict` gives them, and every eigenvalue's
    ``real``, ``imag`` and ``participation`` (a dict by state, or empty without
    ``participation``); both sorted as :func:`modes` sorts.
    """
    w, P = _eigen(sys)
    names = list(sys.state_labels)
    # Mode.dominant_states for every column: largest factor (rounded to 1e-9) first, equal
    # factors in name order, at most 3 of at least 0.05, else the largest
    by_name = np.argsort(np.array(names, dtype=object), kind="stable")
    ranked = by_name[np.argsort(-np.round(P[by_name], 9), axis=0, kind="stable")]
    order = sorted(range(len(w)), key=lambda i: -float(w[i].real))
    modes_out, eigen_out = [], []
    for i in order:
        lam = complex(w[i])
        top = ranked[:3, i]
        dom = [names[k] for k in top if P[k, i] >= 0.05] or [names[top[0]]]
        if not lam.imag < -1e-12:
            modes_out.append({"real": lam.real, "imag": lam.imag,
                              "frequency_hz": abs(lam.imag) / (2 * np.pi),
                              "damping": _damping(lam), "dominant_states": dom})
        eigen_out.append({"real": lam.real, "imag": lam.imag,
                          "participation": dict(zip(names, P[:, i].tolist(), strict=True))
                          if participation else {}})
    return modes_out, eigen_out


def track_modes(mode_lists: list[list[Mode]]) -> np.ndarray:
    """Follow modes across a sweep, matching each point's modes to the first point's.

    ``order[k, j]`` is the index, in ``mode_lists[k]``, of the mode that continues mode ``j``
    of the first point.

    Consecutive points are matched by a linear assignment on a distance mixing the eigenvalue
    shift (relative) and the change of participation vector, so that crossing modes keep their
    identity. All lists must have the same length, and the modes the same states.

    Parameters
    ----------
    mode_lists : list of list of Mode
        The modes of each point of a sweep, in the sweep's order (e.g. from :func:`vsps_toolbox.linear.modes`
        with ``upper_half=False``).

    Returns
    -------
    ndarray of int
        ``order``, shape ``(len(mode_lists), n)`` with ``n`` the number of modes per point;
        ``order[0]`` is ``0 .. n - 1``.

    Raises
    ------
    ValueError
        If the lists have different lengths.

    Examples
    --------
    >>> import control
    >>> from vsps_toolbox.linear import modes, track_modes
    >>> def diag(a, b):
    ...     return control.ss([[a, 0.0], [0.0, b]], [[1.0], [1.0]], [[1.0, 1.0]], [[0.0]],
    ...                       states=["x", "y"])
    >>> first, second = modes(diag(-1.0, -3.0)), modes(diag(-1.2, -0.8))
    >>> [m.real for m in first], [m.real for m in second]  # sorted by real part
    ([-1.0, -3.0], [-0.8, -1.2])
    >>> track_modes([first, second])[1]  # the x mode is now second, the y mode first
    array([1, 0])
    """
    n = len(mode_lists[0])
    if any(len(ml) != n for ml in mode_lists):
        raise ValueError("every point of a sweep must have the same number of modes")
    order = np.zeros((len(mode_lists), n), dtype=int)
    order[0] = np.arange(n)
    for k in range(1, len(mode_lists)):
        prev = [mode_lists[k - 1][j] for j in order[k - 1]]
        cur = mode_lists[k]
        keys = list(prev[0].participation)
        P0 = np.array([[m.participation[s] for s in keys] for m in prev])
        P1 = np.array([[m.participation[s] for s in keys] for m in cur])
        L0 = np.array([m.eigenvalue for m in prev])
        L1 = np.array([m.eigenvalue for m in cur])
        dl = np.abs(L0[:, None] - L1[None, :]) / (np.abs(L0)[:, None] + np.abs(L1)[None, :] + 1e-9)
        dp = np.abs(P0[:, None, :] - P1[None, :, :]).sum(axis=2)
        rows, cols = linear_sum_assignment(dl + dp)
        order[k, rows] = cols
    return order
