"""Tests of estimation.metrics: hand-worked values and independent oracles."""

from __future__ import annotations

import datetime

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from estimation.metrics import (
    ClearMotAccumulator,
    accuracy_over_time,
    angular_error,
    clear_mot,
    gospa,
    match_within,
    nees,
    ospa,
)


def test_gospa_hand_worked() -> None:
    # X = {(0,0), (5,0)}, Y = {(0,1)}, c = 2, p = 2.
    # Best assignment: (0,0)<->(0,1), d = 1 -> localisation 1**2 = 1.
    # (5,0) is unassigned: false += 1, costing c**p / 2 = 4 / 2 = 2.
    # d = (1 + 2) ** (1/2) = sqrt(3).
    r = gospa([[0, 0], [5, 0]], [[0, 1]], c=2.0, p=2.0)
    assert r.distance == pytest.approx(np.sqrt(3.0))
    assert r.localisation == pytest.approx(1.0)
    assert (r.missed, r.false) == (0, 1)
    assert r.assignment.tolist() == [0]


def test_gospa_pair_beyond_cutoff_is_a_miss_and_a_false() -> None:
    # One truth, one estimate 3 m apart, c = 2, p = 1: not assignable.
    # d = (c/2 * (1 missed + 1 false)) = 2 -> d = 2.
    r = gospa([[3, 0]], [[0, 0]], c=2.0, p=1.0)
    assert r.distance == pytest.approx(2.0)
    assert (r.missed, r.false, r.localisation) == (1, 1, 0.0)
    assert r.assignment.tolist() == [-1]


def test_gospa_empty_sets() -> None:
    # No estimates, two truths, c = 2, p = 2: (2 * 4/2) ** 0.5 = 2.
    assert gospa(np.zeros((0, 2)), [[0, 0], [1, 1]]).distance == pytest.approx(2.0)
    assert gospa([], []).distance == 0.0


def test_ospa_hand_worked() -> None:
    # X = {(0,0)}, Y = {(0,1), (10,0)}, c = 2, p = 2, n = 2:
    # ((1**2 + 2**2 * (2 - 1)) / 2) ** 0.5 = sqrt(5/2).
    assert ospa([[0, 0]], [[0, 1], [10, 0]]) == pytest.approx(np.sqrt(2.5))
    assert ospa([], []) == 0.0
    assert ospa([], [[0, 0]], c=3.0) == 3.0


def _stonesoup_states(points: np.ndarray, t: datetime.datetime) -> list:
    from stonesoup.types.state import State

    return [State(np.asarray(p, dtype=float).reshape(-1, 1), timestamp=t) for p in points]


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 6),
    st.integers(0, 6),
    st.integers(0, 10_000),
    st.sampled_from([1.0, 2.0]),
)
def test_gospa_and_ospa_match_stonesoup(n_est: int, n_truth: int, seed: int, p: float) -> None:
    # Stone Soup needs at least one state to know the time, so n_est >= 1.
    from stonesoup.metricgenerator.ospametric import GOSPAMetric, OSPAMetric

    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 4, (n_est, 2))
    y = rng.uniform(0, 4, (n_truth, 2))
    t = datetime.datetime(2026, 1, 1)
    c = 1.5
    ref, _ = GOSPAMetric(c=c, p=p).compute_gospa_metric(
        _stonesoup_states(x, t), _stonesoup_states(y, t)
    )
    ours = gospa(x, y, c=c, p=p)
    assert ours.distance == pytest.approx(ref.value["distance"], abs=1e-9)
    assert ours.localisation == pytest.approx(ref.value["localisation"], abs=1e-9)
    # Stone Soup reports the missed/false terms as costs c**p / 2 each.
    assert ours.missed * c**p / 2 == pytest.approx(ref.value["missed"], abs=1e-9)
    assert ours.false * c**p / 2 == pytest.approx(ref.value["false"], abs=1e-9)
    if n_truth > 0:
        ref_ospa = OSPAMetric(c=c, p=p).compute_OSPA_distance(
            _stonesoup_states(x, t), _stonesoup_states(y, t)
        )
        if p == 1.0:
            assert ospa(x, y, c=c, p=p) == pytest.approx(ref_ospa.value, abs=1e-9)
        else:
            # Stone Soup's OSPA assigns by the sum of d, not of d**p, so for p > 1 its
            # value is an upper bound of the definition's minimum.
            assert ospa(x, y, c=c, p=p) <= ref_ospa.value + 1e-9


