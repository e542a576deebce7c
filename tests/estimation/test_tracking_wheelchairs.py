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
