"""Review round eight: discrete Bayes, decisions, existence and heading, against hand-worked values."""

from __future__ import annotations

import math
from fractions import Fraction as F

import numpy as np
import pytest

from decision.freespace import FreespaceEstimator
from estimation.beliefs import Categorical
from estimation.discrete import SPRT, AveragedPosteriorDecision, BatchDiscreteBayesFilter, DiscreteBayesFilter
from estimation.discrete.transition import Transition
from estimation.errors import (
    NegativeProbabilityError,
    NonFiniteError,
    NotStochasticError,
    ShapeError,
    TimeOrderError,
    ValidationError,
    ZeroEvidenceError,
)
from estimation.kalman import ConstantVelocity
from estimation.tracking import HeadingModel, ObjectClass, Tracker
from estimation.tracking.existence import ExistenceModel


class _ExactTransition(Transition):
    """A user's own exact model: ``columns`` is its Fraction matrix (float one to match)."""

    n_states = 2
    labels = None
    exact = True

    def __init__(self, columns: list[list[F]]) -> None:
        self._m = np.array(columns, dtype=object)

    def matrix(self, u: str | None = None, dt: float | None = None) -> np.ndarray:
        return self._m.astype(float)

    def exact_matrix(self, u: str | None = None, dt: float | None = None) -> np.ndarray:
        return self._m


def test_a_users_exact_transition_is_checked_like_its_float_one() -> None:
    # column 0 sums to 3/2: the Fraction path gave the belief (3/4, 1/2), summing to 5/4
    bad = _ExactTransition([[F(1), F(1, 2)], [F(1, 2), F(1, 2)]])
    with pytest.raises(NotStochasticError, match=r"_ExactTransition.exact_matrix\(u=None\).*column 0 sums to 3/2"):
        DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]), bad).predict()
    # by hand: (1/3 * 1/2 + 1/2 * 1/2, 2/3 * 1/2 + 1/2 * 1/2) = (5/12, 7/12)
    good = _ExactTransition([[F(1, 3), F(1, 2)], [F(2, 3), F(1, 2)]])
    out = DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]), good).predict()
    assert out.probs.tolist() == [F(5, 12), F(7, 12)]
    wrong_shape = _ExactTransition([[F(1, 3), F(1, 2), F(0)], [F(2, 3), F(1, 2), F(1)]])
    with pytest.raises(ShapeError, match="exact_matrix"):
        DiscreteBayesFilter(Categorical([F(1, 2), F(1, 2)]), wrong_shape).predict()


def test_a_heading_model_without_floor_leaves_the_tracker_as_it_was_at_zero_evidence() -> None:
    # floor 0: after confident "front" readings a "back" one has zero evidence; the scan raised
    # with the clock and the kinematics already moved (x 2.00 -> 2.14), existence and heading not
    front, back = np.eye(6)[0], np.eye(6)[3]
    tr = Tracker([ObjectClass("wheelchair", motion=ConstantVelocity(0.5),
                              heading=HeadingModel(likelihood_floor=0.0))])
    r = 0.01 * np.eye(2)
    for k in range(6):
        tr.step_arrays([[2.0, 0.0]], k / 15, r, orientation_probs=[front])
    before = tr.report()
    with pytest.raises(ZeroEvidenceError):
        tr.step_arrays([[2.3, 0.0]], 6 / 15, r, orientation_probs=[back])
    after = tr.report()
    assert tr.time == pytest.approx(5 / 15) and after.stamp == before.stamp
    for name in ("means", "covs", "existence", "scores", "hits"):
        np.testing.assert_array_equal(getattr(after, name), getattr(before, name))
    np.testing.assert_array_equal(after.heading_probs[0], before.heading_probs[0])


def test_torch_tensors_are_probability_vectors_at_their_precision() -> None:
    torch = pytest.importorskip("torch")
    x = torch.softmax(torch.tensor([0.3, 1.2, -0.7, 2.0]), 0)  # float32: was a bare TypeError
    c = Categorical(x)
    np.testing.assert_allclose(c.probs, x.double().numpy() / float(x.double().sum()), rtol=1e-15)
    y = torch.softmax(torch.tensor([[0.3, 1.2], [2.0, -1.0]], dtype=torch.float64), 1)
    bank = BatchDiscreteBayesFilter(y)
    np.testing.assert_allclose(np.asarray(bank.probs), y.numpy(), rtol=1e-15)


