"""KalmanFilter and RTS: hand-computed 1-D steps, filterpy as the oracle, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter as FilterpyKF
from filterpy.kalman import rts_smoother
from numpy.testing import assert_allclose
from scipy.stats import multivariate_normal

from estimation.beliefs import Gaussian
from estimation.errors import NonFiniteError, ShapeError, TimeOrderError, ValidationError
from estimation.kalman import (
    ConstantAcceleration,
    ConstantVelocity,
    KalmanFilter,
    KalmanFilterBank,
    LinearMeasurement,
    LinearMotion,
    PositionMeasurement,
    RandomWalk,
    rts_smooth,
)


def one_d_filter(q: float, r: float) -> KalmanFilter:
    return KalmanFilter(LinearMotion([[1.0]], [[q]]), LinearMeasurement([[1.0]], [[r]]))


def test_two_hand_computed_1d_steps() -> None:
    kf = one_d_filter(q=1.0, r=2.0)
    b = Gaussian(np.array([0.0]), np.array([[1.0]]))
    # predict: x = 0, P = 1 + 1 = 2
    b = kf.predict(b, 1.0)
    assert b.mean[0] == 0.0 and b.cov[0, 0] == 2.0
    # update z = 1: S = 2 + 2 = 4, K = 2 / 4 = 0.5, x = 0 + 0.5 * (1 - 0) = 0.5,
    # Joseph: P = (1 - 0.5)^2 * 2 + 0.5^2 * 2 = 0.5 + 0.5 = 1
    res = kf.update_detailed(b, [1.0])
    assert res.S[0, 0] == 4.0 and res.gain[0, 0] == 0.5
    assert res.posterior.mean[0] == 0.5 and res.posterior.cov[0, 0] == 1.0
    # NIS = 1^2 / 4 = 0.25; log N(1; 0, 4) = -0.5 (log(2 pi) + log 4 + 0.25)
    assert res.nis == pytest.approx(0.25, rel=1e-15)
    assert res.log_likelihood == pytest.approx(-0.5 * (np.log(2 * np.pi) + np.log(4.0) + 0.25))
    # second step: predict P = 2, z = 2: K = 0.5, x = 0.5 + 0.5 * (2 - 0.5) = 1.25, P = 1
    b = kf.update(kf.predict(res.posterior, 1.0), [2.0])
    assert b.mean[0] == 1.25 and b.cov[0, 0] == 1.0


def test_hand_computed_random_walk_step() -> None:
    # 1-D random walk q = 0.25 m^2/s, dt = 4 s: P = 1 + 0.25 * 4 = 2
    # z = 3 with std 1 (R = 1): S = 3, K = 2/3, x = 0 + 2/3 * 3 = 2,
    # Joseph: (1/3)^2 * 2 + (2/3)^2 * 1 = 2/9 + 4/9 = 2/3
    kf = KalmanFilter(RandomWalk(0.25, ndim=1), PositionMeasurement(1.0, state_dim=1, ndim=1))
    b = kf.update(kf.predict(Gaussian(np.zeros(1), np.eye(1)), 4.0), [3.0])
    assert b.mean[0] == pytest.approx(2.0, rel=1e-15)
    assert b.cov[0, 0] == pytest.approx(2.0 / 3.0, rel=1e-15)


def test_hand_computed_cv_predict_1d() -> None:
    # CV q = 3, dt = 1, x = [1, 2], P = I: x- = [3, 2],
    # F P F^T = [[2, 1], [1, 1]], plus Q = [[1, 1.5], [1.5, 3]] -> [[3, 2.5], [2.5, 4]]
    kf = KalmanFilter(ConstantVelocity(3.0, ndim=1), PositionMeasurement(1.0, 2, ndim=1))
    b = kf.predict(Gaussian(np.array([1.0, 2.0]), np.eye(2)), 1.0)
    assert_allclose(b.mean, [3.0, 2.0])
    assert_allclose(b.cov, [[3.0, 2.5], [2.5, 4.0]], rtol=1e-15)


def _filterpy_twin(motion, meas, x0, P0) -> FilterpyKF:  # type: ignore[no-untyped-def]
    d, m = motion.dim, meas.H.shape[0]
    f = FilterpyKF(dim_x=d, dim_z=m)
    f.x, f.P = x0.reshape(d, 1).copy(), P0.copy()
    f.H, f.R = np.array(meas.H), np.array(meas.R)
    return f


@pytest.mark.parametrize(
    ("motion", "meas"),
    [
        (ConstantVelocity(0.8), PositionMeasurement(0.3)),
        (ConstantAcceleration(0.5), PositionMeasurement(np.array([[0.2, 0.05], [0.05, 0.1]]), 6)),
        (RandomWalk(0.3), PositionMeasurement(0.5, state_dim=2)),
    ],
)
def test_kf_matches_filterpy_on_a_sequence(motion, meas) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(7)
    d = motion.dim
    x0, P0 = rng.normal(size=d), np.eye(d) * 2.0
    ours = KalmanFilter(motion, meas)
    fp = _filterpy_twin(motion, meas, x0, P0)
    b = Gaussian(x0, P0)
    for k in range(60):
        dt = float(rng.uniform(0.02, 0.5))
        b = ours.predict(b, dt)
        fp.predict(F=motion.F(dt), Q=motion.Q(dt))
        assert_allclose(b.mean, fp.x.ravel(), rtol=0, atol=1e-9)
        assert_allclose(b.cov, fp.P, rtol=0, atol=1e-9)
        z = rng.normal(size=2) + b.mean[:2]
        R = None if k % 3 else np.diag(rng.uniform(0.01, 1.0, 2))
        b = ours.update(b, z, R=R)
        fp.update(z, R=R)
        assert_allclose(b.mean, fp.x.ravel(), rtol=0, atol=1e-9)
        assert_allclose(b.cov, fp.P, rtol=0, atol=1e-9)


def test_update_detailed_matches_scipy_and_filterpy() -> None:
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.2)
    kf = KalmanFilter(cv, pm)
    b = kf.predict(Gaussian(np.array([1.0, 2.0, 0.5, -0.5]), np.eye(4)), 0.1)
    z = np.array([1.3, 1.7])
    res = kf.update_detailed(b, z)
    fp = _filterpy_twin(cv, pm, b.mean, b.cov)
    fp.update(z)
    assert_allclose(res.innovation, fp.y.ravel(), atol=1e-12)
    assert_allclose(res.S, fp.S, atol=1e-12)
    assert_allclose(res.gain, fp.K, atol=1e-12)
    assert res.nis == pytest.approx(float(fp.mahalanobis) ** 2, rel=1e-10)
    expected = multivariate_normal(mean=b.mean[:2], cov=res.S).logpdf(z)
    assert res.log_likelihood == pytest.approx(expected, rel=1e-12)
    nu, S = kf.innovation(b, z)
    assert_allclose(nu, res.innovation) and assert_allclose(S, res.S)
    assert_allclose(kf.update(b, z).cov, res.posterior.cov, atol=1e-15)


def test_rts_matches_filterpy_rts_smoother() -> None:
    rng = np.random.default_rng(3)
    cv, pm = ConstantVelocity(0.6), PositionMeasurement(0.4)
    kf = KalmanFilter(cv, pm)
    T = 40
    dts = rng.uniform(0.05, 0.3, T)
    zs = np.cumsum(rng.normal(size=(T, 2)), axis=0)
    zs[[5, 17]] = np.nan  # two missed detections: predict only
    means, covs, _, _ = kf.filter(Gaussian(np.zeros(4), 10.0 * np.eye(4)), zs, dts)
    # filterpy convention: Fs[k], Qs[k] take step k to k + 1
    Fs = np.stack([cv.F(t) for t in np.append(dts[1:], 0.0)])
    Qs = np.stack([cv.Q(t) for t in np.append(dts[1:], 0.0)])
    xs_fp, Ps_fp, _, _ = rts_smoother(means.copy(), covs.copy(), Fs, Qs)
    xs, Ps = rts_smooth(means, covs, Fs, Qs)
    assert_allclose(xs, xs_fp, rtol=0, atol=1e-9)
    assert_allclose(Ps, Ps_fp, rtol=0, atol=1e-9)
    xs2, Ps2 = kf.smooth(means, covs, dts)
    assert_allclose(xs2, xs, atol=1e-12) and assert_allclose(Ps2, Ps, atol=1e-12)
    # the last step has no future: smoothed = filtered; earlier ones shrink
    assert_allclose(xs[-1], means[-1]) and assert_allclose(Ps[-1], covs[-1])
    assert np.all(np.trace(Ps, axis1=1, axis2=2) <= np.trace(covs, axis1=1, axis2=2) + 1e-12)


def test_filter_sequence_matches_step_by_step_and_skips_nan_rows() -> None:
    kf = KalmanFilter(ConstantVelocity(1.0), PositionMeasurement(0.5))
    prior = Gaussian(np.zeros(4), np.eye(4))
    zs = np.array([[1.0, 0.0], [np.nan, np.nan], [2.0, 0.5]])
    means, covs, pm, pc = kf.filter(prior, zs, 0.5)
    b1 = kf.update(kf.predict(prior, 0.5), zs[0])
    b2 = kf.predict(b1, 0.5)
    assert_allclose(means[1], b2.mean) and assert_allclose(covs[1], b2.cov)
    assert_allclose(pm[2], kf.predict(b2, 0.5).mean)
    assert_allclose(means[2], kf.update(kf.predict(b2, 0.5), zs[2]).mean)


def test_posterior_is_read_only_and_symmetric() -> None:
    kf = KalmanFilter(ConstantVelocity(1.0), PositionMeasurement(0.5))
    b = kf.update(kf.predict(Gaussian(np.zeros(4), np.eye(4)), 0.1), [0.3, 0.1])
    assert np.array_equal(b.cov, b.cov.T)
    with pytest.raises(ValueError):
        b.cov[0, 0] = 1.0


# -- bad input ----------------------------------------------------------------


@pytest.fixture
def cv_kf() -> KalmanFilter:
    return KalmanFilter(ConstantVelocity(1.0), PositionMeasurement(0.5))


@pytest.fixture
def belief() -> Gaussian:
    return Gaussian(np.zeros(4), np.eye(4))


def test_wrong_z_shape(cv_kf: KalmanFilter, belief: Gaussian) -> None:
    with pytest.raises(ShapeError, match=r"z: expected shape \(2,\), got \(3,\)"):
        cv_kf.update(belief, [1.0, 2.0, 3.0])


def test_nan_measurement(cv_kf: KalmanFilter, belief: Gaussian) -> None:
    with pytest.raises(NonFiniteError, match="z: expected finite"):
        cv_kf.update(belief, [np.nan, 0.0])


def test_negative_dt(cv_kf: KalmanFilter, belief: Gaussian) -> None:
    with pytest.raises(TimeOrderError, match="dt"):
        cv_kf.predict(belief, -0.01)


def test_belief_of_wrong_dimension(cv_kf: KalmanFilter) -> None:
    with pytest.raises(ShapeError, match="belief: expected a Gaussian of dimension 4"):
        cv_kf.predict(Gaussian(np.zeros(2), np.eye(2)), 0.1)
    with pytest.raises(ValidationError, match="belief"):
        cv_kf.predict((np.zeros(4), np.eye(4)), 0.1)  # type: ignore[arg-type]


def test_non_psd_covariance_is_rejected(cv_kf: KalmanFilter, belief: Gaussian) -> None:
    bad = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(ValidationError, match="cov: expected a positive semi-definite"):
        Gaussian(np.zeros(4), bad)
    with pytest.raises(ValidationError, match="R: expected a positive semi-definite"):
        cv_kf.update(belief, [0.0, 0.0], R=np.diag([1.0, -0.5]))


def test_measurement_of_other_state_dimension() -> None:
    with pytest.raises(ShapeError, match=r"measurement.H: expected shape \(m, 4\)"):
        KalmanFilter(ConstantVelocity(1.0), PositionMeasurement(0.1, state_dim=6))


def test_rts_bad_shapes() -> None:
    with pytest.raises(ShapeError, match="covs"):
        rts_smooth(np.zeros((3, 2)), np.zeros((3, 3, 3)), np.eye(2), np.eye(2))
    with pytest.raises(ShapeError, match="Fs"):
        rts_smooth(np.zeros((3, 2)), np.tile(np.eye(2), (3, 1, 1)), np.eye(3), np.eye(2))
    with pytest.raises(NonFiniteError, match="means"):
        rts_smooth(np.full((3, 2), np.nan), np.tile(np.eye(2), (3, 1, 1)), np.eye(2), np.eye(2))


def test_filter_sequence_bad_input(cv_kf: KalmanFilter, belief: Gaussian) -> None:
    with pytest.raises(NonFiniteError, match="zs"):
        cv_kf.filter(belief, np.array([[1.0, np.inf]]), 0.1)
    with pytest.raises(ShapeError, match="zs"):
        cv_kf.filter(belief, np.zeros((3, 3)), 0.1)
    with pytest.raises(TimeOrderError, match="dt"):
        cv_kf.filter(belief, np.zeros((2, 2)), np.array([0.1, -0.1]))


# -- review: contract breaks at the edge --------------------------------------------------


@pytest.mark.parametrize("dt", [None, "0.1", True, [0.1], 1j])
def test_dt_that_is_not_a_real_number_names_dt(cv_kf: KalmanFilter, belief: Gaussian, dt: object) -> None:
    # None used to raise a bare TypeError from float(); "0.1" was silently converted
    with pytest.raises(ValidationError, match=r"dt: expected a real number"):
        cv_kf.predict(belief, dt)  # type: ignore[arg-type]


def test_numpy_and_integer_dt_still_work(cv_kf: KalmanFilter, belief: Gaussian) -> None:
    ref = cv_kf.predict(belief, 1.0)
    for dt in (1, np.float32(1.0), np.int64(1), np.array(1.0)):
        assert_allclose(cv_kf.predict(belief, dt).cov, ref.cov, rtol=0, atol=0)  # type: ignore[arg-type]


def test_filter_and_smooth_reject_dts_of_the_wrong_length(cv_kf: KalmanFilter, belief: Gaussian) -> None:
    zs = np.zeros((5, 2))
    with pytest.raises(ShapeError, match=r"dts: expected shape \(5,\), got \(3,\)"):
        cv_kf.filter(belief, zs, [0.1, 0.1, 0.1])  # was a raw numpy broadcast ValueError
    means, covs, _, _ = cv_kf.filter(belief, zs, 0.1)
    with pytest.raises(ShapeError, match=r"dts: expected shape \(5,\), got \(2, 5\)"):
        cv_kf.smooth(means, covs, np.full((2, 5), 0.1))
    with pytest.raises(ValidationError, match=r"dts: expected a numeric array of real numbers, got str"):
        cv_kf.filter(belief, zs, ["0.1"] * 5)
    # one float, a (T,) array and a 0-d array give the same run
    a = cv_kf.filter(belief, zs, 0.1)[0]
    assert_allclose(cv_kf.filter(belief, zs, np.full(5, 0.1))[0], a, rtol=0, atol=0)
    assert_allclose(cv_kf.filter(belief, zs, np.array(0.1))[0], a, rtol=0, atol=0)


def test_text_is_not_a_number(cv_kf: KalmanFilter, belief: Gaussian) -> None:
    with pytest.raises(ValidationError, match=r"z: expected a numeric array of real numbers, got str"):
        cv_kf.update(belief, ["0", "0"])
    with pytest.raises(ValidationError, match=r"R: expected a numeric array of real numbers, got str"):
        cv_kf.update(belief, [0.0, 0.0], R="0.1")
    with pytest.raises(ValidationError, match=r"zs: expected a numeric array of real numbers"):
        cv_kf.filter(belief, [["0", "0"]], 0.1)
    with pytest.raises(ValidationError, match=r"q: expected a real number"):
        ConstantVelocity("0.5")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"mean: expected a numeric array of real numbers, got complex"):
        Gaussian([1j, 0.0], np.eye(2))  # type: ignore[arg-type]
    bank = KalmanFilterBank(ConstantVelocity(1.0), PositionMeasurement(0.5))
    with pytest.raises(ValidationError, match=r"dt: expected a real number"):
        bank.predict(np.zeros((1, 4)), np.eye(4)[None], None)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"dt: expected a numeric array of real numbers"):
        bank.predict(np.zeros((1, 4)), np.eye(4)[None], ["0.1"])
