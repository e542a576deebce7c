"""Kalman filters: linear-Gaussian models, KF, EKF, UKF, IMM, a batched bank, RTS, NIS/NEES,
and motion-noise fitting from observed tracklets.

See ``docs/concepts/kalman.md`` for the equations and the state layouts.
"""

from estimation.kalman.bank import KalmanFilterBank
from estimation.kalman.consistency import nees, nis
from estimation.kalman.filter import KalmanFilter, KalmanUpdate, rts_smooth
from estimation.kalman.fitting import MotionNoiseFit, OneStepScores, Tracklet, fit_motion_noise, one_step_scores
from estimation.kalman.imm import IMM, IMMBank, IMMBankState, IMMBelief
from estimation.kalman.models import (
    ConstantAcceleration,
    ConstantVelocity,
    LinearMeasurement,
    LinearMotion,
    MeasurementModel,
    MotionModel,
    NearlyStationary,
    PositionMeasurement,
    RandomWalk,
)
from estimation.kalman.nonlinear import (
    ExtendedKalmanFilter,
    MerweScaledSigmaPoints,
    UnscentedKalmanFilter,
)

__all__ = [
    "ConstantAcceleration",
    "ConstantVelocity",
    "ExtendedKalmanFilter",
    "IMM",
    "IMMBank",
    "IMMBankState",
    "IMMBelief",
    "KalmanFilter",
    "KalmanFilterBank",
    "KalmanUpdate",
    "LinearMeasurement",
    "LinearMotion",
    "MerweScaledSigmaPoints",
    "MeasurementModel",
    "MotionNoiseFit",
    "MotionModel",
    "NearlyStationary",
    "OneStepScores",
    "PositionMeasurement",
    "RandomWalk",
    "Tracklet",
    "UnscentedKalmanFilter",
    "fit_motion_noise",
    "nees",
    "nis",
    "one_step_scores",
    "rts_smooth",
]
