"""Review round twelve: discrete Bayes filters checked as a user checks their own Bayes updates.

Every expected value is worked by hand (fractions.Fraction) or comes from an independent
oracle (filterpy.discrete_bayes, scipy.stats.norm); none is the library's own output.
"""

from __future__ import annotations

import math
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from estimation.beliefs import Categorical
from estimation.discrete import (
    AveragedPosteriorDecision,
    DiscreteBayesFilter,
    LikelihoodTable,
    LogDiscreteBayesFilter,
    averaged_posterior_decision,
)

# --- the averaged-posterior decision at exactly the threshold --------------------------------


@pytest.mark.parametrize(("threshold", "window"), [(0.7, 3), (0.9, 9), (0.95, 3), (0.85, 13), (0.99, 6)])
def test_averaged_decision_of_posteriors_equal_to_the_threshold_passes(threshold: float, window: int) -> None:
    """``window`` posteriors all equal to the threshold average to the threshold, and the rule
    (paper 2: pass when P_av >= P_th) must accept. By hand: (n x) / n = x >= x.

    The mean was ``math.fsum(values) / n``, rounded twice: three posteriors of 0.7 averaged to
    0.6999999999999998 and the rule said False (so did 9 x 0.9, 3 x 0.95, 13 x 0.85, 6 x 0.99).
    """
    rule = AveragedPosteriorDecision("FS", threshold=threshold, window=window)
    post = Categorical([threshold, 1.0 - threshold], ("FS", "OB"))
    decisions = [rule.update(post) for _ in range(window)]
    assert decisions[-1] is True
    assert rule.mean == threshold  # the mean of n equal values is that value
    assert averaged_posterior_decision([threshold] * window, "FS", threshold, window) is True


def test_averaged_decision_control_default_threshold_and_below() -> None:
    """Control (passes before and after): the paper's 0.8 over five posteriors of 0.8 passes, and
    five of 0.79 do not (mean 0.79 < 0.8 by hand)."""
    assert averaged_posterior_decision([0.8] * 5, "FS", 0.8, 5) is True
    assert averaged_posterior_decision([0.79] * 5, "FS", 0.8, 5) is False
    # exact posteriors keep an exact mean: (7/10 + 9/10) / 2 = 4/5 reaches the written 0.8
    rule = AveragedPosteriorDecision("FS", 0.8, 2)
    rule.update(F(7, 10))
    assert rule.update(F(9, 10)) is True and rule.mean == F(4, 5)


# --- the log-space filter and exact numbers below the float range ----------------------------


def test_log_filter_keeps_a_fraction_likelihood_below_the_float_range() -> None:
    """A likelihood vector of exact Fractions (1/10**400, 1/10**401) is a valid measurement:
    by hand the posterior from (1/2, 1/2) is (10/11, 1/11), as DiscreteBayesFilter gives exactly.
    LogDiscreteBayesFilter, the filter documented for likelihoods below the float range, took the
    log of their float values (0.0) and raised ZeroEvidenceError."""
    tiny = [F(1, 10**400), F(1, 10**401)]
    lf = LogDiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]))
    post = lf.update(tiny)
    np.testing.assert_allclose(post.probs, [10 / 11, 1 / 11], rtol=1e-12)
    # log eta = log((1/2) 10^-400 + (1/2) 10^-401) = log(11/20) - 400 log 10, by hand
    want = math.log(11 / 20) - 400 * math.log(10)
    assert lf.log_marginal_likelihood == pytest.approx(want, rel=1e-12)
    assert DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)])).update(tiny).probs.tolist() == [
        F(10, 11), F(1, 11)
    ]


def test_log_filter_keeps_a_table_row_below_the_float_range() -> None:
    """The same row given as an exact LikelihoodTable label: posterior (10/11, 1/11) by hand."""
    table = LikelihoodTable({"far": [F(1, 10**400), F(1, 10**401)]}, exhaustive=False)
    lf = LogDiscreteBayesFilter(Categorical([0.5, 0.5]), measurement=table)
    np.testing.assert_allclose(lf.update("far").probs, [10 / 11, 1 / 11], rtol=1e-12)
    assert table.log_likelihood("far")[0] == pytest.approx(-400 * math.log(10), rel=1e-14)


