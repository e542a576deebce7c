"""Kalman filters: linear-Gaussian models, KF, EKF, UKF, IMM, a batched bank, RTS, NIS/NEES.

See ``docs/concepts/kalman.md`` for the equations and the state layouts.
"""

from estimation.kalman.bank import KalmanFilterBank
from estimation.kalman.consistency import nees, nis
from estimation.kalman.filter import KalmanFilter, KalmanUpdate, rts_smooth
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

__all__ = [
    "ConstantAcceleration",
    "ConstantVelocity",
    "KalmanFilter",
    "KalmanFilterBank",
    "KalmanUpdate",
    "LinearMeasurement",
    "LinearMotion",
    "MeasurementModel",
    "MotionModel",
    "NearlyStationary",
    "PositionMeasurement",
    "RandomWalk",
    "nees",
    "nis",
    "rts_smooth",
]