def test_clear_mot_hand_worked() -> None:
    # Truth a at x = 0, 1, 2, 3 over 4 frames; truth b at x = 10 in frames 0-1.
    # Hyps: frame 0: 1 at a (d = 0.1), 2 at b (d = 0.2)          -> 2 matches
    #       frame 1: 1 at a (0.1); b unmatched (hyp 2 at 12, FP)  -> 1 match, 1 miss, 1 FP
    #       frame 2: 3 at a (0.1): a switches from 1 to 3         -> 1 match, 1 switch
    #       frame 3: none                                         -> 1 miss
    # Objects: 2 + 2 + 1 + 1 = 6. MOTA = 1 - (2 + 1 + 1) / 6 = 1/3.
    # MOTP = (0.1 + 0.2 + 0.1 + 0.1) / 4 = 0.125.
    truths = [
        {"a": [0, 0], "b": [10, 0]},
        {"a": [1, 0], "b": [10, 0]},
        {"a": [2, 0]},
        {"a": [3, 0]},
    ]
    hyps = [
        {1: [0.1, 0], 2: [10, 0.2]},
        {1: [1.1, 0], 2: [12, 0]},
        {3: [2.1, 0]},
        {},
    ]
    r = clear_mot(truths, hyps)
    assert (r.n_matches, r.n_misses, r.n_false_positives, r.n_switches) == (4, 2, 1, 1)
    assert r.n_objects == 6 and r.n_frames == 4
    assert r.mota == pytest.approx(1 / 3)
    assert r.motp == pytest.approx(0.125)


def test_clear_mot_keeps_correspondence_over_closer_hypothesis() -> None:
    # Frame 0: hyp 1 matches a. Frame 1: hyp 1 at 0.5 m and hyp 2 at 0.1 m:
    # the old correspondence (within 0.75 m) is kept, so no switch; hyp 2 is an FP.
    r = clear_mot(
        [{"a": [0, 0]}, {"a": [0, 0]}],
        [{1: [0, 0]}, {1: [0.5, 0], 2: [0.1, 0]}],
    )
    assert (r.n_switches, r.n_false_positives, r.n_matches) == (0, 1, 2)


def test_clear_mot_dont_cares_hand_worked() -> None:
    # One frame, threshold 0.75 m. Truth a at (0, 0); a don't-care chair at (5, 0).
    # Hyps: 1 at (0.1, 0) -> matches a; 2 at (5.2, 0) -> unmatched, 0.2 m from the
    # don't-care: dropped; 3 at (9, 0) -> unmatched, marked don't-care: dropped;
    # 4 at (3, 0) -> unmatched, 2 m from the don't-care: a false positive.
    # Objects 1, misses 0, FP 1: MOTA = 1 - 1 / 1 = 0.
    acc = ClearMotAccumulator(0.75)
    acc.update(["a"], [[0, 0]], [1, 2, 3, 4], [[0.1, 0], [5.2, 0], [9, 0], [3, 0]],
               dont_care_xy=[[5, 0]], hyp_dont_care=np.array([False, False, True, False]))
    r = acc.result()
    assert (r.n_matches, r.n_misses, r.n_false_positives, r.n_objects) == (1, 0, 1, 1)
    assert r.mota == pytest.approx(0.0)


