"""Review round twelve: the Kalman core against filterpy and hand arithmetic (edge cases)."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter as FilterpyKF
from filterpy.kalman import MerweScaledSigmaPoints as FilterpyPoints
from numpy.testing import assert_allclose

from estimation.beliefs import Gaussian
from estimation.errors import (
    NegativeProbabilityError,
    NonFiniteError,
    NotStochasticError,
    ShapeError,
    ValidationError,
)
from estimation.kalman import (
    IMM,
    ConstantVelocity,
    ExtendedKalmanFilter,
    IMMBank,
    IMMBankState,
    KalmanFilter,
    KalmanFilterBank,
    LinearMeasurement,
    MerweScaledSigmaPoints,
    NearlyStationary,
    PositionMeasurement,
    Tracklet,
    UnscentedKalmanFilter,
    fit_motion_noise,
    one_step_scores,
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


# -- the closed-form 2x2 inverse of S at extreme scales -----------------------------------

Z = np.array([3.0, 4.0])


@pytest.mark.parametrize("variance", [1e156, 1e200])
def test_a_huge_prior_takes_the_measurement(variance: float) -> None:
    """The closed-form inverse of a 2x2 ``S`` divided by ``det = a d - b c``, which overflows to
    inf once the variances pass 1.3e154: the inverse, and so the gain, became 0 and the update
    returned the prior unchanged (mean 0, variance 1e156) without a word. filterpy
    (``np.linalg.inv``) takes the measurement: mean ``z``, variance ``R = 0.01``."""
    P = np.diag([variance, variance, 1.0, 1.0])
    pm = PositionMeasurement(0.1)
    fp = _filterpy_update(np.zeros(4), P, Z, pm.H, pm.R)
    assert_allclose(fp.x[:2], Z)  # the oracle itself
    post = KalmanFilter(ConstantVelocity(0.1), pm).update(Gaussian(np.zeros(4), P), Z)
    assert_allclose(post.mean, fp.x, rtol=1e-12)
    assert_allclose(post.cov, fp.P, rtol=1e-12, atol=1e-15)
    mean, cov = KalmanFilterBank(ConstantVelocity(0.1), pm).update(np.zeros((1, 4)), P[None], Z[None])
    assert_allclose(mean[0], fp.x, rtol=1e-12)
    assert_allclose(cov[0], fp.P, rtol=1e-12, atol=1e-15)


def test_a_very_large_prior_keeps_the_measurement_variance() -> None:
    """At variance 1e150 ``d / det`` is not ``1 / a`` to the last bit, so ``I - K H`` was 2e-16
    instead of 0 and the Joseph form's ``(I-KH) P (I-KH)^T`` added 4.9e118 to the posterior
    variance of the single filter. By hand (and filterpy): ``P^+_xx = P R / (P + R) = 0.01``."""
    P = np.diag([1e150, 1e150, 1.0, 1.0])
    pm = PositionMeasurement(0.1)
    post = KalmanFilter(ConstantVelocity(0.1), pm).update(Gaussian(np.zeros(4), P), Z)
    assert post.cov[0, 0] == pytest.approx(0.01, rel=1e-12)
    assert post.cov[1, 1] == pytest.approx(0.01, rel=1e-12)


def test_a_tiny_positive_definite_innovation_covariance_is_inverted() -> None:
    """``S = 2e-300 I`` is positive definite, but ``a d`` underflowed to 0 and the update raised
    "expected a positive-definite matrix, det 0". By hand (and filterpy), with P = R: the gain
    is 1/2, so the mean moves half way to ``z``."""
    tiny = 1e-150
    pm = PositionMeasurement(tiny)
    P = np.diag([tiny**2, tiny**2, 1.0, 1.0])
    z = np.array([tiny, 0.0])
    post = KalmanFilter(ConstantVelocity(0.1), pm).update(Gaussian(np.zeros(4), P), z)
    assert_allclose(post.mean[:2] / tiny, [0.5, 0.0], rtol=1e-12)
    mean, _ = KalmanFilterBank(ConstantVelocity(0.1), pm).update(np.zeros((1, 4)), P[None], z[None])
    assert_allclose(mean[0, :2] / tiny, [0.5, 0.0], rtol=1e-12)


def test_an_ordinary_update_is_unchanged() -> None:
    """Control: an ordinary correlated ``S`` gives filterpy's posterior (single filter and bank)."""
    P = np.array([[2.0, 0.4, 0.3, 0.0], [0.4, 1.0, 0.0, 0.2], [0.3, 0.0, 1.0, 0.1], [0.0, 0.2, 0.1, 1.0]])
    R = np.array([[0.04, 0.01], [0.01, 0.09]])
    pm = PositionMeasurement(R)
    fp = _filterpy_update(np.ones(4), P, Z, pm.H, pm.R)
    post = KalmanFilter(ConstantVelocity(0.1), pm).update(Gaussian(np.ones(4), P), Z)
    assert_allclose(post.mean, fp.x, rtol=1e-14)
    assert_allclose(post.cov, fp.P, rtol=1e-13, atol=1e-15)
    mean, cov = KalmanFilterBank(ConstantVelocity(0.1), pm).update(np.ones((1, 4)), P[None], Z[None])
    assert_allclose(mean[0], fp.x, rtol=1e-14)
    assert_allclose(cov[0], fp.P, rtol=1e-13, atol=1e-15)


