"""EKF and UKF against filterpy on the same nonlinear sequence; sigma points; bad input."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter as FilterpyEKF
from filterpy.kalman import KalmanFilter as FilterpyKF
from filterpy.kalman import MerweScaledSigmaPoints as FilterpyPoints
from filterpy.kalman import UnscentedKalmanFilter as FilterpyUKF
from numpy.testing import assert_allclose

from estimation.beliefs import Gaussian
from estimation.errors import NonFiniteError, ShapeError, TimeOrderError, ValidationError
from estimation.kalman import (
    ConstantVelocity,
    ExtendedKalmanFilter,
    KalmanFilter,
    MerweScaledSigmaPoints,
    PositionMeasurement,
    UnscentedKalmanFilter,
)

# Unicycle state [x, y, heading, speed]; range-bearing measurement from the origin.


def f(x: np.ndarray, dt: float) -> np.ndarray:
    return np.array([x[0] + x[3] * np.cos(x[2]) * dt, x[1] + x[3] * np.sin(x[2]) * dt, x[2], x[3]])


def F_jac(x: np.ndarray, dt: float) -> np.ndarray:
    c, s = np.cos(x[2]), np.sin(x[2])
    return np.array(
        [
            [1.0, 0.0, -x[3] * s * dt, c * dt],
            [0.0, 1.0, x[3] * c * dt, s * dt],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def h(x: np.ndarray) -> np.ndarray:
    return np.array([np.hypot(x[0], x[1]), np.arctan2(x[1], x[0])])


def H_jac(x: np.ndarray) -> np.ndarray:
    r2 = x[0] ** 2 + x[1] ** 2
    r = np.sqrt(r2)
    return np.array([[x[0] / r, x[1] / r, 0.0, 0.0], [-x[1] / r2, x[0] / r2, 0.0, 0.0]])


def Q_of(dt: float) -> np.ndarray:
    return np.diag([0.01, 0.01, 0.02, 0.05]) * dt


R = np.diag([0.05**2, 0.01**2])
X0 = np.array([5.0, 3.0, 0.3, 1.0])
P0 = np.diag([0.2, 0.2, 0.05, 0.1])


def sequence(seed: int = 2, T: int = 40) -> list[tuple[float, np.ndarray]]:
    rng = np.random.default_rng(seed)
    x, out = X0.copy(), []
    for _ in range(T):
        dt = float(rng.uniform(0.05, 0.3))
        x = f(x, dt) + rng.multivariate_normal(np.zeros(4), Q_of(dt))
        out.append((dt, h(x) + rng.multivariate_normal(np.zeros(2), R)))
    return out


class _FilterpyUnicycleEKF(FilterpyEKF):  # type: ignore[misc]
    """filterpy's EKF propagates x with F x; a nonlinear model overrides predict_x."""

    dt = 0.1

    def predict_x(self, u: object = 0) -> None:
        self.x = f(self.x, self.dt)


def test_ekf_matches_filterpy() -> None:
    ours = ExtendedKalmanFilter(f, F_jac, h, H_jac, Q_of, R, dim=4)
    fp = _FilterpyUnicycleEKF(dim_x=4, dim_z=2)
    fp.x, fp.P, fp.R = X0.copy(), P0.copy(), R.copy()
    b = Gaussian(X0, P0)
    for dt, z in sequence():
        fp.F, fp.Q, fp.dt = F_jac(fp.x, dt), Q_of(dt), dt  # Jacobian at the prior mean
        fp.predict()
        b = ours.predict(b, dt)
        assert_allclose(b.mean, fp.x, rtol=0, atol=1e-9)
        assert_allclose(b.cov, fp.P, rtol=0, atol=1e-9)
        fp.update(z, H_jac, h)
        b = ours.update(b, z)
        assert_allclose(b.mean, fp.x, rtol=0, atol=1e-9)
        assert_allclose(b.cov, fp.P, rtol=0, atol=1e-9)


def test_ekf_with_linear_models_is_the_kalman_filter() -> None:
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.2)
    ekf = ExtendedKalmanFilter(
        lambda x, dt: cv.F(dt) @ x,
        lambda x, dt: cv.F(dt),
        lambda x: pm.H @ x,
        lambda x: pm.H,
        cv.Q,
        pm.R,
        dim=4,
    )
    kf = KalmanFilter(cv, pm)
    a = b = Gaussian(np.array([0.0, 1.0, 1.0, 0.0]), np.eye(4))
    for z in ([0.1, 1.0], [0.3, 1.1], [0.2, 0.9]):
        a, b = ekf.update(ekf.predict(a, 0.1), z), kf.update(kf.predict(b, 0.1), z)
        assert_allclose(a.mean, b.mean, atol=1e-14) and assert_allclose(a.cov, b.cov, atol=1e-14)


