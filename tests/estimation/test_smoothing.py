"""Tests of estimation.smoothing against filterpy (an independent Kalman filter and RTS)."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter, rts_smoother

from estimation.errors import NonFiniteError, ShapeError, TimeOrderError, ValidationError
from estimation.kalman.models import ConstantVelocity, PositionMeasurement
from estimation.smoothing import FixedLagSmoother


def _run(method: str) -> tuple[FixedLagSmoother, KalmanFilter, list, list]:
    motion, meas = ConstantVelocity(0.5), PositionMeasurement(0.1)
    s = FixedLagSmoother(motion, meas, lag=0.5, method=method)  # type: ignore[arg-type]
    s.initialize(0.0, [0, 0, 1, 0], np.eye(4))
    kf = KalmanFilter(4, 2)
    kf.x, kf.P, kf.H, kf.R = np.array([0, 0, 1, 0.0]), np.eye(4), meas.H, meas.R
    rng = np.random.default_rng(0)
    t = 0.0
    means, covs, fs, qs = [kf.x.copy()], [kf.P.copy()], [], []
    for k in range(30):
        dt = 0.1 + 0.05 * (k % 3)  # irregular steps
        t += dt
        z = rng.normal(size=2) + np.array([t, 0.0])
        kf.F, kf.Q = motion.F(dt), motion.Q(dt)
        kf.predict()
        if k % 5 != 4:
            kf.update(z)
            s.update(t, z)
        else:
            s.update(t, None)  # a missed detection
        means.append(kf.x.copy())
        covs.append(kf.P.copy())
        fs.append(kf.F.copy())
        qs.append(kf.Q.copy())
    return s, kf, [np.array(means), np.array(covs)], [fs, qs]


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_newest_marginal_matches_kalman_filter(method: str) -> None:
    s, kf, _, _ = _run(method)
    mean, cov = s.newest()
    np.testing.assert_allclose(mean, kf.x, atol=1e-8)
    np.testing.assert_allclose(cov, kf.P, atol=1e-9)


def test_window_states_match_rts_smoother() -> None:
    # For a linear-Gaussian model marginalising the past is exact, so the states in
    # the window equal the full-run RTS smoothed states (filterpy's rts_smoother).
    s, _, (means, covs), (fs, qs) = _run("incremental")
    # filterpy's rts_smoother wants F[k], Q[k] of the step *out of* k.
    f = np.array(fs[1:] + [np.eye(4)])
    q = np.array(qs[1:] + [np.zeros((4, 4))])
    xs, ps, _, _ = rts_smoother(means[1:], covs[1:], f, q)
    times, wm, wc = s.window()
    assert times.size >= 3 and times[-1] - times[0] <= 0.5 + 1e-9
    k = len(xs) - times.size
    np.testing.assert_allclose(wm, xs[k:], atol=1e-7)
    np.testing.assert_allclose(wc, ps[k:], atol=1e-8)


def test_bad_input() -> None:
    s = FixedLagSmoother(ConstantVelocity(0.5), PositionMeasurement(0.1), lag=1.0)
    with pytest.raises(ValidationError, match="initialize"):
        s.update(0.1, [0.0, 0.0])
    with pytest.raises(ShapeError, match="mean"):
        s.initialize(0.0, [0, 0], np.eye(4))
    s.initialize(0.0, [0, 0, 0, 0], np.eye(4))
    with pytest.raises(TimeOrderError, match="t:"):
        s.update(-1.0, [0.0, 0.0])
    with pytest.raises(NonFiniteError, match="z"):
        s.update(0.1, [np.nan, 0.0])
    with pytest.raises(ValidationError, match="lag"):
        FixedLagSmoother(ConstantVelocity(0.5), PositionMeasurement(0.1), lag=0.0)
    with pytest.raises(ValidationError, match="method"):
        FixedLagSmoother(ConstantVelocity(0.5), PositionMeasurement(0.1), 1.0, "x")  # type: ignore[arg-type]


# -- review fixes: tiny / zero steps, zero process noise, small scales, R, GTSAM failures -------


def _filterpy_kf(x0: np.ndarray, P0: np.ndarray, meas: PositionMeasurement) -> KalmanFilter:
    kf = KalmanFilter(4, 2)
    kf.x, kf.P, kf.H, kf.R = x0.copy(), P0.copy(), np.array(meas.H), np.array(meas.R)
    return kf


_X0, _P0 = np.array([0, 0, 1, 0.0]), np.diag([0.2, 0.2, 0.5, 0.5])


def _started(method: str, q: float = 0.3, lag: float = 1.0
             ) -> tuple[FixedLagSmoother, ConstantVelocity, PositionMeasurement]:
    """A CV smoother (q, 0.1 m position noise) initialised at t = 0 with ``_X0``, ``_P0``."""
    cv, pm = ConstantVelocity(q), PositionMeasurement(0.1)
    s = FixedLagSmoother(cv, pm, lag=lag, method=method)  # type: ignore[arg-type]
    s.initialize(0.0, _X0, _P0)
    return s, cv, pm


def _assert_matches(s: FixedLagSmoother, kf: KalmanFilter, rtol: float = 1e-8) -> None:
    mean, cov = s.newest()
    np.testing.assert_allclose(mean, kf.x, rtol=0, atol=rtol * np.abs(kf.x).max())
    np.testing.assert_allclose(cov, kf.P, rtol=0, atol=rtol * np.abs(kf.P).max())


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_reviewer_reproducer_repeated_stamp_then_short_step(method: str) -> None:
    s, cv, pm = _started(method)
    s.update(0.0, [0, 0])  # was: RuntimeError "Indeterminate linear system ... x0"
    assert s.window()[0].tolist() == [0.0]  # a repeated stamp adds no state
    s.update(0.1, [0, 0])  # was: RuntimeError 'key "x1" already exists'
    kf = _filterpy_kf(_X0, _P0, pm)
    kf.update(np.zeros(2))  # dt = 0: F = I, Q = 0, so only the update
    kf.F, kf.Q = cv.F(0.1), cv.Q(0.1)
    kf.predict()
    kf.update(np.zeros(2))
    _assert_matches(s, kf)
    assert s.window()[0].tolist() == [0.0, 0.1]


@pytest.mark.parametrize("method", ["incremental", "batch"])
@pytest.mark.parametrize("q", [0.3, 0.0])
@pytest.mark.parametrize("dt", [0.0, 1e-6, 1e-3, 0.1])
def test_newest_matches_filterpy_for_tiny_zero_steps_and_zero_noise(method: str, q: float, dt: float) -> None:
    # Every dt <= 1e-3 (and q = 0 at any dt) crashed GTSAM: the 1e-12 I floor on Q made the
    # between factor's information ~1e12 times the prior's. dt = 0 alternates with 0.05 s steps.
    s, cv, pm = _started(method, q=q, lag=0.3)
    kf = _filterpy_kf(_X0, _P0, pm)
    rng = np.random.default_rng(3)
    t = 0.0
    for k in range(25):
        step = dt if dt > 0 or k % 2 else 0.05
        t += step
        z = rng.normal(scale=0.1, size=2) + [t, 0.0]
        kf.F, kf.Q = cv.F(step), cv.Q(step)
        kf.predict()
        if k % 7 == 6:
            s.update(t, None)
        else:
            kf.update(z)
            s.update(t, z)
        _assert_matches(s, kf)
    times = s.window()[0]
    assert np.all(np.diff(times) > 0)  # one state per distinct stamp, none duplicated


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_small_scale_covariances_keep_their_correlations(method: str) -> None:
    # GTSAM's noiseModel.Gaussian.Covariance(smart=True) treats a covariance whose off-diagonal
    # entries are below 1e-9 as diagonal: a millimetre-scale problem lost its correlations
    # (covariance off by 1e-4 relative, window means by 2 %). Oracle: filterpy KF and RTS.
    motion, meas = ConstantVelocity(1e-6), PositionMeasurement(1e-4)
    x0, P0 = np.array([0, 0, 1e-3, 0.0]), np.eye(4) * 1e-6
    s = FixedLagSmoother(motion, meas, lag=0.5, method=method)  # type: ignore[arg-type]
    s.initialize(0.0, x0, P0)
    kf = _filterpy_kf(x0, P0, meas)
    rng = np.random.default_rng(0)
    means, covs, fs, qs = [], [], [], []
    for k in range(30):
        t = 0.1 * (k + 1)
        z = rng.normal(scale=1e-4, size=2) + [1e-3 * t, 0.0]
        kf.F, kf.Q = motion.F(0.1), motion.Q(0.1)
        kf.predict()
        kf.update(z)
        s.update(t, z)
        means.append(kf.x.copy())
        covs.append(kf.P.copy())
        fs.append(kf.F.copy())
        qs.append(kf.Q.copy())
    _assert_matches(s, kf, rtol=1e-9)
    xs, ps, _, _ = rts_smoother(
        np.array(means), np.array(covs), np.array(fs[1:] + [np.eye(4)]), np.array(qs[1:] + [np.zeros((4, 4))])
    )
    times, wm, wc = s.window()
    k = len(xs) - times.size
    np.testing.assert_allclose(wm, xs[k:], rtol=0, atol=1e-9 * np.abs(xs).max())
    np.testing.assert_allclose(wc, ps[k:], rtol=0, atol=1e-9 * np.abs(ps).max())


def test_batch_mean_converges_with_an_uninformative_prior() -> None:
    # LM's default damping (1e-5 I) swamped the information of a 1e6 m^2 prior and its stopping
    # rule left the batch mean unconverged (off by 67 % here).
    motion, meas = ConstantVelocity(0.3), PositionMeasurement(1e-3)
    x0, P0 = np.array([0, 0, 1, 0.0]), np.eye(4) * 3e5
    s = FixedLagSmoother(motion, meas, lag=1.0, method="batch")
    s.initialize(0.0, x0, P0)
    kf = _filterpy_kf(x0, P0, meas)
    rng = np.random.default_rng(0)
    for k in range(20):
        t = 1e-6 * (k + 1)
        z = rng.normal(scale=1e-3, size=2) + [t, 0.0]
        kf.F, kf.Q = motion.F(1e-6), motion.Q(1e-6)
        kf.predict()
        kf.update(z)
        s.update(t, z)
    _assert_matches(s, kf, rtol=1e-6)


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_update_R_float_is_a_standard_deviation_and_bad_R_is_rejected(method: str) -> None:
    s, cv, pm = _started(method)
    s.update(0.1, [0.1, 0.0], R=0.3)  # std 0.3 m, as KalmanFilter.update and LinearMeasurement
    s.update(0.2, [0.2, 0.0], R=[[0.04, 0.01], [0.01, 0.09]])
    kf = _filterpy_kf(_X0, _P0, pm)
    kf.F, kf.Q = cv.F(0.1), cv.Q(0.1)
    kf.predict()
    kf.update(np.array([0.1, 0.0]), R=np.eye(2) * 0.09)
    kf.predict()
    kf.update(np.array([0.2, 0.0]), R=np.array([[0.04, 0.01], [0.01, 0.09]]))
    _assert_matches(s, kf)
    before = s.newest()
    cases = [
        (-0.1, ValidationError, r"R \(standard deviation\): expected a value > 0"),
        (np.eye(3), ShapeError, r"R: expected shape \(2, 2\)"),
        ([[1.0, 2.0], [2.0, 1.0]], ValidationError, r"R: expected a positive semi-definite"),
        ([[1.0, 0.5], [0.0, 1.0]], ValidationError, r"R: expected a symmetric"),
        (np.diag([1.0, 0.0]), ValidationError, r"R: expected a positive-definite covariance"),
        ([[np.nan, 0.0], [0.0, 1.0]], NonFiniteError, r"R: expected finite"),
        ("0.1", ValidationError, r"R: expected a numeric array of real numbers"),
    ]
    for R, error, match in cases:
        with pytest.raises(error, match=match):
            s.update(0.3, [0.3, 0.0], R=R)  # type: ignore[arg-type]
    after = s.newest()  # a rejected call changes nothing
    np.testing.assert_array_equal(before[0], after[0])
    np.testing.assert_array_equal(before[1], after[1])
    assert s.window()[0].tolist() == [0.0, 0.1, 0.2]


def test_time_order_and_bad_times_after_a_repeated_stamp() -> None:
    s = FixedLagSmoother(ConstantVelocity(0.3), PositionMeasurement(0.1), lag=1.0)
    s.initialize(0.0, [0, 0, 1, 0], np.eye(4))
    s.update(0.5, [0.5, 0.0])
    s.update(0.5, [0.5, 0.0])
    with pytest.raises(TimeOrderError, match=r"t: expected a time >= 0.5, got 0.4"):
        s.update(0.4, [0.4, 0.0])
    with pytest.raises(NonFiniteError, match="t:"):
        s.update(np.nan, [0.4, 0.0])
    with pytest.raises(ValidationError, match="t: expected a real number"):
        s.update("0.6", [0.6, 0.0])  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="cov: expected a positive-definite"):
        FixedLagSmoother(ConstantVelocity(0.3), PositionMeasurement(0.1), 1.0).initialize(
            0.0, [0, 0, 0, 0], np.diag([1.0, 1.0, 1.0, 0.0])
        )
    with pytest.raises(ShapeError, match=r"measurement.H: expected shape \(m, 4\)"):
        FixedLagSmoother(ConstantVelocity(0.3), PositionMeasurement(0.1, state_dim=6), 1.0)
    assert s.window()[0].tolist() == [0.0, 0.5]


class _FailingUpdate:
    """Wraps a GTSAM smoother: the next update adds its factors and values, then raises."""

    def __init__(self, inner: object) -> None:
        self.inner = inner

    def update(self, graph: object, values: object, stamps: object) -> None:
        self.inner.update(graph, values, stamps)  # type: ignore[attr-defined]
        raise RuntimeError("Indeterminate linear system detected (injected)")

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_a_gtsam_failure_is_a_library_error_and_adds_nothing(method: str) -> None:
    s, cv, pm = _started(method)
    kf = _filterpy_kf(_X0, _P0, pm)
    for t in (0.1, 0.2, 0.3):
        kf.F, kf.Q = cv.F(0.1), cv.Q(0.1)
        kf.predict()
        kf.update(np.array([t, 0.0]))
        s.update(t, [t, 0.0])
    before = s.window()
    s._smoother = _FailingUpdate(s._smoother)  # type: ignore[assignment]
    with pytest.raises(ValidationError, match=r"update: GTSAM could not solve .*Indeterminate"):
        s.update(0.4, [0.4, 0.0])  # the half-added x4 and its factors must not survive
    after = s.window()
    for a, b in zip(before, after, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    s.update(0.4, [0.4, 0.0])  # the same state can be added again: key x4 was not kept
    kf.predict()
    kf.update(np.array([0.4, 0.0]))
    _assert_matches(s, kf)
    assert s.window()[0].tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