def test_a_singular_innovation_covariance_is_still_refused() -> None:
    """Control: a singular ``S`` (P of rank 1 in the position block, R = 0) is refused by both
    closed forms, as before."""
    pm = LinearMeasurement(np.eye(2, 4), np.zeros((2, 2)))
    P = np.zeros((4, 4))
    P[:2, :2] = 1.0
    with pytest.raises(ValidationError, match=r"S: expected a positive-definite"):
        KalmanFilter(ConstantVelocity(0.1), pm).update(Gaussian(np.zeros(4), P), Z)
    with pytest.raises(ValidationError, match=r"S: expected positive-definite"):
        KalmanFilterBank(ConstantVelocity(0.1), pm).update(np.zeros((1, 4)), P[None], Z[None])


# -- a user's own measurement model: H ------------------------------------------------------


class _UserMeasurement:
    """A measurement model of the user's own (the MeasurementModel protocol): ``H`` as given."""

    def __init__(self, H: object) -> None:
        self.H = H
        self.R = 0.01 * np.eye(2)


@pytest.mark.parametrize(
    ("H", "error", "match"),
    [
        (np.array([[np.nan, 0, 0, 0], [0, 1, 0, 0.0]]), NonFiniteError, r"measurement.H: expected finite"),
        (np.array([[np.inf, 0, 0, 0], [0, 1, 0, 0.0]]), NonFiniteError, r"measurement.H: expected finite"),
        ([["1", "0", "0", "0"], ["0", "1", "0", "0"]], ValidationError, r"measurement.H: .*got str"),
        (np.eye(2, 4) + 1j, ValidationError, r"measurement.H: .*got complex"),
    ],
)
def test_a_user_measurement_matrix_is_checked(H: object, error: type, match: str) -> None:
    """``measurement_parts`` checked a user model's ``R`` (finite, PSD) but read ``H`` with
    ``np.asarray(dtype=float)``: a complex ``H`` lost its imaginary part (a ComplexWarning) and
    text was parsed, both filtering on; a NaN ``H`` was accepted and the first update raised
    "S: expected a positive-definite matrix, got variances nan" (naming S, not H)."""
    for cls in (KalmanFilter, KalmanFilterBank):
        with pytest.raises(error, match=match):
            cls(ConstantVelocity(0.1), _UserMeasurement(H))  # type: ignore[arg-type]


def test_a_user_measurement_matrix_that_is_right_works() -> None:
    """Control: a user model with a float ``H = [I 0]`` and R = 0.01 I: from P = I, z = (1, 1),
    by hand x = 1 / 1.01 on both axes."""
    post = KalmanFilter(ConstantVelocity(0.1), _UserMeasurement(np.eye(2, 4))).update(  # type: ignore[arg-type]
        Gaussian(np.zeros(4), np.eye(4)), [1.0, 1.0]
    )
    assert_allclose(post.mean, [1 / 1.01, 1 / 1.01, 0.0, 0.0], rtol=1e-14)


# -- KalmanFilterBank.log_likelihood on a singular or indefinite S -------------------------


