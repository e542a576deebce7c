"""Kalman filters: linear-Gaussian models, KF, EKF, UKF, IMM, a batched bank, RTS, NIS/NEES.

See ``docs/concepts/kalman.md`` for the equations and the state layouts.
"""

from estimation.kalman.bank import KalmanFilterBank
from estimation.kalman.consistency import nees, nis
from estimation.kalman.filter import KalmanFilter, KalmanUpdate, rts_smooth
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
    "MotionModel",
    "NearlyStationary",
    "PositionMeasurement",
    "RandomWalk",
    "UnscentedKalmanFilter",
    "nees",
    "nis",
    "rts_smooth",
]