@pytest.mark.parametrize(
    ("alpha", "beta", "kappa"), [(1e-3, 2.0, 0.0), (0.5, 2.0, -1.0), (1.0, 0.0, 3.0)]
)
def test_sigma_points_and_weights_match_filterpy(alpha: float, beta: float, kappa: float) -> None:
    ours = MerweScaledSigmaPoints(4, alpha, beta, kappa)
    fp = FilterpyPoints(4, alpha=alpha, beta=beta, kappa=kappa)
    assert_allclose(ours.Wm, fp.Wm, rtol=1e-14) and assert_allclose(ours.Wc, fp.Wc, rtol=1e-14)
    assert_allclose(ours.sigma_points(X0, P0), fp.sigma_points(X0, P0), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize(("alpha", "beta", "kappa"), [(0.3, 2.0, 0.0), (1.0, 2.0, -1.0)])
def test_ukf_matches_filterpy(alpha: float, beta: float, kappa: float) -> None:
    ours = UnscentedKalmanFilter(f, h, Q_of, R, dim=4, alpha=alpha, beta=beta, kappa=kappa)
    points = FilterpyPoints(4, alpha=alpha, beta=beta, kappa=kappa)
    fp = FilterpyUKF(dim_x=4, dim_z=2, dt=0.1, hx=h, fx=f, points=points)
    fp.x, fp.P, fp.R = X0.copy(), P0.copy(), R.copy()
    b = Gaussian(X0, P0)
    for dt, z in sequence(seed=4):
        fp.Q = Q_of(dt)
        fp.predict(dt=dt)
        b = ours.predict(b, dt)
        assert_allclose(b.mean, fp.x, rtol=0, atol=1e-9)
        assert_allclose(b.cov, fp.P, rtol=0, atol=1e-9)
        # same update form: sigma points drawn afresh from the prediction (filterpy would
        # otherwise reuse the points it propagated, whose spread lacks Q)
        fp.sigmas_f = points.sigma_points(fp.x, fp.P)
        fp.update(z)
        b = ours.update(b, z)
        assert_allclose(b.mean, fp.x, rtol=0, atol=1e-9)
        assert_allclose(b.cov, fp.P, rtol=0, atol=1e-9)


def test_ukf_on_linear_models_equals_the_kalman_filter() -> None:
    # the unscented transform is exact for linear maps
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.2)
    ukf = UnscentedKalmanFilter(
        lambda x, dt: cv.F(dt) @ x, lambda x: pm.H @ x, cv.Q, pm.R, dim=4, alpha=0.5
    )
    kf = KalmanFilter(cv, pm)
    a = b = Gaussian(np.array([0.0, 1.0, 1.0, 0.0]), np.eye(4))
    for z in ([0.1, 1.0], [0.3, 1.1]):
        a, b = ukf.update(ukf.predict(a, 0.1), z), kf.update(kf.predict(b, 0.1), z)
        assert_allclose(a.mean, b.mean, atol=1e-12) and assert_allclose(a.cov, b.cov, atol=1e-12)


# -- bad input ----------------------------------------------------------------


def test_callable_returning_wrong_shape_names_it() -> None:
    ekf = ExtendedKalmanFilter(lambda x, dt: x[:3], F_jac, h, H_jac, Q_of, R, dim=4)
    with pytest.raises(ShapeError, match=r"f\(x, dt\): expected shape \(4,\)"):
        ekf.predict(Gaussian(X0, P0), 0.1)
    ukf = UnscentedKalmanFilter(f, lambda x: np.array([np.nan, 0.0]), Q_of, R, dim=4)
    with pytest.raises(NonFiniteError, match=r"h\(x\)"):
        ukf.update(Gaussian(X0, P0), [1.0, 0.1])