def test_log_filter_keeps_an_exact_prior_below_the_float_range() -> None:
    """Prior (10^-400, 1 - 10^-400) and a measurement only state 0 explains (L = (1, 0)): by hand
    the posterior is (1, 0), as DiscreteBayesFilter gives. The log filter read the prior's first
    entry as 0.0 (log -inf) and raised ZeroEvidenceError."""
    prior = Categorical([F(1, 10**400), 1 - F(1, 10**400)])
    assert DiscreteBayesFilter(prior).update([1, 0]).probs.tolist() == [1, 0]
    lf = LogDiscreteBayesFilter(prior)
    assert lf.log_probs[0] == pytest.approx(-400 * math.log(10), rel=1e-14)
    assert lf.update([1, 0]).probs.tolist() == [1.0, 0.0]


def test_log_filter_control_zero_likelihood_still_raises() -> None:
    """Control: an exact zero stays impossible (log -inf), and a likelihood of exact zeros
    still raises ZeroEvidenceError, before and after the fix."""
    from estimation.errors import ZeroEvidenceError

    lf = LogDiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]))
    with pytest.raises(ZeroEvidenceError):
        lf.update([F(0), F(0)])
    np.testing.assert_allclose(lf.update([F(1, 4), F(3, 4)]).probs, [0.25, 0.75], rtol=1e-15)


# --- the pure decision functions on a numpy array of posteriors -----------------------------


def test_last_posterior_decision_takes_a_numpy_array_like_the_averaged_rule() -> None:
    """``last_posterior_decision`` is documented for a sequence of P(state) values, and its sibling
    ``averaged_posterior_decision`` takes a numpy array of them; ``not posteriors`` raised numpy's
    bare ValueError ("truth value of an array ... is ambiguous") for an array of two or more and
    for an empty one. By hand: the last value 0.85 >= 0.8 passes, 0.75 does not, none is None."""
    from estimation.discrete import last_posterior_decision

    assert last_posterior_decision(np.array([0.9, 0.8, 0.85])) is True
    assert last_posterior_decision(np.array([0.9, 0.8, 0.75])) is False
    assert last_posterior_decision(np.array([])) is None
    # control: a list and a one-element array worked before
    assert last_posterior_decision([0.9, 0.8, 0.85]) is True
    assert last_posterior_decision(np.array([0.85])) is True
    assert averaged_posterior_decision(np.array([0.9, 0.8, 0.85]), window=3) is True


# --- exact numbers beyond float64's range in a likelihood, table or matrix --------------------


@pytest.mark.parametrize("big", [10**400, F(10**400, 3)], ids=["int", "fraction"])
def test_likelihood_beyond_float_range_is_a_validation_error_naming_the_field(big: object) -> None:
    """A likelihood vector, table row or matrix holding an exact number beyond float64's range
    raised a bare OverflowError from numpy's float conversion (``int too large to convert to
    float``), naming no field; real_array, its sibling, already says ValidationError naming the
    field (round eleven's fix). Expected: ValidationError whose message names the field."""
    from estimation.discrete import MarkovTransition
    from estimation.errors import ValidationError

    f = DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]))
    with pytest.raises(ValidationError, match="likelihood"):
        f.update([big, 1])
    assert f.belief.probs.tolist() == [F(1, 2), F(1, 2)]  # unchanged
    with pytest.raises(ValidationError, match="table"):
        LikelihoodTable({"a": [big, 1]}, exhaustive=False)
    with pytest.raises(ValidationError, match="matrix"):
        MarkovTransition([[big, 0], [1 - big, 1]])


def test_likelihood_at_the_edge_of_float_range_control() -> None:
    """Control: 10**308 fits a float; the exact posterior of L = (10**308, 1) from (1/2, 1/2) is
    (10**308 / (10**308 + 1), 1 / (10**308 + 1)) by hand."""
    post = DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)])).update([10**308, 1])
    assert post.probs.tolist() == [F(10**308, 10**308 + 1), F(1, 10**308 + 1)]


# --- the Gaussian-turn kernel for a large heading change -------------------------------------


def _wrapped_normal_bins(k: int, sigma: float, mu: float) -> np.ndarray:
    """Oracle: c_d = sum over n = d mod K of Phi(((n + 1/2) w - mu) / s) - Phi(((n - 1/2) w - mu) / s)
    with Phi(x) = erfc(-x / sqrt 2) / 2 from math.erfc, for |mu| < 2 pi."""

    def phi(x: float) -> float:
        return 0.5 * math.erfc(-x / math.sqrt(2.0))

    w = 2 * math.pi / k
    c = np.zeros(k)
    for n in range(-50 * k, 50 * k):
        c[n % k] += phi(((n + 0.5) * w - mu) / sigma) - phi(((n - 0.5) * w - mu) / sigma)
    return c


