"""Review round twelve: estimation.smoothing (GTSAM fixed-lag smoother, RTS).

Expected values come from filterpy (``KalmanFilter``, ``rts_smoother``), hand arithmetic or
counts of GTSAM's own graph, never from the library's output.
"""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter as FilterpyKF

from estimation.kalman.models import ConstantVelocity, PositionMeasurement
from estimation.smoothing import FixedLagSmoother


class _CountingGraph:
    """A GTSAM factor graph that counts the slots read through ``at``."""

    def __init__(self, inner: object, counter: list[int]) -> None:
        self.inner, self.counter = inner, counter

    def at(self, i: int) -> object:
        self.counter[0] += 1
        return self.inner.at(i)  # type: ignore[attr-defined]

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)


class _CountingSmoother:
    """Wraps a GTSAM smoother: ``getFactors`` returns a :class:`_CountingGraph`."""

    def __init__(self, inner: object, counter: list[int]) -> None:
        self.inner, self.counter = inner, counter

    def getFactors(self) -> _CountingGraph:  # noqa: N802 (GTSAM's name)
        return _CountingGraph(self.inner.getFactors(), self.counter)  # type: ignore[attr-defined]

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)


class _CountingValues:
    """GTSAM Values that count ``exists`` calls."""

    def __init__(self, inner: object, counter: list[int]) -> None:
        self.inner, self.counter = inner, counter

    def exists(self, key: int) -> bool:
        self.counter[0] += 1
        return bool(self.inner.exists(key))  # type: ignore[attr-defined]

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)


class _CountingEstimate:
    """Wraps a GTSAM smoother: ``calculateEstimate`` returns :class:`_CountingValues`."""

    def __init__(self, inner: object, counter: list[int]) -> None:
        self.inner, self.counter = inner, counter

    def calculateEstimate(self) -> _CountingValues:  # noqa: N802 (GTSAM's name)
        return _CountingValues(self.inner.calculateEstimate(), self.counter)  # type: ignore[attr-defined]

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)


def _cv_run(s: FixedLagSmoother, kf: FilterpyKF, cv: ConstantVelocity, steps: int, t: float,
            rng: np.random.Generator) -> float:
    for _ in range(steps):
        t += 0.1
        kf.F, kf.Q = cv.F(0.1), cv.Q(0.1)
        kf.predict()
        z = np.array([t, 0.0]) + rng.normal(scale=0.1, size=2)
        kf.update(z)
        s.update(t, z)
    return t


def test_incremental_update_cost_does_not_grow_with_the_run() -> None:
    """iSAM2 keeps an empty slot for every factor it removed (3 a step here), and
    ``_live_factors``, run after every update to save the last consistent graph, read every
    slot from 0 in Python: an update cost O(steps so far), 1 ms at 2000 steps and 25 ms at
    10^4 (one track at 10 Hz fell behind real time within an hour). Expected: the slots read
    per update stay about the window's factor count (lag 0.5 s at 10 Hz: 6 states, about 12
    factors), not the 3 * 600 slots GTSAM's graph holds after 600 steps. The result is
    checked against filterpy's Kalman filter too."""
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    x0, P0 = np.array([0.0, 0.0, 1.0, 0.0]), np.diag([0.2, 0.2, 0.5, 0.5])
    s = FixedLagSmoother(cv, pm, lag=0.5)
    s.initialize(0.0, x0, P0)
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.H, kf.R = x0.copy(), P0.copy(), np.array(pm.H), np.array(pm.R)
    rng = np.random.default_rng(0)
    t = _cv_run(s, kf, cv, 600, 0.0, rng)
    slots = s._smoother.getFactors().size()
    assert slots >= 1500  # the premise: GTSAM's graph keeps the removed factors' slots
    counter = [0]
    s._smoother = _CountingSmoother(s._smoother, counter)  # type: ignore[assignment]
    _cv_run(s, kf, cv, 5, t, rng)
    assert counter[0] / 5 <= 60, f"{counter[0] / 5} slots read per update of {slots}"
    mean, cov = s.newest()
    np.testing.assert_allclose(mean, kf.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cov, kf.P, rtol=1e-9, atol=1e-15)


