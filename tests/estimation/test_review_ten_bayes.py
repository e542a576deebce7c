"""Review round ten: a robotics engineer unit-testing Bayes updates and smoothers by hand.

Every expected value comes from a hand computation (exact Fractions), a float64 oracle, or a
typed-code check; none from the library's own output.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from estimation.beliefs import Categorical, Gaussian
from estimation.discrete import (
    BatchDiscreteBayesFilter,
    ControlledTransition,
    DiscreteBayesFilter,
    KernelTransition,
    LikelihoodTable,
    MarkovTransition,
)
from estimation.errors import NotStochasticError
from estimation.kalman import IMM, ConstantVelocity, IMMBank, NearlyStationary, PositionMeasurement

# ---------------------------------------------------------------------------------------------
# float32 models: a float32 belief is accepted (checked at float32 precision), but a float32
# transition, kernel, likelihood table or IMM mode matrix was refused as "not stochastic"
# ---------------------------------------------------------------------------------------------

T32 = np.array([[0.9, 0.2], [0.1, 0.8]], dtype=np.float32)  # float64 column sum 0.99999998


def test_float32_transition_gives_the_hand_computed_prediction():
    """A float32 column-stochastic matrix (what a model trained in torch / loaded from a float32
    .npy gives) was refused by MarkovTransition / ControlledTransition with NotStochasticError:
    its columns sum to 0.99999998 in float64, outside the float64 tolerance 1e-9 K, though they
    are one to float32 precision (a float32 Categorical is accepted for the same reason).
    Expected by hand: T p for p = (1/2, 1/2) is (0.55, 0.45) (to float32 precision)."""
    prior = Categorical([0.5, 0.5], ("a", "b"))
    for transition in (MarkovTransition(T32), ControlledTransition({"go": T32})):
        f = DiscreteBayesFilter(prior, transition)
        p = f.predict(None if isinstance(transition, MarkovTransition) else "go")
        np.testing.assert_allclose(p.as_float(), [0.55, 0.45], atol=1e-7)
        assert abs(float(p.as_float().sum()) - 1.0) < 1e-15  # renormalised in float64


def test_float32_kernel_and_table_are_accepted():
    """KernelTransition(float32 kernel) and LikelihoodTable({...: float32 rows}) (and
    ``from_matrix``) raised NotStochasticError for sums of 1 +- 3e-8. Expected: the update of
    (1/2, 1/2) with the likelihood (0.6, 0.3) is (2/3, 1/3), by hand."""
    k = KernelTransition(np.array([0.1, 0.2, 0.4, 0.2, 0.1], dtype=np.float32), 8)
    np.testing.assert_allclose(k.matrix().sum(axis=0), 1.0, atol=1e-15)
    rows = {"o": np.float32([0.6, 0.3]), "c": np.float32([0.4, 0.7])}
    for table in (LikelihoodTable(rows), LikelihoodTable.from_matrix(np.stack(list(rows.values())), ["o", "c"])):
        f = DiscreteBayesFilter(Categorical([0.5, 0.5]), measurement=table)
        np.testing.assert_allclose(f.update("o").as_float(), [2 / 3, 1 / 3], atol=1e-7)


def test_float32_imm_transition_is_accepted():
    """IMM / IMMBank refused a float32 mode matrix [[0.95, 0.1], [0.05, 0.9]] (float64 column
    sums 0.99999999), and IMMBelief float32 mode probabilities of three modes."""
    T = np.array([[0.95, 0.1], [0.05, 0.9]], dtype=np.float32)
    models = [ConstantVelocity(0.5), NearlyStationary()]
    imm = IMM(models, T, PositionMeasurement(0.2))
    IMMBank(models, T, PositionMeasurement(0.2))
    np.testing.assert_allclose(imm.transition.sum(axis=0), 1.0, atol=1e-15)
    b = imm.initial(Gaussian(np.zeros(4), np.eye(4)), np.float32([0.3, 0.7]))
    # hand: c_bar = T mu = (0.95 * 0.3 + 0.1 * 0.7, 0.05 * 0.3 + 0.9 * 0.7) = (0.355, 0.645)
    np.testing.assert_allclose(imm.predict(b, 0.1).probs, [0.355, 0.645], atol=1e-7)


def test_float64_tolerance_is_unchanged_control():
    """Control: a float64 column off by 1e-6 is still refused, float32 or not only where its
    own precision allows; and a float32 column off by 1e-3 is refused too."""
    with pytest.raises(NotStochasticError):
        MarkovTransition([[0.9, 0.2], [0.1 + 1e-6, 0.8]])
    with pytest.raises(NotStochasticError):
        MarkovTransition(np.array([[0.9, 0.2], [0.101, 0.8]], dtype=np.float32))
    with pytest.raises(NotStochasticError):
        IMM([ConstantVelocity(0.5), NearlyStationary()], [[0.95, 0.1], [0.05 + 1e-6, 0.9]],
            PositionMeasurement(0.2))
    bank = BatchDiscreteBayesFilter(np.float32([[0.1, 0.2, 0.7]]))  # already accepted before
    assert abs(float(bank.probs.sum()) - 1.0) < 1e-15


# ---------------------------------------------------------------------------------------------
# typed user code: the documented door example (docs/concepts/discrete_bayes.md, the
# DiscreteBayesFilter docstring) runs, but mypy refused it: numpy's ArrayLike names no Fraction,
# and LinearMotion / LinearMeasurement / IMMBelief / Tracklet took only ndarrays (R: Array, not
# the documented std float). tests/typecheck/user_code.py (mypy in `make test`) now holds them.
# ---------------------------------------------------------------------------------------------


def test_documented_typed_user_code_runs():
    """tests/typecheck/user_code.py, which mypy checks in `make test` (13 errors before the fix),
    also runs, and its door numbers are the book's: the update of (1/2, 1/2) by the likelihood
    (1/2, 1/4) is (2/3, 1/3) (hand)."""
    import runpy
    from pathlib import Path

    scope = runpy.run_path(str(Path(__file__).parents[1] / "typecheck" / "user_code.py"))
    assert list(scope["posterior"].probs) == [F(2, 3), F(1, 3)]


# ---------------------------------------------------------------------------------------------
# FixedLagSmoother: the incremental (iSAM2) smoother rebuilt after a failed update was wrong
# once states had been marginalised; a copy shared the GTSAM engine with the original
# ---------------------------------------------------------------------------------------------


def _filterpy_run(ts, zs, skip=()):
    """filterpy's Kalman filter over (ts, zs) from N(0, I) at t = 0: the newest (x, P) after each
    step, skipping the indices in ``skip`` (an independent oracle of the smoother's newest)."""
    from filterpy.kalman import KalmanFilter as FilterpyKF

    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.1)
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.H, kf.R = np.zeros(4), np.eye(4), np.array(pm.H), np.array(pm.R)
    t, out = 0.0, {}
    for k, (tk, z) in enumerate(zip(ts, zs, strict=True)):
        if k in skip:
            continue
        kf.F, kf.Q = cv.F(tk - t), cv.Q(tk - t)
        kf.predict()
        kf.update(z)
        t, out[k] = tk, (kf.x.copy(), kf.P.copy())
    return out


