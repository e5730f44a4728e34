"""The AMPC's state estimators: one contract, :class:`Estimator`, and two filters on it.

The estimated state is ``z = [x; d]``: ``x`` the prediction model's state (pu on each
block's base) and ``d`` the unknown imbalance (the plant input ``P_load``, pu on 100 MVA),
modelled as a random walk (offset-free estimation). Each sample the AMPC calls, on the current
linearized, ZOH-discretized model with ``A_a = [[A_d, B_d,load], [0, 1]]``::

    correct(y, y_pred, C)    the measurement update, C = dy/dz at the prior estimate
    predict(z_next, A_a)     the time update, z_next the model's affine prediction

and, for its linear equivalent, ``stationary_gain(A_a, C, Q, R)``: the measurement-update gain the
estimator converges to on a model fixed at a point. An estimator of your own subclasses
:class:`Estimator` and is given to :class:`~vsps_toolbox.controllers.AMPC` as
``AMPC(plant, settings, estimator=...)`` (the AMPC keeps a copy of it, started at each
:meth:`~vsps_toolbox.controllers.AMPC.reset`).

- :class:`KalmanFilter` (the default, the paper's): the time-varying Kalman filter
  (covariance propagated along the linearizations, the update in Joseph form)::

      correct:  K = P C^T (C P C^T + R)^-1,  z += K (y - y_pred),  P = (I - K C) P (I - K C)^T + K R K^T
      predict:  z = z_next,                  P = A_a P A_a^T + Q

- :class:`StationaryKalmanFilter`: the stationary gain of the latest model (the discrete
  algebraic Riccati equation, solved again only when the model changes); no covariance is
  propagated, so each sample costs a matrix-vector product once the model settles.
"""

from __future__ import annotations

import abc

import numpy as np
from scipy.linalg import solve_discrete_are

__all__ = ["Estimator", "KalmanFilter", "StationaryKalmanFilter"]


def _stationary(Aa: np.ndarray, C: np.ndarray, Q: np.ndarray, R: np.ndarray):
    P = solve_discrete_are(Aa.T, C.T, Q, R)
    K = np.linalg.solve(C @ P @ C.T + R, C @ P).T  # C P C^T + R is symmetric
    return K, P


class Estimator(abc.ABC):
    """The contract of an AMPC state estimator of ``z = [x; d]``.

    Subclasses implement :meth:`start`, :meth:`correct` and :meth:`predict`;
    :meth:`stationary_gain` defaults to the stationary Kalman gain (override it when the
    estimator's own fixed-model gain differs, e.g. a Luenberger observer's placed poles).

    Attributes
    ----------
    z : ndarray
        The current estimate: after :meth:`correct` the posterior, after :meth:`predict` the
        prior of the next sample.

    Examples
    --------
    The smallest estimator: the model's prediction, never corrected (an open-loop observer;
    ``AMPC(plant, estimator=OpenLoop())`` would run with it):

    >>> import numpy as np
    >>> from vsps_toolbox.controllers.ampc import Estimator
    >>> class OpenLoop(Estimator):
    ...     def start(self, z0, P0, Q, R):
    ...         self.z = np.asarray(z0, float).copy()
    ...     def correct(self, y, y_pred, C):
    ...         return np.asarray(y, float) - y_pred
    ...     def predict(self, z_next, Aa):
    ...         self.z = np.asarray(z_next, float).copy()
    >>> est = OpenLoop()
    >>> est.start(np.zeros(2), np.eye(2), np.eye(2), np.eye(1))
    >>> est.correct(np.array([0.5]), np.array([0.0]), np.array([[1.0, 0.0]]))
    array([0.5])
    >>> est.z
    array([0., 0.])
    """

    z: np.ndarray

    @abc.abstractmethod
    def start(self, z0: np.ndarray, P0: np.ndarray, Q: np.ndarray, R: np.ndarray) -> None:
        """(Re)start at an estimate.

        Parameters
        ----------
        z0 : ndarray
            Initial estimate, ``(nz,)``.
        P0 : ndarray
            Its covariance, ``(nz, nz)``.
        Q : ndarray
            Process-noise covariance per sample (of ``z``), ``(nz, nz)``.
        R : ndarray
            Measurement-noise covariance, ``(ny, ny)``.
        """

    @abc.abstractmethod
    def correct(self, y: np.ndarray, y_pred: np.ndarray, C: np.ndarray) -> np.ndarray:
        """Measurement update with the innovation ``y - y_pred`` and ``C = dy/dz``.

        Parameters
        ----------
        y : ndarray
            The measurements, ``(ny,)``.
        y_pred : ndarray
            The model's outputs at the prior estimate, ``(ny,)``.
        C : ndarray
            The outputs' Jacobian with respect to ``z``, ``(ny, nz)``.

        Returns
        -------
        ndarray
            The innovation ``y - y_pred``, ``(ny,)``.
        """

    @abc.abstractmethod
    def predict(self, z_next: np.ndarray, Aa: np.ndarray) -> None:
        """Time update: the model's prediction ``z_next`` and its Jacobian ``A_a``.

        Parameters
        ----------
        z_next : ndarray
            The model's (affine) prediction of ``z`` at the next sample, ``(nz,)``.
        Aa : ndarray
            Its Jacobian with respect to ``z``, ``(nz, nz)``.
        """

    def stationary_gain(self, Aa: np.ndarray, C: np.ndarray, Q: np.ndarray,
                        R: np.ndarray) -> np.ndarray:
        """The measurement-update gain on a model fixed at a point (what the AMPC's linear
        equivalent uses): by default the stationary Kalman gain of ``(A_a, C, Q, R)``.

        Parameters
        ----------
        Aa : ndarray
            State matrix of the augmented model, ``(nz, nz)``.
        C : ndarray
            Output matrix, ``(ny, nz)``.
        Q : ndarray
            Process-noise covariance per sample, ``(nz, nz)``.
        R : ndarray
            Measurement-noise covariance, ``(ny, ny)``.

        Returns
        -------
        ndarray
            ``K``, ``(nz, ny)``: the posterior is ``z + K (y - y_pred)``.

        Raises
        ------
        numpy.linalg.LinAlgError
            If the model is not detectable (SciPy's Riccati solver).
        """
        return _stationary(Aa, C, Q, R)[0]


