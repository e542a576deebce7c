"""Tests of perception.segmentation: hand-computed cases and scikit-learn as the DBSCAN oracle."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.cluster import DBSCAN

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from perception.scan import LaserScan
from perception.segmentation import Segment, Segmenter, dbscan, jump_distance, remove_lines


def test_segment_centroid_is_the_mean_point() -> None:
    # (0+2+4)/3 = 2, (0+0+3)/3 = 1
    s = Segment(np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 3.0]]), np.array([3, 4, 5]))
    np.testing.assert_allclose(s.centroid, [2.0, 1.0])
    assert s.n_points == 3
    assert not s.points.flags.writeable


def test_segment_rejects_empty_and_mismatched_input() -> None:
    with pytest.raises(ShapeError, match="points"):
        Segment(np.zeros((0, 2)), np.zeros(0, dtype=int))
    with pytest.raises(ShapeError, match="beam_indices"):
        Segment(np.zeros((2, 2)), np.array([1]))
    with pytest.raises(NonFiniteError, match="points"):
        Segment(np.array([[np.nan, 0.0]]), np.array([0]))


def _zigzag(n: int, d: float) -> np.ndarray:
    # n points along x at 5 cm spacing, alternately d above and below y = 1. The best
    # line is y = 1 (mean 0 offset, x spread >> d), so the RMS orthogonal residual is d.
    x = 0.05 * np.arange(n)
    y = 1.0 + d * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    return np.column_stack((x, y))


def test_remove_lines_threshold_is_the_rms_residual() -> None:
    # 12 points, RMS residual 0.009 < 0.01: one line window, all removed.
    assert not remove_lines(_zigzag(12, 0.009), line_residual=0.01, min_line_points=12).any()
    # RMS residual 0.011 > 0.01: kept.
    assert remove_lines(_zigzag(12, 0.011), line_residual=0.01, min_line_points=12).all()
    # 11 points < L = 12: no window at all, kept even though straight.
    assert remove_lines(_zigzag(11, 0.0), line_residual=0.01, min_line_points=12).all()


def test_remove_lines_removes_a_wall_and_keeps_a_round_object() -> None:
    wall = np.column_stack((np.linspace(-2, 2, 60), np.full(60, 3.0)))
    t = np.linspace(0, np.pi, 15)
    ring = np.column_stack((0.3 * np.cos(t), 1.0 - 0.3 * np.sin(t)))
    pts = np.vstack((ring, wall))
    keep = remove_lines(pts, line_residual=0.01, min_line_points=12)
    assert keep[:15].all()
    assert not keep[15:].any()


def test_remove_lines_needs_dense_points() -> None:
    # Collinear but 0.5 m apart > line_max_gap 0.3 m: not a wall.
    pts = np.column_stack((0.5 * np.arange(20), np.ones(20)))
    assert remove_lines(pts, line_max_gap=0.3).all()
    assert not remove_lines(pts, line_max_gap=0.6).any()


def test_remove_lines_rejects_bad_parameters() -> None:
    with pytest.raises(ValidationError, match="min_line_points"):
        remove_lines(np.zeros((5, 2)), min_line_points=2)
    with pytest.raises(ValidationError, match="line_residual"):
        remove_lines(np.zeros((5, 2)), line_residual=0.0)
    with pytest.raises(ShapeError, match="points"):
        remove_lines(np.zeros((5, 3)))


def test_dbscan_hand_example() -> None:
    pts = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [5.0, 0.0], [5.1, 0.0]])
    # eps 0.15, min 2: neighbours within 0.15 are the 0.1-spaced pairs -> two clusters.
    np.testing.assert_array_equal(dbscan(pts, 0.15, 2), [0, 0, 0, 1, 1])
    # min 3: only x = 0.1 has 3 points (itself, 0, 0.2) -> core; 0 and 0.2 are its border;
    # the pair at x = 5 has 2 points each -> noise.
    np.testing.assert_array_equal(dbscan(pts, 0.15, 3), [0, 0, 0, -1, -1])


@settings(max_examples=60, deadline=None)
@given(
    pts=arrays(np.float64, st.tuples(st.integers(0, 80), st.just(2)),
               elements=st.floats(-3, 3, allow_nan=False, width=32)),
    eps=st.floats(0.05, 1.0),
    min_samples=st.integers(1, 6),
)
def test_dbscan_equals_sklearn(pts: np.ndarray, eps: float, min_samples: int) -> None:
    ours = dbscan(pts, eps, min_samples)
    if pts.shape[0] == 0:
        assert ours.shape == (0,)
        return
    ref = DBSCAN(eps=eps, min_samples=min_samples).fit(pts).labels_
    np.testing.assert_array_equal(ours, ref)


def test_dbscan_equals_sklearn_on_scan_like_points() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = np.sort(rng.uniform(-np.pi / 2, np.pi / 2, 181))
        r = rng.uniform(0.5, 6.0, 181)
        pts = np.column_stack((r * np.cos(a), r * np.sin(a)))
        np.testing.assert_array_equal(
            dbscan(pts, 0.2, 3), DBSCAN(eps=0.2, min_samples=3).fit(pts).labels_
        )


def test_dbscan_rejects_bad_input() -> None:
    with pytest.raises(NonFiniteError, match="points"):
        dbscan(np.array([[np.inf, 0.0]]), 0.1, 2)
    with pytest.raises(ValidationError, match="eps"):
        dbscan(np.zeros((3, 2)), -1.0, 2)
    with pytest.raises(ValidationError, match="min_samples"):
        dbscan(np.zeros((3, 2)), 0.1, 0)


def test_jump_distance_hand_example() -> None:
    pts = np.array([[0.0, 0.0], [0.1, 0.0], [1.0, 0.0], [1.05, 0.0], [1.1, 0.0], [3.0, 0.0]])
    # jumps 0.1, 0.9, 0.05, 0.05, 1.9 against 0.5: breaks after index 1 and 4.
    np.testing.assert_array_equal(jump_distance(pts, 0.5), [0, 0, 1, 1, 1, 2])
    # min_points 2 drops the single last point; the others are renumbered in order.
    np.testing.assert_array_equal(jump_distance(pts, 0.5, min_points=2), [0, 0, 1, 1, 1, -1])
    assert jump_distance(np.zeros((0, 2)), 0.5).shape == (0,)


def _scan_of(points: np.ndarray, n_beams: int = 181) -> LaserScan:
    """A 1-degree scan whose beam nearest each point's bearing returns that point's range."""
    ranges = np.full(n_beams, np.inf)
    ang = np.arctan2(points[:, 1], points[:, 0])
    idx = np.round((ang + np.pi / 2) / np.deg2rad(1.0)).astype(int)
    ranges[idx] = np.hypot(points[:, 0], points[:, 1])
    return LaserScan(ranges, angle_min=-np.pi / 2, angle_increment=np.deg2rad(1.0), range_max=10)


def test_segmenter_separates_objects_and_drops_the_wall() -> None:
    # A wall at x = 3 over beams -40..40 deg and a 5-beam blob at 1.5 m, 60 deg left.
    ang = np.deg2rad(np.arange(-40, 41))
    wall = np.column_stack((np.full(ang.size, 3.0), 3.0 * np.tan(ang)))
    b = np.deg2rad(np.arange(58, 63))
    blob = np.column_stack((1.5 * np.cos(b), 1.5 * np.sin(b)))
    scan = _scan_of(np.vstack((wall, blob)))
    segs = Segmenter(eps=0.15, min_samples=3).segment(scan)
    assert len(segs) == 1
    np.testing.assert_array_equal(segs[0].beam_indices, np.arange(148, 153))
    # Without wall removal the wall (3 m * 1 deg = 5 cm spacing) becomes a cluster too.
    assert len(Segmenter(eps=0.15, min_samples=3, remove_walls=False).segment(scan)) == 2


def test_segmenter_on_empty_or_tiny_scans_returns_no_segments() -> None:
    nan_scan = LaserScan(np.full(181, np.nan), angle_min=-np.pi / 2, angle_increment=np.pi / 180)
    assert Segmenter().segment(nan_scan) == []
    one = np.full(181, np.nan)
    one[90] = 2.0
    one_scan = LaserScan(one, angle_min=-np.pi / 2, angle_increment=np.pi / 180)
    assert Segmenter().segment(one_scan) == []


def test_segmenter_jump_method_and_bad_parameters() -> None:
    pts = np.array([[1.0, 0.0], [1.0, 0.05], [1.0, 0.1], [2.0, 1.0], [2.0, 1.05], [2.0, 1.1]])
    segs = Segmenter(eps=0.3, method="jump", remove_walls=False).segment_points(pts)
    assert [s.n_points for s in segs] == [3, 3]
    with pytest.raises(ValidationError, match="method"):
        Segmenter(method="kmeans")
    with pytest.raises(ValidationError, match="scan"):
        Segmenter().segment(pts)  # type: ignore[arg-type]


@pytest.mark.parametrize(("gap_after", "kept"), [(11, []), (10, list(range(11)))])
def test_remove_lines_counts_the_gaps_inside_each_window(gap_after: int, kept: list[int]) -> None:
    # 24 collinear points 0.1 m apart except one 0.5 m step after point ``gap_after``.
    # A window of L = 12 points starting at s holds the steps s .. s + 10.
    # Step 11: windows s = 0 (points 0-11) and s = 12 (points 12-23) avoid it -> every point goes.
    # Step 10: only windows s >= 11 avoid it (s = 11, 12: points 11-23) -> points 0-10 stay.
    x = 0.1 * np.arange(24)
    x[gap_after + 1:] += 0.4
    pts = np.column_stack((x, np.full(24, 2.0)))
    keep = remove_lines(pts, line_residual=0.01, min_line_points=12, line_max_gap=0.3)
    np.testing.assert_array_equal(np.flatnonzero(keep), kept)


def test_segmenter_checks_the_parameters_of_its_steps_when_built() -> None:
    with pytest.raises(ValidationError, match="line_residual"):
        Segmenter(line_residual=0.0)
    with pytest.raises(ValidationError, match="min_line_points"):
        Segmenter(min_line_points=2)
    with pytest.raises(ValidationError, match="line_max_gap"):
        Segmenter(line_max_gap=-1.0)
    with pytest.raises(ValidationError, match="min_samples"):
        Segmenter(min_samples=0)
    # Parameters of a step that does not run are not its concern.
    assert Segmenter(line_residual=0.0, remove_walls=False).segment_points(np.zeros((0, 2))) == []
    assert Segmenter(min_samples=0, method="jump").method == "jump"


# --- scan_noise and the noise-adaptive line threshold -------------------------------------------------

def test_scan_noise_by_hand() -> None:
    """Points 0.1 m apart along x, alternately 0 and 0.01 m off the line: every middle point lies
    0.01 m from the chord of its neighbours, so sigma = 1.4826 * 0.01 / sqrt(1.5) = 0.012105 m."""
    from perception.segmentation import scan_noise

    x = 0.1 * np.arange(30)
    y = np.where(np.arange(30) % 2 == 0, 0.0, 0.01)
    assert scan_noise(np.column_stack([x, y])) == pytest.approx(1.4826 * 0.01 / np.sqrt(1.5), rel=1e-12)
    # 22 points give 20 triples, exactly MIN_NOISE_TRIPLES; a missing beam after point 10 breaks
    # the two triples across it, leaving 18: too few
    pts = np.column_stack([x[:22], y[:22]])
    assert np.isfinite(scan_noise(pts))
    assert np.isnan(scan_noise(pts, np.arange(22) + (np.arange(22) >= 11)))
    # fewer than MIN_NOISE_TRIPLES triples: no estimate
    assert np.isnan(scan_noise(np.column_stack([x, y]), 3 * np.arange(30)))
    assert np.isnan(scan_noise(np.column_stack([x[:10], y[:10]])))
    # neighbours further apart than max_gap are two surfaces
    assert np.isnan(scan_noise(np.column_stack([x, y]), max_gap=0.15))


def test_scan_noise_recovers_gaussian_noise_normal_to_a_wall() -> None:
    from perception.segmentation import scan_noise

    # Returns 5 cm apart (a 1-degree scanner at 3 m), noise well below the spacing: the chord of
    # two neighbours tilts by at most a few degrees, so the estimate is unbiased to about 1 %.
    rng = np.random.default_rng(0)
    for sigma in (0.002, 0.005, 0.01):
        x = 0.05 * np.arange(20000)
        pts = np.column_stack([x, 2.0 + rng.normal(0, sigma, x.size)])
        assert scan_noise(pts) == pytest.approx(sigma, rel=0.04)


@settings(max_examples=30, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-5, 5), st.floats(-5, 5), st.integers(0, 1000))
def test_scan_noise_is_invariant_to_rigid_motion(theta: float, tx: float, ty: float, seed: int) -> None:
    from perception.segmentation import scan_noise

    rng = np.random.default_rng(seed)
    pts = np.column_stack([np.linspace(0, 4, 200), rng.normal(0, 0.02, 200)])
    c, s = np.cos(theta), np.sin(theta)
    moved = pts @ np.array([[c, s], [-s, c]]) + (tx, ty)
    assert scan_noise(moved) == pytest.approx(scan_noise(pts), rel=1e-6, abs=1e-12)


def _noisy_wall_scan(sigma: float, seed: int = 1) -> LaserScan:
    """A 1-degree scan of a wall 3 m ahead with range noise ``sigma``."""
    rng = np.random.default_rng(seed)
    ang = np.deg2rad(np.arange(-60.0, 60.5, 1.0))
    r = 3.0 / np.cos(ang) + rng.normal(0, sigma, ang.size)
    return LaserScan(r, float(ang[0]), float(np.deg2rad(1.0)))


def test_noise_factor_removes_the_walls_of_a_noisier_scanner() -> None:
    fixed = Segmenter(eps=0.5, min_samples=2, line_residual=0.02)
    adaptive = Segmenter(eps=0.5, min_samples=2, line_residual=0.02, line_noise_factor=2.0)
    noisy = _noisy_wall_scan(0.04)
    assert sum(s.n_points for s in fixed.segment(noisy)) > 50  # much of the wall survives 0.02 m
    assert sum(s.n_points for s in adaptive.segment(noisy)) < 5
    # a quiet wall: kappa * sigma is below line_residual, so the threshold and the clusters are the same
    quiet = _noisy_wall_scan(0.003)
    xy, b = quiet.cartesian(), np.flatnonzero(quiet.valid)
    assert adaptive.line_threshold(xy, b) == 0.02
    assert [s.beam_indices.tolist() for s in adaptive.segment(quiet)] == \
        [s.beam_indices.tolist() for s in fixed.segment(quiet)]
    assert adaptive.line_threshold(xy[:5], b[:5]) == 0.02  # too few returns for an estimate


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_noise_factor_is_checked(bad: float) -> None:
    with pytest.raises(ValidationError, match="line_noise_factor"):
        Segmenter(line_noise_factor=bad)


def test_inputs_of_the_wrong_kind_are_refused_not_coerced() -> None:
    labels = dbscan([], 0.1, 2)  # no points: no labels
    assert labels.shape == (0,) and labels.dtype == np.int64
    assert Segmenter().segment_points([]) == []
    with pytest.raises(ValidationError, match="eps"):
        dbscan(np.zeros((3, 2)), np.array([0.1]), 2)
    with pytest.raises(ShapeError, match="beam_indices: expected integers"):
        Segmenter().segment_points(np.zeros((5, 2)), [0.5, 1, 2, 3, 4])  # 0.5 is no beam
    with pytest.raises(ValidationError, match="remove_walls"):
        Segmenter(remove_walls="no")  # type: ignore[arg-type]  # a non-empty string is truthy
    with pytest.raises(ValidationError, match="ranges: expected real"):
        LaserScan(np.ones(3) + 0j, angle_min=0.0, angle_increment=0.1)