def test_clear_mot_true_object_wins_over_a_dont_care() -> None:
    # Hyp 1 at (0.1, 0) lies within 0.75 m of both truth a (0, 0) and a don't-care at
    # (0.2, 0): it is matched to a first, so a is no miss. Frame 2 has no truth, only
    # the don't-care: hyp 1 (0.1 m from it) is neither a match nor an FP.
    acc = ClearMotAccumulator()
    acc.update(["a"], [[0, 0]], [1], [[0.1, 0]], dont_care_xy=[[0.2, 0]])
    acc.update([], np.zeros((0, 2)), [1], [[0.1, 0]], dont_care_xy=[[0.2, 0]])
    r = acc.result()
    assert (r.n_matches, r.n_misses, r.n_false_positives, r.n_objects, r.n_frames) == (1, 0, 0, 1, 2)
    assert r.mota == pytest.approx(1.0)


def test_clear_mot_dont_care_inputs_are_checked() -> None:
    acc = ClearMotAccumulator()
    with pytest.raises(ShapeError, match="hyp_dont_care"):
        acc.update([], np.zeros((0, 2)), [1], [[0, 0]], hyp_dont_care=[1])
    with pytest.raises(ShapeError, match="hyp_dont_care"):
        acc.update([], np.zeros((0, 2)), [1], [[0, 0]], hyp_dont_care=np.array([True, False]))
    with pytest.raises(NonFiniteError, match="dont_care_xy"):
        acc.update([], np.zeros((0, 2)), [1], [[0, 0]], dont_care_xy=[[np.nan, 0]])
    with pytest.raises(ShapeError, match="dont_care_xy"):
        acc.update([], np.zeros((0, 2)), [1], [[0, 0]], dont_care_xy=[[0, 0, 0]])
    # A rejected frame leaves the counts untouched.
    assert acc.result().n_frames == 0


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000))
def test_clear_mot_matches_motmetrics(seed: int) -> None:
    import motmetrics as mm

    rng = np.random.default_rng(seed)
    acc_ref = mm.MOTAccumulator(auto_id=True)
    ours = ClearMotAccumulator(0.75)
    # objects 8 m apart (a 12-step walk of 0.2 m steps closes that in no run): no hypothesis can
    # be matched to two objects, the one case where the bookkeeping differs (motmetrics depends on
    # the order of the truths there, ours keeps a track with its latest truth:
    # test_review_eight_metrics); switches, misses and clutter near an object remain
    pos = rng.uniform(0, 3, (4, 2)) + np.array([[8.0 * i, 0.0] for i in range(4)])
    for frame in range(12):
        pos += rng.normal(0, 0.2, pos.shape)
        present = np.flatnonzero(rng.random(4) < 0.8)
        tids = [int(i) for i in present]
        txy = pos[present]
        hyp_src = present[rng.random(present.size) < 0.85]
        hxy = pos[hyp_src] + rng.normal(0, 0.3, (hyp_src.size, 2))
        hids = [int(i) + 10 * int(rng.integers(0, 2)) for i in hyp_src]
        # Hypothesis ids must be unique within a frame.
        hids = [h if hids.count(h) == 1 else 100 + k for k, h in enumerate(hids)]
        n_clutter = int(rng.integers(0, 2))
        hxy = np.vstack([hxy, rng.uniform([0, 0], [27, 3], (n_clutter, 2))])
        hids = hids + [1000 * (frame + 1) + k for k in range(n_clutter)]  # new ids each frame
        d = np.sqrt(mm.distances.norm2squared_matrix(txy, hxy, max_d2=0.75**2))
        acc_ref.update(tids, hids, d)
        ours.update(tids, txy, hids, hxy)
    summary = mm.metrics.create().compute(
        acc_ref, metrics=["mota", "motp", "num_switches", "num_false_positives", "num_misses"]
    )
    r = ours.result()
    ref = summary.iloc[0]
    if np.isfinite(ref["mota"]):
        assert r.mota == pytest.approx(ref["mota"], abs=1e-12)
    assert r.n_switches == ref["num_switches"]
    assert r.n_false_positives == ref["num_false_positives"]
    assert r.n_misses == ref["num_misses"]
    if np.isfinite(ref["motp"]):
        assert r.motp == pytest.approx(ref["motp"], abs=1e-9)


