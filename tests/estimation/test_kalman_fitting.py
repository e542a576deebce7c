"""Motion-noise fitting: one-step predictive scores against hand algebra and filterpy; the ML fit
recovers known noise; consistency; bad input."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import IMMEstimator, KalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2, multivariate_normal

from estimation.errors import NonFiniteError, ShapeError, TimeOrderError, ValidationError
from estimation.kalman import ConstantVelocity, NearlyStationary
from estimation.kalman.fitting import Tracklet, fit_motion_noise, one_step_scores

CV = ConstantVelocity(0.3)
NS = NearlyStationary(tau=0.2, velocity_std=0.05)


def _random_tracklets(rng: np.random.Generator, n: int, dt: float | None = None) -> list[Tracklet]:
    out = []
    for _ in range(n):
        k = int(rng.integers(2, 12))
        t = dt * np.arange(1, k + 1) if dt else np.cumsum(rng.uniform(0.1, 0.6, k))
        out.append(Tracklet(t, np.cumsum(rng.normal(0.0, 0.2, (k, 2)), axis=0)))
    return out


def _filterpy_kf(sr: float, sv: float, z0: np.ndarray) -> KalmanFilter:
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    kf.R = sr**2 * np.eye(2)
    kf.x = np.r_[z0, 0.0, 0.0]
    kf.P = np.diag([sr**2, sr**2, sv**2, sv**2])
    return kf


def test_two_positions_by_hand() -> None:
    # From rest at z0 with P0 = diag(sr^2, sr^2, sv^2, sv^2): after dt the predicted position
    # variance per axis is sr^2 + sv^2 dt^2 + q dt^3 / 3, and S adds sr^2.
    q, sr, sv, dt = 0.3, 0.05, 0.8, 0.4
    z0, z1 = np.array([1.0, 2.0]), np.array([1.3, 1.9])
    s = one_step_scores([Tracklet([0.0, dt], [z0, z1])], ConstantVelocity(q), sr, sv)
    var = sr**2 + sv**2 * dt**2 + q * dt**3 / 3 + sr**2
    want = -np.log(2 * np.pi * var) - 0.5 * ((z1 - z0) ** 2).sum() / var
    assert s.log_likelihood == pytest.approx([want], abs=1e-12)
    assert s.nis == pytest.approx([((z1 - z0) ** 2).sum() / var], abs=1e-12)
    np.testing.assert_allclose(s.error, [z1 - z0], atol=1e-15)
    np.testing.assert_allclose(s.dt, [dt])


def test_constant_velocity_matches_filterpy() -> None:
    rng = np.random.default_rng(3)
    tks = _random_tracklets(rng, 7)
    sr, sv = 0.07, 0.8
    ours = one_step_scores(tks, CV, sr, sv)
    ref = []
    for tk in tks:
        kf = _filterpy_kf(sr, sv, tk.positions[0])
        for k in range(1, len(tk)):
            dt = tk.times[k] - tk.times[k - 1]
            kf.F, kf.Q = CV.F(dt), CV.Q(dt)
            kf.predict()
            kf.update(tk.positions[k])
            ref.append(kf.log_likelihood)
    np.testing.assert_allclose(ours.log_likelihood, ref, rtol=0, atol=1e-10)


def test_imm_matches_filterpy_mixture_likelihood() -> None:
    # filterpy mixes with the transition matrix of the previous update, so a constant dt
    rng = np.random.default_rng(4)
    dt, rate, sr, sv = 0.4, 0.5, 0.05, 0.8
    tks = _random_tracklets(rng, 6, dt=dt)
    ours = one_step_scores(tks, CV, sr, sv, stationary=NS, switch_rate=rate)
    p = 0.5 * -np.expm1(-2 * rate * dt)
    M = np.array([[1 - p, p], [p, 1 - p]])
    ref = []
    for tk in tks:
        fs = [_filterpy_kf(sr, sv, tk.positions[0]) for _ in range(2)]
        for f, m in zip(fs, (CV, NS), strict=True):
            f.F, f.Q = m.F(dt), m.Q(dt)
        imm = IMMEstimator(fs, np.array([0.5, 0.5]), M)
        for k in range(1, len(tk)):
            imm.predict()
            cbar = imm.cbar.copy()
            imm.update(tk.positions[k])
            ref.append(np.log(sum(c * f.likelihood for c, f in zip(cbar, fs, strict=True))))
    np.testing.assert_allclose(ours.log_likelihood, ref, rtol=0, atol=1e-10)


def test_imm_nis_uses_the_moment_matched_prediction() -> None:
    # One step from identical modes: both predict z0 with covariances S_cv and S_ns; the
    # moment-matched S is their mean (equal means), and the likelihood their 50/50 mixture.
    sr, sv, dt = 0.05, 0.8, 0.4
    z0, z1 = np.zeros(2), np.array([0.2, -0.1])
    s = one_step_scores([Tracklet([0.0, dt], [z0, z1])], CV, sr, sv, stationary=NS, switch_rate=0.0)
    P0 = np.diag([sr**2, sr**2, sv**2, sv**2])
    S = [(m.F(dt) @ P0 @ m.F(dt).T + m.Q(dt))[:2, :2] + sr**2 * np.eye(2) for m in (CV, NS)]
    mix = 0.5 * sum(multivariate_normal(z0, Si).pdf(z1) for Si in S)
    assert s.log_likelihood[0] == pytest.approx(np.log(mix), abs=1e-12)
    assert s.nis[0] == pytest.approx(z1 @ np.linalg.solve(0.5 * (S[0] + S[1]), z1), abs=1e-12)


def _simulate(rng: np.random.Generator, q: float, sr: float, n: int, k: int, dt: float) -> list[Tracklet]:
    motion = ConstantVelocity(q)
    F, L = motion.F(dt), np.linalg.cholesky(motion.Q(dt))
    out = []
    for _ in range(n):
        x = np.r_[rng.uniform(-5, 5, 2), rng.normal(0, 0.8, 2)]
        zs = []
        for _ in range(k):
            zs.append(x[:2] + rng.normal(0, sr, 2))
            x = F @ x + L @ rng.standard_normal(4)
        out.append(Tracklet(dt * np.arange(k), np.array(zs)))
    return out


def test_fit_recovers_the_simulated_noise() -> None:
    rng = np.random.default_rng(5)
    tks = _simulate(rng, q=0.2, sr=0.05, n=300, k=20, dt=0.4)
    f = fit_motion_noise(tks, q0=1.0, measurement_std0=0.2)
    assert f.q == pytest.approx(0.2, rel=0.15)
    assert f.measurement_std == pytest.approx(0.05, rel=0.1)
    assert f.n_steps == 300 * 19
    # the optimum is not worse than the truth
    truth = one_step_scores(tks, ConstantVelocity(0.2), 0.05)
    assert f.mean_log_likelihood >= truth.mean_log_likelihood - 1e-9


def test_fit_sigma_only_keeps_q() -> None:
    rng = np.random.default_rng(6)
    tks = _simulate(rng, q=0.2, sr=0.05, n=100, k=10, dt=0.4)
    f = fit_motion_noise(tks, q0=0.2, measurement_std0=0.3, fit_q=False)
    assert f.q == 0.2
    assert f.measurement_std == pytest.approx(0.05, rel=0.15)


def test_consistent_model_holds_its_gates() -> None:
    # Data drawn from the model itself, started at rest as the filter assumes.
    rng = np.random.default_rng(7)
    motion, sr, sv, dt = ConstantVelocity(0.3), 0.05, 0.8, 0.4
    F, L = motion.F(dt), np.linalg.cholesky(motion.Q(dt))
    tks = []
    for _ in range(400):
        # the first label z0 = 0 is the truth plus label noise, so the truth is N(z0, sr^2)
        # and the velocity N(0, sv^2): the filter's P0
        x = np.r_[rng.normal(0, sr, 2), rng.normal(0, sv, 2)]
        zs = [np.zeros(2)]
        for _ in range(9):
            x = F @ x + L @ rng.standard_normal(4)
            zs.append(x[:2] + rng.normal(0, sr, 2))
        tks.append(Tracklet(dt * np.arange(10), np.array(zs)))
    s = one_step_scores(tks, motion, sr, sv)
    n = s.nis.size
    for g in (0.9, 0.99):
        tol = 4 * np.sqrt(g * (1 - g) / n)  # four binomial standard errors
        assert abs(s.gate_coverage(g) - g) < tol
    assert abs(s.nis.mean() - chi2(2).mean()) < 0.15


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), q=st.floats(1e-3, 5.0), sr=st.floats(1e-3, 0.5))
def test_scores_are_finite_and_coverage_monotone(seed: int, q: float, sr: float) -> None:
    tks = _random_tracklets(np.random.default_rng(seed), 4)
    s = one_step_scores(tks, ConstantVelocity(q), sr, stationary=NS)
    assert s.log_likelihood.shape == s.nis.shape == (sum(len(t) - 1 for t in tks),)
    assert np.isfinite(s.log_likelihood).all() and (s.nis >= 0).all()
    cov = [s.gate_coverage(g) for g in (0.5, 0.9, 0.99, 0.999)]
    assert cov == sorted(cov)


def test_bad_input() -> None:
    with pytest.raises(TimeOrderError, match="times"):
        Tracklet([0.0, 0.0], [[0, 0], [1, 1]])
    with pytest.raises(ShapeError, match="positions"):
        Tracklet([0.0, 1.0], [[0, 0, 0], [1, 1, 1]])
    with pytest.raises(ShapeError, match="positions"):
        Tracklet([0.0, 1.0, 2.0], [[0, 0], [1, 1]])
    with pytest.raises(NonFiniteError, match="positions"):
        Tracklet([0.0, 1.0], [[0, np.nan], [1, 1]])
    ok = Tracklet([0.0, 1.0], [[0, 0], [1, 1]])
    with pytest.raises(ValidationError, match="at least one"):
        one_step_scores([], CV, 0.1)
    with pytest.raises(ValidationError, match=r"tracklets\[0\]: expected at least 2"):
        one_step_scores([Tracklet([0.0], [[0, 0]])], CV, 0.1)
    with pytest.raises(ValidationError, match=r"tracklets\[1\]: expected a Tracklet"):
        one_step_scores([ok, "x"], CV, 0.1)  # type: ignore[list-item]
    with pytest.raises(ValidationError, match="measurement_std"):
        one_step_scores([ok], CV, 0.0)
    with pytest.raises(ValidationError, match="initial_velocity_std"):
        one_step_scores([ok], CV, 0.1, initial_velocity_std=np.inf)
    with pytest.raises(ValidationError, match="switch_rate"):
        one_step_scores([ok], CV, 0.1, stationary=NS, switch_rate=-1.0)
    with pytest.raises(ValidationError, match="q0"):
        fit_motion_noise([ok], q0=0.0)
    with pytest.raises(ValidationError, match="probability"):
        one_step_scores([ok], CV, 0.1).gate_coverage(1.0)
