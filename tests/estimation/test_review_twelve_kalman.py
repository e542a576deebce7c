"""Review round twelve: the Kalman core against filterpy and hand arithmetic (edge cases)."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter as FilterpyKF
from filterpy.kalman import MerweScaledSigmaPoints as FilterpyPoints
from numpy.testing import assert_allclose

from estimation.beliefs import Gaussian
from estimation.errors import NonFiniteError, ShapeError, ValidationError
from estimation.kalman import (
    ConstantVelocity,
    ExtendedKalmanFilter,
    KalmanFilter,
    LinearMeasurement,
    MerweScaledSigmaPoints,
    PositionMeasurement,
    UnscentedKalmanFilter,
)


def _filterpy_update(x: np.ndarray, P: np.ndarray, z: np.ndarray, H: np.ndarray, R: np.ndarray) -> FilterpyKF:
    kf = FilterpyKF(dim_x=x.shape[0], dim_z=z.shape[0])
    kf.x, kf.P, kf.H, kf.R = x.copy(), P.copy(), H.copy(), R.copy()
    kf.update(z)
    return kf


# -- sigma points: a non-symmetric or non-finite covariance ----------------------------------


def test_sigma_points_refuse_a_non_symmetric_covariance() -> None:
    """``MerweScaledSigmaPoints.sigma_points`` documents a ValidationError for a ``cov`` that is
    not symmetric PSD. ``np.linalg.cholesky`` reads the lower triangle only, so
    ``[[1, 0.5], [0, 1]]`` gave, without a word, the points of the identity: their weighted
    covariance (computed here by hand from the points and the weights) was ``I``, not the
    matrix passed."""
    points = MerweScaledSigmaPoints(2, alpha=1.0)
    with pytest.raises(ValidationError, match=r"cov: expected a symmetric matrix"):
        points.sigma_points(np.zeros(2), np.array([[1.0, 0.5], [0.0, 1.0]]))


@pytest.mark.parametrize(
    ("mean", "cov", "error", "match"),
    [
        (np.zeros(2), np.array([[np.nan, 0.0], [0.0, 1.0]]), NonFiniteError, r"cov: expected finite"),
        (np.zeros(2), np.array([[np.inf, 0.0], [0.0, 1.0]]), NonFiniteError, r"cov: expected finite"),
        (np.array([np.nan, 0.0]), np.eye(2), NonFiniteError, r"mean: expected finite"),
        (np.zeros(3), np.eye(2), ShapeError, r"mean: expected shape \(2,\), got \(3,\)"),
        (np.zeros(2), np.eye(3), ShapeError, r"cov: expected shape \(2, 2\), got \(3, 3\)"),
    ],
)
def test_sigma_points_name_a_bad_mean_or_covariance(
    mean: np.ndarray, cov: np.ndarray, error: type, match: str
) -> None:
    """A NaN covariance gave NaN points (Cholesky does not fail on NaN), an inf one inf points,
    a mean of the wrong length numpy's bare broadcasting ValueError; the errors are named now."""
    with pytest.raises(error, match=match):
        MerweScaledSigmaPoints(2, alpha=1.0).sigma_points(mean, cov)


def test_sigma_points_of_a_symmetric_covariance_are_filterpys() -> None:
    """Control: a symmetric positive-definite ``cov`` gives filterpy's points, and their weighted
    mean and covariance are the input's (the unscented transform is exact to second order)."""
    cov = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, -0.2], [0.1, -0.2, 0.5]])
    mean = np.array([1.0, -2.0, 0.5])
    ours = MerweScaledSigmaPoints(3, alpha=0.5, beta=2.0, kappa=0.0)
    X = ours.sigma_points(mean, cov)
    assert_allclose(X, FilterpyPoints(3, alpha=0.5, beta=2.0, kappa=0.0).sigma_points(mean, cov), atol=1e-14)
    m = ours.Wm @ X
    assert_allclose(m, mean, atol=1e-14)
    assert_allclose(((X - m).T * ours.Wc) @ (X - m), cov, atol=1e-13)


# -- EKF / UKF: text and complex numbers ----------------------------------------------------


def _ekf(h: object, R: object = 0.1) -> ExtendedKalmanFilter:
    return ExtendedKalmanFilter(
        lambda x, dt: x, lambda x, dt: np.eye(2), h, lambda x: np.eye(1, 2), np.eye(2), R, 2  # type: ignore[arg-type]
    )


