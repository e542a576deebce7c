"""A detection probability that falls with range: the model, its fit, and its use in the
tracker's score, existence filter and JPDA, against hand-worked values."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from estimation.kalman import ConstantVelocity
from estimation.tracking import (
    Detection,
    ExistenceModel,
    ManagementPolicy,
    ObjectClass,
    RangeDetectionProbability,
    Tracker,
    gate,
    jpda,
)
from estimation.tracking.management import score_increment

R = 0.0025 * np.eye(2)


def test_piecewise_linear_by_hand() -> None:
    pd = RangeDetectionProbability([4.0, 6.0, 8.0], [0.9, 0.4, 0.1])
    # below the first knot 0.9; 5 m halfway 0.9 -> 0.4; 7 m halfway 0.4 -> 0.1; beyond 8 m 0.1
    assert pd(np.array([0.0, 4.0, 5.0, 7.0, 8.0, 30.0])).tolist() == pytest.approx([0.9, 0.9, 0.65, 0.25, 0.1, 0.1])
    assert pd.ranges == (4.0, 6.0, 8.0) and isinstance(pd.probabilities, tuple)
    assert RangeDetectionProbability([2.0], [0.3])(np.array([0.0, 9.0])).tolist() == [0.3, 0.3]


@pytest.mark.parametrize(
    ("ranges", "probs", "error", "match"),
    [
        ([1.0, 1.0], [0.5, 0.5], ValidationError, "ranges: expected metres >= 0, strictly increasing"),
        ([2.0, 1.0], [0.5, 0.5], ValidationError, "strictly increasing"),
        ([-1.0, 1.0], [0.5, 0.5], ValidationError, "ranges"),
        ([1.0, 2.0], [0.0, 0.5], ValidationError, r"probabilities: expected values in \(0, 1\)"),
        ([1.0, 2.0], [0.5, 1.0], ValidationError, "probabilities"),
        ([1.0, 2.0], [0.5], ShapeError, "probabilities: expected shape"),
        ([], [], ShapeError, "ranges: expected a non-empty"),
        ([1.0, float("nan")], [0.5, 0.5], NonFiniteError, "ranges"),
        ([1.0, 2.0], [0.5, float("inf")], NonFiniteError, "probabilities"),
    ],
)
def test_bad_knots_are_refused_by_name(ranges: list[float], probs: list[float], error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        RangeDetectionProbability(ranges, probs)


def test_fit_by_hand() -> None:
    # Bin [0, 1): 2 object-scans, 1 detected -> (1 + 1) / (2 + 2) = 0.5 at 0.5 m.
    # Bin [1, 2): 3 object-scans, 2 detected -> 3 / 5 = 0.6 at 1.5 m.
    # Bin [2, 3): none -> 1 / 2 = 0.5 at 2.5 m (min_count 0 is refused; with 1 it has no knot).
    # 3.5 m lies outside the edges: not counted.
    r, hit = [0.5, 0.2, 1.5, 1.1, 1.9, 3.5], np.array([True, False, True, True, False, True])
    pd = RangeDetectionProbability.fit(r, hit, [0.0, 1.0, 2.0, 3.0], min_count=1)
    assert pd.ranges == (0.5, 1.5)
    assert pd.probabilities == pytest.approx((0.5, 0.6))
    # min_count 3: only the second bin has a knot, so 0.6 holds everywhere
    pd = RangeDetectionProbability.fit(r, hit, [0.0, 1.0, 2.0, 3.0], min_count=3)
    assert pd.ranges == (1.5,) and pd.probabilities == pytest.approx((0.6,))
    with pytest.raises(ValidationError, match="at least 4 object-scans"):
        RangeDetectionProbability.fit(r, hit, [0.0, 1.0, 2.0, 3.0], min_count=4)
    with pytest.raises(ValidationError, match="min_count"):
        RangeDetectionProbability.fit(r, hit, [0.0, 1.0, 2.0, 3.0], min_count=0)
    # 20 of 20 detected -> 21 / 22 = 0.9545, clipped to the ceiling 0.9; 0 of 20 -> 1 / 22, floor 0.1
    pd = RangeDetectionProbability.fit(np.r_[np.full(20, 0.5), np.full(20, 1.5)], np.arange(40) < 20,
                                       [0.0, 1.0, 2.0], floor=0.1, ceiling=0.9, min_count=20)
    assert pd.probabilities == pytest.approx((0.9, 0.1))
    pd = RangeDetectionProbability.fit(np.r_[np.full(20, 0.5), np.full(20, 1.5)], np.arange(40) < 20, [0.0, 1.0, 2.0],
                                       min_count=20)
    assert pd.probabilities == pytest.approx((21 / 22, 1 / 22))


def test_fit_refuses_bad_input_by_name() -> None:
    with pytest.raises(ShapeError, match="detected: expected a bool array of shape"):
        RangeDetectionProbability.fit([1.0, 2.0], [1, 0], [0.0, 3.0])
    with pytest.raises(ShapeError, match="detected"):
        RangeDetectionProbability.fit([1.0, 2.0], np.array([True]), [0.0, 3.0])
    with pytest.raises(ValidationError, match="edges"):
        RangeDetectionProbability.fit([1.0], np.array([True]), [3.0, 1.0])
    with pytest.raises(ValidationError, match="edges"):
        RangeDetectionProbability.fit([1.0], np.array([True]), [1.0])
    with pytest.raises(ValidationError, match="floor, ceiling"):
        RangeDetectionProbability.fit([1.0], np.array([True]), [0.0, 2.0], floor=0.5, ceiling=0.4, min_count=1)
    with pytest.raises(NonFiniteError, match="ranges"):
        RangeDetectionProbability.fit([float("nan")], np.array([True]), [0.0, 2.0])
    with pytest.raises(ShapeError, match="edges: expected a 1-D sequence"):
        RangeDetectionProbability.fit([1.0], np.array([True]), [[0.0, 2.0]])
    with pytest.raises(ValidationError, match="floor: expected a real number"):
        RangeDetectionProbability.fit([1.0], np.array([True]), [0.0, 2.0], floor="a", min_count=1)  # type: ignore[arg-type]
    # a range on the last edge is outside the half-open last bin
    pd = RangeDetectionProbability.fit([1.0, 2.0], np.array([True, False]), [0.0, 2.0], min_count=1)
    assert pd.probabilities == pytest.approx((2 / 3,))
    with pytest.raises(NonFiniteError, match="ranges: expected ranges in metres, got 1 NaN"):
        pd(np.array([1.0, np.nan]))
    assert pd(np.array([np.inf])).tolist() == pytest.approx([2 / 3])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 9.99), st.booleans()), min_size=1, max_size=60))
def test_fit_is_a_probability_per_bin_between_floor_and_ceiling(data: list[tuple[float, bool]]) -> None:
    r = np.array([d[0] for d in data])
    hit = np.array([d[1] for d in data])
    pd = RangeDetectionProbability.fit(r, hit, np.arange(0.0, 10.01, 2.0), min_count=1)
    p = np.array(pd.probabilities)
    assert np.all((p >= 0.02) & (p <= 0.98))
    # a knot at the centre of each bin with data; its estimate lies between the hit rate
    # and 1/2 (the prior's pull)
    b = np.minimum((r // 2).astype(int), 4)
    assert pd.ranges == tuple(2.0 * k + 1.0 for k in range(5) if np.any(b == k))
    for rk, pk in zip(pd.ranges, p, strict=True):
        k = int(rk // 2)
        rate = np.count_nonzero(hit[b == k]) / np.count_nonzero(b == k)
        assert min(rate, 0.5) - 1e-12 <= pk <= max(rate, 0.5) + 1e-12


def test_score_increment_with_one_p_d_per_track_by_hand() -> None:
    # Track 0 hit (d2 = 1, |S| = 1) with P_D 0.3: ln(0.3 / 0.01) - 0.5 (1 + 2 ln 2 pi);
    # track 1 missed with P_D 0.3: ln 0.7; track 2 missed with P_D 0.9: ln 0.1.
    inc = score_increment(np.array([True, False, False]), np.array([1.0, 0.0, 0.0]), np.zeros(3),
                          np.array([0.3, 0.3, 0.9]), 0.01)
    assert inc.tolist() == pytest.approx([np.log(30) - 0.5 * (1 + 2 * np.log(2 * np.pi)), np.log(0.7), np.log(0.1)])


def test_existence_miss_with_one_p_d_per_track_by_hand() -> None:
    # p = 0.5, a miss, P_R = 0.3: P_D 0.9 -> 0.1 * 0.5 / (0.1 * 0.5 + 0.7 * 0.5) = 0.125;
    # P_D 0.2 is below P_R, so the miss takes max(P_D, P_R) = 0.3: 0.7 / (0.7 + 0.7) = 0.5, no
    # evidence (with P_D itself, 0.8 / 1.5, a miss would raise the belief: review round six).
    m = ExistenceModel(detection_probability=0.9, repeat_probability=0.3)
    no = np.zeros(2, dtype=bool)
    p = m.update(np.full(2, 0.5), no, 0.5, np.ones(2, dtype=bool), np.array([0.9, 0.2]))
    assert p.tolist() == pytest.approx([0.125, 0.5])
    assert m.update(np.full(2, 0.5), no, 0.5, None, np.array([0.9, 0.2])).tolist() == pytest.approx(p.tolist())


def test_jpda_with_one_p_d_per_track_by_hand() -> None:
    # Both tracks (S = I) gate one detection, at d2 = 0 and d2 = 1; P_G = 1, lambda = 0.1;
    # P_D 0.9 for track 0 and 0.3 for track 1. w_a = 0.9 / (2 pi 0.1), w_b = 0.3 e^{-1/2} / (2 pi 0.1);
    # events: none (0.1 * 0.7), track 0 (w_a * 0.7), track 1 (0.1 * w_b).
    pairs = gate([[0.0, 0.0], [1.0, 0.0]], [np.eye(2)] * 2, [[0.0, 0.0]], 9.21)
    w = jpda(pairs, np.array([0.9, 0.3]), 0.1, gate_probability=1.0)
    wa = 0.9 / (2 * np.pi * 0.1)
    wb = 0.3 * np.exp(-0.5) / (2 * np.pi * 0.1)
    tot = 0.07 + 0.7 * wa + 0.1 * wb
    assert w.beta.tolist() == pytest.approx([0.7 * wa / tot, 0.1 * wb / tot])
    assert w.beta0.tolist() == pytest.approx([(0.07 + 0.1 * wb) / tot, (0.07 + 0.7 * wa) / tot])
    # one value per track, all equal, is the one value
    same = jpda(pairs, np.array([0.9, 0.9]), 0.1)
    one = jpda(pairs, 0.9, 0.1)
    np.testing.assert_array_equal(same.beta, one.beta)
    np.testing.assert_array_equal(same.beta0, one.beta0)
    with pytest.raises(ShapeError, match=r"detection_probability: expected one value or shape \(2,\)"):
        jpda(pairs, np.array([0.9, 0.9, 0.9]), 0.1)
    with pytest.raises(ValidationError, match="detection_probability"):
        jpda(pairs, np.array([0.9, 0.0]), 0.1)


def _cv(**kw: object) -> ObjectClass:
    return ObjectClass("wheelchair", motion=ConstantVelocity(0.5), initial_velocity_std=1.0,
                       clutter_density=0.01, **kw)  # type: ignore[arg-type]


def test_tracker_scores_a_far_miss_with_the_p_d_at_its_range() -> None:
    # A track born at (7, 0) (P_D(7 m) = 0.25) and one at (2, 0) (P_D(2 m) = 0.9), then a
    # scan with no detection: score ln(1 - 0.25) = -0.287682 and ln(0.1) = -2.302585 (the
    # born track's score is 0); existence (P_R 0.3) from the birth 0.95 (leak aside): the far miss
    # takes max(0.25, 0.3), 0.95 * 0.7 / (0.95 * 0.7 + 0.05 * 0.7), against 0.95 * 0.1 / (0.95 * 0.1
    # + 0.05 * 0.7).
    pd = RangeDetectionProbability([4.0, 6.0, 8.0], [0.9, 0.4, 0.1])
    cls = _cv(detectability=pd, existence=ExistenceModel(time_constant=1e9, repeat_probability=0.3),
              policy=ManagementPolicy(confirm_m=3, confirm_n=4))
    tr = Tracker([cls], include_tentative=True)
    tr.step([Detection(0.0, [7.0, 0.0], R, class_probability=0.95),
             Detection(0.0, [2.0, 0.0], R, class_probability=0.95)], 0.0)
    rep = tr.step([], 0.1)
    by_x = {round(t.mean[0]): t for t in rep}
    assert by_x[7].score == pytest.approx(np.log(0.75), abs=1e-12)
    assert by_x[2].score == pytest.approx(np.log(0.1), abs=1e-12)
    # the miss at 7 m: P_D 0.25 < P_R, so max(P_D, P_R) = 0.3 and the belief stays (0.7 / 0.7)
    assert by_x[7].existence == pytest.approx(0.95 * 0.7 / (0.95 * 0.7 + 0.05 * 0.7), abs=1e-6)
    assert by_x[2].existence == pytest.approx(0.95 * 0.1 / (0.95 * 0.1 + 0.05 * 0.7), abs=1e-6)
    # The range is from the sensor's pose: with the sensor at (5, 0) both tracks are near.
    tr = Tracker([cls], include_tentative=True)
    tr.step([Detection(0.0, [2.0, 0.0], R, class_probability=0.95)], 0.0, sensor_pose=(5.0, 0.0, 0.0))
    rep = tr.step([], 0.1, sensor_pose=(5.0, 0.0, 0.0))
    assert rep[0].score == pytest.approx(np.log(0.1), abs=1e-12)


def test_flat_detectability_is_the_flat_p_d() -> None:
    # A one-knot model of 0.9 everywhere tracks exactly as detection_probability 0.9 with the
    # existence model's 0.9 (GNN and JPDA, CV and IMM).
    rng = np.random.default_rng(4)
    scans = []
    for k in range(30):
        dets = [Detection(0.1 * k, [1.0 + 0.1 * k + rng.normal(0, 0.05), y + rng.normal(0, 0.05)], R,
                          class_probability=float(rng.uniform(0.5, 1.0)))
                for y in (0.0, 0.6) if rng.random() < 0.8]
        dets.append(Detection(0.1 * k, rng.uniform(0, 8, 2), R, class_probability=0.3))
        scans.append(dets)
    for assoc in ("gnn", "jpda"):
        for stationary in (None, ObjectClass.wheelchair().stationary):
            base = _cv(association=assoc, stationary=stationary, detection_probability=0.9,
                       existence=ExistenceModel(detection_probability=0.9))
            flat = dataclasses.replace(base, detectability=RangeDetectionProbability([0.0], [0.9]))
            a, b = Tracker([base]), Tracker([flat])
            for k, dets in enumerate(scans):
                ra, rb = a.step(dets, 0.1 * k), b.step(dets, 0.1 * k)
                assert ra.ids.tolist() == rb.ids.tolist()
                np.testing.assert_allclose(rb.positions, ra.positions, rtol=0, atol=1e-12)
                np.testing.assert_allclose(rb.scores, ra.scores, rtol=0, atol=1e-9)
                np.testing.assert_allclose(rb.existence, ra.existence, rtol=0, atol=1e-12)


def test_object_class_refuses_another_detectability() -> None:
    with pytest.raises(ValidationError, match="detectability: expected a RangeDetectionProbability or None"):
        _cv(detectability=lambda r: np.full(len(r), 0.5))