class KalmanFilter(Estimator):
    """Time-varying Kalman filter on ``z = [x; d]`` (the AMPC's default estimator).

    The filter itself is unit-agnostic. Constructed without arguments it waits for
    :meth:`start` (as the AMPC does at each reset); with them it starts at once.

    Parameters
    ----------
    z0 : ndarray, optional
        Initial estimate, ``(nz,)``.
    P0 : ndarray, optional
        Initial covariance, ``(nz, nz)``.
    Q : ndarray, optional
        Process-noise covariance per sample (of ``z``), ``(nz, nz)``.
    R : ndarray, optional
        Measurement-noise covariance, ``(ny, ny)``.

    Attributes
    ----------
    z : ndarray
        The current estimate (after :meth:`correct`: the posterior; after :meth:`predict`:
        the prior of the next sample).
    P : ndarray
        Its covariance.
    gain : ndarray
        The gain ``K`` of the last :meth:`correct`, ``(nz, ny)`` (zero before).

    Examples
    --------
    A position measured with a drift ``d`` (the integrating state), one sample of 0.1 s:

    >>> import numpy as np
    >>> from vsps_toolbox.controllers.ampc import KalmanFilter
    >>> Aa = np.array([[1.0, 0.1], [0.0, 1.0]])
    >>> C = np.array([[1.0, 0.0]])
    >>> Q, R = np.diag([1e-6, 1e-4]), np.array([[1e-4]])
    >>> kf = KalmanFilter(np.zeros(2), np.eye(2), Q, R)
    >>> kf.correct(np.array([0.01]), C @ kf.z, C)
    array([0.01])
    >>> kf.predict(Aa @ kf.z, Aa)
    >>> kf.z.round(4)
    array([0.01, 0.  ])
    >>> K, P = KalmanFilter.stationary(Aa, C, Q, R)
    >>> K.round(4)
    array([[0.3687],
           [0.7946]])
    """

    def __init__(self, z0: np.ndarray | None = None, P0: np.ndarray | None = None,
                 Q: np.ndarray | None = None, R: np.ndarray | None = None) -> None:
        given = [v is not None for v in (z0, P0, Q, R)]
        if any(given) and not all(given):
            raise TypeError("KalmanFilter: give all of z0, P0, Q, R or none (then start())")
        if all(given):
            self.start(z0, P0, Q, R)

    def start(self, z0: np.ndarray, P0: np.ndarray, Q: np.ndarray, R: np.ndarray) -> None:
        """(Re)start at ``z0`` with covariance ``P0``.

        Parameters
        ----------
        z0 : ndarray
            Initial estimate, ``(nz,)``.
        P0 : ndarray
            Its covariance, ``(nz, nz)``.
        Q : ndarray
            Process-noise covariance per sample (of ``z``), ``(nz, nz)``.
        R : ndarray
            Measurement-noise covariance, ``(ny, ny)``.
        """
        self.z = np.asarray(z0, float).copy()
        self.P = np.asarray(P0, float).copy()
        self.Q, self.R = np.asarray(Q, float), np.asarray(R, float)
        self.gain = np.zeros((len(self.z), len(self.R)))

    def correct(self, y: np.ndarray, y_pred: np.ndarray, C: np.ndarray) -> np.ndarray:
        """Measurement update; updates ``z``, ``P`` (in Joseph form) and ``gain``.

        Parameters
        ----------
        y : ndarray
            The measurements, ``(ny,)``.
        y_pred : ndarray
            The model's outputs at the prior estimate, ``(ny,)``.
        C : ndarray
            The outputs' Jacobian with respect to ``z``, ``(ny, nz)``.

        Returns
        -------
        ndarray
            The innovation ``y - y_pred``, ``(ny,)``.
        """
        P = self.P
        S = C @ P @ C.T + self.R
        K = np.linalg.solve(S, C @ P).T  # S is symmetric
        nu = np.asarray(y, float) - y_pred
        self.z = self.z + K @ nu
        IKC = np.eye(len(self.z)) - K @ C
        self.P = IKC @ P @ IKC.T + K @ self.R @ K.T  # Joseph form: stays symmetric, PSD
        self.gain = K
        return nu

    def predict(self, z_next: np.ndarray, Aa: np.ndarray) -> None:
        """Time update: ``z = z_next``, ``P = A_a P A_a^T + Q``.

        Parameters
        ----------
        z_next : ndarray
            The model's (affine) prediction of ``z`` at the next sample, ``(nz,)``.
        Aa : ndarray
            Its Jacobian with respect to ``z``, ``(nz, nz)``.
        """
        self.z = np.asarray(z_next, float).copy()
        self.P = Aa @ self.P @ Aa.T + self.Q

    @staticmethod
    def stationary(Aa: np.ndarray, C: np.ndarray, Q: np.ndarray, R: np.ndarray):
        """The stationary filter of a fixed model: ``(K, P)``, ``P`` the prior covariance
        (the solution of the filter's discrete algebraic Riccati equation) and ``K`` the
        measurement-update gain ``P C^T (C P C^T + R)^-1``; the predictor form's gain (what
        ``control.dlqe`` returns) is ``A_a K``.

        Parameters
        ----------
        Aa : ndarray
            State matrix of the augmented model, ``(nz, nz)``.
        C : ndarray
            Output matrix, ``(ny, nz)``.
        Q : ndarray
            Process-noise covariance per sample, ``(nz, nz)``.
        R : ndarray
            Measurement-noise covariance, ``(ny, ny)``.

        Returns
        -------
        K : ndarray
            The measurement-update gain, ``(nz, ny)``.
        P : ndarray
            The stationary prior covariance, ``(nz, nz)``.

        Raises
        ------
        numpy.linalg.LinAlgError
            From SciPy's Riccati solver, if the model is not detectable or the equation has no
            stabilizing solution (SciPy raises it as ``LinAlgError``).
        """
        return _stationary(Aa, C, Q, R)


