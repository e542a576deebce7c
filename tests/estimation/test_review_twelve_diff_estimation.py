"""Review round twelve, a second look at the day's diff in ``estimation/`` (05a758b..a227715).

Each test names what was wrong and where its expected value comes from (hand computation,
the old code's documented behaviour, or an independent oracle), never the library's own output.
"""

from __future__ import annotations

import time
from fractions import Fraction

import numpy as np
import pytest

from estimation.discrete import (
    AveragedPosteriorDecision,
    LastPosteriorDecision,
    averaged_posterior_decision,
    last_posterior_decision,
)
from estimation.kalman._common import inv_spd_batch, inv_spd_small

# -- decision rules: a 0-d array posterior -------------------------------------------------


def test_averaged_decision_takes_a_0d_posterior_as_its_threshold_and_window() -> None:
    """The diff made ``threshold`` (``unwrap_0d`` in ``_check_threshold``) and ``window``
    (``check_int``) accept a 0-d array, what ``np.load`` of a saved number gives, but the
    posterior passed to ``update`` of the same rule still raised "expected a Categorical or the
    probability P(FS), got ndarray". Expected: ``np.array(0.9)`` is read as 0.9, so the mean of
    0.9 and 0.7 is 0.8 (hand computation) and reaches the threshold 0.8 as the floats do."""
    rule = AveragedPosteriorDecision("FS", threshold=np.array(0.8), window=np.array(2))
    assert rule.update(np.array(0.9)) is None
    assert rule.update(np.array(0.7)) is True
    assert rule.mean == pytest.approx(0.8, abs=1e-15)


def test_last_decision_and_helpers_take_0d_posteriors() -> None:
    """Siblings of the rule above: ``LastPosteriorDecision.update`` and the two helper
    functions refused a 0-d posterior that their threshold accepts. Expected (hand): 0.9 >= 0.8
    is True and 0.7 >= 0.8 is False."""
    assert LastPosteriorDecision("FS", 0.8).update(np.array(0.9)) is True
    assert last_posterior_decision([np.array(0.7)], "FS", 0.8) is False
    assert averaged_posterior_decision([np.array(0.9), np.array(0.9)], "FS", 0.8, 2) is True


def test_0d_posterior_outside_unit_interval_still_refused() -> None:
    """Control (passes before and after): a 0-d posterior of 1.5 is refused, before as an
    ndarray, after by the [0, 1] check."""
    from estimation.errors import ValidationError

    with pytest.raises(ValidationError, match="posterior"):
        LastPosteriorDecision("FS", 0.8).update(np.array(1.5))


# -- AveragedPosteriorDecision: the mean rounded once, at O(window) Fraction cost -----------


def test_averaged_decision_update_is_not_a_fraction_sum_over_the_window() -> None:
    """Commit "averaged posterior mean rounded once" computed ``mean`` as a sum of Fractions
    over every stored value at every ``update``: 3 ms per update at a window of 1000 (33 us
    before), 23 us at the default window of 5 (4 us before), for every (dim, state) rule of the
    freespace decision each frame. The rounding fix itself is right; expected here: 200 updates
    of a full window of 3000 float posteriors take well under a second (before the diff, with
    ``math.fsum``, about 20 ms; with the Fraction sum about 2 s)."""
    rng = np.random.default_rng(0)
    rule = AveragedPosteriorDecision("FS", 0.5, window=3000)
    values = rng.random(3200).tolist()
    for v in values[:3000]:
        rule.update(v)
    t0 = time.perf_counter()
    for v in values[3000:]:
        rule.update(v)
    elapsed = time.perf_counter() - t0
    assert elapsed < 0.3, f"200 updates of a 3000-window took {elapsed:.2f} s"
    # and the mean still the correctly rounded exact mean of the last 3000 (oracle: Fractions)
    want = float(sum((Fraction(v) for v in values[-3000:]), Fraction(0)) / 3000)
    assert rule.mean == want


def test_averaged_decision_mean_is_the_exact_mean_rounded_once_over_a_sliding_window() -> None:
    """Control for the faster mean: over a sliding window of floats, exact ints (0, 1) and
    Fractions, the mean equals the oracle ``float(sum(Fraction(v)) / n)`` (a Fraction when every
    value in the window is exact), and three 0.7 average to 0.7 (the diff's own example)."""
    rng = np.random.default_rng(1)
    for window in (1, 3, 7):
        rule = AveragedPosteriorDecision("FS", 0.5, window)
        seen: list[object] = []
        for _ in range(120):
            pick = int(rng.integers(0, 6))
            v = [float(rng.random()), 0.7, 1, 0, Fraction(1, 3), float(10.0 ** -rng.uniform(0, 320))][pick]
            seen.append(v)
            rule.update(v)
            win = seen[-window:]
            exact = sum((Fraction(x) for x in win), Fraction(0)) / len(win)  # type: ignore[arg-type]
            want = exact if all(isinstance(x, int | Fraction) for x in win) else float(exact)
            assert rule.mean == want and type(rule.mean) is type(want)
        rule.reset()
        assert rule.mean is None
    three = AveragedPosteriorDecision("FS", 0.7, 3)
    for _ in range(3):
        decision = three.update(0.7)
    assert three.mean == 0.7 and decision is True


# -- the 2x2 inverse's scaling outside 1e-100..1e100 ---------------------------------------