def test_gaussian_turn_kernel_for_a_heading_change_of_many_turns_is_finite() -> None:
    """The kernel depends on omega dt only modulo 2 pi. omega dt = 1e17 rad (turn_rate 1e17 rad/s,
    dt 1 s, sigma 0.01) gave a NaN matrix, silently: (n +- 1/2) w - mu lost every digit at 1e17,
    each bin's mass came out 0 and c / c.sum() was 0 / 0. Expected: a distribution, equal to the
    oracle at mu = fmod(1e17, 2 pi) (the float 1e17 is an exact integer, its remainder exact)."""
    from estimation.discrete import GaussianTurnTransition

    g = GaussianTurnTransition(8, 0.01, turn_rate=1e17)
    k = g.kernel(1.0)
    assert np.all(np.isfinite(k)) and k.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(k, _wrapped_normal_bins(8, 0.01, math.fmod(1e17, 2 * math.pi)), atol=1e-12)


def test_gaussian_turn_heading_change_overflow_is_a_named_error() -> None:
    """turn_rate 1e300 rad/s over dt 1e10 s overflows to an infinite heading change; with sigma 0
    this raised a bare OverflowError (int(round(inf))). Expected: NonFiniteError naming it."""
    from estimation.discrete import GaussianTurnTransition
    from estimation.errors import NonFiniteError

    with pytest.raises(NonFiniteError, match="turn_rate"):
        GaussianTurnTransition(8, 0.0, turn_rate=1e300).matrix(dt=1e10)


def test_gaussian_turn_control_a_small_drift_matches_the_oracle() -> None:
    """Control (before and after): K = 8, sigma 0.5 rad/sqrt(s), omega 0.3 rad/s, dt 0.7 s;
    and the same drift plus three full turns (mu + 6 pi) gives the same kernel to 1e-12."""
    from estimation.discrete import GaussianTurnTransition

    mu, s = 0.3 * 0.7, 0.5 * math.sqrt(0.7)
    want = _wrapped_normal_bins(8, s, mu)
    np.testing.assert_allclose(GaussianTurnTransition(8, 0.5, 0.3).kernel(0.7), want, atol=1e-12)
    rate = (mu + 6 * math.pi) / 0.7
    np.testing.assert_allclose(GaussianTurnTransition(8, 0.5, rate).kernel(0.7), want, atol=1e-12)


def test_log_filter_keeps_an_exact_transition_entry_below_the_float_range() -> None:
    """T = [[1 - e, 0], [e, 1]] with e = 1/10**400 (exact, column-stochastic), prior (1, 0):
    by hand the prediction is (1 - e, e), and the measurement L = (0, 1) that only state 1
    explains gives the posterior (0, 1) with log eta = log e = -400 ln 10, as DiscreteBayesFilter
    gives exactly. The log filter took log T of the float matrix (e read as 0.0, log -inf) and
    raised ZeroEvidenceError."""
    from estimation.discrete import MarkovTransition

    e = F(1, 10**400)
    chain = MarkovTransition([[1 - e, 0], [e, 1]])
    exact = DiscreteBayesFilter(Categorical([1, 0]), chain)
    rec = exact.step(None, [0, 1])
    assert rec.predicted.probs.tolist() == [1 - e, e] and rec.posterior.probs.tolist() == [0, 1]
    lf = LogDiscreteBayesFilter(Categorical([1, 0]), chain)
    lrec = lf.step(None, [0, 1])
    assert lrec.posterior.probs.tolist() == [0.0, 1.0]
    assert lrec.log_evidence == pytest.approx(-400 * math.log(10), rel=1e-14)