def test_accuracy_over_time_hand_worked() -> None:
    # Bins [0, 1) and [1, 2): first holds tau 0.2 (right), 0.5 (wrong) -> 1/2;
    # second holds 1.0, 1.5 (both right) -> 1; tau 3 is outside every bin.
    centres, acc, counts = accuracy_over_time(
        [0.2, 0.5, 1.0, 1.5, 3.0], [True, False, True, True, False], [0, 1, 2]
    )
    assert centres.tolist() == [0.5, 1.5]
    assert acc.tolist() == [0.5, 1.0]
    assert counts.tolist() == [2, 2]


def test_angular_error_wraps() -> None:
    # 179 deg vs -179 deg are 2 deg apart.
    assert np.rad2deg(angular_error(np.deg2rad(179), np.deg2rad(-179))) == pytest.approx(2.0)


def test_nees_matches_hand_value() -> None:
    # e = (1, 2), P = diag(1, 4): 1**2/1 + 2**2/4 = 2.
    assert nees([[1.0, 2.0]], [np.diag([1.0, 4.0])]).tolist() == pytest.approx([2.0])


def test_bad_inputs_raise() -> None:
    with pytest.raises(NonFiniteError, match="estimates"):
        gospa([[np.nan, 0]], [[0, 0]])
    with pytest.raises(ShapeError, match="truths"):
        gospa([[0, 0]], [[0, 0, 0]])
    with pytest.raises(ValidationError, match="c:"):
        ospa([[0, 0]], [[0, 0]], c=0.0)
    with pytest.raises(ValidationError, match="p:"):
        gospa([[0, 0]], [[0, 0]], p=0.5)
    with pytest.raises(ShapeError, match="hypotheses"):
        clear_mot([{}], [])
    with pytest.raises(ShapeError, match="truth_ids"):
        ClearMotAccumulator().update(["a"], np.zeros((2, 2)), [], np.zeros((0, 2)))
    with pytest.raises(ValidationError, match="threshold"):
        ClearMotAccumulator(-1.0)
    with pytest.raises(ValidationError, match="bin_edges"):
        accuracy_over_time([0.1], [True], [1, 0])


