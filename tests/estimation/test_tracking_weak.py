"""Weak detections (``ManagementPolicy.strong_probability``): ByteTrack's second assignment,
checked on hand-made scans against the same tracker without the rule."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.errors import ValidationError
from estimation.tracking import ManagementPolicy, ObjectClass, Tracker, TrackStatus

R = 0.05**2 * np.eye(2)


def _tracker(strong: float) -> Tracker:
    # 3 of 4 confirms; births need p >= 0.5 as for wheelchairs
    pol = ManagementPolicy(min_birth_probability=0.5, strong_probability=strong)
    return Tracker([ObjectClass("wheelchair", policy=pol)], report_frame="world")


def _confirmed(tr: Tracker, n: int = 4) -> None:
    """A chair standing at (2, 0), seen strongly for ``n`` scans (0.1 s apart)."""
    for k in range(n):
        tr.step_arrays([[2.0, 0.0]], 0.1 * k, R, class_probability=[0.9])


def test_a_weak_detection_updates_a_confirmed_track_as_a_strong_one_would() -> None:
    # The same scans into a tracker that calls p = 0.3 weak and one that has no weak rule:
    # the confirmed track's update must be the same numbers (the Kalman update does not
    # look at the class probability), and the far weak detection starts no track in
    # either (0.3 < min_birth_probability).
    got = {}
    for strong in (0.6, 0.0):
        tr = _tracker(strong)
        _confirmed(tr)
        rep = tr.step_arrays([[2.04, 0.01], [6.0, 3.0]], 0.4, R, class_probability=[0.3, 0.3])
        assert len(rep) == 1 and rep.status[0] is TrackStatus.CONFIRMED
        assert rep.last_seen[0] == pytest.approx(0.4)  # updated now, not coasting
        got[strong] = (rep.means.copy(), rep.covs.copy(), rep.existence.copy())
    for a, b in zip(got[0.6], got[0.0], strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_weak_detection_never_feeds_a_tentative_track() -> None:
    # Born at t = 0 from p = 0.9; then two weak detections on it. Without the rule they
    # are hits and 3 of 4 confirms it at the third scan; with the rule the track has one
    # hit and dies once 3 of 4 is out of reach (after the second scan).
    for strong, alive in ((0.0, True), (0.6, False)):
        tr = _tracker(strong)
        tr.step_arrays([[2.0, 0.0]], 0.0, R, class_probability=[0.9])
        for k in (1, 2):
            rep = tr.step_arrays([[2.0, 0.0]], 0.1 * k, R, class_probability=[0.4])
        full = tr.report(include_tentative=True)
        assert (len(full) == 1 and full.status[0] is TrackStatus.CONFIRMED) == alive, strong
        assert len(rep) == (1 if alive else 0)


def test_strong_detections_choose_first() -> None:
    # A confirmed track at (2, 0); a weak detection (p = 0.55) on the prediction and a
    # strong one (p = 0.6) 0.08 m away, both in the gate. Without the rule the costs are
    # d2 - 2 ln(p / (1 - p)): the weak pair about 0 - 0.401, the strong one
    # 0.08^2 / S - 0.811 with S <= 2 R (d2 >= 1.28), so the weak one is nearer and cheaper.
    # With the rule the strong detection is assigned first, whatever the distance.
    xs = {}
    for strong in (0.0, 0.6):
        tr = _tracker(strong)
        _confirmed(tr)
        rep = tr.step_arrays([[2.0, 0.0], [2.08, 0.0]], 0.4, R, class_probability=[0.55, 0.6])
        old = rep.ids.min()
        xs[strong] = float(rep.means[rep.ids == old][0, 0])
    assert xs[0.0] < 2.03  # the nearer (weak) detection
    assert xs[0.6] > 2.03  # the strong one


def test_all_strong_scans_are_unchanged() -> None:
    # With every probability >= strong_probability the rule changes nothing, bit for bit.
    rng = np.random.default_rng(3)
    out = {}
    for strong in (0.0, 0.5):
        tr = _tracker(strong)
        reps = []
        for k in range(40):
            z = np.vstack([[2.0 + 0.05 * k, 0.0], rng.uniform(-5, 5, (3, 2))]) + rng.normal(0, 0.03, (4, 2))
            p = rng.uniform(0.5, 1.0, 4)
            reps.append(tr.step_arrays(z, 0.1 * k, R, class_probability=p))
        out[strong] = [(r.ids.tolist(), r.means.tolist()) for r in reps]
        rng = np.random.default_rng(3)
    assert out[0.0] == out[0.5]


def test_bad_strong_probability_is_refused() -> None:
    with pytest.raises(ValidationError, match="strong_probability"):
        ManagementPolicy(strong_probability=1.5)
    with pytest.raises(ValidationError, match="strong_probability"):
        ManagementPolicy(strong_probability=float("nan"))
    with pytest.raises(ValidationError, match="strong_probability.*jpda"):
        ObjectClass("wheelchair", association="jpda", policy=ManagementPolicy(strong_probability=0.6))


def test_a_weak_detection_gives_no_orientation_evidence() -> None:
    # A heading filter fed "front" by strong detections; then a weak detection saying
    # "back". The weak one must leave the heading belief as a scan without orientation
    # would (the same numbers as the no-orientation detection), while a strong one moves it.
    from estimation.orientation import SIX_CLASS
    from estimation.tracking import HeadingModel

    def run(p_last: float, orient_last: bool) -> np.ndarray:
        pol = ManagementPolicy(min_birth_probability=0.5, strong_probability=0.6)
        tr = Tracker([ObjectClass("wheelchair", policy=pol, heading=HeadingModel())], report_frame="world")
        front = np.eye(6)[SIX_CLASS.index("front")]
        for k in range(4):
            tr.step_arrays([[2.0, 0.0]], 0.1 * k, R, class_probability=[0.9], orientation_probs=[front])
        back = np.eye(6)[SIX_CLASS.index("back")] * 0.9 + 0.1 / 6
        rep = tr.step_arrays([[2.0, 0.0]], 0.4, R, class_probability=[p_last],
                             orientation_probs=[back] if orient_last else None)
        return rep.heading_probs[0]

    np.testing.assert_array_equal(run(0.3, True), run(0.3, False))
    assert not np.allclose(run(0.9, True), run(0.9, False))


def test_a_coasting_track_takes_no_weak_detection() -> None:
    # Confirmed at (2, 0), then a scan with nothing: the track is lost (coasting). A weak
    # detection on it in the next scan must not update it (ByteTrack gives low-score
    # detections only to tracks matched in the previous frame); a strong one does.
    for p, updated in ((0.3, False), (0.9, True)):
        tr = _tracker(0.6)
        _confirmed(tr)
        tr.step_arrays(np.zeros((0, 2)), 0.4, R)
        rep = tr.step_arrays([[2.02, 0.0]], 0.5, R, class_probability=[p])
        assert len(rep) == 1
        assert (rep.last_seen[0] == pytest.approx(0.5)) == updated, p


def test_a_weak_detection_starts_no_track_in_an_empty_tracker() -> None:
    # No tracks yet (the tracker's first-scan path): p = 0.55 passes min_birth_probability
    # 0.5 but is weak under strong_probability 0.6, so it starts nothing; without the rule
    # it starts a tentative track.
    for strong, n in ((0.6, 0), (0.0, 1)):
        tr = _tracker(strong)
        tr.step_arrays([[2.0, 0.0]], 0.0, R, class_probability=[0.55])
        assert len(tr.report(include_tentative=True)) == n, strong
