"""Unit tests of the tracking pieces: gating, association, management, existence, heading, legs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from estimation.orientation import EIGHT_CLASS, SIX_CLASS
from estimation.tracking import Detection, HeadingModel, ManagementPolicy, gate, gnn, jpda, pair_legs
from estimation.tracking.association import gnn_listed
from estimation.tracking.existence import ExistenceModel
from estimation.tracking.gating import GatedPairs, chi2_threshold, gate_2d
from estimation.tracking.heading import neighbour_confusion
from estimation.tracking.management import score_increment

# -- gating ---------------------------------------------------------------------


def test_chi2_threshold_known_value() -> None:
    # The 99% quantile of chi-square with 2 dof is -2 ln(0.01) = 9.2103.
    assert chi2_threshold(0.99, 2) == pytest.approx(-2 * np.log(0.01))


def test_gate_hand_worked() -> None:
    # S = I: d2 = squared Euclidean distance. Threshold 9.21 keeps 3.0 m (9.0)
    # and drops 3.1 m (9.61).
    pairs = gate([[0.0, 0.0]], [np.eye(2)], [[3.0, 0.0], [0.0, 3.1]], threshold=9.21)
    assert pairs.rows.tolist() == [0] and pairs.cols.tolist() == [0]
    assert pairs.d2.tolist() == pytest.approx([9.0])
    # S = diag(4, 1): a detection 3 m along x has d2 = 9 / 4 = 2.25.
    pairs = gate([[0.0, 0.0]], [np.diag([4.0, 1.0])], [[3.0, 0.0]], threshold=9.21)
    assert pairs.d2.tolist() == pytest.approx([2.25])
    assert pairs.log_det_s.tolist() == pytest.approx([np.log(4.0)])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 40), st.integers(0, 40))
def test_kdtree_gate_equals_dense_gate(seed: int, n: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    zp = rng.uniform(0, 5, (n, 2))
    a = rng.normal(0, 0.3, (n, 2, 2))
    s = a @ a.transpose(0, 2, 1) + 0.01 * np.eye(2)
    z = rng.uniform(0, 5, (m, 2))
    dense = gate(zp, s, z, 9.21, use_kdtree=False)
    tree = gate(zp, s, z, 9.21, use_kdtree=True)
    key_d = sorted(zip(dense.rows.tolist(), dense.cols.tolist(), strict=True))
    key_t = sorted(zip(tree.rows.tolist(), tree.cols.tolist(), strict=True))
    assert key_d == key_t


def _random_gate_problem(seed: int, n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    zp = rng.uniform(0, 5, (n, 2))
    a = rng.normal(0, 0.3, (n, 2, 2))
    s = a @ a.transpose(0, 2, 1) + 0.01 * np.eye(2)
    # Some detections share an x (ties at the sweep's strip ends).
    k = min(n, m // 4)
    z = np.vstack([rng.uniform(0, 5, (m, 2)), np.column_stack([zp[:k, 0], rng.uniform(0, 5, k)])])
    return zp, s, z


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 40), st.integers(0, 40))
def test_sweep_kdtree_and_dense_give_identical_pairs(seed: int, n: int, m: int) -> None:
    # Every candidate search must give the same pairs in the same (track, detection)
    # order with bit-identical d2, so the tracker's result cannot depend on the search.
    zp, s, z = _random_gate_problem(seed, n, m)
    s00, s01, s11 = s[:, 0, 0], s[:, 0, 1], s[:, 1, 1]
    out = [gate_2d(zp, s00, s01, s11, z, 9.21, method) for method in ("sweep", "kdtree", "dense")]
    for other in out[1:]:
        assert out[0].rows.tolist() == other.rows.tolist()
        assert out[0].cols.tolist() == other.cols.tolist()
        assert out[0].d2.tolist() == other.d2.tolist()
    # The dense path is the definition: d2 = nu^T S^-1 nu over all pairs (numpy solve).
    nu = z[None, :, :] - zp[:, None, :]
    d2 = np.einsum("nmi,nmi->nm", nu, np.linalg.solve(s[:, None], nu[..., None])[..., 0]) if n and len(z) else None
    if d2 is not None:
        rows, cols = np.nonzero(d2 <= 9.21)
        near = np.abs(d2 - 9.21) < 1e-9  # pairs on the boundary may go either way
        keep = ~near[rows, cols]
        got = set(zip(out[0].rows.tolist(), out[0].cols.tolist(), strict=True))
        assert set(zip(rows[keep].tolist(), cols[keep].tolist(), strict=True)) <= got
        np.testing.assert_allclose(out[0].d2, d2[out[0].rows, out[0].cols], rtol=1e-9, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 30), st.integers(1, 30))
def test_gating_a_subset_equals_the_subset_of_gating_all(seed: int, n: int, m: int) -> None:
    # The tracker gates once and lets confirmed, then tentative, tracks choose among
    # their pairs; that equals gating each group against the free detections alone.
    zp, s, z = _random_gate_problem(seed, n, m)
    rng = np.random.default_rng(seed + 1)
    rows = np.flatnonzero(rng.random(n) < 0.5)
    cols = np.flatnonzero(rng.random(len(z)) < 0.5)
    every = gate(zp, s, z, 9.21)
    sel = np.isin(every.rows, rows) & np.isin(every.cols, cols)
    sub = gate(zp[rows], s[rows], z[cols], 9.21)
    assert rows[sub.rows].tolist() == every.rows[sel].tolist()
    assert cols[sub.cols].tolist() == every.cols[sel].tolist()
    assert sub.d2.tolist() == every.d2[sel].tolist()


def test_gate_bad_input() -> None:
    with pytest.raises(NonFiniteError, match="z"):
        gate([[0.0, 0.0]], [np.eye(2)], [[np.nan, 0.0]], 9.0)
    with pytest.raises(ShapeError, match="S"):
        gate([[0.0, 0.0]], [np.eye(3)], [[0.0, 0.0]], 9.0)
    with pytest.raises(ValidationError, match="gate_probability"):
        chi2_threshold(1.0)


# -- association ------------------------------------------------------------------


def _brute_force(d2: np.ndarray, valid: np.ndarray) -> tuple[int, float]:
    """Largest number of gated pairs, then least total cost, over all matchings."""
    n, m = d2.shape
    best = (0, 0.0)
    for k in range(min(n, m), 0, -1):
        for rows in itertools.combinations(range(n), k):
            for cols in itertools.permutations(range(m), k):
                if all(valid[r, c] for r, c in zip(rows, cols, strict=True)):
                    cost = sum(d2[r, c] for r, c in zip(rows, cols, strict=True))
                    if best[0] < k or cost < best[1]:
                        best = (k, cost)
        if best[0] == k:
            return best
    return best


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 4), st.integers(1, 4))
def test_gnn_matches_brute_force(seed: int, n: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    zp = rng.uniform(0, 2, (n, 2))
    z = rng.uniform(0, 2, (m, 2))
    s = np.broadcast_to(0.2 * np.eye(2), (n, 2, 2))
    pairs = gate(zp, s, z, 9.21)
    a = gnn(pairs)
    d2 = np.full((n, m), np.inf)
    d2[pairs.rows, pairs.cols] = pairs.d2
    k, cost = _brute_force(d2, np.isfinite(d2))
    assert len(a) == k
    assert len(set(a.tracks.tolist())) == k and len(set(a.detections.tolist())) == k
    assert d2[a.tracks, a.detections].sum() == pytest.approx(cost)


def test_gnn_prefers_global_over_greedy() -> None:
    # Track 0 at x=0, track 1 at x=1; detections at 0.6 and 1.7 (S = I, gate 9.21).
    # Greedy nearest for track 1 takes 0.6 (0.16) leaving track 0 with 1.7 (2.89):
    # total 3.05. Global: 0 <- 0.6 (0.36), 1 <- 1.7 (0.49): total 0.85.
    pairs = gate([[0.0, 0], [1.0, 0]], [np.eye(2)] * 2, [[0.6, 0], [1.7, 0]], 9.21)
    a = gnn(pairs)
    assert dict(zip(a.tracks.tolist(), a.detections.tolist(), strict=True)) == {0: 0, 1: 1}


def test_jpda_hand_worked_one_track_two_detections() -> None:
    # S = I, P_D = 0.9, P_G = 1, lambda = 0.1. g_j = exp(-d2/2) / (2 pi).
    # Detections at d2 = 0 and d2 = 1: w_1 = 0.9 / (2 pi 0.1), w_2 = w_1 e^{-1/2},
    # w_miss = 1 - 0.9 = 0.1; beta_j = w_j / (w_1 + w_2 + 0.1).
    pairs = gate([[0.0, 0.0]], [np.eye(2)], [[0.0, 0.0], [1.0, 0.0]], 9.21)
    w = jpda(pairs, 0.9, 0.1, gate_probability=1.0)
    w1 = 0.9 / (2 * np.pi * 0.1)
    w2 = w1 * np.exp(-0.5)
    tot = w1 + w2 + 0.1
    assert w.beta.tolist() == pytest.approx([w1 / tot, w2 / tot])
    assert w.beta0.tolist() == pytest.approx([0.1 / tot])


def test_jpda_two_tracks_share_one_detection() -> None:
    # Both tracks (S = I) gate one detection at d2 = 0 and d2 = 1.
    # Events: none (0.1 * 0.1), track0 (w_a * 0.1), track1 (0.1 * w_b).
    pairs = gate([[0.0, 0.0], [1.0, 0.0]], [np.eye(2)] * 2, [[0.0, 0.0]], 9.21)
    w = jpda(pairs, 0.9, 0.1, gate_probability=1.0)
    wa = 0.9 / (2 * np.pi * 0.1)
    wb = wa * np.exp(-0.5)
    tot = 0.01 + 0.1 * wa + 0.1 * wb
    assert w.beta.tolist() == pytest.approx([0.1 * wa / tot, 0.1 * wb / tot])
    assert w.beta0.tolist() == pytest.approx([(0.01 + 0.1 * wb) / tot, (0.01 + 0.1 * wa) / tot])


def test_jpda_bad_parameters() -> None:
    pairs = gate([[0.0, 0.0]], [np.eye(2)], [[0.0, 0.0]], 9.21)
    with pytest.raises(ValidationError, match="detection_probability"):
        jpda(pairs, 1.5, 0.1)
    with pytest.raises(ValidationError, match="clutter_density"):
        jpda(pairs, 0.9, 0.0)


# -- management -----------------------------------------------------------------


def test_m_of_n_bits_hand_worked() -> None:
    pol = ManagementPolicy(confirm_m=3, confirm_n=4)
    h = np.array([0b1], dtype=np.int64)  # born with a hit
    h = pol.push(h, np.array([True]))  # 0b11
    assert not pol.confirmable(h)[0]
    h = pol.push(h, np.array([False]))  # 0b110: 2 hits at age 3, one scan left -> 3 possible
    assert not pol.hopeless(h, np.array([3]))[0]
    h2 = pol.push(h, np.array([False]))  # 0b1100: 2 hits at age 4 -> can no longer reach 3
    assert pol.hopeless(h2, np.array([4]))[0]
    h3 = pol.push(h, np.array([True]))  # 0b1101: 3 hits in the last 4
    assert pol.confirmable(h3)[0]
    # The window forgets older bits: 0b11010 & 0b1111 = 0b1010, 2 hits.
    assert pol.push(h3, np.array([False]))[0] == 0b1010


def test_policy_validation() -> None:
    with pytest.raises(ValidationError, match="confirm_m"):
        ManagementPolicy(confirm_m=5, confirm_n=4)
    with pytest.raises(ValidationError, match="max_coast_time"):
        ManagementPolicy(max_coast_time=0.0)


def test_score_increment_hand_worked() -> None:
    # Hit with d2 = 1, |S| = 1, P_D = 0.9, lambda = 0.01:
    # ln(90) - 0.5 (1 + 0 + 2 ln 2 pi). Miss: ln(0.1).
    inc = score_increment(np.array([True, False]), np.array([1.0, 0.0]), np.zeros(2), 0.9, 0.01)
    assert inc[0] == pytest.approx(np.log(90) - 0.5 * (1 + 2 * np.log(2 * np.pi)))
    assert inc[1] == pytest.approx(np.log(0.1))


# -- existence --------------------------------------------------------------------


def test_existence_hand_worked() -> None:
    m = ExistenceModel(detection_probability=0.9, repeat_probability=0.3)
    p = np.array([0.5])
    yes, no = np.array([True]), np.array([False])
    p = m.update(p, yes, np.array([0.8]), no)  # 0.5*0.8 / (0.5*0.8 + 0.5*0.2) = 0.8
    assert p[0] == pytest.approx(0.8)
    p2 = m.update(p, yes, np.array([0.8]), no)  # 0.64 / (0.64 + 0.04) = 0.941176
    assert p2[0] == pytest.approx(0.64 / 0.68)
    p3 = m.update(p, no, np.zeros(1), yes)  # miss: 0.8*0.1 / (0.08 + 0.2*0.7) = 0.3636
    assert p3[0] == pytest.approx(0.08 / 0.22)
    # Leak: a = (1 - e^{-1}) / 2 over dt = tau; p' = 0.8 (1 - a) + 0.2 a.
    a = 0.5 * (1 - np.exp(-1.0))
    assert m.predict(p, m.time_constant)[0] == pytest.approx(0.8 * (1 - a) + 0.2 * a)


# -- heading ----------------------------------------------------------------------


def test_neighbour_confusion_rows() -> None:
    c = neighbour_confusion(SIX_CLASS, 0.9)
    np.testing.assert_allclose(c.sum(axis=1), 1.0)
    # front (0 deg) is nearest to right45 and left45 (45 deg each): 0.05 to each.
    i = SIX_CLASS.index
    assert c[i("front"), i("right45")] == pytest.approx(0.05)
    assert c[i("front"), i("left45")] == pytest.approx(0.05)
    # back (180) is nearest to right and left (90 deg each).
    assert c[i("back"), i("right")] == pytest.approx(0.05)


def test_heading_bins_follow_the_convention() -> None:
    # Chair at the origin, sensor on +x: bearing chair->sensor = 0.
    # Heading 0 faces the sensor: alpha = 0, "front". Heading +90 deg: alpha = +90,
    # "right" (the sensor sees the chair's right side). Heading 180: "back".
    hm = HeadingModel(n_bins=72)
    cls = hm.class_of_bins(np.array([0.0]))[0]
    lab = SIX_CLASS.labels
    assert lab[cls[0]] == "front"
    assert lab[cls[18]] == "right"  # bin 18 = 90 deg
    assert lab[cls[36]] == "back"
    assert lab[cls[54]] == "left"  # 270 deg = -90


def test_orientation_likelihood_with_perfect_classifier() -> None:
    # Identity confusion, floor 0: "front" seen along bearing pi/2 (sensor to the
    # north of the chair) gives likelihood 1 exactly on headings within 22.5 deg
    # of pi/2 and 0 elsewhere.
    hm = HeadingModel(n_bins=72, confusion=np.eye(6), likelihood_floor=0.0)
    lik = hm.orientation_likelihood([np.pi / 2], [np.eye(6)[0]])[0]
    deg = np.rad2deg(hm.centres)
    inside = np.abs((deg - 90 + 180) % 360 - 180) < 22.5
    assert np.all(lik[inside] == 1.0) and np.all(lik[~inside] == 0.0)


def test_heading_summary_and_prediction_spread() -> None:
    hm = HeadingModel(n_bins=360, turn_std=0.2)
    p = np.zeros((1, 360))
    p[0, 90] = 1.0
    mean, spread = hm.summary(p)
    assert mean[0] == pytest.approx(np.pi / 2) and spread[0] == pytest.approx(0.0, abs=1e-6)
    # A random walk of sigma = 0.2 rad/sqrt(s) over 1 s: circular std of a wrapped
    # normal is sqrt(-2 ln e^{-s^2/2}) = s = 0.2 (bins of 1 deg add ~0.3 deg^2 only).
    _, spread = hm.summary(hm.predict(p, 1.0))
    assert spread[0] == pytest.approx(0.2, rel=0.02)


def test_velocity_likelihood_peaks_on_motion_direction() -> None:
    hm = HeadingModel(n_bins=72, max_kappa=2.0)
    lik = hm.velocity_likelihood([[0.0, 1.0], [0.05, 0.0]], np.broadcast_to(0.01 * np.eye(2), (2, 2, 2)))
    assert np.argmax(lik[0]) == 18  # +90 deg
    # kappa = min(2, 1 / 0.01): lik at the opposite heading is exp(2 * (-1 - 1)).
    assert lik[0].min() == pytest.approx(np.exp(-4.0))
    assert np.all(lik[1] == 1.0)  # slower than min_speed: no evidence


def test_eight_class_truth_likelihood_hand_worked() -> None:
    # A six-class classifier measured on eight-class truth (rows = truth, 8 x 6). Bearing 0:
    # a heading of 135 deg is alpha = 135, nearest eight-class centre back_right45 (row 6);
    # with six-class truth the same bin takes the row of "back" (180, 45 deg away) or "right"
    # (90, 45 deg away): whichever argmin meets first, never the back-45 row.
    conf = np.full((8, 6), 0.0)
    conf[np.arange(6), np.arange(6)] = 1.0
    conf[6] = [0.0, 0.7, 0.1, 0.2, 0.0, 0.0]  # back_right45 mostly reported as right45
    conf[7] = [0.0, 0.0, 0.0, 0.2, 0.7, 0.1]  # back_left45 mostly reported as left45
    hm = HeadingModel(n_bins=8, confusion=conf, truth_scheme="eight", likelihood_floor=0.0)
    right45 = np.eye(6)[SIX_CLASS.index("right45")]
    lik = hm.orientation_likelihood([0.0], [right45])[0]
    # Bins 0, 45, ..., 315 deg; only bin 45 (truth right45, 1.0) and bin 135 (back_right45,
    # 0.7) can report right45.
    assert lik.tolist() == pytest.approx([0.0, 1.0, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0])
    # A soft report q mixes the rows: l_b = sum_z q_z P(z | k(b)), scaled to a largest value of
    # one. q = half back, half left45: l = 0.5 at 180 (back) and 315 (left45), 0.5 * 0.2 + 0.5 *
    # 0.7 = 0.45 at 225 (back_left45), 0.5 * 0.2 = 0.1 at 135 (back_right45).
    q = np.array([0.0, 0.0, 0.0, 0.5, 0.5, 0.0])
    lik = hm.orientation_likelihood([0.0], [q])[0]
    assert lik.tolist() == pytest.approx([0.0, 0.0, 0.0, 0.2, 1.0, 0.9, 0.0, 1.0])
    assert hm.truth_scheme is EIGHT_CLASS


def test_eight_class_truth_validation() -> None:
    with pytest.raises(ShapeError, match=r"confusion: expected shape \(8, 6\)"):
        HeadingModel(confusion=np.eye(6), truth_scheme="eight")
    with pytest.raises(ValidationError, match="confusion: required with truth_scheme 'eight'"):
        HeadingModel(truth_scheme="eight")
    with pytest.raises(ValidationError, match="truth_scheme"):
        HeadingModel(truth_scheme=8)  # type: ignore[arg-type]
    # Square (default) truth is the reported scheme.
    assert HeadingModel().truth_scheme is SIX_CLASS


def test_heading_model_validation() -> None:
    with pytest.raises(ValidationError, match="n_bins"):
        HeadingModel(n_bins=2)
    with pytest.raises(ShapeError, match="confusion"):
        HeadingModel(confusion=np.eye(3))
    with pytest.raises(ShapeError, match="orientation_probs"):
        HeadingModel().orientation_likelihood([0.0], [[1.0, 0.0]])


# -- legs -------------------------------------------------------------------------


def _leg(x: float, y: float, p: float = 0.9) -> Detection:
    return Detection(0.0, [x, y], 0.01 * np.eye(2), label="leg", class_probability=p)


def test_pair_legs_hand_worked() -> None:
    # Legs at (1, 0) and (1, 0.3) pair (0.3 m < 0.8 m); (3, 0) is alone.
    people = pair_legs([_leg(1, 0, 0.7), _leg(3, 0), _leg(1, 0.3, 0.9)])
    assert len(people) == 2
    pair, single = people
    assert pair.extras["legs"] == 2 and single.extras["legs"] == 1
    np.testing.assert_allclose(pair.position, [1.0, 0.15])
    # R = (R1 + R2)/4 + 0.1^2 I = 0.005 + 0.01 = 0.015 on the diagonal.
    np.testing.assert_allclose(pair.covariance, 0.015 * np.eye(2))
    assert pair.class_probability == 0.9 and pair.label == "person"
    np.testing.assert_allclose(single.covariance, (0.01 + 0.04) * np.eye(2))


def test_pair_legs_too_far_apart() -> None:
    assert [d.extras["legs"] for d in pair_legs([_leg(0, 0), _leg(0, 0.9)])] == [1, 1]
    assert pair_legs([]) == []
    with pytest.raises(ValidationError, match="max_distance"):
        pair_legs([_leg(0, 0)], max_distance=0.0)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 30), st.integers(1, 30))
def test_components_match_scipy_connected_components(seed: int, n: int, m: int) -> None:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from estimation.tracking.association import components

    rng = np.random.default_rng(seed)
    pairs = gate(rng.uniform(0, 3, (n, 2)), np.broadcast_to(0.1 * np.eye(2), (n, 2, 2)),
                 rng.uniform(0, 3, (m, 2)), 9.21)
    ours = components(pairs)
    g = coo_matrix((np.ones(len(pairs)), (pairs.rows, pairs.cols + n)), shape=(n + m, n + m))
    _, ref = connected_components(g, directed=False)
    ref_pair = ref[pairs.rows]
    # Same partition: pairs share our label exactly when they share scipy's.
    assert np.array_equal(ours[:, None] == ours[None, :], ref_pair[:, None] == ref_pair[None, :])


def test_existence_closed_form_equals_batch_discrete_filter() -> None:
    from estimation.discrete import BatchDiscreteBayesFilter

    m = ExistenceModel()
    p = np.array([0.1, 0.5, 0.9, 0.7])
    det = np.array([True, False, True, False])
    miss = np.array([False, True, False, False])
    cp = np.array([0.8, 0.0, 0.3, 0.0])
    bank = BatchDiscreteBayesFilter(np.column_stack([p, 1 - p]), m.transition(0.3), labels=("yes", "no"))
    bank.predict()
    bank.update(m.likelihoods(det, cp, miss))
    np.testing.assert_allclose(m.update(m.predict(p, 0.3), det, cp, miss), bank.probs[:, 0])


def test_kdtree_gate_with_more_detections_in_a_gate_than_the_nearest_query_fetches() -> None:
    # 30 detections within 0.1 m of track 0 (more than the 8 nearest fetched at once).
    rng = np.random.default_rng(4)
    z = np.vstack([rng.normal(0, 0.05, (30, 2)), rng.uniform(5, 9, (10, 2))])
    zp = np.array([[0.0, 0.0], [7.0, 7.0]])
    s = np.broadcast_to(0.05 * np.eye(2), (2, 2, 2))
    tree = gate(zp, s, z, 9.21, use_kdtree=True)
    dense = gate(zp, s, z, 9.21, use_kdtree=False)
    assert sorted(zip(tree.rows.tolist(), tree.cols.tolist(), strict=True)) == sorted(
        zip(dense.rows.tolist(), dense.cols.tolist(), strict=True)
    )
    assert int((tree.rows == 0).sum()) == 30


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 30), st.integers(0, 30))
def test_unordered_gate_gives_the_same_pairs(seed: int, n: int, m: int) -> None:
    # The tracker's GNN asks for the pairs unsorted; they must be the sorted ones permuted.
    zp, s, z = _random_gate_problem(seed, n, m)
    s00, s01, s11 = s[:, 0, 0], s[:, 0, 1], s[:, 1, 1]
    for method in ("sweep", "kdtree", "dense"):
        a = gate_2d(zp, s00, s01, s11, z, 9.21, method)
        b = gate_2d(zp, s00, s01, s11, z, 9.21, method, ordered=False)
        got = sorted(zip(b.rows.tolist(), b.cols.tolist(), b.d2.tolist(), strict=True))
        assert got == list(zip(a.rows.tolist(), a.cols.tolist(), a.d2.tolist(), strict=True))


def test_review_equals_confirmable_and_hopeless() -> None:
    rng = np.random.default_rng(4)
    pol = ManagementPolicy(confirm_m=3, confirm_n=5, confirm_score=2.0, confirm_min_existence=0.7)
    history = rng.integers(0, 32, 200).astype(np.int64)
    age = rng.integers(1, 9, 200).astype(np.int64)
    score, existence = rng.normal(1.0, 2.0, 200), rng.random(200)
    ok, hopeless = pol.review(history, age, score, existence)
    np.testing.assert_array_equal(ok, pol.confirmable(history, score, existence))
    np.testing.assert_array_equal(hopeless, pol.hopeless(history, age))
    # 0b00011 at age 5: 2 hits, no scan left of the first 5 -> hopeless, not confirmable
    ok1, hop1 = pol.review(np.array([0b11]), np.array([5]))
    assert not ok1[0] and hop1[0]


def test_existence_birth_is_the_update_of_an_even_prior() -> None:
    m = ExistenceModel()
    p = np.array([0.0, 0.3, 0.5, 0.95, 1.0])
    ones, none = np.ones(5, dtype=bool), np.zeros(5, dtype=bool)
    np.testing.assert_array_equal(m.birth(p), m.update(np.full(5, 0.5), ones, p, none))
    # c = 0.3: 0.15 / (0.15 + 0.35) = 0.3; the clip keeps 0 and 1 at 0.01 and 0.99
    np.testing.assert_allclose(m.birth(p), [0.01, 0.3, 0.5, 0.95, 0.99])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 6), st.integers(1, 6))
def test_gnn_listed_takes_what_gnn_takes(seed: int, n: int, m: int) -> None:
    # The list version runs gnn's steps on Python lists: the same pairs, checked against
    # gnn itself and against the brute-force optimum (most pairs, then least cost).
    rng = np.random.default_rng(seed)
    pairs = gate(rng.uniform(0, 2, (n, 2)), np.broadcast_to(0.2 * np.eye(2), (n, 2, 2)),
                 rng.uniform(0, 2, (m, 2)), 9.21)
    got = gnn_listed(pairs.rows.tolist(), pairs.cols.tolist(), pairs.d2.tolist(), list(range(len(pairs))))
    assert sorted(got) == gnn(pairs).pair_index.tolist()
    d2 = np.full((n, m), np.inf)
    d2[pairs.rows, pairs.cols] = pairs.d2
    k, cost = _brute_force(d2, np.isfinite(d2))
    assert len(got) == k
    assert float(pairs.d2[got].sum()) == pytest.approx(cost)


def test_gnn_listed_hand_worked() -> None:
    # Pairs (track, detection, cost): (0, 0, 1.0) alone; (1, 1, 4.0), (1, 2, 0.5), (2, 2, 0.1)
    # conflict on detection 2. Options for tracks 1, 2: {1-1, 2-2} = 4.1 (two pairs) beats
    # {1-2} = 0.5 (one pair), so all of pair 0, pair 1 and pair 3 are taken; labels 10..13.
    got = gnn_listed([0, 1, 1, 2], [0, 1, 2, 2], [1.0, 4.0, 0.5, 0.1], [10, 11, 12, 13])
    assert sorted(got) == [10, 11, 13]


def test_gnn_listed_star_ties_follow_the_solver() -> None:
    # One track, two detections at the same cost 1.0 (pairs listed detection 1 first): the
    # solver scans detections in index order and keeps the first minimum, detection 0,
    # i.e. label 21; likewise two tracks on one detection keep track 0 (label 30).
    assert gnn_listed([0, 0], [1, 0], [1.0, 1.0], [20, 21]) == [21]
    assert gnn_listed([1, 0], [0, 0], [1.0, 1.0], [31, 30]) == [30]
    pairs = GatedPairs(np.array([0, 0]), np.array([1, 0]), np.array([1.0, 1.0]), np.zeros(1), 1, 2)
    assert gnn(pairs).pair_index.tolist() == [1]


@pytest.mark.parametrize("m", [1, 2, 3])
def test_jpda_likelihood_has_the_normaliser_of_its_dimension(m: int) -> None:
    # One track, one detection at the prediction (d2 = 0), S = 0.5 I (m x m):
    # g = (2 pi)^(-m/2) |S|^(-1/2), beta = (P_D g / lambda) / (1 - P_D + P_D g / lambda).
    pairs = gate(np.zeros((1, m)), [0.5 * np.eye(m)], np.zeros((1, m)), 20.0)
    assert pairs.dim == m
    g = (2 * np.pi) ** (-m / 2) * 0.5 ** (-m / 2)
    hit = 0.9 * g / 0.1
    assert jpda(pairs, 0.9, 0.1).beta[0] == pytest.approx(hit / (0.1 + hit), rel=1e-12)