def test_averaged_posterior_decision_takes_a_deque() -> None:
    """A ``collections.deque`` is a ``collections.abc.Sequence`` (the documented input), and the
    natural container for a sliding window of posteriors, but ``posteriors[-window:]`` raised
    TypeError (a deque has no slices). By hand: the last five of (0.5, 0.9 x 5) average 0.9 >=
    0.8; the last five of (0.9 x 5, 0.5) average (4 x 0.9 + 0.5) / 5 = 0.82 >= 0.8; of
    (0.5 x 3, 0.9 x 3), (0.5, 0.5, 0.9, 0.9, 0.9), 3.7 / 5 = 0.74 < 0.8."""
    from collections import deque

    assert averaged_posterior_decision(deque([0.5, 0.9, 0.9, 0.9, 0.9, 0.9])) is True
    assert averaged_posterior_decision(deque([0.9] * 5 + [0.5])) is True
    assert averaged_posterior_decision(deque([0.5] * 3 + [0.9] * 3)) is False
    # control: the same as lists, and too few for the window
    assert averaged_posterior_decision([0.5] * 3 + [0.9] * 3) is False
    assert averaged_posterior_decision([0.9] * 4) is None


# --- a product underflowing while its posterior is a normal float ----------------------------


def _two_updates(make):  # type: ignore[no-untyped-def]
    """(1/2, 1/2), then L = (1e-200, 1): the belief is (1e-200, 1) / (1 + 1e-200) ~ (1e-200, 1);
    then L = (1e-200, 1e-100): the products are (1e-400, 1e-100), the posterior of state 0 is
    1e-400 / (1e-400 + 1e-100) = 1e-300 by hand, a normal float."""
    f = make()
    f.update([1e-200, 1.0])
    return f, f.update([1e-200, 1e-100])


@pytest.mark.parametrize("kind", ["linear", "log"])
def test_posterior_within_float_range_survives_an_underflowed_product(kind: str) -> None:
    """DiscreteBayesFilter multiplied L_i pbar_i = 1e-200 * 1e-200 to 0.0 before dividing by the
    evidence 1e-100, so the posterior 1e-300 (a normal float, by hand above) became 0 and the
    state was lost for good: a later L = (1, 1e-250) gave (0, 1) where by hand it is
    (1e-300 / (1e-300 + 1e-250), ...) = (1e-50, 1), and L = (1, 0) raised ZeroEvidenceError
    although the evidence is 1e-300 > 0 (the class notes: only an evidence that is exactly zero
    raises). The log filter gets all three right (control)."""
    cls = DiscreteBayesFilter if kind == "linear" else LogDiscreteBayesFilter
    f, post = _two_updates(lambda: cls(Categorical([0.5, 0.5])))
    assert post[0] == pytest.approx(1e-300, rel=1e-12, abs=0)
    g, _ = _two_updates(lambda: cls(Categorical([0.5, 0.5])))
    assert f.update([1.0, 1e-250])[0] == pytest.approx(1e-50, rel=1e-12, abs=0)
    rec = g.step(None, [1.0, 0.0])
    assert rec.posterior.probs.tolist() == [1.0, 0.0]
    assert rec.log_evidence == pytest.approx(-300 * math.log(10), rel=1e-12)


def test_batch_posterior_within_float_range_survives_an_underflowed_product() -> None:
    """The same in BatchDiscreteBayesFilter (row 0; row 1 masked as a control, kept at (1/2, 1/2)):
    the posterior 1e-300 by hand, and a log marginal likelihood of
    log((1 + 1e-200) / 2) + log(1e-100 (1 + 1e-300) / (1 + 1e-200)) ~ log(1/2) - 100 ln 10."""
    from estimation.discrete import BatchDiscreteBayesFilter

    b = BatchDiscreteBayesFilter([[0.5, 0.5], [0.5, 0.5]])
    b.update([[1e-200, 1.0], [1e-200, 1.0]], mask=np.array([True, False]))
    b.update([[1e-200, 1e-100], [1e-200, 1e-100]], mask=np.array([True, False]))
    assert b.probs[0, 0] == pytest.approx(1e-300, rel=1e-12, abs=0)
    assert b.probs[1].tolist() == [0.5, 0.5]
    assert b.log_marginal_likelihood[0] == pytest.approx(math.log(0.5) - 100 * math.log(10), rel=1e-14)
    b.update([[1.0, 0.0], [1.0, 0.0]], mask=np.array([True, False]))
    assert b.probs[0].tolist() == [1.0, 0.0]


def test_underflow_control_ordinary_products_unchanged() -> None:
    """Control: products far from underflow take the linear path, posteriors as filterpy's
    discrete_bayes.update gives them, and an exact zero likelihood keeps its state at 0."""
    from filterpy.discrete_bayes import update

    prior, lik = np.array([0.2, 0.3, 0.5]), np.array([0.9, 0.0, 0.1])
    want = update(lik, prior.copy())
    got = DiscreteBayesFilter(Categorical(prior)).update(lik).probs
    np.testing.assert_allclose(got, want, rtol=1e-15)
    assert got[1] == 0.0


