"""Review round five of the Kalman models, the covariance checks and the metrics against hand
values: each test fails without its fix."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.beliefs import Gaussian
from estimation.errors import NonFiniteError, ShapeError, ValidationError
from estimation.kalman import (
    ConstantVelocity,
    KalmanFilter,
    KalmanFilterBank,
    MerweScaledSigmaPoints,
    NearlyStationary,
    PositionMeasurement,
)
from estimation.metrics import ClearMotAccumulator, accuracy_over_time, gospa, match_within, ospa


def test_small_indefinite_or_asymmetric_covariances_are_refused() -> None:
    # An absolute tolerance (1e-9 for any matrix below 1) let a variance of -5e-10 through; it
    # came out as a negative posterior variance and a negative Mahalanobis distance.
    with pytest.raises(ValidationError, match="positive semi-definite"):
        Gaussian([0, 0], [[1e-8, 0], [0, -5e-10]])
    with pytest.raises(ValidationError, match="symmetric"):
        Gaussian([0, 0], [[1e-8, 5e-10], [-5e-10, 1e-8]])
    kf = KalmanFilter(ConstantVelocity(0.1), PositionMeasurement(0.1))
    with pytest.raises(ValidationError, match="R"):
        kf.update(Gaussian(np.zeros(4), np.eye(4)), [0, 0], R=[[1e-6, 0], [0, -5e-10]])
    # round-off at any scale still passes: 1e-20 I with an asymmetry of 1e-16 of its size
    tiny = 1e-20 * np.eye(2)
    tiny[0, 1] = 1e-36
    assert Gaussian([0, 0], tiny).cov[0, 0] == 1e-20
    Gaussian([0, 0], np.zeros((2, 2)))  # a point mass is PSD


def test_nearly_stationary_with_a_huge_time_constant_stays_finite() -> None:
    # tau = 1e160: tau * tau overflowed to inf and x**3 underflowed to 0, so Q was NaN.
    # The series 2 s2 dt^3 / tau (1/3 - ...) by hand: 2 * 0.05^2 * 0.1^3 / (3e160) = 1.6667e-166.
    q = NearlyStationary(1e160, 0.05, 0.0).Q(0.1)
    assert np.all(np.isfinite(q))
    assert q[0, 0] == pytest.approx(2 * 0.05**2 * 0.1**3 / 3e160, rel=1e-9)


@pytest.mark.parametrize(("kw", "error", "match"), [
    ({"beta": float("nan")}, NonFiniteError, "beta: expected a finite number"),
    ({"kappa": float("inf")}, NonFiniteError, "kappa"),
    ({"alpha": "0.5"}, ValidationError, "alpha: expected a real number"),
    ({"n": 2.5}, ValidationError, "n: expected an integer >= 1"),
])
def test_sigma_point_settings_are_named(kw: dict, error: type, match: str) -> None:
    # beta NaN gave Wc[0] = NaN, kappa inf Wm[0] = NaN, and the UKF a NaN covariance.
    with pytest.raises(error, match=match):
        MerweScaledSigmaPoints(**{"n": 2, "alpha": 0.5, **kw})


def test_the_bank_refuses_text_and_complex_numbers() -> None:
    # np.asarray(dtype=float) parsed "0" as 0 and dropped imaginary parts.
    b = KalmanFilterBank(ConstantVelocity(0.1), PositionMeasurement(0.1))
    with pytest.raises(ValidationError, match="mean: expected a numeric array of real numbers, got str"):
        b.predict([["0", "0", "1", "0"]], np.eye(4)[None], 1.0)
    with pytest.raises(ValidationError, match="mean: .*complex"):
        b.predict(np.zeros((1, 4)) + 0j, np.eye(4)[None], 1.0)
    with pytest.raises(ValidationError, match="z: .*str"):
        b.update(np.zeros((1, 4)), np.eye(4)[None], [["1", "2"]])


def test_accuracy_over_time_takes_booleans_only() -> None:
    # 0.5, 2 or NaN all counted as correct through a bool cast.
    for bad in ([0.5, 0.2], [float("nan"), 1.0], [2, 0]):
        with pytest.raises(ValidationError, match="correct: expected booleans"):
            accuracy_over_time([0.0, 0.5], bad, [0.0, 1.0])
    _, acc, n = accuracy_over_time([0.0, 0.5], [0, 1], [0.0, 1.0])
    assert acc.tolist() == [0.5] and n.tolist() == [2]


@pytest.mark.parametrize("bad", ["1", None, True, float("inf"), float("nan"), 0.0])
def test_matching_thresholds_are_checked_alike(bad: object) -> None:
    with pytest.raises(ValidationError, match="threshold: expected a finite distance > 0"):
        ClearMotAccumulator(bad)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="threshold: expected a finite distance > 0"):
        match_within([[0.0, 0.0]], [[0.1, 0.0]], bad)  # type: ignore[arg-type]


def test_point_sets_of_two_dimensions_are_refused_when_one_is_empty() -> None:
    with pytest.raises(ShapeError, match="truths: expected points of dimension 3, got 2"):
        gospa(np.zeros((0, 3)), [[0.0, 0.0]])
    with pytest.raises(ShapeError, match="dimension"):
        ospa(np.zeros((0, 3)), [[0.0, 0.0]])
    # three estimates of no dimension are not an empty set
    with pytest.raises(ShapeError, match=r"estimates: expected points of dimension >= 1, got shape \(3, 0\)"):
        ospa(np.zeros((3, 0)), np.zeros((0, 2)))
    # an empty list says nothing of its dimension: c for each unmatched point, as before
    assert ospa([], [[0.0, 0.0, 0.0]], c=2.0) == 2.0


def test_nonlinear_filters_refuse_a_state_dimension_below_one() -> None:
    from estimation.kalman import ExtendedKalmanFilter, UnscentedKalmanFilter

    def f(x: np.ndarray, dt: float) -> np.ndarray:
        return x

    for bad in (0, 2.5):
        with pytest.raises(ValidationError, match="dim: expected an integer >= 1"):
            ExtendedKalmanFilter(f, lambda x, dt: np.eye(1), lambda x: x, lambda x: np.eye(1), 0.1, 0.1, dim=bad)
        with pytest.raises(ValidationError, match="dim"):
            UnscentedKalmanFilter(f, lambda x: x, 0.1, 0.1, dim=bad)
