"""Review round seven: estimation fixes, each checked against scipy or a value worked by hand."""

from __future__ import annotations

import math
from fractions import Fraction as F

import numpy as np
import pytest
from scipy.special import logsumexp

from estimation.beliefs import Categorical, Gaussian
from estimation.discrete import SPRT, BatchDiscreteBayesFilter, DiscreteBayesFilter, LogDiscreteBayesFilter
from estimation.errors import ShapeError, ValidationError
from estimation.kalman import IMMBankState, LinearMeasurement, LinearMotion, PositionMeasurement
from estimation.metrics import angular_error
from estimation.orientation import relative_orientation, world_heading


def test_log_filter_takes_log_likelihoods_beyond_the_float_range() -> None:
    # A scan's summed per-beam log-likelihood of 1000: exp(1000) overflowed in the record
    f = LogDiscreteBayesFilter(Categorical([0.5, 0.5]))
    post = f.update_log([1000.0, 998.0])
    joint = np.log([0.5, 0.5]) + [1000.0, 998.0]
    np.testing.assert_allclose(post.as_float(), np.exp(joint - logsumexp(joint)), rtol=1e-12)
    assert f.log_marginal_likelihood == pytest.approx(logsumexp(joint), rel=1e-12)  # 999.434
    rec = f.history[-1]
    assert rec.evidence == math.inf and rec.log_evidence == pytest.approx(999.4338, abs=1e-4)


def test_sprt_takes_a_likelihood_ratio_below_the_float_range() -> None:
    # l1 / l0 = 5e-324 / 2 rounds to 0: log(0) raised; the difference of logs is -745.13
    f = DiscreteBayesFilter(Categorical([0.5, 0.5], ("FS", "OB")))
    s = SPRT(h1="FS")
    assert s.update_record(f.step(None, [5e-324, 2.0])) is False
    assert s.llr == pytest.approx(math.log(5e-324) - math.log(2.0), rel=1e-12)
    s2 = SPRT(h1="FS")
    s2.update_record(DiscreteBayesFilter(Categorical([0.5, 0.5], ("FS", "OB"))).step(None, [1e200, 1e-200]))
    assert s2.llr == pytest.approx(400 * math.log(10), rel=1e-12)  # 921.03, not inf


def test_exact_filter_keeps_an_evidence_below_the_float_range() -> None:
    # eta = (1 + 3) / 2 * 10^-400 = 2 * 10^-400; float(eta) is 0.0, where math.log raised
    f = DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]))
    post = f.update([F(1, 10**400), F(3, 10**400)])
    assert post.probs[0] == F(1, 4) and post.probs[1] == F(3, 4)
    assert f.log_marginal_likelihood == pytest.approx(math.log(2) - 400 * math.log(10), rel=1e-12)


@pytest.mark.parametrize("cov", [np.diag([1e6, 1e6, -1e-4, 1e-2]),
                                 # positive diagonal, indefinite small block beside a large one:
                                 # eigenvalues 1e6 and 1e-4 +- 2e-4, i.e. -1e-4
                                 np.array([[1e6, 0, 0], [0, 1e-4, 2e-4], [0, 2e-4, 1e-4]])])
def test_a_negative_variance_is_refused_beside_large_ones(cov) -> None:
    with pytest.raises(np.linalg.LinAlgError):  # the oracle refuses it too
        np.linalg.cholesky(cov)
    with pytest.raises(ValidationError, match="cov: expected a positive semi-definite"):
        Gaussian(np.zeros(cov.shape[0]), cov)
    with pytest.raises(ValidationError, match="positive semi-definite"):
        PositionMeasurement(np.diag([1e4, -1e-6]))


def test_round_off_and_zero_variances_still_pass() -> None:
    Gaussian(np.zeros(2), [[1.0, 1.0], [1.0, 1.0 - 1e-16]])  # singular within round-off
    Gaussian(np.zeros(3), np.diag([1e6, 0.0, 1e-12]))
    Gaussian(np.zeros(2), np.zeros((2, 2)))


def test_models_copy_the_callers_arrays() -> None:
    f, q, h, r = np.eye(2), 0.01 * np.eye(2), np.array([[1.0, 0.0]]), np.array([[0.04]])
    motion, meas = LinearMotion(f, q), LinearMeasurement(h, r)
    assert all(a.flags.writeable for a in (f, q, h, r))
    f[0, 1] = 0.1  # the model keeps what it was given
    assert motion.F_matrix[0, 1] == 0.0 and not motion.F_matrix.flags.writeable
    assert not meas.R.flags.writeable