def _inverse_by_correlation(sa: float, sd: float, r: float) -> np.ndarray:
    """Oracle: S = D C D with D = diag(sa, sd), C = [[1, r], [r, 1]], so
    S^-1 = D^-1 C^-1 D^-1 with C^-1 = [[1, -r], [-r, 1]] / (1 - r^2), entry by entry."""
    k = 1.0 / (1.0 - r * r)
    return np.array([[k / sa / sa, -r * k / sa / sd], [-r * k / sa / sd, k / sd / sd]])


@pytest.mark.parametrize(
    ("sa", "sd", "r"),
    [(1e-150, 10**50.5, 0.0), (1e-150, 10**50.5, 0.6), (1e-152, 1e60, -0.3), (1e75, 1e-80, 0.9)],
)
def test_inv_spd_2x2_scaled_by_larger_variance_refused_positive_definite_s(sa: float, sd: float, r: float) -> None:
    """The diff divided an S with a variance outside 1e-100..1e100 by its larger variance
    first; with variances (1e-300, 1e101) the smaller became 1e-401 = 0, the determinant 0,
    and a positive-definite S whose inverse diag(1e300, 1e-101) is a float was refused as
    "expected a positive-definite matrix, det 0" (the code before the diff, a d = 1e-199,
    inverted it). Expected: the inverse D^-1 C^-1 D^-1 of its correlation form (oracle above),
    from ``inv_spd_small`` and ``inv_spd_batch`` alike."""
    S = np.array([[sa * sa, r * sa * sd], [r * sa * sd, sd * sd]])
    want = _inverse_by_correlation(sa, sd, r)
    np.testing.assert_allclose(inv_spd_small(S), want, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(inv_spd_batch(np.stack([S, np.eye(2)]))[0], want, rtol=1e-12, atol=0.0)


def test_inv_spd_2x2_in_range_unchanged() -> None:
    """Control: inside 1e-100..1e100 the closed form d/det, -b/det, ... (hand computation:
    S = [[4, 1], [1, 3]], det 11) is used as it is."""
    S = np.array([[4.0, 1.0], [1.0, 3.0]])
    want = np.array([[3.0 / 11.0, -1.0 / 11.0], [-1.0 / 11.0, 4.0 / 11.0]])
    assert np.array_equal(inv_spd_small(S), want)
    assert np.array_equal(inv_spd_batch(S[None])[0], want)


# -- ExistenceModel: masks given as (empty) lists ------------------------------------------


def test_existence_update_and_likelihoods_take_empty_lists() -> None:
    """The diff made ``ExistenceModel.update`` / ``likelihoods`` take lists (``_flags``), but an
    empty scan with no tracks, ``update([], [], 0.9, None)``, raised "detected: expected a bool
    mask, got float64 entries" (numpy reads ``[]`` as a float array), while the same call with
    ``np.zeros(0, bool)`` gave ``[]``. Expected (hand): no tracks, an empty result; likelihoods
    of shape (0, 2)."""
    from estimation.tracking.existence import ExistenceModel

    e = ExistenceModel()
    assert e.update([], [], 0.9, None).shape == (0,)
    assert e.update([], [], [], []).shape == (0,)
    assert e.likelihoods([], [], []).shape == (0, 2)


def test_existence_float_mask_still_refused() -> None:
    """Control (before and after): a non-empty float mask is no bool mask."""
    from estimation.errors import ValidationError
    from estimation.tracking.existence import ExistenceModel

    with pytest.raises(ValidationError, match="detected: expected a bool mask"):
        ExistenceModel().update([0.5], [0.5], 0.9, None)


# -- pair_legs: a row of people beyond _EXACT_LEGS legs ------------------------------------


def _row_of_people(people: int, stride: float = 0.35, gap: float = 0.3, y: float = 2.0) -> list:
    from estimation.tracking.detection import Detection

    xs = [x for p in range(people) for x in (p * (stride + gap), p * (stride + gap) + stride)]
    return [Detection(stamp=0.0, position=np.array([x, y]), covariance=np.eye(2) * 0.01, label="leg") for x in xs]


@pytest.mark.parametrize("people", [9, 30])
def test_pair_legs_row_of_people_beyond_16_legs_makes_no_phantoms(people: int) -> None:
    """The diff replaced greedy pairing by the maximum matching to stop "two people side by
    side, the gap between them narrower than their stride" from making a phantom between them,
    but only for groups of at most 16 legs: 9 people in a row (legs 0.35 m apart, 0.3 m between
    people, 18 legs in one connected group) still paired the inner legs greedily, 8 phantoms at
    the gaps and 2 single legs. Expected (hand, and networkx's max_weight_matching with
    maxcardinality): the only perfect matching, one pair per person at x = 0.175 + 0.65 k."""
    from estimation.tracking.legs import pair_legs

    out = pair_legs(_row_of_people(people))
    pairs = sorted(float(d.position[0]) for d in out if d.extras["legs"] == 2)
    assert len(pairs) == people and len(out) == people
    np.testing.assert_allclose(pairs, 0.175 + 0.65 * np.arange(people), atol=1e-12)


def test_pair_legs_row_of_8_people_control() -> None:
    """Control (before and after): 8 people in a row, 16 legs, within the exact search."""
    from estimation.tracking.legs import pair_legs

    out = pair_legs(_row_of_people(8))
    assert sorted(round(float(d.position[0]), 9) for d in out) == [round(0.175 + 0.65 * k, 9) for k in range(8)]