def _data(n=36, seed=3):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.uniform(0.05, 0.2, n)), rng.normal(size=(n, 2)) * 3.0


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_fixed_lag_smoother_after_a_failed_update_still_equals_the_kalman_filter(method):
    """A measurement with R std 1e-160 makes GTSAM fail ("indeterminate linear system"); update
    raises ValidationError and, as documented, "a failed call adds nothing": the smoother is
    rebuilt from its last graph. For the incremental smoother the rebuilt graph read iSAM2's
    marginal factor (a LinearContainerFactor on the change from iSAM2's linearization point) as
    a change from the estimate: the newest mean then differed from the Kalman filter's by
    ~0.1-0.3 m for the rest of the run. Expected: filterpy's KF skipping that measurement."""
    from estimation.errors import ValidationError
    from estimation.smoothing import FixedLagSmoother

    ts, zs = _data()
    s = FixedLagSmoother(ConstantVelocity(0.5), PositionMeasurement(0.1), lag=0.5, method=method)
    s.initialize(0.0, np.zeros(4), np.eye(4))
    for k in range(20):
        s.update(ts[k], zs[k])
    with pytest.raises(ValidationError, match="GTSAM could not solve"):
        s.update(ts[20], zs[20], R=1e-160)
    ref = _filterpy_run(ts, zs, skip={20})
    for k in range(21, len(ts)):
        s.update(ts[k], zs[k])
        mean, cov = s.newest()
        np.testing.assert_allclose(mean, ref[k][0], atol=1e-8)
        np.testing.assert_allclose(cov, ref[k][1], atol=1e-8)


@pytest.mark.parametrize("method", ["incremental", "batch"])
def test_copied_fixed_lag_smoother_is_independent_and_still_right(method):
    """copy.copy(smoother) shared the GTSAM smoother and the key lists with the original, so
    updating the copy added states to the original's window; copy.deepcopy raised TypeError
    (GTSAM objects cannot be pickled). Expected: the original keeps its window and the copy (and
    a copy of the copy) goes on exactly as filterpy's Kalman filter does."""
    import copy

    from estimation.smoothing import FixedLagSmoother

    ts, zs = _data()
    ref = _filterpy_run(ts, zs)
    s = FixedLagSmoother(ConstantVelocity(0.5), PositionMeasurement(0.1), lag=0.5, method=method)
    s.initialize(0.0, np.zeros(4), np.eye(4))
    for k in range(20):
        s.update(ts[k], zs[k])
    times, means, _ = s.window()
    shallow, deep = copy.copy(s), copy.deepcopy(s)
    for c in (shallow, deep):
        c.update(ts[20], zs[20])
    np.testing.assert_array_equal(s.window()[0], times)  # the original is untouched
    np.testing.assert_allclose(s.window()[1], means, atol=1e-12)
    again = copy.deepcopy(deep)
    for c in (deep, again):
        for k in range(21, len(ts)):
            c.update(ts[k], zs[k])
        np.testing.assert_allclose(c.newest()[0], ref[len(ts) - 1][0], atol=1e-8)
        np.testing.assert_allclose(c.newest()[1], ref[len(ts) - 1][1], atol=1e-8)


