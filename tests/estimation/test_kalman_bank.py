"""KalmanFilterBank: equals N single filters, stays PSD over 10^5 steps, gating, bad input."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.spatial.distance import mahalanobis
from scipy.stats import multivariate_normal

from estimation.beliefs import Gaussian
from estimation.errors import NonFiniteError, ShapeError, TimeOrderError, ValidationError
from estimation.kalman import (
    ConstantAcceleration,
    ConstantVelocity,
    KalmanFilter,
    KalmanFilterBank,
    LinearMeasurement,
    NearlyStationary,
    PositionMeasurement,
    RandomWalk,
)

EPS = np.finfo(float).eps


def random_state(rng: np.random.Generator, n: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    A = rng.normal(size=(n, d, d))
    return rng.normal(size=(n, d)), A @ A.transpose(0, 2, 1) + 0.1 * np.eye(d)


MODELS = {
    "cv": (ConstantVelocity(0.7), PositionMeasurement(0.3)),
    "ca": (ConstantAcceleration(0.4), PositionMeasurement(np.diag([0.1, 0.2]), state_dim=6)),
    "rw": (RandomWalk(0.2), PositionMeasurement(0.5, state_dim=2)),
    # a general H (not a selection of state entries) exercises the matmul path
    "ns_general_H": (
        NearlyStationary(),
        LinearMeasurement([[1.0, 0.5, 0.0, 0.1], [0.0, 1.0, 0.2, 0.0], [0.3, 0.0, 0.0, 1.0]], 0.2),
    ),
}


@settings(max_examples=25, deadline=None)
@given(
    name=st.sampled_from(sorted(MODELS)),
    n=st.integers(1, 12),
    seed=st.integers(0, 2**32 - 1),
    shared_dt=st.booleans(),
    per_track_R=st.booleans(),
)
def test_bank_equals_n_single_filters(
    name: str, n: int, seed: int, shared_dt: bool, per_track_R: bool
) -> None:
    motion, meas = MODELS[name]
    rng = np.random.default_rng(seed)
    d, m = motion.dim, meas.H.shape[0]
    bank, kf = KalmanFilterBank(motion, meas), KalmanFilter(motion, meas)
    mean, cov = random_state(rng, n, d)
    beliefs = [Gaussian(mean[i], cov[i]) for i in range(n)]
    for _ in range(3):
        dt = float(rng.uniform(0, 0.5)) if shared_dt else rng.uniform(0.0, 0.5, n)
        pmask, umask = rng.random(n) < 0.7, rng.random(n) < 0.6
        z = rng.normal(size=(n, m))
        z[~umask] = np.nan  # tracks without a detection may carry NaN rows
        R = None
        if per_track_R:
            B = rng.normal(size=(n, m, m))
            R = B @ B.transpose(0, 2, 1) + 0.05 * np.eye(m)
        mean, cov = bank.predict(mean, cov, dt, pmask)
        mean, cov = bank.update(mean, cov, z, umask, R)
        for i in range(n):
            if pmask[i]:
                beliefs[i] = kf.predict(beliefs[i], dt if shared_dt else float(dt[i]))
            if umask[i]:
                beliefs[i] = kf.update(beliefs[i], z[i], None if R is None else R[i])
        for i in range(n):
            assert_allclose(mean[i], beliefs[i].mean, rtol=1e-9, atol=1e-9)
            assert_allclose(cov[i], beliefs[i].cov, rtol=1e-9, atol=1e-9)
        assert np.array_equal(cov, cov.transpose(0, 2, 1))


def test_masked_out_tracks_pass_through_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    bank = KalmanFilterBank(ConstantVelocity(1.0), PositionMeasurement(0.2))
    mean, cov = random_state(rng, 5, 4)
    mask = np.array([True, False, True, False, False])
    m2, P2 = bank.predict(mean, cov, 0.3, mask)
    m3, P3 = bank.update(m2, P2, rng.normal(size=(5, 2)), mask)
    assert np.array_equal(m3[~mask], mean[~mask]) and np.array_equal(P3[~mask], cov[~mask])
    assert not np.allclose(m3[mask], mean[mask])


def _assert_symmetric_psd(P: np.ndarray) -> None:
    assert np.array_equal(P, P.transpose(0, 2, 1))
    ev = np.linalg.eigvalsh(P)
    # eigvalsh itself is accurate to ~d * eps * ||P||; anything below that is rounding
    assert np.all(ev.min(axis=1) >= -4 * EPS * ev.max(axis=1)), ev.min(axis=1)


def test_covariances_stay_symmetric_psd_over_1e5_steps_extreme_noise() -> None:
    # Per-track dt in {1e-4 s, 100 s} with q = 1 gives Q from q dt^3/3 = 3e-13 to 1e6; R has
    # a 1e-12 axis and a 1e6 axis, so every track mixes tiny and huge noise (condition ~1e18).
    bank = KalmanFilterBank(
        ConstantVelocity(1.0), LinearMeasurement(np.eye(2, 4), np.diag([1e-12, 1e6]))
    )
    rng = np.random.default_rng(11)
    dts = np.array([1e-4, 1e-4, 100.0, 100.0, 1e-4, 100.0])
    n = dts.size
    mean, cov = np.zeros((n, 4)), np.tile(np.diag([1e6, 1e-12, 1.0, 1e6]), (n, 1, 1))
    for k in range(100_000):
        mean, cov = bank.predict(mean, cov, dts)
        mean, cov = bank.update(mean, cov, rng.normal(size=(n, 2)))
        if k % 5000 == 0:
            _assert_symmetric_psd(cov)
    _assert_symmetric_psd(cov)
    assert np.isfinite(mean).all()


@settings(max_examples=8, deadline=None)
@given(
    log_q=st.floats(-12, 6),
    log_r=st.lists(st.floats(-12, 6), min_size=2, max_size=2),
    dt=st.floats(1e-3, 10.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_psd_property_for_random_noise_scales(
    log_q: float, log_r: list[float], dt: float, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    R = np.diag(10.0 ** np.array(log_r))
    bank = KalmanFilterBank(ConstantVelocity(10.0**log_q), LinearMeasurement(np.eye(2, 4), R))
    mean, cov = random_state(rng, 4, 4)
    for _ in range(2000):
        mean, cov = bank.predict(mean, cov, dt)
        mean, cov = bank.update(mean, cov, rng.normal(size=(4, 2)))
    _assert_symmetric_psd(cov)


def test_innovation_loglik_and_mahalanobis_against_scipy() -> None:
    rng = np.random.default_rng(5)
    meas = PositionMeasurement(0.4)
    bank = KalmanFilterBank(ConstantVelocity(1.0), meas)
    mean, cov = random_state(rng, 3, 4)
    z = rng.normal(size=(3, 2))
    nu, S = bank.innovation(mean, cov, z)
    ll = bank.log_likelihood(mean, cov, z)
    Z = rng.normal(size=(5, 2))
    D2 = bank.mahalanobis2(mean, cov, Z)
    assert D2.shape == (3, 5)
    for i in range(3):
        Si = cov[i, :2, :2] + meas.R
        assert_allclose(S[i], Si, rtol=1e-14)
        assert_allclose(nu[i], z[i] - mean[i, :2], rtol=1e-14)
        assert ll[i] == pytest.approx(multivariate_normal(mean[i, :2], Si).logpdf(z[i]), rel=1e-12)
        for j in range(5):
            ref = mahalanobis(Z[j], mean[i, :2], np.linalg.inv(Si)) ** 2
            assert D2[i, j] == pytest.approx(ref, rel=1e-10)


def test_update_with_log_likelihood_is_update_plus_loglik() -> None:
    rng = np.random.default_rng(8)
    bank = KalmanFilterBank(ConstantVelocity(1.0), PositionMeasurement(0.4))
    mean, cov = random_state(rng, 4, 4)
    z, mask = rng.normal(size=(4, 2)), np.array([True, False, True, True])
    m1, P1, ll = bank.update_with_log_likelihood(mean, cov, z, mask)
    m2, P2 = bank.update(mean, cov, z, mask)
    assert np.array_equal(m1, m2) and np.array_equal(P1, P2)
    ref = bank.log_likelihood(mean, cov, z)
    assert_allclose(ll[mask], ref[mask], rtol=1e-12)
    assert np.isnan(ll[1])


def test_empty_bank_and_no_detections() -> None:
    bank = KalmanFilterBank(ConstantVelocity(1.0), PositionMeasurement(0.4))
    m, P = bank.predict(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros(0))
    m, P = bank.update(m, P, np.zeros((0, 2)))
    assert m.shape == (0, 4) and P.shape == (0, 4, 4)
    assert bank.mahalanobis2(
        np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)), np.zeros((0, 2))
    ).shape == (2, 0)


def test_check_state_rejects_non_psd() -> None:
    bank = KalmanFilterBank(ConstantVelocity(1.0), PositionMeasurement(0.4))
    cov = np.tile(np.eye(4), (2, 1, 1))
    cov[1, 0, 0] = -1.0
    with pytest.raises(ValidationError, match="cov: expected a positive semi-definite"):
        bank.check_state(np.zeros((2, 4)), cov)


# -- bad input ----------------------------------------------------------------


@pytest.fixture
def bank() -> KalmanFilterBank:
    return KalmanFilterBank(ConstantVelocity(1.0), PositionMeasurement(0.4))


M0, P0 = np.zeros((3, 4)), np.tile(np.eye(4), (3, 1, 1))


@pytest.mark.parametrize(
    ("call", "exc", "message"),
    [
        (
            lambda b: b.predict(np.zeros((3, 5)), P0, 0.1),
            ShapeError,
            r"mean: expected shape \(N, 4\)",
        ),
        (
            lambda b: b.predict(M0, np.zeros((3, 4, 3)), 0.1),
            ShapeError,
            r"cov: expected shape \(3, 4, 4\)",
        ),
        (lambda b: b.predict(M0, np.full((3, 4, 4), np.nan), 0.1), NonFiniteError, "mean/cov"),
        (lambda b: b.predict(M0, P0, -0.1), TimeOrderError, "dt"),
        (lambda b: b.predict(M0, P0, np.array([0.1, -0.1, 0.1])), TimeOrderError, "dt"),
        (lambda b: b.predict(M0, P0, np.array([0.1, np.nan, 0.1])), NonFiniteError, "dt"),
        (lambda b: b.predict(M0, P0, np.ones(4)), ShapeError, r"dt: expected shape \(3,\)"),
        (lambda b: b.predict(M0, P0, 0.1, mask=np.ones(3)), ShapeError, "mask: expected a boolean"),
        (lambda b: b.update(M0, P0, np.zeros((3, 3))), ShapeError, r"z: expected shape \(3, 2\)"),
        (lambda b: b.update(M0, P0, np.full((3, 2), np.nan)), NonFiniteError, "z: expected finite"),
        (lambda b: b.update(M0, P0, np.zeros((3, 2)), R=np.zeros((2, 2, 2))), ShapeError, "R"),
        (
            lambda b: b.update(M0, P0, np.zeros((3, 2)), R=np.tile(-np.eye(2), (3, 1, 1))),
            ValidationError,
            "R: expected a positive semi-definite",
        ),
        (
            lambda b: b.mahalanobis2(M0, P0, np.zeros((4, 3))),
            ShapeError,
            r"Z: expected shape \(M, 2\)",
        ),
        (lambda b: b.mahalanobis2(M0, P0, np.full((4, 2), np.inf)), NonFiniteError, "Z"),
    ],
)
def test_bank_bad_input(
    bank: KalmanFilterBank, call: Callable[[KalmanFilterBank], object], exc: type, message: str
) -> None:
    with pytest.raises(exc, match=message):
        call(bank)


def test_nan_rows_allowed_only_outside_the_mask(bank: KalmanFilterBank) -> None:
    z = np.array([[0.1, 0.2], [np.nan, np.nan], [0.3, 0.1]])
    mask = np.array([True, False, True])
    mean, _ = bank.update(M0, P0, z, mask)
    assert np.isfinite(mean).all()
    with pytest.raises(NonFiniteError, match="z"):
        bank.update(M0, P0, z, ~mask)
