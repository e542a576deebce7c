"""Transition and measurement models, the batch filter and the log-space filter on hand-worked cases."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from scipy.stats import norm

from estimation.beliefs import Categorical
from estimation.discrete import (
    BatchDiscreteBayesFilter,
    ConfusionMatrixModel,
    ControlledTransition,
    DiscreteBayesFilter,
    KernelTransition,
    LikelihoodTable,
    LogDiscreteBayesFilter,
    MarkovTransition,
)
from estimation.errors import ZeroEvidenceError


def test_kernel_transition_by_hand() -> None:
    kernel = [F(1, 4), F(1, 2), F(1, 4)]
    start = Categorical([1, 0, 0, 0])
    # offset 1 (the centre) means "no motion": shift -1 with 1/4, 0 with 1/2, +1 with 1/4,
    # and the -1 shift of cell 0 wraps to cell 3.
    centred = DiscreteBayesFilter(start, KernelTransition(kernel, 4))
    assert centred.predict().probs.tolist() == [F(1, 2), F(1, 4), 0, F(1, 4)]
    # offset 0: kernel[0] is no motion, kernel[1] one cell forward, kernel[2] two.
    ahead = DiscreteBayesFilter(start, KernelTransition(kernel, 4, offset=0))
    assert ahead.predict().probs.tolist() == [F(1, 4), F(1, 2), F(1, 4), 0]
    # T[i, j] = kernel weight of the shift (i - j) mod 4; for offset 1, T[3, 0] = 1/4 (shift -1).
    t = KernelTransition(kernel, 4).exact_matrix()
    assert t is not None and t[3, 0] == F(1, 4) and t[2, 0] == 0


def test_kernel_longer_than_the_grid_wraps() -> None:
    # K = 2, kernel over shifts -1, 0, +1: shifts -1 and +1 both land on the other cell.
    t = KernelTransition([0.2, 0.5, 0.3], 2).matrix()
    np.testing.assert_allclose(t, [[0.5, 0.5], [0.5, 0.5]], atol=1e-15)


def test_gaussian_turn_kernel_against_scipy_normal() -> None:
    # K = 4 bins of w = pi/2; sigma * sqrt(dt) = w/2, so the bin edges of shift d sit at
    # (2d - 1) and (2d + 1) standard deviations; shift d also collects d + 4n (wrapping).
    w = np.pi / 2
    model = KernelTransition.gaussian_turn(4, sigma_per_sqrt_s=w / 2 / np.sqrt(0.25))
    c = model.kernel(0.25)
    phi = norm.cdf
    c0 = phi(1) - phi(-1)
    c1 = phi(3) - phi(1) + phi(-5) - phi(-7)
    c2 = 2 * (phi(5) - phi(3))
    np.testing.assert_allclose(c, [c0, c1, c2, c1], atol=1e-9)
    # Column j of T is the kernel rotated to start at j.
    np.testing.assert_allclose(model.matrix(dt=0.25)[:, 1], [c1, c0, c1, c2], atol=1e-9)


def test_gaussian_turn_drift_and_zero_dt() -> None:
    model = KernelTransition.gaussian_turn(8, 0.0, turn_rate=np.pi / 2)
    # 8 bins of 45 deg; a 90 deg/s turn over 1 s moves every bin by 2, and dt = 0 is the identity.
    np.testing.assert_array_equal(model.matrix(dt=1.0) @ np.eye(8)[0], np.eye(8)[2])
    np.testing.assert_array_equal(model.matrix(dt=0.0), np.eye(8))
    # Width grows with dt: variance of the shift (in bins^2) is sigma^2 dt / w^2.
    wide = KernelTransition.gaussian_turn(72, 0.4)
    shifts = np.arange(72)
    shifts[shifts > 36] -= 72
    w = 2 * np.pi / 72
    for dt in (0.1, 1.0):
        c = wide.kernel(dt)
        # discretising to bins adds the uniform-rounding variance 1/12 bin^2 (Sheppard).
        assert (c * shifts**2).sum() == pytest.approx(0.4**2 * dt / w**2 + 1 / 12, rel=1e-3)


def test_confusion_matrix_model_by_hand() -> None:
    # Counts, rows = truth (FS, OB), columns = reported (fs, ob):  FS: 8 2,  OB: 1 9.
    # Laplace alpha = 1 over Z = 2 labels: P(z | x) = (C[x, z] + 1) / (row total + 2)
    #   P(fs|FS) = 9/12 = 3/4   P(ob|FS) = 3/12 = 1/4
    #   P(fs|OB) = 2/12 = 1/6   P(ob|OB) = 10/12 = 5/6
    model = ConfusionMatrixModel([[8, 2], [1, 9]], ["fs", "ob"], ["FS", "OB"], alpha=1)
    assert model.exact_matrix is not None
    assert model.exact_matrix.tolist() == [[F(3, 4), F(1, 6)], [F(1, 4), F(5, 6)]]
    as_float = ConfusionMatrixModel([[8, 2], [1, 9]], ["fs", "ob"], ["FS", "OB"], alpha=1.0)
    np.testing.assert_allclose(as_float.matrix, [[0.75, 1 / 6], [0.25, 5 / 6]], atol=1e-15)
    # No smoothing: a count of zero is a likelihood of exactly zero.
    hard = ConfusionMatrixModel([[10, 0], [0, 10]], ["fs", "ob"], alpha=0)
    assert hard.likelihood("ob")[0] == 0.0
    # Smoothed, the same counts give 1/12 instead of 0: (0 + 1) / (10 + 2).
    soft = ConfusionMatrixModel([[10, 0], [0, 10]], ["fs", "ob"], alpha=F(1))
    assert soft.exact_likelihood("ob").tolist() == [F(1, 12), F(11, 12)]


def test_likelihood_table_from_matrix_and_log() -> None:
    table = LikelihoodTable.from_matrix([[0.9, 0.3], [0.1, 0.7]], ["hit", "miss"], ["A", "B"])
    np.testing.assert_array_equal(table.likelihood("miss"), [0.1, 0.7])
    np.testing.assert_allclose(table.log_likelihood("hit"), np.log([0.9, 0.3]))
    partial = LikelihoodTable({"hit": [0.9, 0.3]}, exhaustive=False)
    assert partial.labels == ("hit",)


def test_batch_with_labels_mask_and_per_filter_controls() -> None:
    states = ("open", "closed")
    trans = ControlledTransition({"push": [[1, 0.8], [0, 0.2]], "nothing": np.eye(2)}, states)
    sensor = LikelihoodTable({"open": [0.6, 0.2], "closed": [0.4, 0.8]}, states)
    bank = BatchDiscreteBayesFilter(np.full((3, 2), 0.5), trans, sensor, labels=states)
    bank.predict(["nothing", "push", "push"])
    # filter 0: (1/2, 1/2) then z=open -> (3/4, 1/4), eta = 2/5
    # filter 1: push -> (1/2 + 0.8/2, 0.2/2) = (0.9, 0.1); z=closed -> (0.36, 0.08)/0.44
    # filter 2: push -> (0.9, 0.1); no measurement -> (0.9, 0.1), eta = 1
    bank.update(["open", "closed", None])
    np.testing.assert_allclose(bank.probs, [[0.75, 0.25], [0.36 / 0.44, 0.08 / 0.44], [0.9, 0.1]],
                               atol=1e-12)
    np.testing.assert_allclose(bank.evidence, [0.4, 0.44, 1.0], atol=1e-12)
    # Same measurement for all but mask filter 0 out.
    bank.update("open", mask=np.array([False, True, True]))
    assert bank.probs[0, 0] == pytest.approx(0.75)
    assert bank.belief(2)["open"] == pytest.approx(0.54 / 0.56)  # (0.9*0.6, 0.1*0.2) / 0.56


def test_batch_zero_evidence_names_the_filters_and_changes_nothing() -> None:
    bank = BatchDiscreteBayesFilter([[1.0, 0.0], [0.5, 0.5]])
    before = bank.probs.copy()
    with pytest.raises(ZeroEvidenceError, match=r"filters \[0\]"):
        bank.update([[0.0, 1.0], [0.0, 1.0]])
    np.testing.assert_array_equal(bank.probs, before)


def test_log_space_survives_a_long_run_where_linear_space_underflows() -> None:
    # Static two-state problem; every measurement favours A by 1e300 : 1 (likelihoods 1 and 1e-300).
    # After n updates the exact log-odds is log P(B)/P(A) = n * log(1e-300) (equal priors).
    table = LikelihoodTable({"a": [1.0, 1e-300], "b": [0.0, 1.0]}, ("A", "B"), exhaustive=False)
    n = 100_000
    lin = DiscreteBayesFilter(Categorical([0.5, 0.5], ("A", "B")), None, table, max_history=0)
    log = LogDiscreteBayesFilter(Categorical([0.5, 0.5], ("A", "B")), None, table, max_history=0)
    for _ in range(n):
        log.update("a")
    for _ in range(3):
        lin.update("a")
    assert lin.belief["B"] == 0.0  # (1e-300)^2 / 2 has underflowed to 0 in linear space
    lp = log.log_probs
    assert lp[1] - lp[0] == pytest.approx(n * np.log(1e-300), rel=1e-9)
    # log P(z_1..n) = log(1/2 * 1 + 1/2 * 1e-300n) ~ log(1/2)
    assert log.log_marginal_likelihood == pytest.approx(np.log(0.5), abs=1e-9)
    # "b" rules A out; only the log-space filter still holds the mass of B.
    with pytest.raises(ZeroEvidenceError):
        lin.update("b")
    assert log.update("b")["B"] == 1.0
    # Likelihoods below the float range go in as logs: e^-1e5 vs 1.
    log2 = LogDiscreteBayesFilter(Categorical([0.5, 0.5]))
    log2.update_log([-1e5, 0.0])
    assert log2.log_probs[0] == pytest.approx(-1e5, rel=1e-12)


def test_exactness_is_dropped_for_float_models() -> None:
    f = DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]), MarkovTransition([[0.5, 0.5], [0.5, 0.5]]))
    assert f.exact
    assert not f.predict().exact
    g = DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]))
    assert g.update([F(1, 3), F(2, 3)]).probs.tolist() == [F(1, 3), F(2, 3)]
    assert not g.update([0.5, 0.5]).exact


def test_log_space_prediction_keeps_states_below_the_float_range() -> None:
    # Belief log p = (0, -1e5) up to normalisation. A swap T = [[0, 1], [1, 0]] moves the tiny
    # mass to A and the large one to B: log pbar = (-1e5, 0); the identity keeps (0, -1e5).
    for t, expected in (([[0.0, 1.0], [1.0, 0.0]], [-1e5, 0.0]), (np.eye(2), [0.0, -1e5])):
        f = LogDiscreteBayesFilter(Categorical([0.5, 0.5]), MarkovTransition(t))
        f.update_log([0.0, -1e5])
        f.predict()
        lp = f.log_probs
        np.testing.assert_allclose(lp - lp.max(), expected, rtol=1e-12)
    # A state fed only by tiny states still gets the exact log-sum: row C of T takes
    # 1/2 from A and 1/2 from B, both at log p = -1e5 relative to the state D that holds the mass.
    t = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    t[:, 0] = [0.5, 0, 0.5, 0]
    t[:, 1] = [0, 0.5, 0.5, 0]
    f = LogDiscreteBayesFilter(Categorical.uniform(4), MarkovTransition(t))
    f.update_log([-1e5, -1e5, -np.inf, 0.0])
    f.predict()
    lp = f.log_probs
    # log pbar_C - log pbar_D = log(1/2 e^-1e5 + 1/2 e^-1e5) - 0 = -1e5
    assert lp[2] - lp[3] == pytest.approx(-1e5, rel=1e-12)
    assert lp[0] - lp[3] == pytest.approx(-1e5 + np.log(0.5), rel=1e-12)


# -- review: column renormalisation, underflowing likelihoods, batch labels --------------------


def test_columns_within_tolerance_are_renormalised_so_predict_only_runs_do_not_drift() -> None:
    # Columns sum to 1 + 9e-10 (accepted, within 1e-9 K). Unnormalised, the belief's total grew
    # by that factor per step: 1e5 predicts gave a sum of 1.00009, no longer a valid Categorical.
    e = 9e-10
    t = MarkovTransition([[0.7 + e, 0.2 + e], [0.3, 0.8]])
    np.testing.assert_allclose(t.matrix().sum(axis=0), 1.0, rtol=0, atol=4e-16)
    # hand: column j divided by its sum 1 + e
    np.testing.assert_allclose(t.matrix(), [[(0.7 + e) / (1 + e), (0.2 + e) / (1 + e)],
                                            [0.3 / (1 + e), 0.8 / (1 + e)]], rtol=1e-15)
    f = DiscreteBayesFilter(Categorical([0.5, 0.5]), t, max_history=0)
    bank = BatchDiscreteBayesFilter([[0.5, 0.5], [1.0, 0.0]], t)
    for _ in range(100_000):
        f.predict()
        bank.predict()
    assert abs(float(f.belief.probs.sum()) - 1.0) < 1e-10
    Categorical(f.belief.probs)  # still validates
    np.testing.assert_allclose(bank.probs.sum(axis=1), 1.0, rtol=0, atol=1e-10)
    # the stationary distribution of the normalised chain: pi_0 = T01 / (T01 + T10)
    a, b = (0.2 + e) / (1 + e), 0.3 / (1 + e)
    np.testing.assert_allclose(f.belief.probs, [a / (a + b), b / (a + b)], rtol=1e-9)


def test_kernels_and_controlled_matrices_are_renormalised_and_exact_models_untouched() -> None:
    e = 4e-10
    k = KernelTransition([0.25 + e, 0.5, 0.25], 5)
    assert float(np.sum(k.kernel)) == pytest.approx(1.0, abs=4e-16)
    np.testing.assert_allclose(k.matrix().sum(axis=0), 1.0, rtol=0, atol=4e-16)
    c = ControlledTransition({"go": [[0.5 + e, 0.0], [0.5, 1.0]]})
    np.testing.assert_allclose(c.matrix("go").sum(axis=0), 1.0, rtol=0, atol=4e-16)
    exact = MarkovTransition([[F(1, 3), F(1, 2)], [F(2, 3), F(1, 2)]])
    m = exact.exact_matrix()
    assert m is not None and m.tolist() == [[F(1, 3), F(1, 2)], [F(2, 3), F(1, 2)]]
    # a column that already sums to exactly 1.0 in floats is kept bit for bit
    assert MarkovTransition([[0.25, 0.5], [0.75, 0.5]]).matrix().tolist() == [[0.25, 0.5], [0.75, 0.5]]


def test_linear_filter_rescales_likelihoods_that_underflow() -> None:
    # L = [5e-324, 5e-324]: the products L_i p_i underflow to 0 in floats, but the evidence
    # is 5e-324 > 0 and the posterior is the prior, as the log-space filter gives.
    lin = DiscreteBayesFilter(Categorical([0.5, 0.5]))
    log = LogDiscreteBayesFilter(Categorical([0.5, 0.5]))
    lik = [5e-324, 5e-324]
    assert lin.update(lik).probs.tolist() == [0.5, 0.5]  # was ZeroEvidenceError
    np.testing.assert_allclose(lin.belief.probs, log.update(lik).probs, rtol=1e-15)
    rec = lin.history[-1]
    assert rec.log_evidence == pytest.approx(np.log(5e-324), rel=1e-12)
    assert lin.log_marginal_likelihood == pytest.approx(log.log_marginal_likelihood, rel=1e-12)
    # unequal tiny likelihoods: posterior proportional to 1e-310 * 0.5 : 3e-310 * 0.5 = 1 : 3
    lin2 = DiscreteBayesFilter(Categorical([0.5, 0.5]))
    np.testing.assert_allclose(lin2.update([1e-310, 3e-310]).probs, [0.25, 0.75], rtol=1e-12)
    with pytest.raises(ZeroEvidenceError):  # a truly zero evidence still raises
        DiscreteBayesFilter(Categorical([1.0, 0.0])).update([0.0, 5e-324])
    bank = BatchDiscreteBayesFilter([[0.5, 0.5], [0.2, 0.8]])
    bank.update([[5e-324, 5e-324], [1.0, 0.5]])
    np.testing.assert_allclose(bank.probs, [[0.5, 0.5], [1 / 3, 2 / 3]], rtol=1e-12)  # hand: 0.2 : 0.4
    assert bank.log_marginal_likelihood[0] == pytest.approx(np.log(5e-324), rel=1e-12)
    assert bank.log_marginal_likelihood[1] == pytest.approx(np.log(0.6), rel=1e-12)
    with pytest.raises(ZeroEvidenceError, match=r"filters \[1\]"):
        BatchDiscreteBayesFilter([[0.5, 0.5], [1.0, 0.0]]).update([[5e-324, 0.0], [0.0, 5e-324]])


def test_batch_labels_follow_the_models_and_mismatches_raise_as_in_the_single_filter() -> None:
    t = MarkovTransition(np.eye(2), ("x", "y"))
    bank = BatchDiscreteBayesFilter([[0.5, 0.5]], t)  # array priors carry no names: the model's
    assert bank.labels == ("x", "y") and bank.belief(0).labels == ("x", "y")
    with pytest.raises(ValueError, match=r"transition: state labels \('x', 'y'\) differ"):
        DiscreteBayesFilter(Categorical([0.5, 0.5]), t)  # the single filter (labels "0", "1")
    with pytest.raises(ValueError, match=r"transition: state labels \('x', 'y'\) differ"):
        BatchDiscreteBayesFilter([Categorical([0.5, 0.5])], t)
    with pytest.raises(ValueError, match=r"transition: state labels \('x', 'y'\) differ"):
        BatchDiscreteBayesFilter([[0.5, 0.5]], t, labels=("a", "b"))
    sensor = LikelihoodTable({"z": [0.5, 0.5]}, ("a", "b"), exhaustive=False)
    with pytest.raises(ValueError, match=r"measurement: state labels \('a', 'b'\) differ"):
        BatchDiscreteBayesFilter([[0.5, 0.5]], t, sensor)