def test_bank_log_likelihood_names_a_singular_innovation_covariance() -> None:
    """``log_likelihood`` solved with ``np.linalg.solve`` unguarded: a singular ``S`` (P = 0,
    R = 0) raised numpy's bare ``LinAlgError: Singular matrix``, where ``mahalanobis2`` and
    ``update_with_log_likelihood`` of the same bank raise ValidationError."""
    bank = KalmanFilterBank(ConstantVelocity(0.1), LinearMeasurement(np.eye(2, 4), np.zeros((2, 2))))
    with pytest.raises(ValidationError, match=r"cov: innovation covariance S is singular"):
        bank.log_likelihood(np.zeros((1, 4)), np.zeros((1, 4, 4)), [[1.0, 1.0]])


def test_bank_log_likelihood_refuses_an_indefinite_innovation_covariance() -> None:
    """A covariance from outside with the position block ``[[1, 2], [2, 1]]`` (eigenvalues 3 and
    -1; the bank does not eigen-check its inputs) gives ``det S = -3``; ``slogdet``'s sign was
    dropped and a finite "log-likelihood" ``-(log 2 pi) - log(3)/2 - nis/2`` came back for a
    density that does not exist."""
    bank = KalmanFilterBank(ConstantVelocity(0.1), LinearMeasurement(np.eye(2, 4), np.zeros((2, 2))))
    P = np.eye(4)[None].copy()
    P[0, :2, :2] = [[1.0, 2.0], [2.0, 1.0]]
    with pytest.raises(ValidationError, match=r"not positive definite for 1 track"):
        bank.log_likelihood(np.zeros((1, 4)), P, [[1.0, 0.0]])


def test_bank_log_likelihood_is_scipys() -> None:
    """Control: per track ``log N(z_n; H x_n, H P_n H^T + R)`` equals
    ``scipy.stats.multivariate_normal.logpdf``, and an empty bank gives ``(0,)``."""
    from scipy.stats import multivariate_normal

    rng = np.random.default_rng(12)
    pm = PositionMeasurement(np.array([[0.04, 0.01], [0.01, 0.09]]))
    bank = KalmanFilterBank(ConstantVelocity(0.3), pm)
    A = rng.normal(size=(5, 4, 4))
    P = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(4)
    x, z = rng.normal(size=(5, 4)), rng.normal(size=(5, 2))
    expected = [multivariate_normal(x[n, :2], P[n, :2, :2] + pm.R).logpdf(z[n]) for n in range(5)]
    assert_allclose(bank.log_likelihood(x, P, z), expected, rtol=1e-13)
    assert bank.log_likelihood(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 2))).shape == (0,)


# -- IMM / IMMBank: an assigned mode transition matrix -------------------------------------

T_COLUMN = np.array([[0.95, 0.1], [0.05, 0.9]])  # T[i, j] = P(mode i | previous mode j)


def _imms() -> tuple[IMM, IMMBank]:
    models = [ConstantVelocity(0.5), NearlyStationary()]
    return IMM(models, T_COLUMN, PositionMeasurement(0.1)), IMMBank(models, T_COLUMN, PositionMeasurement(0.1))


def test_an_assigned_row_stochastic_transition_is_refused() -> None:
    """The constructor refuses a row-stochastic matrix (filterpy's ``M = T^T``) with
    NotStochasticError, but ``imm.transition`` was a plain attribute: assigning ``T^T`` was
    taken, and from mu = (0.5, 0.5) the predicted mode probabilities came out (0.5, 0.5)
    (``T^T mu`` renormalised) instead of the column-stochastic ``T mu = (0.525, 0.475)``."""
    for est in _imms():
        with pytest.raises(NotStochasticError, match=r"transition: expected a column-stochastic"):
            est.transition = T_COLUMN.T
        with pytest.raises(NegativeProbabilityError, match=r"transition"):
            est.transition = np.array([[1.1, 0.0], [-0.1, 1.0]])
        with pytest.raises(ShapeError, match=r"transition"):
            est.transition = np.eye(3)
        assert_allclose(est.transition, T_COLUMN)  # unchanged by the refused assignments


def test_an_assigned_column_stochastic_transition_is_used() -> None:
    """Control: a valid new ``T`` is used: by hand ``T mu`` with ``T = [[0.8, 0.3], [0.2, 0.7]]``
    and mu = (0.5, 0.5) is (0.55, 0.45), for the single IMM and the bank."""
    imm, bank = _imms()
    T_new = np.array([[0.8, 0.3], [0.2, 0.7]])
    imm.transition = T_new
    bank.transition = T_new
    pred = imm.predict(imm.initial(Gaussian(np.zeros(4), np.eye(4)), [0.5, 0.5]), 0.1)
    assert_allclose(pred.probs, [0.55, 0.45], rtol=1e-14)
    state = bank.predict(bank.initial(np.zeros((1, 4)), np.eye(4)[None], [0.5, 0.5]), 0.1)
    assert_allclose(state.probs[0], [0.55, 0.45], rtol=1e-14)


