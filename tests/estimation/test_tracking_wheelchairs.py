"""Synthetic wheelchair scenes: the heading filter beats the single-frame classifier.

Scenes come from ``benchmarks/bench_tracking.py`` (ground truth + noise, orientation
classes drawn from a 90%-accurate confusion matrix). The tracker's confusion matrix
is estimated on a separate validation draw; the scene seeds differ from the ones
the heading filter's turn noise was chosen on (10-12).
"""

from __future__ import annotations

import numpy as np

from benchmarks.bench_tracking import confusion_counts, evaluate_chairs, make_chair_scene


def test_stationary_wheelchair_class_accuracy_after_one_second() -> None:
    counts = confusion_counts(0.90, 500, seed=1)
    scene = make_chair_scene(30, 20, moving=False, accuracy=0.90, seed=200)
    raw = float(np.mean(scene.raw_correct))
    assert 0.86 <= raw <= 0.94  # single frame, about 90%
    r = evaluate_chairs(scene, counts)
    late = (r["tau"] >= 1.0) & (r["tau"] < 2.0)
    assert late.sum() >= 200
    assert r["correct"][late].mean() >= 0.97


def test_moving_wheelchair_heading_error() -> None:
    counts = confusion_counts(0.90, 500, seed=1)
    r = evaluate_chairs(make_chair_scene(15, 36, moving=True, accuracy=0.90, seed=300), counts)
    err = np.rad2deg(r["heading_error"][r["tau"] >= 0.5])
    assert np.isnan(err).mean() < 0.05  # nearly every chair has a track
    assert np.nanmedian(err) <= 15.0


def test_detector_fed_rooms_bookkeeping() -> None:
    # Ray-cast room with three still chairs, the shipped detector and tracker: the
    # per-chair-scan arrays line up, a chair-scan without a track is never right, and the
    # single-frame record holds only detected, labelled chairs.
    from benchmarks.bench_tracking import _chair_room, evaluate_detected_chairs

    room = _chair_room(300, moving=False)
    assert sum(o.cls == "wheelchair" for o in room.objects) == 3
    r = evaluate_detected_chairs(300, moving=False)
    n = r["tau"].size
    assert n > 0 and all(r[k].shape == (n,) for k in ("correct", "heading_error", "speed", "labelled"))
    assert (r["tau"] >= 0).all() and (r["speed"] < 1e-9).all()  # still chairs
    no_track = np.isnan(r["heading_error"])
    assert not r["correct"][no_track].any()
    assert not r["correct"][r["labelled"] == 0].any()
    assert set(np.unique(r["single"])) <= {0.0, 1.0} and r["single"].size <= n


def test_detector_fed_moving_heading_error() -> None:
    # the 15 deg target for moving chairs, with the shipped detector's detections
    from benchmarks.bench_tracking import evaluate_detected_chairs

    runs = [evaluate_detected_chairs(sd, moving=True) for sd in (400, 401, 402, 403)]
    tau = np.concatenate([r["tau"] for r in runs])
    speed = np.concatenate([r["speed"] for r in runs])
    err = np.rad2deg(np.concatenate([r["heading_error"] for r in runs]))[(speed > 0.2) & (tau >= 0.5)]
    assert err.size >= 50
    assert np.nanmedian(err) <= 15.0
