"""``LaserDetector.weak_threshold``: the accepted detections are unchanged, and the weak ones
are the clusters of the band that no accepted cluster links to, checked cluster by cluster."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from estimation.errors import ValidationError
from perception.pipeline import MODELS_DIR, LaserDetector

pytestmark = pytest.mark.skipif(not (MODELS_DIR / "wheelchair_pipeline.json").is_file(),
                                reason="no shipped models in perception/models")


@pytest.fixture(scope="module")
def scans() -> list:
    from perception.simulation import Simulation, load_scenario

    frames = Simulation(load_scenario("ward_corridor"), rng=5).run(duration=20.0)
    return [f.scan for f in frames[::2]]


def _linked(a: np.ndarray, b: np.ndarray, radius: float) -> bool:
    """``neighbour_links``' rule, by hand: the centroid of one cluster within ``radius`` of the
    nearest point of the other, either way round."""
    da = np.linalg.norm(b - a.mean(axis=0), axis=1).min()
    db = np.linalg.norm(a - b.mean(axis=0), axis=1).min()
    return bool(min(da, db) <= radius)


def test_weak_detections_leave_the_accepted_ones_unchanged_and_follow_the_rule(scans: list) -> None:
    shipped = LaserDetector.default()
    weak_at = 0.1
    with_weak = dataclasses.replace(shipped, weak_threshold=weak_at)
    # Every cluster on its own, with its probability: threshold 0, no merging.
    clusters = dataclasses.replace(shipped, threshold=0.0, merge_radius=0.0)
    n_weak = n_dropped = 0
    for scan in scans:
        strong, both = shipped.detect(scan), with_weak.detect(scan)
        assert len(both) >= len(strong)
        for a, b in zip(strong, both, strict=False):  # the accepted detections come first, unchanged
            np.testing.assert_array_equal(a.position, b.position)
            np.testing.assert_array_equal(a.covariance, b.covariance)
            assert a.class_probability == b.class_probability
            np.testing.assert_array_equal(a.extras["beam_indices"], b.extras["beam_indices"])
        weak = both[len(strong):]
        n_weak += len(weak)
        assert all(weak_at <= d.class_probability < shipped.threshold for d in weak)
        # Expected weak beams: band clusters linked to no accepted cluster.
        each = clusters.detect(scan)
        r, a = scan.ranges, scan.angles
        pts = {tuple(b): np.column_stack((r[b] * np.cos(a[b]), r[b] * np.sin(a[b])))
               for b in (c.extras["beam_indices"] for c in each)}
        acc = [c for c in each if c.class_probability >= shipped.threshold]
        band = [c for c in each if weak_at <= c.class_probability < shipped.threshold]
        free = [c for c in band if not any(
            _linked(pts[tuple(c.extras["beam_indices"])], pts[tuple(a.extras["beam_indices"])], shipped.merge_radius)
            for a in acc)]
        n_dropped += len(band) - len(free)
        want = sorted(int(i) for c in free for i in c.extras["beam_indices"])
        got = sorted(int(i) for d in weak for i in d.extras["beam_indices"])
        assert got == want
    assert n_weak > 0 and n_dropped > 0  # the scenes have weak clusters, and fragments of accepted ones


def test_weak_threshold_is_checked_and_saved(tmp_path: Path) -> None:
    shipped = LaserDetector.default()
    with pytest.raises(ValidationError, match="weak_threshold"):
        dataclasses.replace(shipped, weak_threshold=shipped.threshold + 0.1)
    with pytest.raises(ValidationError, match="weak_threshold"):
        dataclasses.replace(shipped, weak_threshold=-0.1)
    dataclasses.replace(shipped, weak_threshold=0.2).save(tmp_path)
    assert LaserDetector.load(tmp_path).weak_threshold == 0.2
    shipped.save(tmp_path / "plain")
    assert LaserDetector.load(tmp_path / "plain").weak_threshold is None


def test_the_wheelchair_class_calls_weak_what_the_shipped_detector_rejects() -> None:
    # ObjectClass.wheelchair() hard-codes the shipped threshold as its strong probability:
    # a retrained detector with another threshold must update it.
    from estimation.tracking import ObjectClass

    assert ObjectClass.wheelchair().policy.strong_probability == LaserDetector.default().threshold