class StationaryKalmanFilter(Estimator):
    """The stationary Kalman filter of the latest model: the Riccati equation's gain of the
    last ``(A_a, C)``, solved again only when either changes (relative ``rtol``).

    Until the first :meth:`predict` (no ``A_a`` yet) the update is the time-varying filter's
    from ``P0``. On a fixed model it equals :class:`KalmanFilter` once that has converged.

    Parameters
    ----------
    rtol : float, optional
        A model change below this (the largest entry's change relative to the largest entry)
        keeps the gain. Default 1e-9.

    Attributes
    ----------
    z : ndarray
        The current estimate.
    gain : ndarray
        The gain of the last :meth:`correct`, ``(nz, ny)``.
    solves : int
        How many Riccati equations it solved since :meth:`start`.

    Examples
    --------
    >>> import numpy as np
    >>> from vsps_toolbox.controllers.ampc import StationaryKalmanFilter
    >>> Aa = np.array([[1.0, 0.1], [0.0, 1.0]])
    >>> C = np.array([[1.0, 0.0]])
    >>> Q, R = np.diag([1e-6, 1e-4]), np.array([[1e-4]])
    >>> f = StationaryKalmanFilter()
    >>> f.start(np.zeros(2), np.eye(2), Q, R)
    >>> for _ in range(3):
    ...     _ = f.correct(np.array([0.01]), C @ f.z, C)
    ...     f.predict(Aa @ f.z, Aa)
    >>> f.gain.round(4).ravel(), f.solves
    (array([0.3687, 0.7946]), 1)
    """

    def __init__(self, rtol: float = 1e-9) -> None:
        if not (np.isfinite(rtol) and rtol >= 0.0):
            raise ValueError(f"StationaryKalmanFilter: rtol = {rtol!r}: expected >= 0")
        self.rtol = float(rtol)

    def start(self, z0: np.ndarray, P0: np.ndarray, Q: np.ndarray, R: np.ndarray) -> None:
        """(Re)start at ``z0``; ``P0`` serves the first update only.

        Parameters
        ----------
        z0 : ndarray
            Initial estimate, ``(nz,)``.
        P0 : ndarray
            Its covariance, ``(nz, nz)``.
        Q : ndarray
            Process-noise covariance per sample (of ``z``), ``(nz, nz)``.
        R : ndarray
            Measurement-noise covariance, ``(ny, ny)``.
        """
        self.z = np.asarray(z0, float).copy()
        self._P0 = np.asarray(P0, float).copy()
        self.Q, self.R = np.asarray(Q, float), np.asarray(R, float)
        self.gain = np.zeros((len(self.z), len(self.R)))
        self._Aa: np.ndarray | None = None
        self._model: tuple[np.ndarray, np.ndarray] | None = None
        self._K: np.ndarray | None = None
        self.solves = 0

    def _changed(self, M: np.ndarray, M0: np.ndarray) -> bool:
        scale = max(float(np.max(np.abs(M0))), 1e-300)
        return M.shape != M0.shape or float(np.max(np.abs(M - M0))) > self.rtol * scale

    def correct(self, y: np.ndarray, y_pred: np.ndarray, C: np.ndarray) -> np.ndarray:
        """Measurement update with the gain of the latest model.

        Parameters
        ----------
        y : ndarray
            The measurements, ``(ny,)``.
        y_pred : ndarray
            The model's outputs at the prior estimate, ``(ny,)``.
        C : ndarray
            The outputs' Jacobian with respect to ``z``, ``(ny, nz)``.

        Returns
        -------
        ndarray
            The innovation ``y - y_pred``, ``(ny,)``.

        Raises
        ------
        numpy.linalg.LinAlgError
            If the latest model is not detectable.
        """
        C = np.asarray(C, float)
        if self._Aa is None:  # no model yet: the time-varying update from P0
            P = self._P0
            K = np.linalg.solve(C @ P @ C.T + self.R, C @ P).T
        else:
            if self._model is None or self._changed(self._Aa, self._model[0]) or \
                    self._changed(C, self._model[1]):
                self._K = self.stationary_gain(self._Aa, C, self.Q, self.R)
                self._model = (self._Aa.copy(), C.copy())
                self.solves += 1
            K = self._K
        nu = np.asarray(y, float) - y_pred
        self.z = self.z + K @ nu
        self.gain = K
        return nu

    def predict(self, z_next: np.ndarray, Aa: np.ndarray) -> None:
        """Time update: ``z = z_next``; ``A_a`` is kept for the next gain.

        Parameters
        ----------
        z_next : ndarray
            The model's (affine) prediction of ``z`` at the next sample, ``(nz,)``.
        Aa : ndarray
            Its Jacobian with respect to ``z``, ``(nz, nz)``.
        """
        self.z = np.asarray(z_next, float).copy()
        self._Aa = np.asarray(Aa, float)