def test_imm_bank_state_copies_the_callers_arrays() -> None:
    probs = np.array([[0.5, 0.5]])
    s = IMMBankState(np.zeros((1, 2, 4)), np.tile(np.eye(4), (1, 2, 1, 1)), probs)
    assert not np.shares_memory(s.probs, probs)
    probs[0] = [2.0, -1.0]
    assert s.probs.tolist() == [[0.5, 0.5]]


def test_batch_filter_takes_float32_priors_like_categorical() -> None:
    p32 = np.array([[0.1, 0.2, 0.7], [0.3, 0.3, 0.4]], dtype=np.float32)
    bank = BatchDiscreteBayesFilter(p32)
    np.testing.assert_allclose(bank.probs.sum(axis=1), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(bank.probs[0], Categorical(p32[0]).as_float(), rtol=0, atol=1e-15)


def test_orientation_refuses_angles_that_are_not_one_per_chair() -> None:
    chairs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    with pytest.raises(ShapeError, match=r"heading: expected one angle per chair, shape \(3,\)"):
        relative_orientation(np.zeros((3, 1)), chairs)
    with pytest.raises(ShapeError, match="alpha"):
        world_heading(np.zeros(4), chairs)
    # one per chair, one for all, and many for one chair still work: alpha = psi - atan2(-c_y, -c_x)
    np.testing.assert_allclose(relative_orientation(np.zeros(3), chairs), [np.pi - 2 * np.pi, np.pi / 2, 0.0])
    assert relative_orientation(0.0, chairs).shape == (3,)
    assert relative_orientation(np.zeros(5), [1.0, 0.0]).shape == (5,)


def test_angular_error_refuses_text() -> None:
    with pytest.raises(ValidationError, match="a"):
        angular_error("3.0", 0.0)
    assert float(angular_error(3.0, -3.0)) == pytest.approx(2 * np.pi - 6.0)


def test_round_off_below_zero_on_a_state_of_zero_variance_passes() -> None:
    # E[x x^T] - mu mu^T of samples with one constant coordinate: its variance comes out a few
    # ulps below zero; a state of zero variance has nothing else in its row to measure against
    Gaussian(np.zeros(2), [[1.0, 0.0], [0.0, 0.3 - 0.1 - 0.2]])  # -2.8e-17
    rng = np.random.default_rng(0)
    for _ in range(200):
        x = rng.normal(size=(50, 3)) * [1.0, 0.3, 0.0] + [0.5, 0.2, 1.7]
        Gaussian(np.zeros(3), (x.T @ x) / 50 - np.outer(x.mean(0), x.mean(0)))
    with pytest.raises(ValidationError, match="negative variance"):
        Gaussian(np.zeros(2), np.diag([1e-8, -5e-10]))


def test_float16_rows_far_from_one_are_refused() -> None:
    from estimation.errors import NotStochasticError

    row = np.full(72, 1.5 / 72, dtype=np.float16)  # sums to 1.5: 8 ulps x 72 states let it pass
    with pytest.raises(NotStochasticError):
        Categorical(row)
    with pytest.raises(NotStochasticError):
        BatchDiscreteBayesFilter(row[None, :])


def test_exact_log_evidence_in_the_float_range_keeps_its_digits() -> None:
    # eta = 1 + 1e-9 as a Fraction of 300-digit integers: the difference of two logs of 690
    # lost 1e-5 of its value; log of the float keeps it
    big = 10**300
    f = DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]))
    f.update([F(big + big // 10**9, big), F(big + big // 10**9, big)])
    assert f.log_marginal_likelihood == pytest.approx(math.log1p(1e-9), rel=1e-9)


def test_orientation_takes_leading_axes_and_one_chair_in_any_form() -> None:
    chairs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    assert relative_orientation(np.zeros((4, 3)), chairs).shape == (4, 3)  # T x N headings
    assert relative_orientation(np.zeros(5), [[1.0, 2.0]]).shape == (5,)
    with pytest.raises(ShapeError):
        relative_orientation(np.zeros((3, 3, 1)), chairs)