# -- review: non-finite c / p, duplicate ids, point dimensions, non-PSD NEES ----------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"c": np.inf}, r"c: expected a finite cut-off distance > 0"),  # gave nan
        ({"c": np.nan}, r"c: expected a finite cut-off distance > 0"),
        ({"c": 0.0}, r"c: expected a finite cut-off distance > 0"),
        ({"p": np.inf}, r"p: expected a finite order p >= 1"),  # gave a raw scipy ValueError
        ({"p": np.nan}, r"p: expected a finite order p >= 1"),
        ({"p": 0.5}, r"p: expected a finite order p >= 1"),
        ({"c": "2"}, r"c: expected a real number"),
    ],
)
def test_gospa_and_ospa_reject_non_finite_cutoff_and_order(kwargs: dict, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        gospa([[0, 0]], [[5, 0]], **kwargs)
    with pytest.raises(ValidationError, match=match):
        ospa([[0, 0]], [[5, 0]], **kwargs)  # c = inf gave inf


def test_gospa_large_finite_cutoff_hand_worked() -> None:
    # c = 1e6 >> d = 5: the pair is assigned, distance = (5^2)^(1/2) = 5
    r = gospa([[0, 0]], [[5, 0]], c=1e6)
    assert r.distance == pytest.approx(5.0) and r.missed == r.false == 0


def test_clear_mot_rejects_duplicate_ids_within_a_frame() -> None:
    acc = ClearMotAccumulator()
    # perfect tracking used to score MOTA 0.5 with one identity switch
    text = r"truth_ids: expected distinct ids within a frame, got duplicates \['A'\]"
    with pytest.raises(ValidationError, match=text):
        acc.update(["A", "A"], [[0, 0], [5, 0]], [1, 2], [[0, 0], [5, 0]])
    with pytest.raises(ValidationError, match=r"hyp_ids: expected distinct ids within a frame, got duplicates \[7\]"):
        acc.update(["A", "B"], [[0, 0], [5, 0]], [7, 7], [[0, 0], [5, 0]])
    with pytest.raises(ValidationError, match=r"truth_ids: expected hashable ids"):
        acc.update([["A"]], [[0, 0]], [1], [[0, 0]])  # type: ignore[list-item]
    assert acc.result().n_frames == 0  # rejected frames are not counted
    acc.update(["A", "B"], [[0, 0], [5, 0]], [1, 2], [[0, 0], [5, 0]])
    r = acc.result()
    assert (r.mota, r.n_switches, r.n_matches) == (1.0, 0, 2)


def test_clear_mot_points_of_different_dimensions_raise_shape_error() -> None:
    acc = ClearMotAccumulator()
    with pytest.raises(ShapeError, match=r"hyp_xy: expected points of dimension 3 like truth_xy, got 2"):
        acc.update(["A"], [[0, 0, 0]], [1], [[0, 0]])  # was a raw scipy ValueError
    acc.update(["A"], [[0, 0, 0]], [], np.zeros((0, 2)))  # no hypotheses: nothing to compare
    assert acc.result().n_misses == 1


def test_metrics_nees_rejects_a_covariance_that_is_not_positive_definite() -> None:
    with pytest.raises(ValidationError, match=r"P: expected a positive semi-definite matrix"):
        nees([1.0, 0.0], [[-1.0, 0.0], [0.0, 1.0]])  # was -1.0
    with pytest.raises(ValidationError, match=r"P: expected invertible"):
        nees([1.0, 0.0], [[1.0, 0.0], [0.0, 0.0]])


def test_match_within_takes_the_most_pairs_by_hand() -> None:
    # Truths at 0 and 0.8 m, detections at 0.1 and -0.7 m, tau = 0.75: pairing (0, -0.7) and
    # (0.8, 0.1), 0.7 m each, gives two pairs; GOSPA's assignment (0, 0.1) gives one.
    truth = [[0.0, 0.0], [0.8, 0.0]]
    hyp = [[0.1, 0.0], [-0.7, 0.0]]
    assert match_within(truth, hyp, 0.75).tolist() == [1, 0]
    g = gospa(hyp, truth, c=0.75, p=1)
    assert (g.assignment >= 0).sum() == 1  # the rule match_within replaces
    # At exactly tau a pair counts (d <= tau, as CLEAR MOT).
    assert match_within([[0.0, 0.0]], [[0.75, 0.0]], 0.75).tolist() == [0]
    assert match_within(np.zeros((0, 2)), hyp).tolist() == []
    assert match_within(truth, np.zeros((0, 2))).tolist() == [-1, -1]
    with pytest.raises(ValidationError, match="threshold"):
        match_within(truth, hyp, 0.0)
    with pytest.raises(ShapeError, match="dimension"):
        match_within(truth, [[0.0, 0.0, 0.0]])


@settings(max_examples=60, deadline=None)
@given(m=st.integers(0, 4), n=st.integers(0, 4), seed=st.integers(0, 2**16))
def test_match_within_equals_brute_force(m: int, n: int, seed: int) -> None:
    # Every one-to-one pairing within tau, enumerated: the most pairs, then the least distance.
    import itertools

    rng = np.random.default_rng(seed)
    truth, hyp = rng.uniform(0, 2, (m, 2)), rng.uniform(0, 2, (n, 2))
    d = np.hypot(*(truth[:, None, :] - hyp[None, :, :]).transpose(2, 0, 1)) if m and n else np.zeros((m, n))
    best = (0, 0.0)
    for k in range(min(m, n), 0, -1):
        costs = [sum(d[i, j] for i, j in zip(ti, hj, strict=True))
                 for ti in itertools.combinations(range(m), k) for hj in itertools.permutations(range(n), k)
                 if all(d[i, j] <= 0.75 for i, j in zip(ti, hj, strict=True))]
        if costs:
            best = (k, min(costs))
            break
    a = match_within(truth, hyp, 0.75)
    assert int((a >= 0).sum()) == best[0]
    assert sum(d[i, j] for i, j in enumerate(a) if j >= 0) == pytest.approx(best[1], abs=1e-12)
    assert len(set(a[a >= 0].tolist())) == best[0]  # one-to-one