def test_window_reads_the_window_not_the_whole_run() -> None:
    """``window()`` asked GTSAM's estimate whether each of the run's states still exists, every
    state since the start (601 here), to find the 6 of the window: O(steps so far) per call.
    The marginalised states are the oldest (by time, which never decreases), so the window is
    the run's newest states. Expected: about 7 look-ups (the 6 states and the one before), and
    the window's times those of the last 0.5 s (6 stamps 0.1 s apart, by hand)."""
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    x0, P0 = np.array([0.0, 0.0, 1.0, 0.0]), np.diag([0.2, 0.2, 0.5, 0.5])
    s = FixedLagSmoother(cv, pm, lag=0.55)
    s.initialize(0.0, x0, P0)
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.H, kf.R = x0.copy(), P0.copy(), np.array(pm.H), np.array(pm.R)
    t = _cv_run(s, kf, cv, 600, 0.0, np.random.default_rng(2))
    counter = [0]
    s._smoother = _CountingEstimate(s._smoother, counter)  # type: ignore[assignment]
    times, means, _ = s.window()
    assert counter[0] <= 10, f"{counter[0]} look-ups for a window of {times.size}"
    np.testing.assert_allclose(times, t - 0.1 * np.arange(5, -1, -1), rtol=0, atol=1e-9)
    np.testing.assert_allclose(means[-1], kf.x, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_control_long_run_still_equals_filterpy(method: str) -> None:
    """Control (passes before and after): after 200 steps (the incremental smoother's graph
    has 600 slots) the newest state still equals filterpy's Kalman filter, rtol 1e-9, and a
    rebuilt copy (a fresh GTSAM smoother, slots from 0) goes on equal to it."""
    import copy

    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    x0, P0 = np.array([0.0, 0.0, 1.0, 0.0]), np.diag([0.2, 0.2, 0.5, 0.5])
    s = FixedLagSmoother(cv, pm, lag=0.5, method=method)  # type: ignore[arg-type]
    s.initialize(0.0, x0, P0)
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.H, kf.R = x0.copy(), P0.copy(), np.array(pm.H), np.array(pm.R)
    rng = np.random.default_rng(1)
    t = _cv_run(s, kf, cv, 200, 0.0, rng)
    s2 = copy.deepcopy(s)
    _cv_run(s2, kf, cv, 20, t, rng)
    mean, cov = s2.newest()
    np.testing.assert_allclose(mean, kf.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cov, kf.P, rtol=1e-9, atol=1e-15)


# -- rts_smooth (estimation.kalman, re-exported by estimation.smoothing) ----------------------


def _rts_inputs(T: int = 4, d: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    means = np.arange(T * d, dtype=float).reshape(T, d)
    covs = np.tile(np.eye(d), (T, 1, 1))
    return means, covs, np.eye(d), 0.1 * np.eye(d)


@pytest.mark.parametrize(
    ("which", "bad", "match"),
    [
        ("covs", -np.eye(2), r"covs: expected a positive semi-definite"),
        ("covs", np.array([[1.0, 0.5], [0.0, 1.0]]), r"covs: expected a symmetric"),
        ("Qs", np.array([[1.0, 2.0], [2.0, 1.0]]), r"Qs: expected a positive semi-definite"),
        ("Qs", np.array([[1.0, 0.5], [0.0, 1.0]]), r"Qs: expected a symmetric"),
    ],
)
def test_rts_smooth_refuses_a_covariance_that_is_not_symmetric_psd(which: str, bad: np.ndarray,
                                                                    match: str) -> None:
    """rts_smooth took filtered covariances and process noise that are no covariances (a
    negative variance, an eigenvalue of -1 in [[1, 2], [2, 1]], an asymmetric matrix) and
    returned "smoothed" covariances from them without a word (covs[1] = -I gave step 1 a
    smoothed variance of +1.24; every covs = -I, negative ones). By definition a covariance is symmetric PSD, which the
    library's Gaussian, LinearMotion and LinearMeasurement all check, naming the field."""
    from estimation.errors import ValidationError
    from estimation.smoothing import rts_smooth

    means, covs, F, Q = _rts_inputs()
    if which == "covs":
        covs[1] = bad
    else:
        Q = bad
    with pytest.raises(ValidationError, match=match):
        rts_smooth(means, covs, F, Q)


def test_rts_smooth_names_the_shape_of_means() -> None:
    """A 1-D ``means`` got "means: expected shape (N, N), got (3,)", which asks for a square
    matrix; the documented shape is (T, d)."""
    from estimation.errors import ShapeError
    from estimation.smoothing import rts_smooth

    with pytest.raises(ShapeError, match=r"means: expected shape \(T, d\), got \(3,\)"):
        rts_smooth(np.zeros(3), np.tile(np.eye(2), (3, 1, 1)), np.eye(2), np.eye(2))


def test_rts_smooth_control_two_step_scalar_by_hand() -> None:
    """Control (passes before and after): a 2-step scalar case by hand, P1^- = 1 + 0.5 = 1.5,
    C0 = 1/1.5, x0^s = 1 + (2/3)(3 - 1) = 7/3, P0^s = 1 + (4/9)(0.5 - 1.5) = 5/9; a singular
    but PSD process noise (Q = 0) passes."""
    from estimation.smoothing import rts_smooth

    xs, ps = rts_smooth([[1.0], [3.0]], [[[1.0]], [[0.5]]], [[1.0]], [[0.5]])
    np.testing.assert_allclose(xs.ravel(), [7 / 3, 3.0], rtol=1e-14)
    np.testing.assert_allclose(ps.ravel(), [5 / 9, 0.5], rtol=1e-14)
    xs, ps = rts_smooth([[1.0], [3.0]], [[[1.0]], [[0.5]]], [[1.0]], [[0.0]])
    np.testing.assert_allclose(xs.ravel(), [3.0, 3.0], rtol=1e-14)
    np.testing.assert_allclose(ps.ravel(), [0.5, 0.5], rtol=1e-14)


# -- reassigning the smoother's models ----------------------------------------------------------


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_reassigned_models_are_used_as_the_kalman_filters_are(method: str) -> None:
    """``motion`` and ``measurement`` were plain attributes: assigning a new measurement model
    (another sensor's noise) was silently ignored (the graph kept the old H and R) and a new
    motion model was half used (the graph's F, Q but not the filter run alongside). The
    library's KalmanFilter documents the assignment ("re-checks H and R and uses them").
    Expected: filterpy's Kalman filter with R and Q switched at the same step."""
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    x0, P0 = np.array([0.0, 0.0, 1.0, 0.0]), np.diag([0.2, 0.2, 0.5, 0.5])
    s = FixedLagSmoother(cv, pm, lag=0.5, method=method)  # type: ignore[arg-type]
    s.initialize(0.0, x0, P0)
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.H, kf.R = x0.copy(), P0.copy(), np.array(pm.H), np.array(pm.R)
    rng = np.random.default_rng(4)
    t = _cv_run(s, kf, cv, 5, 0.0, rng)
    cv2, pm2 = ConstantVelocity(5.0), PositionMeasurement(1.0)
    s.motion, s.measurement = cv2, pm2
    kf.R = np.array(pm2.R)
    _cv_run(s, kf, cv2, 10, t, rng)
    mean, cov = s.newest()
    np.testing.assert_allclose(mean, kf.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cov, kf.P, rtol=1e-9, atol=1e-15)
    assert s.motion is cv2 and s.measurement is pm2


def test_a_reassigned_model_is_checked_and_lag_is_read_only() -> None:
    """A model of another state dimension, a singular R: the named errors of the constructor,
    and the smoother keeps its models. ``lag`` (GTSAM's smoother is built with it) was a plain
    attribute whose assignment changed nothing: it is read-only now."""
    from estimation.errors import ShapeError, ValidationError
    from estimation.kalman.models import LinearMeasurement

    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    s = FixedLagSmoother(cv, pm, lag=0.5)
    with pytest.raises(ShapeError, match=r"motion: expected a model of dim 4"):
        s.motion = ConstantVelocity(0.5, ndim=3)
    with pytest.raises(ValidationError, match=r"measurement.R: expected a positive-definite"):
        s.measurement = LinearMeasurement(pm.H, np.diag([1.0, 0.0]))
    with pytest.raises(ShapeError, match=r"measurement.H"):
        s.measurement = PositionMeasurement(0.1, state_dim=6)
    assert s.motion is cv and s.measurement is pm
    with pytest.raises(AttributeError):
        s.lag = 2.0  # type: ignore[misc]
    assert s.lag == 0.5 and s.method == "incremental"


# -- controls against a GTSAM graph built here ---------------------------------------------------


def _own_graph_solution(x0: np.ndarray, P0: np.ndarray, steps: list[tuple[float, np.ndarray | None, np.ndarray]],
                        cv: ConstantVelocity, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The whole run as a gtsam.GaussianFactorGraph of JacobianFactors (prior, F/Q between
    factors, H/R measurements), solved densely: means and marginal covariances of every state."""
    import gtsam

    d = x0.size

    def whitened(cov: np.ndarray) -> tuple[np.ndarray, object]:
        # JacobianFactor takes a diagonal model: whiten by GTSAM's square-root information R
        return np.asarray(gtsam.noiseModel.Gaussian.Covariance(cov, False).R()), \
            gtsam.noiseModel.Unit.Create(cov.shape[0])

    g = gtsam.GaussianFactorGraph()
    w, unit = whitened(P0)
    g.push_back(gtsam.JacobianFactor(0, w, w @ x0, unit))
    for i, (dt, z, R) in enumerate(steps, start=1):
        w, unit = whitened(cv.Q(dt))
        g.push_back(gtsam.JacobianFactor(i - 1, -w @ cv.F(dt), i, w, np.zeros(d), unit))
        if z is not None:
            w, unit = whitened(R)
            g.push_back(gtsam.JacobianFactor(i, w @ H, w @ z, unit))
    ordering = gtsam.Ordering()
    for i in range(len(steps) + 1):
        ordering.push_back(i)
    A, b = g.jacobian(ordering)
    A, b = np.asarray(A), np.asarray(b)
    info = A.T @ A
    x = np.linalg.solve(info, A.T @ b).reshape(-1, d)
    cov = np.linalg.inv(info)
    covs = np.array([cov[i * d:(i + 1) * d, i * d:(i + 1) * d] for i in range(len(steps) + 1)])
    return x, covs


@pytest.mark.parametrize("method", ["incremental", "batch"])
@pytest.mark.parametrize("lag", [0.05, 0.4, 100.0])
def test_control_window_equals_an_own_gtsam_graph(method: str, lag: float) -> None:
    """Control: irregular steps, missed measurements and an R of its own at every step; a lag
    shorter than one step, shorter and longer than the run. The window's states are x_{i|k} of
    the whole run's least-squares problem (marginalising is exact for a linear-Gaussian model),
    built here as a GTSAM linear graph and solved densely."""
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    x0, P0 = np.array([0.0, 0.0, 1.0, 0.0]), np.diag([0.2, 0.2, 0.5, 0.5])
    s = FixedLagSmoother(cv, pm, lag=lag, method=method)  # type: ignore[arg-type]
    s.initialize(0.0, x0, P0)
    rng = np.random.default_rng(5)
    t, stamps, steps = 0.0, [0.0], []
    for k in range(25):
        dt = float(rng.uniform(0.06, 0.2))
        t += dt
        a = rng.normal(size=(2, 2)) * 0.1
        R = a @ a.T + 0.005 * np.eye(2)
        z = None if k % 6 == 5 else np.array([t, 0.0]) + rng.normal(scale=0.1, size=2)
        s.update(t, z, R=None if z is None else R)
        steps.append((dt, z, R))
        stamps.append(t)
    xs, ps = _own_graph_solution(x0, P0, steps, cv, np.array(pm.H))
    times, means, covs = s.window()
    k = len(stamps) - times.size
    np.testing.assert_array_equal(times, stamps[k:])
    assert times[-1] - times[0] <= lag and (k == 0 or times[-1] - stamps[k - 1] > lag)
    np.testing.assert_allclose(means, xs[k:], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(covs, ps[k:], rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("lag", [0.35, 2.0])
def test_incremental_graph_is_compacted_and_stays_exact(monkeypatch: pytest.MonkeyPatch, lag: float) -> None:
    """Even read from the first filled slot, iSAM2's graph keeps an empty slot for each removed
    factor (3 a step), and ``getFactors`` (called after every update) copies all of them: 6 ms
    an update at 10^5 steps, 60 ms at 10^6 (the reviewer timed gtsam.NonlinearFactorGraph's
    copy of 3e5 / 3e6 empty slots: 6.4 / 63 ms). The smoother now rebuilds its graph from the
    last save after ``_COMPACT_SLOTS`` empty slots (3000 shipped; 30 here, so that 200 steps
    rebuild it often). Expected: the
    slot count stays bounded, and the newest state and the window still equal filterpy's
    Kalman filter and RTS smoother."""
    from filterpy.kalman import rts_smoother

    import estimation.smoothing as smoothing

    monkeypatch.setattr(smoothing, "_COMPACT_SLOTS", 30, raising=False)
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    x0, P0 = np.array([0.0, 0.0, 1.0, 0.0]), np.diag([0.2, 0.2, 0.5, 0.5])
    s = FixedLagSmoother(cv, pm, lag=lag)
    s.initialize(0.0, x0, P0)
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.H, kf.R = x0.copy(), P0.copy(), np.array(pm.H), np.array(pm.R)
    rng = np.random.default_rng(6)
    t, means, covs, most = 0.0, [], [], 0
    for k in range(200):
        t += 0.1
        kf.F, kf.Q = cv.F(0.1), cv.Q(0.1)
        kf.predict()
        z = np.array([t, 0.0]) + rng.normal(scale=0.5, size=2)
        if k % 8 == 7:
            s.update(t, None)
        else:
            kf.update(z)
            s.update(t, z)
        means.append(kf.x.copy())
        covs.append(kf.P.copy())
        most = max(most, s._smoother.getFactors().size())
        mean, cov = s.newest()
        np.testing.assert_allclose(mean, kf.x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(cov, kf.P, rtol=1e-9, atol=1e-15)
    window_factors = 3 * (round(lag / 0.1) + 2)
    assert most <= 30 + 2 * window_factors, f"{most} slots"
    F, Q = cv.F(0.1), cv.Q(0.1)
    xs, ps, _, _ = rts_smoother(np.array(means), np.array(covs), np.array([F] * 200), np.array([Q] * 200))
    times, wm, wc = s.window()
    k = 200 - times.size
    np.testing.assert_allclose(wm, xs[k:], rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(wc, ps[k:], rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_the_smoother_forgets_marginalised_states(method: str) -> None:
    """The smoother kept the time and GTSAM key of every state of the run in two lists (about
    70 bytes a step: 70 MB for a track followed a day at 10 Hz), though only the window's are
    ever read. Expected: as many as the window holds (lag 0.35 s at 0.1 s steps: 4, by hand),
    and the smoother still equal to filterpy's KF after a repeated stamp and a miss."""
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    x0, P0 = np.array([0.0, 0.0, 1.0, 0.0]), np.diag([0.2, 0.2, 0.5, 0.5])
    s = FixedLagSmoother(cv, pm, lag=0.35, method=method)  # type: ignore[arg-type]
    s.initialize(0.0, x0, P0)
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.H, kf.R = x0.copy(), P0.copy(), np.array(pm.H), np.array(pm.R)
    rng = np.random.default_rng(8)
    t = _cv_run(s, kf, cv, 100, 0.0, rng)
    z = np.array([t, 0.0])
    s.update(t, z)  # a repeated stamp: a second measurement of the newest state
    kf.update(z)
    s.update(t + 0.1, None)  # a miss
    kf.predict()
    _cv_run(s, kf, cv, 3, t + 0.1, rng)
    assert len(s._times) == len(s._keys) == 4
    assert s.window()[0].size == 4
    mean, cov = s.newest()
    np.testing.assert_allclose(mean, kf.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cov, kf.P, rtol=1e-9, atol=1e-15)


# -- a measurement model of the user's own ------------------------------------------------------


class _OwnMeasurement:
    """A user's measurement model: ``H`` and ``R`` as given, unchecked."""

    def __init__(self, H: object, R: np.ndarray) -> None:
        self.H, self.R = H, R

    @property
    def dim(self) -> int:
        return int(np.asarray(self.R).shape[0])


@pytest.mark.parametrize(
    ("H", "error", "match"),
    [
        (np.array([[1.0, 0, 0, 0], [0, np.nan, 0, 0]]), "NonFiniteError", r"measurement.H: expected finite"),
        (np.array([[1.0, 0, 0, 0], [0, 1 + 1j, 0, 0]]), "ValidationError", r"measurement.H: expected real"),
        ([["1", "0", "0", "0"], ["0", "1", "0", "0"]], "ValidationError", r"measurement.H: expected real"),
    ],
)
@pytest.mark.parametrize("who", ["smoother", "kalman"])
def test_own_measurement_H_must_be_finite_real_numbers(H: object, error: str, match: str, who: str) -> None:
    """measurement_matrix (the smoother's and KalmanFilter's check of ``measurement.H``) used
    ``np.asarray(H, dtype=float)``: a NaN got through to the first update as "S: expected a
    positive-definite matrix, det nan" (naming neither H nor the model), 1 + 1j was read as 1
    (a ComplexWarning only) and the text "1" as 1.0, which the library's real_array exists to
    refuse ("the library's inputs must be real numbers"). Expected: the named error at
    construction, as LinearMeasurement gives for the same H."""
    import estimation.errors as errors
    from estimation.kalman import KalmanFilter

    meas = _OwnMeasurement(H, 0.01 * np.eye(2))
    with pytest.raises(getattr(errors, error), match=match):
        if who == "smoother":
            FixedLagSmoother(ConstantVelocity(0.5), meas, lag=1.0)  # type: ignore[arg-type]
        else:
            KalmanFilter(ConstantVelocity(0.5), meas)  # type: ignore[arg-type]


class _OwnMotion:
    """A user's 1-D-position motion model (state [p, v]) returning F and Q as given."""

    dim = 2

    def __init__(self, F: object, Q: object) -> None:
        self._F, self._Q = F, Q

    def F(self, dt: float) -> object:  # noqa: N802 (the protocol's name)
        return self._F

    def Q(self, dt: float) -> object:  # noqa: N802
        return self._Q

    def F_batch(self, dt: np.ndarray) -> np.ndarray:  # noqa: N802
        return np.stack([np.asarray(self._F)] * len(dt))

    def Q_batch(self, dt: np.ndarray) -> np.ndarray:  # noqa: N802
        return np.stack([np.asarray(self._Q)] * len(dt))


@pytest.mark.parametrize(
    ("F", "Q", "match"),
    [
        (np.array([[1.0, 1j], [0.0, 1.0]]), 0.1 * np.eye(2), r"motion.F\(dt\): expected real numbers"),
        ([["1", "0.1"], ["0", "1"]], 0.1 * np.eye(2), r"motion.F\(dt\): expected real numbers"),
        (np.eye(2), [["0.1", "0"], ["0", "0.1"]], r"motion.Q\(dt\): expected real numbers"),
    ],
)
@pytest.mark.parametrize("who", ["smoother", "kalman", "bank"])
def test_own_motion_F_and_Q_must_be_real_numbers(F: object, Q: object, match: str, who: str) -> None:
    """A user's motion model was converted by np.asarray(dtype=float) before its check
    (checked_fq, which refuses text and complex numbers): F = [[1, 1j], [0, 1]] was predicted
    as the identity with a ComplexWarning only (the smoother's mean came out 0.099 m), and F or
    Q given as text was used as numbers. Expected: the ValidationError naming motion.F(dt) /
    motion.Q(dt) that checked_fq's real-number check gives."""
    from estimation.beliefs import Gaussian
    from estimation.errors import ValidationError
    from estimation.kalman import KalmanFilter, KalmanFilterBank

    motion = _OwnMotion(F, Q)
    pm = PositionMeasurement(0.1, state_dim=2, ndim=1)
    with pytest.raises(ValidationError, match=match):
        if who == "smoother":
            s = FixedLagSmoother(motion, pm, lag=1.0)  # type: ignore[arg-type]
            s.initialize(0.0, np.zeros(2), np.eye(2))
            s.update(0.1, [0.1])
        elif who == "kalman":
            KalmanFilter(motion, pm).predict(Gaussian(np.zeros(2), np.eye(2)), 0.1)  # type: ignore[arg-type]
        else:
            KalmanFilterBank(motion, pm).predict(np.zeros((3, 2)), np.tile(np.eye(2), (3, 1, 1)), 0.1)  # type: ignore[arg-type]


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_control_two_step_scalar_random_walk_by_hand(method: str) -> None:
    """Control: x ~ N(1, 2) at t = 0, random walk q = 0.5 m^2/s, z = 2 at 0.4 s and 1.5 at 1 s,
    R = 0.3^2. By hand: P1^- = 2.2, K1 = 2.2/2.29, x1 = 1 + K1, P1 = 2.2 * 0.09 / 2.29;
    P2^- = P1 + 0.3, x2 = x1 + K2 (1.5 - x1), P2 = P2^- 0.09 / (P2^- + 0.09); RTS back:
    C1 = P1 / P2^-, C0 = 2 / 2.2."""
    from estimation.kalman.models import RandomWalk

    s = FixedLagSmoother(RandomWalk(0.5, ndim=1), PositionMeasurement(0.3, state_dim=1, ndim=1), lag=10.0,
                         method=method)  # type: ignore[arg-type]
    s.initialize(0.0, [1.0], [[2.0]])
    s.update(0.4, [2.0])
    s.update(1.0, [1.5])
    r = 0.09
    pm1 = 2.0 + 0.5 * 0.4
    x1, p1 = 1.0 + pm1 / (pm1 + r) * (2.0 - 1.0), pm1 * r / (pm1 + r)
    pm2 = p1 + 0.5 * 0.6
    x2, p2 = x1 + pm2 / (pm2 + r) * (1.5 - x1), pm2 * r / (pm2 + r)
    c1 = p1 / pm2
    xs1, ps1 = x1 + c1 * (x2 - x1), p1 + c1 * (p2 - pm2) * c1
    c0 = 2.0 / pm1
    xs0, ps0 = 1.0 + c0 * (xs1 - 1.0), 2.0 + c0 * (ps1 - pm1) * c0
    times, means, covs = s.window()
    np.testing.assert_array_equal(times, [0.0, 0.4, 1.0])
    np.testing.assert_allclose(means.ravel(), [xs0, xs1, x2], rtol=1e-9)
    np.testing.assert_allclose(covs.ravel(), [ps0, ps1, p2], rtol=1e-9)
    mean, cov = s.newest()
    np.testing.assert_allclose([mean[0], cov[0, 0]], [x2, p2], rtol=1e-9)


@pytest.mark.parametrize("method", ["incremental", "batch"])
@pytest.mark.parametrize(("p0", "q", "r_std"), [(3e5, 0.3, 1e-3), (1e3, 0.5, 0.1)])
def test_window_covariances_with_an_uninformative_prior(method: str, p0: float, q: float, r_std: float) -> None:
    """The process-noise floor added eps P^- (eps = 1e-12) to Q in every direction. The docs
    call it "a relative change of the model of 1e-12", which holds for the prediction, but
    next to an uninformative prior P^- is far above Q (3e5 m^2 against Q(0.1 s) ~ 1e-4 m^2) and
    Q itself changed by eps P^- / Q = 3e-3: the window's covariances were off by 3.3e-5
    (relative, state 1) with a 3e5 m^2 prior and by 1.1e-8 with 1e3 m^2. Expected: the
    whole run's least-squares solution, a GTSAM linear graph built here and solved densely
    (within 1.4e-15 of a 40-digit mpmath solution of the same problem, checked by the
    reviewer), to rtol 1e-9."""
    cv, pm = ConstantVelocity(q), PositionMeasurement(r_std)
    x0, P0 = np.array([0.0, 0.0, 1.0, 0.0]), np.eye(4) * p0
    s = FixedLagSmoother(cv, pm, lag=100.0, method=method)  # type: ignore[arg-type]
    s.initialize(0.0, x0, P0)
    rng = np.random.default_rng(0)
    steps = []
    for k in range(8):
        t = 0.1 * (k + 1)
        z = rng.normal(scale=r_std, size=2) + [t, 0.0]
        s.update(t, z)
        steps.append((0.1, z, np.array(pm.R)))
    xs, ps = _own_graph_solution(x0, P0, steps, cv, np.array(pm.H))
    _, means, covs = s.window()
    sd = np.sqrt(np.einsum("kii->ki", ps))
    assert np.max(np.abs(means - xs) / sd) < 1e-9
    scale = np.abs(ps).max(axis=(1, 2))
    worst = np.max(np.abs(covs - ps).max(axis=(1, 2)) / scale)
    assert worst < 1e-9, f"window covariance off by {worst:.2g} (relative)"