def test_an_assigned_transition_as_a_list_works() -> None:
    """The constructor takes a nested list; assigned to ``IMMBank.transition`` one was kept as a
    list and the next ``predict`` raised ``AttributeError: 'list' object has no attribute 'T'``.
    By hand ``T mu`` = (0.55, 0.45) as above; the stored matrix is a read-only float array."""
    _, bank = _imms()
    bank.transition = [[0.8, 0.3], [0.2, 0.7]]
    state = bank.predict(bank.initial(np.zeros((1, 4)), np.eye(4)[None], [0.5, 0.5]), 0.1)
    assert_allclose(state.probs[0], [0.55, 0.45], rtol=1e-14)
    assert not bank.transition.flags.writeable


# -- IMMBankState.take ----------------------------------------------------------------------


def _state3() -> IMMBankState:
    rng = np.random.default_rng(3)
    probs = [[0.2, 0.8], [0.5, 0.5], [0.9, 0.1]]
    return IMMBankState(rng.normal(size=(3, 2, 4)), np.tile(np.eye(4), (3, 2, 1, 1)), probs)


def test_take_of_an_empty_list_is_an_empty_state() -> None:
    """``take([])`` (an empty list of indices, "array_like of int, shape (K,)" with K = 0, what
    a list comprehension of surviving tracks gives) raised numpy's bare ``IndexError: arrays
    used as indices must be of integer (or boolean) type``: ``np.asarray([])`` is float."""
    empty = _state3().take([])
    assert empty.means.shape == (0, 2, 4) and empty.covs.shape == (0, 2, 4, 4)
    assert empty.probs.shape == (0, 2)


@pytest.mark.parametrize(
    ("index", "error", "match"),
    [
        (1, ShapeError, r"index: expected a 1-D array of track indices, got shape \(\)"),
        ([0.0, 1.0], ValidationError, r"index: expected integer track indices, got float64"),
        ([0, 3], ValidationError, r"index: expected track indices in \[-3, 3\), got 0 .. 3"),
    ],
)
def test_take_names_a_bad_index(index: object, error: type, match: str) -> None:
    """A scalar index returned a malformed state (``probs`` of shape ``(r,)``, no track axis; the
    next IMMBank step failed on it); float or out-of-range indices raised numpy's bare
    IndexError."""
    with pytest.raises(error, match=match):
        _state3().take(index)  # type: ignore[arg-type]


def test_take_with_indices_and_masks_is_numpys() -> None:
    """Control: integer (repeated, negative) indices and a boolean mask select numpy's rows."""
    s = _state3()
    for index in ([2, 0, 0, -1], np.array([True, False, True])):
        t = s.take(index)
        assert_allclose(t.means, s.means[np.asarray(index)])
        assert_allclose(t.probs, s.probs[np.asarray(index)])


# -- EKF / UKF: a bearing across +-pi (residual_z, z_mean_fn) ----------------------------


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _f_cv(x: np.ndarray, dt: float) -> np.ndarray:
    return np.array([x[0] + dt * x[2], x[1] + dt * x[3], x[2], x[3]])


def _F_cv(x: np.ndarray, dt: float) -> np.ndarray:
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def _h_rb(x: np.ndarray) -> np.ndarray:
    return np.array([np.hypot(x[0], x[1]), np.arctan2(x[1], x[0])])


def _H_rb(x: np.ndarray) -> np.ndarray:
    r2 = x[0] ** 2 + x[1] ** 2
    r = np.sqrt(r2)
    return np.array([[x[0] / r, x[1] / r, 0.0, 0.0], [-x[1] / r2, x[0] / r2, 0.0, 0.0]])