def test_nonlinear_bad_input() -> None:
    ekf = ExtendedKalmanFilter(f, F_jac, h, H_jac, np.eye(4) * 0.01, R, dim=4)
    ukf = UnscentedKalmanFilter(f, h, np.eye(4) * 0.01, R, dim=4)
    b = Gaussian(X0, P0)
    for flt in (ekf, ukf):
        with pytest.raises(TimeOrderError, match="dt"):
            flt.predict(b, -1.0)
        with pytest.raises(ShapeError, match="z"):
            flt.update(b, [1.0])
    with pytest.raises(ValidationError, match="Q"):
        ExtendedKalmanFilter(f, F_jac, h, H_jac, -np.eye(4), R, dim=4)
    with pytest.raises(ValidationError, match="cov: expected a positive semi-definite"):
        ukf.points.sigma_points(X0, np.diag([1.0, 1.0, 1.0, -0.5]))
    with pytest.raises(ValidationError, match="alpha"):
        MerweScaledSigmaPoints(4, alpha=0.0)


# -- review: a PSD-but-singular covariance has sigma points --------------------------------

# Rank 3: the heading is known exactly and x, y are perfectly correlated along one direction.
_A = np.array([[1.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.2, 0.3]])
P_SINGULAR = _A @ _A.T * 0.1


def _eigh_sqrt_rows(A: np.ndarray) -> np.ndarray:
    """filterpy's sqrt_method convention: rows ``U[k]`` with ``U^T U = A``."""
    w, V = np.linalg.eigh(A)
    return (V * np.sqrt(np.clip(w, 0.0, None))).T


def test_sigma_points_of_a_singular_covariance_reproduce_its_moments() -> None:
    assert np.linalg.matrix_rank(P_SINGULAR) == 3
    points = MerweScaledSigmaPoints(4, alpha=0.5, beta=2.0, kappa=0.0)
    X = points.sigma_points(X0, P_SINGULAR)  # Cholesky fails: used to raise ValidationError
    mean = points.Wm @ X
    dX = X - mean
    assert_allclose(mean, X0, rtol=0, atol=1e-12)
    assert_allclose((dX.T * points.Wc) @ dX, P_SINGULAR, rtol=0, atol=1e-12)
    # the same points as filterpy's with the eigendecomposition square root (filterpy's
    # default Cholesky rejects this P with LinAlgError)
    fp = FilterpyPoints(4, alpha=0.5, beta=2.0, kappa=0.0, sqrt_method=_eigh_sqrt_rows)
    assert_allclose(X, fp.sigma_points(X0, P_SINGULAR), rtol=0, atol=1e-12)


def test_ukf_on_a_singular_covariance_matches_filterpy_and_the_kalman_filter() -> None:
    points = FilterpyPoints(4, alpha=0.5, beta=2.0, kappa=0.0, sqrt_method=_eigh_sqrt_rows)
    fp = FilterpyUKF(dim_x=4, dim_z=2, dt=0.1, hx=h, fx=f, points=points)
    fp.x, fp.P, fp.R, fp.Q = X0.copy(), P_SINGULAR.copy(), R.copy(), np.zeros((4, 4))
    ours = UnscentedKalmanFilter(f, h, np.zeros((4, 4)), R, dim=4, alpha=0.5)
    fp.sigmas_f = points.sigma_points(fp.x, fp.P)  # the update draws from the (singular) prior
    fp.update(np.array([5.9, 0.55]))
    b = ours.update(Gaussian(X0, P_SINGULAR), [5.9, 0.55])
    assert_allclose(b.mean, fp.x, rtol=0, atol=1e-10)
    assert_allclose(b.cov, fp.P, rtol=0, atol=1e-10)
    # linear models: the unscented transform is exact, so UKF == KF (filterpy's KF takes singular P)
    cv, pm = ConstantVelocity(0.0), PositionMeasurement(0.2)
    ukf = UnscentedKalmanFilter(lambda x, dt: cv.F(dt) @ x, lambda x: pm.H @ x, cv.Q, pm.R, dim=4)
    kf = FilterpyKF(dim_x=4, dim_z=2)
    kf.x, kf.P, kf.H, kf.R = X0.copy(), P_SINGULAR.copy(), np.array(pm.H), np.array(pm.R)
    g = Gaussian(X0, P_SINGULAR)
    for z in ([5.1, 3.0], [5.2, 3.1]):
        kf.F, kf.Q = cv.F(0.1), cv.Q(0.1)
        kf.predict()
        kf.update(np.array(z))
        g = ukf.update(ukf.predict(g, 0.1), z)
        assert_allclose(g.mean, kf.x, rtol=0, atol=1e-9)
        assert_allclose(g.cov, kf.P, rtol=0, atol=1e-9)