def test_labels_are_names_not_positions() -> None:
    # (1, 0) became ('1', '0') and c[1] read position 1: P('0') = 0.1, not P(1) = 0.9
    with pytest.raises(ValidationError, match="labels: expected str names, got int 1"):
        Categorical([0.9, 0.1], labels=(1, 0))  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="labels: expected str names"):
        Categorical.uniform([0, 5, 10])  # type: ignore[list-item]
    with pytest.raises(ValidationError, match="the string 'FS'"):
        Categorical.uniform("FS")  # was the states 'F' and 'S'
    with pytest.raises(ValidationError, match="state: expected a state's name"):
        AveragedPosteriorDecision(state=1, window=1)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="h0: expected a state's name"):
        SPRT(h1="FS", h0=0)  # type: ignore[arg-type]
    assert Categorical.uniform(3).labels == ("0", "1", "2")
    assert Categorical([0.9, 0.1], ("1", "0"))["1"] == 0.9


def test_decisions_take_numpy_floats_as_probabilities() -> None:
    rule = AveragedPosteriorDecision(state="FS", threshold=0.8, window=2)
    assert rule.update(np.float32(0.9)) is None  # float32 was refused, float64 taken
    assert rule.update(np.float32(0.75)) is True  # (0.9 + 0.75) / 2 = 0.825
    with pytest.raises(ValidationError, match=r"expected P\(FS\) in \[0, 1\], got nan"):
        rule.update(np.float32("nan"))


def test_existence_prediction_refuses_time_going_backwards() -> None:
    em = ExistenceModel()
    with pytest.raises(TimeOrderError, match="dt"):
        em.predict(np.array([1.0]), -5.0)  # gave 1.142
    with pytest.raises(NonFiniteError, match="dt"):
        em.predict(np.array([0.7]), math.nan)
    with pytest.raises(TimeOrderError, match="dt"):
        em.transition(-5.0)  # named the matrix
    # tau = 20 s, dt = 2 s: a = (1 - e^-0.1) / 2 = 0.047581, p' = 0.7 (1 - a) + 0.3 a = 0.68097
    a = 0.5 * (1 - math.exp(-0.1))
    assert em.predict(np.array([0.7]), np.float32(2.0))[0] == pytest.approx(0.7 * (1 - a) + 0.3 * a, rel=1e-12)


def test_existence_miss_likelihood_is_the_documented_max() -> None:
    # P_D 0.2 below P_R 0.3: a miss is (1 - max(0.2, 0.3), 1 - 0.3) = (0.7, 0.7), no evidence
    em = ExistenceModel(detection_probability=0.2, repeat_probability=0.3)
    lik = em.likelihoods(np.array([False]), np.array([0.0]), np.array([True]))
    assert lik.tolist() == [[pytest.approx(0.7), pytest.approx(0.7)]]


def test_sprt_from_a_posterior_takes_the_difference_of_logs() -> None:
    # P(a) / P(b) = 1 / 5e-324 overflowed to inf: llr inf and "accept"; ln 1 - ln 5e-324 = 744.44
    s = SPRT(h1="a", prior_log_odds=800.0)
    assert s.update(Categorical(np.array([1.0, 5e-324]), ("a", "b"))) is False
    assert s.llr == pytest.approx(-math.log(5e-324) - 800.0, rel=1e-12)  # -55.56
    # a Fraction of 1e-400 read as 0.0 through float: llr -inf, "reject"; ln 1e-400 + 1000 = 78.97
    s2 = SPRT(h1="b", h0="a", prior_log_odds=-1000.0)
    assert s2.update(Categorical([1 - F(1, 10**400), F(1, 10**400)], ("a", "b"))) is True
    assert s2.llr == pytest.approx(-400 * math.log(10) + 1000.0, rel=1e-12)  # 78.97
    with pytest.raises(ValidationError, match=r"P\(a\) and P\(b\) are both zero"):
        SPRT(h1="a", h0="b").update(Categorical([0.0, 0.0, 1.0], ("a", "b", "c")))


