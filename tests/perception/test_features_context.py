"""Tests of the scan-level features: signed (chirality), neighbour, scan columns, object merging."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import ShapeError, ValidationError
from perception.classifiers.evaluation import range_hit_rates
from perception.classifiers.train import mirror_clusters, mirror_scan_clusters, mirror_scan_columns
from perception.features import (
    GEOMETRIC_FEATURE_NAMES,
    NEIGHBOUR_FEATURE_NAMES,
    SCAN_FEATURE_NAMES,
    SIGNED_FEATURE_NAMES,
    FeatureExtractor,
    Rasteriser,
    geometric_and_neighbour_features,
    geometric_features,
    merge_neighbours,
    neighbour_features,
    neighbour_links,
    scan_features,
    signed_features,
)
from perception.scan import LaserScan
from perception.segmentation import Segment

SIG = {n: i for i, n in enumerate(SIGNED_FEATURE_NAMES)}
NB = {n: i for i, n in enumerate(NEIGHBOUR_FEATURE_NAMES)}
SC = {n: i for i, n in enumerate(SCAN_FEATURE_NAMES)}

# Three clusters of one scan: A and B 0.4 m apart along y at x = 2, C alone at x = 5.
A = np.array([[2.0, 0.0], [2.0, 0.2]])
B = np.array([[2.0, 0.6], [2.0, 0.8]])
C = np.array([[5.0, 0.0], [5.0, 0.2]])


def test_signed_features_of_a_two_point_cluster_on_the_x_axis() -> None:
    # Centroid (2.1, 0): bearing 0, so the bearing frame is the sensor frame; centred
    # u = (-0.1, 0.1), v = (-0.1, 0.1).
    f = signed_features([np.array([[2.0, -0.1], [2.2, 0.1]])])[0]
    assert f[SIG["signed_uv"]] == pytest.approx((0.01 + 0.01) / 2)
    assert f[SIG["signed_uuv"]] == pytest.approx(0.0, abs=1e-12)  # (0.01 * -0.1 + 0.01 * 0.1) / 2
    assert f[SIG["signed_vvv"]] == pytest.approx(0.0, abs=1e-12)
    # ranges sqrt(4.01) < sqrt(4.85): the first point is the nearest (v = -0.1), the second the farthest.
    assert f[SIG["signed_v_near"]] == pytest.approx(-0.1)
    assert f[SIG["signed_v_far"]] == pytest.approx(0.1)
    assert f[SIG["signed_end_step"]] == pytest.approx(np.sqrt(4.01) - np.sqrt(4.85))
    assert f[SIG["signed_v_near_half"]] == pytest.approx(-0.1)  # only the first point has u < 0
    assert f[SIG["signed_v_asymmetry"]] == pytest.approx(0.0, abs=1e-12)  # 0.1 + (-0.1)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(-1.2, 1.2))
def test_signed_features_change_sign_under_the_mirror_and_keep_under_rotation(seed: int, angle: float) -> None:
    rng = np.random.default_rng(seed)
    pts = np.array([3.0, 0.5]) + rng.normal(size=(7, 2)) * 0.2
    pts = pts[np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))]
    f = signed_features([pts])[0]
    np.testing.assert_allclose(signed_features(mirror_clusters([pts]))[0], -f, atol=1e-9)
    c, s = np.cos(angle), np.sin(angle)
    np.testing.assert_allclose(signed_features([pts @ np.array([[c, s], [-s, c]])])[0], f, atol=1e-9)


def test_neighbour_features_link_the_close_clusters_only() -> None:
    nb = neighbour_features([A, B, C], radius=0.8)
    # Centroid of A (2, 0.1) to the nearest point of B (2, 0.6): 0.5; B's centroid (2, 0.7) to (2, 0.2): 0.5.
    assert nb[0, NB["nb_gap"]] == pytest.approx(0.5)
    assert nb[1, NB["nb_gap"]] == pytest.approx(0.5)
    # C's centroid (5, 0.1) is sqrt(3^2 + 0.1^2) > 3 m from A's points: the 3 m cap.
    assert nb[2, NB["nb_gap"]] == 3.0
    np.testing.assert_array_equal(nb[:, NB["nb_clusters"]], [1, 1, 0])
    # A's union is A + B: 4 points along x = 2 from y = 0 to 0.8, steps 0.2, 0.4, 0.2.
    assert nb[0, NB["union_n_points"]] == 4
    assert nb[0, NB["union_width"]] == pytest.approx(0.8)
    assert nb[0, NB["union_boundary_length"]] == pytest.approx(0.8)
    assert nb[0, NB["union_distance"]] == pytest.approx(np.hypot(2.0, 0.4))
    np.testing.assert_allclose(nb[0], nb[1])  # same union
    # C alone: its union is C.
    assert nb[2, NB["union_n_points"]] == 2 and nb[2, NB["union_width"]] == pytest.approx(0.2)
    # At 0.4 m nothing is linked.
    np.testing.assert_array_equal(neighbour_features([A, B, C], radius=0.4)[:, NB["nb_clusters"]], [0, 0, 0])


def test_one_pass_over_clusters_and_unions_equals_the_separate_features() -> None:
    g, nb = geometric_and_neighbour_features([A, B, C])
    np.testing.assert_allclose(g, geometric_features([A, B, C]))
    np.testing.assert_allclose(nb, neighbour_features([A, B, C]))
    # Given the clusters' own features, only the unions are computed; the result is the same.
    _, nb2 = geometric_and_neighbour_features([A, B, C], geometric=g)
    np.testing.assert_allclose(nb2, nb)
    fe = FeatureExtractor(None, True, neighbours=True)
    np.testing.assert_allclose(fe.transform([A, B, C], neighbours=nb), fe.transform([A, B, C]), atol=1e-6)
    with pytest.raises(ShapeError, match="neighbours"):
        fe.transform([A, B, C], neighbours=np.zeros((3, 4)))


def test_clusters_of_different_scans_are_never_linked() -> None:
    nb = neighbour_features([A, B, C], scans=np.array([7, 8, 7]), radius=0.8)
    np.testing.assert_array_equal(nb[:, NB["nb_clusters"]], [0, 0, 0])
    assert nb[1, NB["nb_gap"]] == 3.0  # B is alone in scan 8
    members, links, _ = neighbour_links([A, B, C], np.array([7, 8, 7]))
    assert [m.tolist() for m in members] == [[0, 2], [1]]
    assert links[0].tolist() == [[True, False], [False, True]]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(-1.0, 1.0), st.booleans())
def test_neighbour_features_are_invariant_to_rotating_or_mirroring_the_scan(seed: int, angle: float,
                                                                            flip: bool) -> None:
    # Rotations stay within the field of view (bearings in (-pi, pi)), where beam order is bearing order.
    rng = np.random.default_rng(seed)
    clusters = [np.array([2.0, y]) + rng.normal(size=(4, 2)) * 0.1 for y in (-1.0, -0.4, 0.3, 1.5)]
    clusters = [p[np.argsort(np.arctan2(p[:, 1], p[:, 0]))] for p in clusters]
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, s], [-s, c]]) @ (np.diag([1.0, -1.0]) if flip else np.eye(2))
    moved = [(p @ rot)[:: -1 if flip else 1] for p in clusters]
    np.testing.assert_allclose(neighbour_features(moved), neighbour_features(clusters), atol=1e-7)


def test_merge_neighbours_joins_accepted_linked_clusters_of_the_same_object() -> None:
    out = merge_neighbours([A, B, C], np.array([True, True, True]))
    np.testing.assert_allclose(out[0], np.vstack([A, B]))  # bearing order: A's points first
    np.testing.assert_allclose(out[1], np.vstack([A, B]))
    np.testing.assert_allclose(out[2], C)
    # B rejected: A stays alone, but B itself still gets A (every cluster keeps its own points).
    out = merge_neighbours([A, B, C], np.array([True, False, True]))
    np.testing.assert_allclose(out[0], A)
    np.testing.assert_allclose(out[1], np.vstack([A, B]))
    # Different object ids are never merged.
    out = merge_neighbours([A, B, C], np.ones(3, dtype=bool), ids=np.array([1, 2, 3]))
    np.testing.assert_allclose(out[0], A)


def test_scan_level_features_reject_bad_input() -> None:
    with pytest.raises(ValidationError, match="radius"):
        neighbour_features([A, B], radius=0.0)
    with pytest.raises(ShapeError, match="scans"):
        neighbour_features([A, B], scans=np.zeros(3))
    with pytest.raises(ShapeError, match="accept"):
        merge_neighbours([A, B], np.ones(3, dtype=bool))
    with pytest.raises(ShapeError, match="ids"):
        merge_neighbours([A, B], np.ones(2, dtype=bool), ids=np.zeros(5))
    with pytest.raises(ShapeError, match="clusters"):
        signed_features([])
    with pytest.raises(ValidationError, match="neighbour_radius"):
        FeatureExtractor(None, True, neighbours=True, neighbour_radius=-1.0)
    with pytest.raises(ValidationError, match="scan_columns"):
        FeatureExtractor(None, True, context=True, scan_columns=True)


def _scan_with_hole(hole_range: float) -> tuple[LaserScan, Segment]:
    """Beams 90-94 (0-4 deg) at 2 m except beam 92 at ``hole_range``; nothing else returns."""
    ranges = np.full(181, np.inf)
    ranges[90:95] = 2.0
    ranges[92] = hole_range
    scan = LaserScan(ranges, -np.pi / 2, np.deg2rad(1.0), range_max=8.0)
    beams = np.array([90, 91, 93, 94])
    a = -np.pi / 2 + np.deg2rad(1.0) * beams
    return scan, Segment(2.0 * np.column_stack((np.cos(a), np.sin(a))), beams)


def test_scan_features_count_the_beams_through_the_cluster() -> None:
    scan, seg = _scan_with_hole(5.0)
    f = scan_features(scan, [seg])[0]
    # Beam 92 returns at 5 m, 3 m behind the cluster's mean range 2 m: one through beam of a 5-beam span.
    assert f[SC["through_beams"]] == 1
    assert f[SC["through_share"]] == pytest.approx(1 / 5)
    assert f[SC["through_depth"]] == pytest.approx(3.0)
    # No valid return on either side: both sides open (3 m jump and step, a 10 deg gap).
    assert f[SC["jump_before"]] == 3.0 and f[SC["range_step_after"]] == 3.0
    assert f[SC["beam_gap_before"]] == pytest.approx(np.deg2rad(10.0))
    scan, seg = _scan_with_hole(2.05)  # 5 cm behind: part of the same surface, not through
    f = scan_features(scan, [seg])[0]
    assert f[SC["through_beams"]] == 0 and f[SC["through_depth"]] == 0.0


def test_mirrored_scans_match_the_per_cluster_mirror_in_the_bearing_frame() -> None:
    # Reflecting the whole scan about x and reflecting each cluster about its own line of sight
    # give clusters that differ only by a rotation about the sensor, so every bearing-frame
    # feature agrees.
    rng = np.random.default_rng(3)
    pts = np.array([2.0, 1.0]) + rng.normal(size=(6, 2)) * 0.15
    pts = pts[np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))]
    (a,), (b,) = mirror_scan_clusters([pts]), mirror_clusters([pts])
    fe = FeatureExtractor(Rasteriser(10, rotate_to_bearing=True).set_extent(1.0), True, signed=True)
    np.testing.assert_allclose(fe.transform([a]), fe.transform([b]), atol=1e-6)
    np.testing.assert_allclose(np.hypot(*a.T), np.hypot(*pts[::-1].T))
    ctx = np.arange(9.0)[None, :]
    np.testing.assert_array_equal(mirror_scan_columns(ctx), [[1, 0, 3, 2, 5, 4, 6, 7, 8]])


def test_extractor_layout_names_the_new_families_and_keeps_old_fingerprints() -> None:
    import hashlib
    import json

    r = Rasteriser(4, rotate_to_bearing=True).set_extent(1.0)
    old = FeatureExtractor(r, True)
    # The layout of the first model files, hashed by hand: no key for the optional families.
    doc = {"geometric": list(GEOMETRIC_FEATURE_NAMES),
           "raster": {"size": 4, "rotate_to_bearing": True, "extent": 1.0}}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    assert old.fingerprint == hashlib.sha256(text.encode()).hexdigest()[:16]
    new = FeatureExtractor(r, True, signed=True, neighbours=True, neighbour_radius=0.7, scan_columns=True)
    back = FeatureExtractor.from_layout(new.layout())
    assert back.signed and back.neighbours and back.scan_columns and back.neighbour_radius == 0.7
    assert back.fingerprint == new.fingerprint != old.fingerprint
    assert new.n_features == 15 + 8 + 17 + 9 + 16
    ctx = np.zeros((3, 9))
    x = new.transform([A, B, C], context=ctx)
    assert x.shape == (3, new.n_features)
    np.testing.assert_allclose(x[:, 15:23], signed_features([A, B, C]), atol=1e-6)
    np.testing.assert_allclose(x[:, 23:40], neighbour_features([A, B, C], radius=0.7), atol=1e-6)
    np.testing.assert_allclose(new.transform_sparse([A, B, C], context=ctx).toarray(), x)
    with pytest.raises(ValidationError, match="context"):
        new.transform([A, B, C])
    with pytest.raises(ShapeError, match="context"):
        new.transform([A, B, C], context=np.zeros((3, 6)))
    bad = new.layout()
    bad["signed"] = ["x"]
    with pytest.raises(ValidationError, match="layout.signed"):
        FeatureExtractor.from_layout(bad)


def test_range_hit_rates_by_hand() -> None:
    scan = LaserScan(np.full(10, 2.0), 0.0, 0.1)
    owner = np.array([1] * 5 + [2] * 3 + [-1] * 2)

    def frame(objs: list[SimpleNamespace], own: np.ndarray, stamp: float) -> SimpleNamespace:
        return SimpleNamespace(scan=LaserScan(scan.ranges, 0.0, 0.1, stamp=stamp), objects=objs,
                               beam_owner=own, to_sensor=lambda xy: np.asarray(xy, dtype=float))

    chair = lambda i, x: SimpleNamespace(cls="wheelchair", id=i, x=x, y=0.0)  # noqa: E731
    frames = [frame([chair(1, 2.0), chair(2, 6.0)], owner, 0.0),
              frame([chair(3, 4.0)], np.array([3, 3] + [-1] * 8), 1.0)]  # 2 beams: not visible
    dets = {0.0: [np.array([2.3, 0.0]), np.array([4.0, 0.0])], 1.0: []}

    class Fake:
        def detect(self, s: LaserScan) -> list[SimpleNamespace]:
            return [SimpleNamespace(position=p) for p in dets[s.stamp]]

    r = range_hit_rates(Fake(), frames)
    # Frame 0: chair 1 (2 m, 5 beams) hit at 0.3 m; chair 2 (6 m, 3 beams) missed; the detection at
    # (4, 0) is 2 m from both chairs: false. Frame 1: its chair has 2 beams, below min_beams 3.
    np.testing.assert_array_equal(r.visible, [1, 0, 1, 0])
    np.testing.assert_array_equal(r.hits, [1, 0, 0, 0])
    assert (r.n_scans, r.n_detections, r.false_detections) == (2, 2, 1)
    assert r.false_per_scan == 0.5
    np.testing.assert_array_equal(r.hit_rate[[0, 2]], [1.0, 0.0])
    assert np.isnan(r.hit_rate[1])


def _ring_scan(ranges: np.ndarray) -> LaserScan:
    return LaserScan(ranges, -np.pi, 2 * np.pi / ranges.size)


def _segment_of(scan: LaserScan, beams: np.ndarray) -> Segment:
    th = scan.angle_min + scan.angle_increment * beams
    r = scan.ranges[beams]
    return Segment(np.column_stack([r * np.cos(th), r * np.sin(th)]), beams)


def test_ring_context_reads_the_neighbour_across_the_seam() -> None:
    # 360 beams of 1 deg: a cluster on beams 355-358 at 2 m, the next return on beam 2 at 2.5 m
    # (beams 359, 0, 1 empty), the previous one on beam 350 at 3 m. Round the ring the cluster's
    # after side is 4 beams on: beam_gap_after = 4 deg, range_step_after = 2.5 - 2 = 0.5 m,
    # jump_after = |p(2) - p(358)| with both points worked out from their angles.
    r = np.full(360, np.nan)
    r[355:359] = 2.0
    r[2] = 2.5
    r[350] = 3.0
    scan = _ring_scan(r)
    seg = _segment_of(scan, np.arange(355, 359))
    out = scan_features(scan, [seg])[0]
    th = lambda b: -np.pi + np.deg2rad(b)  # noqa: E731
    p358 = 2.0 * np.array([np.cos(th(358)), np.sin(th(358))])
    p2 = 2.5 * np.array([np.cos(th(2)), np.sin(th(2))])
    assert out[5] == pytest.approx(np.deg2rad(4.0))  # beam_gap_after
    assert out[3] == pytest.approx(0.5)  # range_step_after
    assert out[1] == pytest.approx(np.hypot(*(p2 - p358)))  # jump_after
    assert out[4] == pytest.approx(np.deg2rad(5.0)) and out[2] == pytest.approx(1.0)  # before: beam 350


@settings(max_examples=30, deadline=None)
@given(k=st.integers(0, 23), seed=st.integers(0, 2**16))
def test_ring_context_does_not_depend_on_where_the_ring_starts(k: int, seed: int) -> None:
    # Starts 0-10 put the cluster's before side across the seam, 14-23 its after side.
    rng = np.random.default_rng(seed)
    r = np.where(rng.random(360) < 0.7, rng.uniform(1.0, 6.0, 360), np.nan)
    r[10:14] = 2.0
    scan = _ring_scan(r)
    beams = np.arange(10, 14)
    base = scan_features(scan, [_segment_of(scan, beams)])[0]
    rolled = scan.rolled(k)  # beam i -> (i - k) mod 360
    moved = (beams - k) % 360
    if np.any(np.diff(moved) != 1):  # the ring start inside the cluster: not a cluster of this scan
        return
    np.testing.assert_allclose(scan_features(rolled, [_segment_of(rolled, moved)])[0], base, atol=1e-9)
