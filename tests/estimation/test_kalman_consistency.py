"""NIS / NEES: hand values, vectorised shapes, and a chi-square consistency test."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.stats import chi2

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from estimation.kalman import ConstantVelocity, KalmanFilterBank, PositionMeasurement, nees, nis


def test_hand_values() -> None:
    # nu = [1, 2], S = diag(1, 4): 1^2/1 + 2^2/4 = 2
    assert float(nis([1.0, 2.0], np.diag([1.0, 4.0]))) == pytest.approx(2.0)
    # e = [3], P = [[9]]: 9 / 9 = 1
    assert float(nees([3.0], [[9.0]])) == pytest.approx(1.0)
    # correlated: e = [1, 1], P = [[2, 1], [1, 2]], P^-1 = [[2, -1], [-1, 2]] / 3 -> (2-1-1+2)/3
    assert float(nees([1.0, 1.0], [[2.0, 1.0], [1.0, 2.0]])) == pytest.approx(2.0 / 3.0)


def test_vectorised_over_leading_axes() -> None:
    rng = np.random.default_rng(0)
    e = rng.normal(size=(5, 7, 3))
    A = rng.normal(size=(5, 7, 3, 3))
    P = A @ np.swapaxes(A, -1, -2) + np.eye(3)
    out = nees(e, P)
    assert out.shape == (5, 7)
    assert out[2, 4] == pytest.approx(e[2, 4] @ np.linalg.solve(P[2, 4], e[2, 4]))


def _simulate_and_filter(
    r_filter: float, runs: int = 400, steps: int = 40, seed: int = 42
) -> tuple[np.ndarray, np.ndarray]:
    """Monte Carlo over ``runs`` CV targets in one bank; NEES (steps, runs), NIS (steps, runs)."""
    rng = np.random.default_rng(seed)
    q, r_true, dt = 0.5, 0.3, 0.1
    cv = ConstantVelocity(q)
    bank = KalmanFilterBank(cv, PositionMeasurement(r_filter))
    F, Q = cv.F(dt), cv.Q(dt)
    P0 = np.diag([1.0, 1.0, 0.5, 0.5])
    truth = rng.multivariate_normal(np.zeros(4), P0, size=runs)  # drawn from the prior
    mean, cov = np.zeros((runs, 4)), np.tile(P0, (runs, 1, 1))
    out_nees, out_nis = np.empty((steps, runs)), np.empty((steps, runs))
    for k in range(steps):
        truth = truth @ F.T + rng.multivariate_normal(np.zeros(4), Q, size=runs)
        z = truth[:, :2] + rng.normal(scale=r_true, size=(runs, 2))
        mean, cov = bank.predict(mean, cov, dt)
        nu, S = bank.innovation(mean, cov, z)
        out_nis[k] = nis(nu, S)
        mean, cov = bank.update(mean, cov, z)
        out_nees[k] = nees(truth - mean, cov)
    return out_nees, out_nis


def test_nees_and_nis_are_chi_square_consistent() -> None:
    runs, steps, d, m = 400, 40, 4, 2
    e, n = _simulate_and_filter(r_filter=0.3, runs=runs, steps=steps)
    # Sum over runs at each step is chi-square with runs * dof; two-sided 99.9 % per step,
    # Bonferroni-corrected over the steps
    alpha = 1e-3 / steps
    for stat, dof in ((e, d), (n, m)):
        lo, hi = chi2.ppf([alpha / 2, 1 - alpha / 2], runs * dof) / runs
        per_step = stat.mean(axis=1)
        assert np.all((per_step > lo) & (per_step < hi)), (per_step.min(), per_step.max(), lo, hi)
    assert e.mean() == pytest.approx(d, rel=0.05)
    assert n.mean() == pytest.approx(m, rel=0.05)


def test_an_overconfident_filter_fails_the_same_bound() -> None:
    # the filter believes R std 0.1 m where the sensor has 0.3 m: NIS and NEES far above dof
    runs, steps, d = 400, 40, 4
    e, n = _simulate_and_filter(r_filter=0.1, runs=runs, steps=steps)
    hi = chi2.ppf(1 - 1e-3 / steps / 2, runs * d) / runs
    assert e[steps // 2 :].mean(axis=1).min() > hi
    assert n.mean() > 3 * 2


def test_bad_input() -> None:
    with pytest.raises(ShapeError, match="S: expected shape"):
        nis(np.zeros(2), np.eye(3))
    with pytest.raises(ShapeError, match="P: expected shape"):
        nees(np.zeros((4, 2)), np.eye(2))
    with pytest.raises(NonFiniteError, match="err"):
        nees([np.nan, 0.0], np.eye(2))
    with pytest.raises(ValidationError, match="P: expected invertible"):
        nees([1.0, 0.0], np.zeros((2, 2)))
    assert_allclose(nees(np.zeros((3, 2)), np.tile(np.eye(2), (3, 1, 1))), 0.0)


@pytest.mark.parametrize(
    ("P", "match"),
    [
        ([[-1.0, 0.0], [0.0, 1.0]],
         r"P: expected a positive semi-definite matrix, got the negative variance -1 at \[0, 0\]"),
        ([[1.0, 2.0], [2.0, 1.0]], r"P: expected a positive semi-definite matrix, smallest eigenvalue -1"),
        ([[1.0, 0.5], [0.0, 1.0]], r"P: expected a symmetric matrix"),
        ([[1.0, 0.0], [0.0, 0.0]], r"P: expected invertible \(positive-definite\)"),
    ],
)
def test_nees_and_nis_reject_covariances_that_are_not_positive_definite(P: list, match: str) -> None:
    # nees([1, 0], [[-1, 0], [0, 1]]) used to return -1.0
    with pytest.raises(ValidationError, match=match):
        nees([1.0, 0.0], P)
    with pytest.raises(ValidationError, match=match.replace("P:", "S:")):
        nis([1.0, 0.0], P)
    stack = np.stack([np.eye(2), np.asarray(P)])  # one bad matrix in a stack is enough
    with pytest.raises(ValidationError, match=match):
        nees(np.zeros((2, 2)), stack)
