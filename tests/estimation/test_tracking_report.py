"""TrackReport.subset and seen_within: which tracks a planner gets when it drops coasting ones."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.errors import ShapeError, ValidationError
from estimation.tracking import Detection, Tracker, TrackReport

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