def _residual_rb(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.asarray(a, dtype=float) - b
    d[1] = _wrap(d[1])
    return d


def _mean_rb(Z: np.ndarray, Wm: np.ndarray) -> np.ndarray:
    return np.array([Wm @ Z[:, 0], np.arctan2(Wm @ np.sin(Z[:, 1]), Wm @ np.cos(Z[:, 1]))])


Q_RB = ConstantVelocity(0.01).Q(0.1)
R_RB = np.diag([0.05**2, 0.02**2])
X0_RB = np.array([-5.0, -0.3, 0.0, 1.0])  # behind the sensor, crossing the bearing +-pi
P0_RB = 0.05 * np.eye(4)


def _bearing_scans() -> list[np.ndarray]:
    rng = np.random.default_rng(4)
    truth, zs = X0_RB.copy(), []
    for _ in range(20):
        truth = _f_cv(truth, 0.1)
        z = _h_rb(truth) + rng.normal(size=2) * [0.05, 0.02]
        z[1] = _wrap(z[1])
        zs.append(z)
    return zs


def test_ukf_with_an_angle_residual_matches_filterpy_across_pi() -> None:
    """A target 5 m behind the sensor whose bearing crosses +-pi: with ``residual_z`` (the bearing
    wrapped) and ``z_mean_fn`` (circular mean) the UKF equals filterpy's
    ``UnscentedKalmanFilter(residual_z=..., z_mean_fn=...)`` over 20 scans (filterpy made to
    redraw its sigma points before the update, as this UKF does). The UKF had no such
    arguments: the plain ``z - z_hat`` and ``Wm @ Z`` were its only form (docs: "What is
    missing")."""
    from filterpy.kalman import UnscentedKalmanFilter as FilterpyUKF

    points = FilterpyPoints(4, alpha=1.0, beta=2.0, kappa=0.0)
    fp = FilterpyUKF(4, 2, 0.1, _h_rb, _f_cv, points, residual_z=_residual_rb, z_mean_fn=_mean_rb)
    fp.x, fp.P, fp.Q, fp.R = X0_RB.copy(), P0_RB.copy(), Q_RB.copy(), R_RB.copy()
    ukf = UnscentedKalmanFilter(_f_cv, _h_rb, Q_RB, R_RB, 4, alpha=1.0, residual_z=_residual_rb, z_mean_fn=_mean_rb)
    b = Gaussian(X0_RB, P0_RB)
    for z in _bearing_scans():
        b = ukf.predict(b, 0.1)
        fp.predict()
        fp.sigmas_f = points.sigma_points(fp.x, fp.P)
        fp.update(z)
        b = ukf.update(b, z)
        assert_allclose(b.mean, fp.x, rtol=0, atol=1e-11)
        assert_allclose(b.cov, fp.P, rtol=0, atol=1e-11)
    assert np.all(np.abs(b.mean[:2] - [-5.0, 1.7]) < 0.1)  # the truth after 20 scans


def test_ekf_with_an_angle_residual_matches_filterpy_across_pi() -> None:
    """The same scans through the EKF with ``residual_z`` equal filterpy's
    ``ExtendedKalmanFilter.update(z, HJacobian, Hx, residual=...)``."""
    from filterpy.kalman import ExtendedKalmanFilter as FilterpyEKF

    fp = FilterpyEKF(4, 2)
    fp.x, fp.P, fp.Q, fp.R, fp.F = X0_RB.copy(), P0_RB.copy(), Q_RB, R_RB, _F_cv(X0_RB, 0.1)
    ekf = ExtendedKalmanFilter(_f_cv, _F_cv, _h_rb, _H_rb, Q_RB, R_RB, 4, residual_z=_residual_rb)
    b = Gaussian(X0_RB, P0_RB)
    for z in _bearing_scans():
        b = ekf.update(ekf.predict(b, 0.1), z)
        fp.predict()
        fp.update(z, _H_rb, _h_rb, residual=_residual_rb)
        assert_allclose(b.mean, fp.x, rtol=0, atol=1e-12)
        assert_allclose(b.cov, fp.P, rtol=0, atol=1e-12)


def test_one_update_across_pi_moves_by_the_wrapped_residual() -> None:
    """By hand, one update: prior bearing pi - 0.01, measured -pi + 0.01, so the wrapped
    residual is (0, +0.02 rad). With the position covariance chosen so that H P H^T = R (H the
    range-bearing Jacobian's position block, invertible here) the gain is ``K = H^-1 / 2``, so the
    position moves by ``H^-1 (0, 0.01)`` (0.05 m across the line of sight) and the velocity,
    uncorrelated, not at all. The plain ``z - h(x)`` residual, -2 pi + 0.02, moved it 15.7 m."""
    x = np.array([5.0 * np.cos(np.pi - 0.01), 5.0 * np.sin(np.pi - 0.01), 0.0, 0.0])
    Hx = _H_rb(x)
    P = np.zeros((4, 4))
    P[:2, :2] = np.linalg.pinv(Hx[:, :2]) @ R_RB @ np.linalg.pinv(Hx[:, :2]).T  # H P H^T = R
    P[2, 2] = P[3, 3] = 1.0
    ekf = ExtendedKalmanFilter(_f_cv, _F_cv, _h_rb, _H_rb, Q_RB, R_RB, 4, residual_z=_residual_rb)
    post = ekf.update(Gaussian(x, P), [5.0, -np.pi + 0.01])
    assert_allclose(post.mean[:2], x[:2] + np.linalg.solve(Hx[:, :2], [0.0, 0.01]), rtol=0, atol=1e-12)
    assert_allclose(post.mean[2:], 0.0, atol=1e-15)


def test_a_residual_of_the_wrong_shape_is_named() -> None:
    """``residual_z`` returning a scalar is a ShapeError naming it."""
    ekf = ExtendedKalmanFilter(_f_cv, _F_cv, _h_rb, _H_rb, Q_RB, R_RB, 4, residual_z=lambda a, b: 0.0)
    with pytest.raises(ShapeError, match=r"residual_z\(a, b\): expected shape \(2,\)"):
        ekf.update(Gaussian(X0_RB, P0_RB), [5.0, 3.0])
    ukf = UnscentedKalmanFilter(_f_cv, _h_rb, Q_RB, R_RB, 4, residual_z=lambda a, b: 0.0)
    with pytest.raises(ShapeError, match=r"residual_z\(a, b\)"):
        ukf.update(Gaussian(X0_RB, P0_RB), [5.0, 3.0])


# -- fitting: scalar arguments that are no numbers ------------------------------------------


def _tracklets() -> list[Tracklet]:
    return [Tracklet([0.0, 0.1, 0.2], [[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])]


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"measurement_std": "0.1"}, r"measurement_std: expected a real number, got str"),
        ({"measurement_std": None}, r"measurement_std: expected a real number, got NoneType"),
        ({"initial_velocity_std": True}, r"initial_velocity_std: expected a real number, got bool"),
        ({"switch_rate": "1"}, r"switch_rate: expected a real number, got str"),
        ({"measurement_std": np.array([0.1, 0.2])}, r"measurement_std: expected a real number"),
    ],
)
def test_one_step_scores_names_a_scalar_that_is_no_number(kw: dict[str, object], match: str) -> None:
    """``one_step_scores`` compared its scalars with ``>`` directly: a string or None raised a
    bare TypeError, an array numpy's "truth value ... is ambiguous" ValueError, and True
    was taken as 1 m/s."""
    args: dict[str, object] = {"measurement_std": 0.1, "stationary": NearlyStationary(), **kw}
    with pytest.raises(ValidationError, match=match):
        one_step_scores(_tracklets(), ConstantVelocity(0.3), **args)  # type: ignore[arg-type]


