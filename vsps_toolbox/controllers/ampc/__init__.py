"""The adaptive model predictive control (paper section II): a state estimator (by default a
Kalman filter), successive linearization, equivalent constraints, a QP solved by PIQP."""

from .controller import AMPC
from .estimator import Estimator, KalmanFilter, StationaryKalmanFilter
from .prediction import Predictor, StageModels, zoh
from .qp import HARD_ROWS, SLACKS, SOFT_ROWS, MPCLayout, MPCProblem
from .settings import AMPCSettings

__all__ = ["AMPC", "AMPCSettings", "Estimator", "KalmanFilter", "StationaryKalmanFilter",
           "Predictor", "StageModels", "zoh", "MPCLayout", "MPCProblem", "SOFT_ROWS", "SLACKS",
           "HARD_ROWS"]
