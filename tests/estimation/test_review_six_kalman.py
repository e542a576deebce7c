"""Review round six: user-written Kalman models and reassigned models (hand-worked values)."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.beliefs import Gaussian
from estimation.errors import NonFiniteError, ShapeError, ValidationError
from estimation.kalman import (
    IMM,
    ConstantVelocity,
    IMMBank,
    KalmanFilter,
    KalmanFilterBank,
    NearlyStationary,
    PositionMeasurement,
)

B0 = Gaussian(np.zeros(4), np.eye(4))


class _Walk:
    """A user's own motion model (the MotionModel protocol, not a subclass): F = I, Q = q I."""

    dim = 4

    def __init__(self, q: np.ndarray) -> None:
        self.q = q

    def F(self, dt: float) -> np.ndarray:
        return np.eye(4)

    def Q(self, dt: float) -> np.ndarray:
        return self.q

    def F_batch(self, dt: np.ndarray) -> np.ndarray:
        return np.broadcast_to(np.eye(4), (len(dt), 4, 4))

    def Q_batch(self, dt: np.ndarray) -> np.ndarray:
        return np.stack([self.q] * len(dt))


class _Position:
    """A user's own measurement model (the MeasurementModel protocol)."""

    def __init__(self, r: object) -> None:
        self.H = np.hstack([np.eye(2), np.zeros((2, 2))])
        self.R = r


def test_reassigned_models_are_used() -> None:
    # By hand: CV with q has Q_vv = q dt, so from P = I the velocity variance is 1 + q dt:
    # q = 100, dt = 0.1 gives 11.0. Before, the filter kept the first model's cached F, Q
    # (1 + 0.1 * 0.1 = 1.01) and its R.
    kf = KalmanFilter(ConstantVelocity(0.1), PositionMeasurement(0.1))
    kf.predict(B0, 0.1)
    kf.motion = ConstantVelocity(100.0)
    assert kf.predict(B0, 0.1).cov[2, 2] == pytest.approx(11.0)
    # x-variance after one update of P_xx = 1 with R = sigma^2: 1 * s2 / (1 + s2); sigma = 10
    kf.measurement = PositionMeasurement(10.0)
    post = kf.update(B0, [1.0, 0.0])
    assert post.cov[0, 0] == pytest.approx(100.0 / 101.0)
    assert post.mean[0] == pytest.approx(1.0 / 101.0)
    bank = KalmanFilterBank(ConstantVelocity(0.1), PositionMeasurement(0.1))
    bank.motion = ConstantVelocity(100.0)
    _, cov = bank.predict(np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)), 0.1)
    assert cov[:, 2, 2] == pytest.approx([11.0, 11.0])
    bank.measurement = PositionMeasurement(10.0)
    _, cov = bank.update(np.zeros((1, 4)), np.eye(4)[None], [[1.0, 0.0]])
    assert cov[0, 0, 0] == pytest.approx(100.0 / 101.0)


@pytest.mark.parametrize(
    ("q", "error", "match"),
    [
        (-5.0 * np.eye(4), ValidationError, r"motion.Q\(dt\): expected a positive semi-definite"),
        (np.full((4, 4), np.nan), NonFiniteError, r"motion.Q\(dt\): expected finite"),
        (np.eye(3), ShapeError, r"motion.Q\(dt\)"),
    ],
)
def test_a_user_motion_model_is_checked(q: np.ndarray, error: type, match: str) -> None:
    # a Q of -5 I gave cov = -4 I from P = I, silently
    with pytest.raises(error, match=match):
        KalmanFilter(_Walk(q), PositionMeasurement(0.1)).predict(B0, 0.1)
    bank = KalmanFilterBank(_Walk(q), PositionMeasurement(0.1))
    for dt in (0.1, np.array([0.1, 0.2])):
        with pytest.raises(error, match=match):
            bank.predict(np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)), dt)


def test_a_user_model_that_is_right_works() -> None:
    # F = I, Q = 0.5 I: the variance grows by exactly 0.5
    out = KalmanFilter(_Walk(0.5 * np.eye(4)), _Position(0.04 * np.eye(2))).predict(B0, 0.1)
    assert np.allclose(out.cov, 1.5 * np.eye(4))


@pytest.mark.parametrize(
    ("r", "error"),
    [([[-0.5, 0.0], [0.0, 1.0]], ValidationError), ([[np.nan, 0.0], [0.0, 1.0]], NonFiniteError),
     (np.eye(3), ShapeError)],
)
def test_a_user_measurement_noise_is_checked(r: object, error: type) -> None:
    # R = diag(-0.5, 1) gave a posterior variance of -1
    for build in (lambda: KalmanFilter(ConstantVelocity(0.1), _Position(r)),
                  lambda: KalmanFilterBank(ConstantVelocity(0.1), _Position(r))):
        with pytest.raises(error, match="measurement.R"):
            build()


def test_imm_bank_names_a_measurement_that_is_no_number() -> None:
    models = [ConstantVelocity(0.3), NearlyStationary(tau=0.2)]
    T = [[0.9, 0.1], [0.1, 0.9]]
    bank = IMMBank(models, T, PositionMeasurement(0.1))
    single = IMM(models, T, PositionMeasurement(0.1))
    state = bank.initial(np.zeros((1, 4)), np.eye(4)[None])
    with pytest.raises(ValidationError, match="z"):
        bank.update(state, [["a", "b"]])
    assert single.n_modes == 2
