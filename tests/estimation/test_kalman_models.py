"""Motion and measurement models: hand-computed matrices and a Van Loan (scipy expm) oracle."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import expm

from estimation.errors import NonFiniteError, ShapeError, TimeOrderError, ValidationError
from estimation.kalman import (
    ConstantAcceleration,
    ConstantVelocity,
    LinearMeasurement,
    LinearMotion,
    NearlyStationary,
    PositionMeasurement,
    RandomWalk,
)


def van_loan(A: np.ndarray, Qc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Discretise dx = A x dt + dW (PSD Qc) with Van Loan's matrix exponential (independent)."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = Qc
    M[n:, n:] = A.T
    E = expm(M * dt)
    F = E[n:, n:].T
    return F, F @ E[:n, n:]


def test_constant_velocity_by_hand_1d() -> None:
    # q = 3, dt = 1: F = [[1, 1], [0, 1]], Q = 3 * [[1/3, 1/2], [1/2, 1]] = [[1, 1.5], [1.5, 3]]
    cv = ConstantVelocity(q=3.0, ndim=1)
    assert_allclose(cv.F(1.0), [[1.0, 1.0], [0.0, 1.0]])
    assert_allclose(cv.Q(1.0), [[1.0, 1.5], [1.5, 3.0]], rtol=1e-15)


def test_constant_velocity_2d_layout_is_x_y_vx_vy() -> None:
    # dt = 0.5, q = 2: position-velocity coupling only within an axis; Q_xx = 2 * 0.125 / 3
    cv = ConstantVelocity(q=2.0)
    F, Q = cv.F(0.5), cv.Q(0.5)
    assert F.shape == (4, 4) and cv.dim == 4
    assert_allclose(
        F @ np.array([1.0, 2.0, 3.0, 4.0]), [1.0 + 0.5 * 3.0, 2.0 + 0.5 * 4.0, 3.0, 4.0]
    )
    assert Q[0, 0] == pytest.approx(2.0 * 0.5**3 / 3.0)
    assert Q[0, 2] == pytest.approx(2.0 * 0.5**2 / 2.0)
    assert Q[2, 2] == pytest.approx(2.0 * 0.5)
    assert Q[0, 1] == 0.0 and Q[0, 3] == 0.0 and Q[2, 3] == 0.0


def test_constant_acceleration_by_hand_1d() -> None:
    # q = 20, dt = 1: Q = 20 * [[1/20, 1/8, 1/6], [1/8, 1/3, 1/2], [1/6, 1/2, 1]]
    ca = ConstantAcceleration(q=20.0, ndim=1)
    assert_allclose(ca.F(1.0), [[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    assert_allclose(
        ca.Q(1.0), [[1.0, 2.5, 20.0 / 6.0], [2.5, 20.0 / 3.0, 10.0], [20.0 / 6.0, 10.0, 20.0]]
    )
    assert ConstantAcceleration(1.0).dim == 6


def test_random_walk_by_hand() -> None:
    # q = 0.5 m^2/s over dt = 2 s: variance 1 m^2 per axis
    rw = RandomWalk(q=0.5)
    assert_allclose(rw.F(2.0), np.eye(2))
    assert_allclose(rw.Q(2.0), np.eye(2))


@pytest.mark.parametrize("dt", [0.01, 0.1, 1.0, 3.0])
def test_cv_and_ca_match_van_loan(dt: float) -> None:
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    F, Q = van_loan(A, np.diag([0.0, 0.7]), dt)
    cv = ConstantVelocity(0.7, ndim=1)
    assert_allclose(cv.F(dt), F, atol=1e-12)
    assert_allclose(cv.Q(dt), Q, rtol=1e-9, atol=1e-15)
    A3 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    F3, Q3 = van_loan(A3, np.diag([0.0, 0.0, 0.3]), dt)
    ca = ConstantAcceleration(0.3, ndim=1)
    assert_allclose(ca.F(dt), F3, atol=1e-12)
    assert_allclose(ca.Q(dt), Q3, rtol=1e-8, atol=1e-15)


@pytest.mark.parametrize("dt", [0.02, 0.1, 0.5, 2.0])
def test_nearly_stationary_is_exact_ornstein_uhlenbeck(dt: float) -> None:
    # dv = -v/tau dt + sqrt(2 s^2 / tau) dW, dx = v dt + sqrt(q_p) dW'
    tau, s, qp = 0.4, 0.08, 2e-3
    A = np.array([[0.0, 1.0], [0.0, -1.0 / tau]])
    F, Q = van_loan(A, np.diag([qp, 2.0 * s**2 / tau]), dt)
    ns = NearlyStationary(tau=tau, velocity_std=s, q_position=qp, ndim=1)
    assert_allclose(ns.F(dt), F, atol=1e-12)
    assert_allclose(ns.Q(dt), Q, rtol=1e-7, atol=1e-16)


def test_nearly_stationary_shares_the_cv_state_and_stops() -> None:
    ns, cv = NearlyStationary(tau=0.5), ConstantVelocity(1.0)
    assert ns.dim == cv.dim == 4
    # after 10 time constants the velocity has decayed by e^-10
    v = ns.F(5.0) @ np.array([0.0, 0.0, 1.0, -1.0])
    assert_allclose(v[2:], np.exp(-10.0) * np.array([1.0, -1.0]))
    # the position moves by tau (1 - e^-10) ~ 0.5 m, the integral of the decaying velocity
    assert v[0] == pytest.approx(0.5 * (1.0 - np.exp(-10.0)))


@pytest.mark.parametrize(
    "model",
    [ConstantVelocity(0.4), ConstantAcceleration(0.2, ndim=3), RandomWalk(0.1), NearlyStationary()],
)
def test_batched_forms_equal_single_steps(model) -> None:  # type: ignore[no-untyped-def]
    dts = np.array([0.0, 0.05, 0.1, 1.3])
    Fb, Qb = model.F_batch(dts), model.Q_batch(dts)
    assert Fb.shape == Qb.shape == (4, model.dim, model.dim)
    for k, dt in enumerate(dts):
        assert_allclose(Fb[k], model.F(float(dt)), rtol=0, atol=0)
        assert_allclose(Qb[k], model.Q(float(dt)), rtol=0, atol=0)
        assert np.linalg.eigvalsh(Qb[k]).min() >= -1e-15


def test_position_measurement() -> None:
    pm = PositionMeasurement(0.2)
    assert_allclose(pm.H, [[1, 0, 0, 0], [0, 1, 0, 0]])
    assert_allclose(pm.R, 0.04 * np.eye(2))  # a float is a standard deviation: 0.2^2
    pm6 = PositionMeasurement(np.diag([0.1, 0.3]), state_dim=6)
    assert pm6.H.shape == (2, 6) and pm6.R[1, 1] == 0.3
    assert isinstance(pm6, LinearMeasurement)


def test_linear_motion_ignores_dt_but_validates_it() -> None:
    lm = LinearMotion(np.eye(2), 0.1 * np.eye(2))
    assert_allclose(lm.F(3.0), np.eye(2))
    with pytest.raises(TimeOrderError, match="dt"):
        lm.Q(-1.0)


# -- bad input ----------------------------------------------------------------


def test_negative_dt_is_time_order_error() -> None:
    with pytest.raises(TimeOrderError, match="dt: expected a time step >= 0"):
        ConstantVelocity(1.0).F(-0.1)
    with pytest.raises(TimeOrderError, match="dt: expected time steps >= 0"):
        ConstantVelocity(1.0).F_batch(np.array([0.1, -0.2]))


def test_non_finite_and_badly_shaped_dt() -> None:
    with pytest.raises(NonFiniteError, match="dt"):
        ConstantVelocity(1.0).Q(float("nan"))
    with pytest.raises(ShapeError, match=r"dt: expected shape \(N,\)"):
        ConstantVelocity(1.0).F_batch(np.ones((3, 1)))


@pytest.mark.parametrize(
    ("factory", "exc", "field"),
    [
        (lambda: ConstantVelocity(-1.0), ValidationError, "q"),
        (lambda: ConstantVelocity(float("inf")), NonFiniteError, "q"),
        (lambda: ConstantVelocity(1.0, ndim=0), ValidationError, "ndim"),
        (lambda: NearlyStationary(tau=0.0), ValidationError, "tau"),
        (lambda: PositionMeasurement(np.eye(3)), ShapeError, "R"),
        (lambda: PositionMeasurement(np.array([[1.0, 2.0], [2.0, 1.0]])), ValidationError, "R"),
        (lambda: PositionMeasurement(0.0), ValidationError, "R"),
        (lambda: PositionMeasurement(0.1, state_dim=5), ValidationError, "state_dim"),
        (
            lambda: LinearMeasurement(np.ones((2, 4)), np.array([[1.0, 0.5], [0.0, 1.0]])),
            ValidationError,
            "R",
        ),
        (lambda: LinearMotion(np.eye(2), -np.eye(2)), ValidationError, "Q_matrix"),
        (lambda: LinearMotion(np.ones((2, 3)), np.eye(2)), ShapeError, "F_matrix"),
    ],
)
def test_bad_model_parameters(factory, exc, field) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(exc, match=field):
        factory()


@pytest.mark.parametrize("dt", [1e-9, 1e-7, 1e-5, 4e-4])
def test_nearly_stationary_q_at_tiny_dt_is_the_series_and_psd(dt: float) -> None:
    # For x = dt / tau << 1 the closed form cancels: Qxx = 2 s^2 tau^2 (x^3/3 - x^4/4 + ...)
    # (the Taylor series of the same integral, worked by hand), and with q_position = 0 the
    # 2 x 2 block must stay positive definite: det = s^4 tau^2 x^4 / 3 + O(x^5).
    tau, s = 0.5, 0.3
    ns = NearlyStationary(tau=tau, velocity_std=s, q_position=0.0, ndim=1)
    x = dt / tau
    Q = ns.Q(dt)
    assert Q[0, 0] == pytest.approx(2 * s**2 * tau**2 * (x**3 / 3 - x**4 / 4), rel=1e-9)
    assert np.linalg.det(Q) == pytest.approx(s**4 * tau**2 * x**4 / 3, rel=1e-3)
    assert np.linalg.eigvalsh(Q).min() > 0


def test_nearly_stationary_q_is_continuous_where_the_series_takes_over() -> None:
    ns = NearlyStationary(tau=0.5, velocity_std=0.3, q_position=0.0, ndim=1)
    below, above = ns.Q(0.5e-3 * (1 - 1e-9))[0, 0], ns.Q(0.5e-3 * (1 + 1e-9))[0, 0]
    assert below == pytest.approx(above, rel=1e-7)