def test_ekf_refuses_a_complex_measurement_function() -> None:
    """``h`` returning a complex array (a user's ``np.emath.sqrt``) was cast with
    ``np.asarray(dtype=float)``: the imaginary part was dropped with only a ComplexWarning and
    the update went on with the real part. The library refuses complex numbers everywhere else
    (``real_array``: "text and complex numbers are refused, not parsed")."""
    ekf = _ekf(lambda x: np.array([x[0] + 1j]))
    with pytest.raises(ValidationError, match=r"h\(x\): expected a numeric array of real numbers, got complex"):
        ekf.update(Gaussian(np.zeros(2), np.eye(2)), [1.0])


@pytest.mark.parametrize("R", ["0.1", [["0.01"]], 0.1 + 0.2j])
def test_ekf_and_ukf_refuse_a_noise_of_text_or_complex(R: object) -> None:
    """``R="0.1"`` was parsed as 0.1 (the KalmanFilter's ``LinearMeasurement`` refuses it) and
    ``R=0.1+0.2j`` raised a bare TypeError from ``float()``."""
    with pytest.raises(ValidationError, match=r"^R: expected a numeric array of real numbers"):
        _ekf(lambda x: x[:1], R)
    with pytest.raises(ValidationError, match=r"^R: expected a numeric array of real numbers"):
        UnscentedKalmanFilter(lambda x, dt: x, lambda x: x[:1], np.eye(2), R, 2)  # type: ignore[arg-type]


def test_ekf_q_callable_returning_text_is_refused() -> None:
    """A ``Q(dt)`` callable returning strings was parsed; the matrix form ``Q`` already refused
    them (``Q: expected real numbers, got strings``)."""
    ekf = ExtendedKalmanFilter(
        lambda x, dt: x, lambda x, dt: np.eye(2), lambda x: x, lambda x: np.eye(2),
        lambda dt: [["1", "0"], ["0", "1"]], 0.1 * np.eye(2), 2,
    )
    with pytest.raises(ValidationError, match=r"Q\(dt\): expected a numeric array of real numbers"):
        ekf.predict(Gaussian(np.zeros(2), np.eye(2)), 0.1)


def test_ekf_with_real_callables_still_matches_the_kalman_filter() -> None:
    """Control: on a linear model (f = F x, h = H x, lists returned) the EKF is the Kalman
    filter: by hand, from P = I, R = 0.01, z = 1: x = 1 / 1.01, P_xx = 0.01 / 1.01."""
    ekf = ExtendedKalmanFilter(
        lambda x, dt: list(x), lambda x, dt: np.eye(2), lambda x: [x[0]], lambda x: [[1.0, 0.0]],
        np.zeros((2, 2)), 0.1, 2,
    )
    post = ekf.update(ekf.predict(Gaussian(np.zeros(2), np.eye(2)), 0.1), [1.0])
    assert post.mean[0] == pytest.approx(1.0 / 1.01)
    assert post.cov[0, 0] == pytest.approx(0.01 / 1.01)


# -- a boolean standard deviation ---------------------------------------------------------


@pytest.mark.parametrize("R", [True, np.bool_(True), np.array(True)])
def test_a_bool_standard_deviation_is_refused(R: object) -> None:
    """``PositionMeasurement(True)`` was a 1 m standard deviation (``real_array`` reads True as
    1.0), where ``ConstantVelocity(q=True)`` and ``predict(dt=True)`` are refused."""
    with pytest.raises(ValidationError, match=r"R \(standard deviation\): expected a real number, got bool"):
        PositionMeasurement(R)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"R \(standard deviation\)"):
        LinearMeasurement(np.eye(2, 4), R)  # type: ignore[arg-type]
    kf = KalmanFilter(ConstantVelocity(0.1), PositionMeasurement(0.1))
    with pytest.raises(ValidationError, match=r"R \(standard deviation\)"):
        kf.update(Gaussian(np.zeros(4), np.eye(4)), [0.0, 0.0], R)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"R \(standard deviation\)"):
        _ekf(lambda x: x[:1], R)


def test_an_integer_standard_deviation_is_still_a_number() -> None:
    """Control: ``PositionMeasurement(1)`` is a 1 m standard deviation, R = I."""
    assert_allclose(PositionMeasurement(1).R, np.eye(2))