# ---------------------------------------------------------------------------------------------
# UKF at map-frame coordinates: not fixed (a limit of the default alpha), documented
# ---------------------------------------------------------------------------------------------


def _ukf_against_filterpy_kf(offset: float, alpha: float = 1e-3) -> None:
    """30 steps of a linear CV model at positions ``offset`` m: the UKF (exact for a linear model)
    against filterpy's KalmanFilter, to 1 % of a standard deviation and 1 % of the covariance."""
    from filterpy.kalman import KalmanFilter as FilterpyKF

    from estimation.kalman import UnscentedKalmanFilter

    rng = np.random.default_rng(3)
    cv, pm = ConstantVelocity(0.5), PositionMeasurement(0.01)
    H = np.array(pm.H)
    ukf = UnscentedKalmanFilter(lambda x, dt: cv.F(dt) @ x, lambda x: H @ x, cv.Q, pm.R, 4, alpha=alpha)
    x0, P0 = np.array([offset, offset, 1.0, 0.0]), np.diag([1.0, 1.0, 0.5, 0.5])
    kf = FilterpyKF(4, 2)
    kf.x, kf.P, kf.F, kf.Q, kf.H, kf.R = x0.copy(), P0.copy(), cv.F(0.1), cv.Q(0.1), H, np.array(pm.R)
    b = Gaussian(x0, P0)
    for _ in range(30):
        z = x0[:2] + rng.normal(size=2) * 0.01
        b = ukf.update(ukf.predict(b, 0.1), z)
        kf.predict()
        kf.update(z)
    assert np.all(np.abs(b.mean - kf.x) <= 0.01 * np.sqrt(np.diag(kf.P)))
    np.testing.assert_allclose(b.cov, kf.P, rtol=0.01, atol=1e-12)


@pytest.mark.xfail(strict=True, reason="UKF's default alpha = 1e-3 puts the sigma points 2e-3 std from a "
                   "mean of 5e6 m, so rounding the points themselves costs ~0.06 std (filterpy's UKF errs "
                   "alike); docs/concepts/kalman.md: filter in a local frame or raise alpha")
def test_ukf_on_a_linear_model_at_utm_coordinates_equals_the_kalman_filter():
    """For a linear model the unscented transform is exact, so the UKF must equal the Kalman
    filter. At UTM-like coordinates (x, y = 5e6 m, a street robot's map frame) with the default
    alpha = 1e-3 it is off by up to 0.06 standard deviations over 30 steps (more than this test's
    0.01)."""
    _ukf_against_filterpy_kf(5e6)


def test_ukf_at_utm_coordinates_with_alpha_one_or_in_a_local_frame_control():
    """Control: the same run in a local frame (5 m), or with alpha = 1 (1e-4 std off), holds."""
    _ukf_against_filterpy_kf(5.0)
    _ukf_against_filterpy_kf(5e6, alpha=1.0)


# ---------------------------------------------------------------------------------------------
# numpy integer models: exact like Python ints (a Categorical of numpy ints already was)
# ---------------------------------------------------------------------------------------------


def test_numpy_integer_transition_keeps_a_hand_computed_belief_exact():
    """MarkovTransition(np.array(..., dtype=int)) (e.g. np.eye(K, dtype=int) for a static state)
    was a float model: an exact prior turned into floats and the engineer's
    ``posterior == Fraction(...)`` failed, while the same matrix as a list of ints, a likelihood
    table of numpy ints and a Categorical of numpy ints are exact. Hand: T = [[1, 1], [0, 0]]
    sends (1/3, 2/3) to (1, 0); a likelihood (1, 2) leaves it (1, 0); with the identity and the
    likelihood (1, 2), (1/3, 2/3) becomes (1/5, 4/5)."""
    prior = Categorical([F(1, 3), F(2, 3)])
    f = DiscreteBayesFilter(prior, MarkovTransition(np.array([[1, 1], [0, 0]])))
    assert list(f.predict().probs) == [F(1), F(0)]
    g = DiscreteBayesFilter(prior, MarkovTransition(np.eye(2, dtype=np.int64)))
    rec = g.step(None, np.array([1, 2]))
    assert list(rec.posterior.probs) == [F(1, 5), F(4, 5)] and rec.evidence == F(5, 3)
    k = KernelTransition(np.array([0, 1, 0]), 4)
    assert k.exact and k.exact_matrix() is not None


def test_numpy_float_transition_stays_float_control():
    """Control: numpy floats are not exact (0.1 is no tenth), as before."""
    f = DiscreteBayesFilter(Categorical([F(1, 3), F(2, 3)]), MarkovTransition(np.eye(2)))
    assert not f.predict().exact