def test_heading_likelihoods_check_their_input() -> None:
    hm = HeadingModel(n_bins=8)
    with pytest.raises(NegativeProbabilityError, match="orientation_probs"):
        hm.orientation_likelihood([0.0], [[-1.0, 0.0, 0.0, 0.0, 0.0, 2.0]])
    with pytest.raises(ShapeError, match="velocity_cov"):
        hm.velocity_likelihood([[1.0, 0.0]], np.eye(2))
    with pytest.raises(NonFiniteError, match="velocity"):
        hm.velocity_likelihood([[math.nan, 0.0]], [np.eye(2)])
    p = np.full((1, 8), 1 / 8)
    lik = np.zeros((1, 8))
    lik[0, 2] = 1.0
    assert hm.update(p, lik, [True])[0].tolist() == [0, 0, 1, 0, 0, 0, 0, 0]  # a list mask


def test_freespace_threshold_reads_a_numpy_float_as_its_decimal() -> None:
    # float32 0.8 is 0.800000011920929: an exact P_av of 4/5 missed it inside the estimator
    assert FreespaceEstimator(threshold=np.float32(0.8)).threshold == 0.8
    assert FreespaceEstimator(threshold=np.float32(0.8)).threshold == AveragedPosteriorDecision(
        threshold=np.float32(0.8)).threshold


def test_a_static_filter_bank_checks_its_time_step() -> None:
    # without a transition the bank took dt = -1 and ['x'] silently; the single filter raises
    bank = BatchDiscreteBayesFilter(np.full((2, 3), 1 / 3))
    with pytest.raises(TimeOrderError, match="dt"):
        bank.predict(dt=-1.0)
    with pytest.raises(NonFiniteError, match=r"dt\[0\]"):
        bank.predict(dt=[math.nan, 0.1])
    np.testing.assert_array_equal(bank.predict(dt=[0.1, 0.2]), np.full((2, 3), 1 / 3))


def test_a_tracker_pickled_before_the_zero_evidence_snapshot_still_steps() -> None:
    import pickle

    tr = Tracker([ObjectClass("wheelchair", motion=ConstantVelocity(0.5), heading=HeadingModel(likelihood_floor=0.0))])
    tr.step_arrays([[2.0, 0.0]], 0.0, 0.01 * np.eye(2))
    state = tr.__dict__.copy()
    del state["_snapshot_each_scan"]  # as a pickle written before the attribute existed
    old = Tracker.__new__(Tracker)
    old.__setstate__(state)
    assert old._snapshot_each_scan is True
    old.step_arrays([[2.0, 0.0]], 0.1, 0.01 * np.eye(2))
    assert pickle.loads(pickle.dumps(old))._snapshot_each_scan is True


def test_velocity_evidence_that_can_underflow_also_takes_the_snapshot() -> None:
    # exp(-2 kappa) is 0 below kappa 372: a confident reverse reading after a certain heading
    # had zero evidence with the default floor too
    from estimation.tracking.tracker import _may_meet_zero_evidence

    assert _may_meet_zero_evidence([ObjectClass("w", heading=HeadingModel(max_kappa=1e4))])
    assert not _may_meet_zero_evidence([ObjectClass("w", heading=HeadingModel())])
    assert not _may_meet_zero_evidence([ObjectClass("w")])


def test_labels_may_come_from_a_generator() -> None:
    # the str check used a one-shot iterable up: ShapeError "expected 2 labels, got 0"
    c = Categorical([0.3, 0.7], (s for s in ("a", "b")))
    assert c.labels == ("a", "b") and c["b"] == 0.7


def test_small_counts_are_not_taken_for_transposed_rates() -> None:
    # 0/1 counts, each reported class counted once and true class 4 never: its empty row is named
    counts = np.eye(6)
    counts[4, 4], counts[5, 4] = 0.0, 1.0
    with pytest.raises(ValidationError, match="hold no counts"):
        HeadingModel(confusion=counts)