def test_fit_and_gate_coverage_name_a_scalar_that_is_no_number() -> None:
    """``fit_motion_noise(q0="0.3")`` and ``gate_coverage("0.5")`` raised bare TypeErrors."""
    with pytest.raises(ValidationError, match=r"q0: expected a real number, got str"):
        fit_motion_noise(_tracklets(), q0="0.3")  # type: ignore[arg-type]
    scores = one_step_scores(_tracklets(), ConstantVelocity(0.3), 0.1)
    with pytest.raises(ValidationError, match=r"probability: expected a real number, got str"):
        scores.gate_coverage("0.5")  # type: ignore[arg-type]


def test_one_step_scores_takes_numpy_and_integer_scalars() -> None:
    """Control: ``np.float32(0.1)`` and the int ``1`` are numbers; by hand, the first step from
    rest at z_0 = 0 with dt = 0.1, q = 0.3, sigma_v = 0.8 and sigma_r = 1 has
    S = 2 sigma_r^2 + sigma_v^2 dt^2 + q dt^3 / 3 per axis, z_1 - z_0 = (0.1, 0)."""
    s = 2.0 + 0.64 * 0.01 + 0.3 * 0.001 / 3.0
    expected = -np.log(2.0 * np.pi * s) - 0.5 * 0.01 / s
    scores = one_step_scores(_tracklets(), ConstantVelocity(0.3), 1)
    assert scores.log_likelihood[0] == pytest.approx(expected, rel=1e-12)
    assert np.all(np.isfinite(one_step_scores(_tracklets(), ConstantVelocity(0.3), np.float32(0.1)).nis))


