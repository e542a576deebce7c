"""TrackReport.subset and seen_within: which tracks a planner gets when it drops coasting ones."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import ShapeError, ValidationError
from estimation.tracking import Detection, ManagementPolicy, ObjectClass, Tracker, TrackReport

R = 0.0025 * np.eye(2)


def _two_tracks_one_lost() -> TrackReport:
    # Two targets seen at t = 0, 0.1, 0.2, 0.3 (3 of 4 confirms both), then only the
    # first at t = 0.4: the second track's last update is 0.3 s, i.e. 0.1 s ago.
    tr = Tracker()
    rep = None
    for k in range(5):
        t = 0.1 * k
        dets = [Detection(t, [2.0, 0.0], R)]
        if k < 4:
            dets.append(Detection(t, [2.0, 3.0], R))
        rep = tr.step(dets, t)
    return rep


def test_seen_within_drops_only_the_coasting_track() -> None:
    rep = _two_tracks_one_lost()
    assert len(rep) == 2
    near = rep.positions[:, 1] < 1.5
    now = rep.seen_within(0.0)
    assert len(now) == 1
    assert now.ids.tolist() == rep.ids[near].tolist()
    np.testing.assert_array_equal(now.means, rep.means[near])
    # 0.4 - 0.3 = 0.1 s ago (up to rounding of 0.1 * k): kept by a 0.15 s window.
    assert len(rep.seen_within(0.15)) == 2


def test_subset_keeps_every_field_in_order() -> None:
    rep = _two_tracks_one_lost()
    sub = rep.subset(np.array([False, True]))
    assert sub.stamp == rep.stamp and sub.frame == rep.frame
    assert sub.ids.tolist() == [int(rep.ids[1])]
    assert sub.labels == (rep.labels[1],) and sub.status == (rep.status[1],)
    np.testing.assert_array_equal(sub.covs[0], rep.covs[1])
    assert sub[0].last_seen == rep[1].last_seen
    assert len(rep.subset(np.zeros(2, dtype=bool))) == 0


def test_subset_and_seen_within_refuse_bad_input() -> None:
    rep = _two_tracks_one_lost()
    with pytest.raises(ShapeError, match="keep"):
        rep.subset(np.array([True]))
    with pytest.raises(ShapeError, match="keep"):
        rep.subset(np.array([1, 0]))
    with pytest.raises(ValidationError, match="seconds"):
        rep.seen_within(-1.0)
    with pytest.raises(ValidationError, match="seconds"):
        rep.seen_within(float("nan"))


# --- duplicate tracks (ManagementPolicy.merge_distance) -------------------------------------


def _duplicates_oracle(pos: np.ndarray, first: np.ndarray, ids: np.ndarray, r: float) -> np.ndarray:
    """The rule written as a plain loop: oldest first, a kept track deletes every kept younger
    track closer than r."""
    order = sorted(range(len(ids)), key=lambda k: (first[k], ids[k]))
    out = np.zeros(len(ids), dtype=bool)
    for a_pos, a in enumerate(order):
        if out[a]:
            continue
        for b in order[a_pos + 1:]:
            if np.hypot(*(pos[a] - pos[b])) < r:
                out[b] = True
    return out


def test_duplicates_by_hand() -> None:
    pol = ManagementPolicy(merge_distance=0.3)
    # 0.2 m apart: track 0 was first seen later (1.0 s > 0.5 s), so it is the duplicate.
    dup = pol.duplicates(np.array([[0.0, 0.0], [0.2, 0.0], [3.0, 0.0]]), np.array([1.0, 0.5, 0.0]),
                         np.array([5, 6, 7]))
    assert dup.tolist() == [True, False, False]
    # Same first sighting: the larger id goes.
    assert pol.duplicates(np.array([[0.0, 0.0], [0.0, 0.1]]), np.zeros(2), np.array([9, 4])).tolist() == [True, False]
    # A chain 0.1 m apart with r = 0.15: track 1 duplicates 0; 2 is 0.2 m from 0 and only
    # near the deleted 1, so it stays.
    chain = ManagementPolicy(merge_distance=0.15).duplicates(
        np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]]), np.array([0.0, 1.0, 2.0]), np.arange(3))
    assert chain.tolist() == [False, True, False]
    assert not ManagementPolicy().duplicates(np.zeros((3, 2)), np.zeros(3), np.arange(3)).any()


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([5, 40, 150]))
def test_duplicates_match_the_plain_rule(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 3, (n, 2))
    first = rng.integers(0, 5, n).astype(float)
    ids = rng.permutation(n)
    pol = ManagementPolicy(merge_distance=0.25)  # n = 150 takes the k-d tree path
    np.testing.assert_array_equal(pol.duplicates(pos, first, ids), _duplicates_oracle(pos, first, ids, 0.25))


def test_tracker_deletes_the_younger_of_two_tracks_on_one_object() -> None:
    # Two detections 0.2 m apart for 4 scans: both tracks confirm (3 of 4); with
    # merge_distance 0.3 the one with the larger id (same first sighting) is deleted.
    def run(policy: ManagementPolicy) -> tuple[list[int], list[int]]:
        tr = Tracker([ObjectClass("wheelchair", policy=policy)])
        deleted: list[int] = []
        for k in range(4):
            t = 0.1 * k
            rep = tr.step([Detection(t, [2.0, 0.0], R, label="wheelchair"),
                           Detection(t, [2.0, 0.2], R, label="wheelchair")], t)
            deleted += tr.deleted_ids
        return rep.ids.tolist(), deleted
    ids, deleted = run(ManagementPolicy())
    assert len(ids) == 2 and deleted == []
    ids_m, deleted_m = run(ManagementPolicy(merge_distance=0.3))
    assert ids_m == [min(ids)] and deleted_m == [max(ids)]


def test_merge_distance_must_be_positive() -> None:
    with pytest.raises(ValidationError, match="merge_distance"):
        ManagementPolicy(merge_distance=0.0)