def test_log_filter_takes_the_log_of_a_subnormal_fraction_exactly() -> None:
    """Fraction(1, 10**322) is a subnormal float 9.88e-323, 1.2 % off; its log is -322 ln 10 by
    hand. The log filter's log likelihood from the exact value: the posterior of
    L = (1/10**322, 1/10**323) from (1/2, 1/2) is (10/11, 1/11) by hand, where the floats
    (9.88e-323, 9.88e-324) give 10.0 / 11 only by luck of rounding and ln L_0 is 0.012 off."""
    lf = LogDiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]))
    rec = lf.step(None, [F(1, 10**322), F(1, 10**323)])
    assert rec.log_likelihood is not None
    np.testing.assert_allclose(rec.log_likelihood, [-322 * math.log(10), -323 * math.log(10)], rtol=1e-14)
    np.testing.assert_allclose(rec.posterior.probs, [10 / 11, 1 / 11], rtol=1e-12)


# --- property: the float filters against exact arithmetic, likelihoods down to 1e-300 -----------

_exponents = st.lists(st.lists(st.integers(0, 300), min_size=3, max_size=3), min_size=1, max_size=4)


@settings(max_examples=60, deadline=None)
@given(_exponents, st.permutations([0, 1, 2]))
def test_float_filters_match_fractions_for_likelihoods_down_to_1e_300(exps: list[list[int]], order: list[int]) -> None:
    """Property: updates with likelihoods 10**-e (e in 0..300) from a uniform prior over three
    states, by DiscreteBayesFilter, LogDiscreteBayesFilter and BatchDiscreteBayesFilter, against
    the same updates in Fractions (the floats' exact values), while every exact belief stays in
    the normal float range (>= 1e-307): every posterior to 1e-12 relative; and the exact
    posterior does not depend on the order of the (independent) measurements. Before the
    underflow fix the linear filters set such posteriors to 0 whenever a product underflowed
    (e.g. exps [[0, 0, 200], [200, 200, 150]], worked below)."""
    liks = [[10.0 ** -e for e in row] for row in exps]
    exact = [F(1, 3)] * 3
    for lik in liks:
        prod = [F(x) * p for x, p in zip(lik, exact, strict=True)]
        exact = [v / sum(prod) for v in prod]
        # a belief below the normal float range (a subnormal, or 0) is the log filter's case
        assume(min(exact) >= F(1, 10**307))
    shuffled = [liks[i % len(liks)] for i in order][: len(liks)] if len(liks) == 3 else liks
    again = [F(1, 3)] * 3
    for lik in shuffled:
        prod = [F(x) * p for x, p in zip(lik, again, strict=True)]
        again = [v / sum(prod) for v in prod]
    assert again == exact  # Bayes with independent measurements: the order does not matter
    lin = DiscreteBayesFilter(Categorical([1 / 3] * 3))
    log = LogDiscreteBayesFilter(Categorical([1 / 3] * 3))
    from estimation.discrete import BatchDiscreteBayesFilter

    bank = BatchDiscreteBayesFilter(np.full((2, 3), 1 / 3))
    for lik in liks:
        lin.update(lik)
        log.update(lik)
        bank.update(np.array([lik, lik]))
    want = np.array([float(v) for v in exact])
    for got in (lin.belief.probs, log.belief.probs, bank.probs[0], bank.probs[1]):
        np.testing.assert_allclose(got, want, rtol=1e-12)


def test_float_filters_match_fractions_example_of_the_property() -> None:
    """A case of the property by hand: (1/3, 1/3, 1/3), L = (1, 1, 1e-200) gives
    (1, 1, 1e-200) / (2 + 1e-200) ~ (1/2, 1/2, 5e-201); then L = (1e-200, 1e-200, 1e-150): the
    products (5e-201, 5e-201, 5e-351), the last below the float range, give state 2 the
    posterior 5e-351 / 1e-200 = 5e-151 (it read 0 before the underflow fix)."""
    for lin in (DiscreteBayesFilter(Categorical([1 / 3] * 3)), LogDiscreteBayesFilter(Categorical([1 / 3] * 3))):
        lin.update([1.0, 1.0, 1e-200])
        assert lin.update([1e-200, 1e-200, 1e-150])[2] == pytest.approx(5e-151, rel=1e-12, abs=0)