# -- the UKF at UTM coordinates: the size of the documented rounding error ------------------


def _ukf_worst_error_in_std(offset: float, alpha: float = 1e-3) -> float:
    """Largest |UKF - filterpy KF| / KF std over 30 steps of a linear CV model at ``offset``."""
    rng = np.random.default_rng(3)
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.01)
    H = np.array(pm.H)
    ukf = UnscentedKalmanFilter(lambda x, dt: cv.F(dt) @ x, lambda x: H @ x, cv.Q, pm.R, 4, alpha=alpha)
    x0, P0 = np.array([offset, offset, 1.0, 0.0]), np.diag([1.0, 1.0, 0.5, 0.5])
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.F, kf.Q, kf.H, kf.R = x0.copy(), P0.copy(), cv.F(0.1), cv.Q(0.1), H, np.array(pm.R)
    b, worst = Gaussian(x0, P0), 0.0
    for _ in range(30):
        z = x0[:2] + rng.normal(size=2) * 0.01
        b = ukf.update(ukf.predict(b, 0.1), z)
        kf.predict()
        kf.update(z)
        worst = max(worst, float(np.max(np.abs(b.mean - kf.x) / np.sqrt(np.diag(kf.P)))))
    return worst


def test_ukf_rounding_at_utm_coordinates_is_the_documented_size() -> None:
    """docs/concepts/kalman.md said the default-alpha UKF is "about 2 standard deviations off" the
    Kalman filter at 5e6 m after 30 steps, 2e-4 at 1e3 m, and 1e-4 with alpha = 1: measured
    against filterpy's KalmanFilter (filterpy's own UKF gives the same numbers) the errors are
    0.06, 1.4e-5 and 2e-7 standard deviations; the page says so now. This pins the sizes
    (within a factor of about 3), not a code change."""
    assert 0.02 < _ukf_worst_error_in_std(5e6) < 0.2
    assert 4e-6 < _ukf_worst_error_in_std(1e3) < 5e-5
    assert _ukf_worst_error_in_std(5e6, alpha=1.0) < 1e-6


def test_an_ordinary_innovation_covariance_is_inverted_by_the_plain_closed_form_bit_for_bit() -> None:
    """The overflow guard must not move ordinary results (benchmarks and the demo are compared
    to the digit across commits): for variances well inside float64's range the inverse is the
    textbook ``[[d, -b], [-c, a]] / (a d - b c)``, bit for bit, single and batched."""
    from estimation.kalman._common import inv_spd_batch, inv_spd_small

    rng = np.random.default_rng(12)
    A = rng.normal(size=(500, 2, 2)) * 10 ** rng.uniform(-6, 6, size=(500, 1, 1))
    S = A @ A.transpose(0, 2, 1) + 1e-3 * np.eye(2)
    a, b, c, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1]
    det = a * d - b * c
    inv_det = 1.0 / det
    batch = np.stack([np.stack([d * inv_det, -b * inv_det], -1), np.stack([-c * inv_det, a * inv_det], -1)], -2)
    assert np.array_equal(inv_spd_batch(S), batch)
    for n in range(0, 500, 25):
        an, bn, cn, dn = S[n].ravel().tolist()
        dt = an * dn - bn * cn
        assert np.array_equal(inv_spd_small(S[n]), np.array([[dn / dt, -bn / dt], [-cn / dt, an / dt]]))


def test_variances_whose_product_underflows_are_scaled_whatever_the_larger_one() -> None:
    """diag(1e-300, 1e-99): the larger variance lies in the ordinary range, but a d = 1e-399
    underflows to 0 and the plain closed form refused the positive-definite S. By hand, the
    inverse of a diagonal matrix is the diagonal of reciprocals: diag(1e300, 1e99)."""
    from estimation.kalman._common import inv_spd_batch, inv_spd_small

    S = np.diag([1e-300, 1e-99])
    assert_allclose(inv_spd_small(S), np.diag([1e300, 1e99]), rtol=1e-14)
    assert_allclose(inv_spd_batch(S[None])[0], np.diag([1e300, 1e99]), rtol=1e-14)
