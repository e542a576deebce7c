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
