"""The vectorised per-scan path against plain per-cluster formulations of the same definitions.

Each reference below is written one cluster (or one beam) at a time from the docstrings, with
other numpy routines (eigen-solver, least squares, ``np.std``), so the batched kernels of
``perception.features``, ``perception.segmentation`` and ``LaserDetector.detect`` are checked
against an independent formulation, not against their own output.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from perception.features import (
    GEOMETRIC_FEATURE_NAMES,
    THROUGH_DEPTH_CAP,
    geometric_features,
    neighbour_features,
    neighbour_links,
    scan_features,
    signed_features,
)
from perception.pipeline import LaserDetector
from perception.scan import LaserScan, scanner
from perception.segmentation import Segment, Segmenter, dbscan
from perception.simulation import Simulation, load_scenario

G = {n: i for i, n in enumerate(GEOMETRIC_FEATURE_NAMES)}


def plain_geometric(p: np.ndarray) -> np.ndarray:
    """The 15 geometric features of one cluster, term by term from the docstring."""
    n = p.shape[0]
    c = p.mean(axis=0)
    q = p - c
    d = np.linalg.norm(q, axis=1)
    out = np.zeros(15)
    out[G["n_points"]] = n
    out[G["std_dev"]] = np.sqrt((d**2).sum() / max(n - 1, 1))
    out[G["mean_deviation"]] = d.mean()
    out[G["width"]] = np.linalg.norm(p[-1] - p[0])
    lam, vec = np.linalg.eigh(q.T @ q / n)  # ascending eigenvalues
    out[G["linearity"]] = n * max(lam[0], 0.0)
    if n >= 3:
        if lam[0] <= 1e-12 * 0.5 * lam.sum():
            out[G["radius"]], out[G["circularity"]] = 10.0, n * max(lam[0], 0.0)
        else:
            # Kasa: x^2 + y^2 + D x + E y + F = 0 in least squares (centred coordinates).
            a = np.column_stack((q, np.ones(n)))
            (dd, ee, ff), *_ = np.linalg.lstsq(a, -(q**2).sum(axis=1), rcond=None)
            centre = -0.5 * np.array([dd, ee])
            r = np.sqrt(max(centre @ centre - ff, 0.0))
            out[G["circularity"]] = ((np.linalg.norm(q - centre, axis=1) - r) ** 2).sum()
            out[G["radius"]] = min(r, 10.0)
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    out[G["boundary_length"]] = steps.sum()
    out[G["boundary_regularity"]] = steps.std() if steps.size else 0.0
    curv, ang = [], []
    for i in range(1, n - 1):
        v1, v2 = p[i - 1] - p[i], p[i + 1] - p[i]
        a, b, cc = np.linalg.norm(v1), np.linalg.norm(v2), np.linalg.norm(p[i + 1] - p[i - 1])
        area2 = abs(v1[0] * v2[1] - v1[1] * v2[0])  # twice the triangle's area
        curv.append(2.0 * area2 / (a * b * cc) if a * b * cc > 0 else 0.0)
        ang.append(np.arccos(np.clip(v1 @ v2 / (a * b), -1, 1)) if a * b > 0 else 0.0)
    out[G["mean_curvature"]] = np.mean(curv) if curv else 0.0
    out[G["mean_angular_difference"]] = np.mean(ang) if ang else 0.0
    out[G["distance"]] = np.linalg.norm(c)
    major, minor = q @ vec[:, 1], q @ vec[:, 0]
    out[G["extent_major"]] = np.ptp(major)
    out[G["extent_minor"]] = np.ptp(minor)
    out[G["range_spread"]] = np.linalg.norm(p, axis=1).std()
    return out


def plain_signed(p: np.ndarray) -> np.ndarray:
    """The 8 signed features of one cluster in its bearing frame."""
    c = p.mean(axis=0)
    b = np.arctan2(c[1], c[0])
    rot = p @ np.array([[np.cos(b), -np.sin(b)], [np.sin(b), np.cos(b)]])
    u, v = (rot - rot.mean(axis=0)).T
    # Ranges are quantised (1 cm), so ranges recomputed from the points tie to within an ulp:
    # the points within 1e-9 m per metre of the nearest (farthest) range share it, mean v.
    r = np.hypot(p[:, 0], p[:, 1])
    front = u < 0
    tol = 1e-9 * max(1.0, r.max())
    v_near, v_far = v[r <= r.min() + tol].mean(), v[r >= r.max() - tol].mean()
    return np.array([
        np.mean(u * v), np.mean(u * u * v), np.mean(v**3), v_near, v_far,
        r[0] - r[-1], v[front].mean() if front.any() else 0.0, v.max() + v.min(),
    ])


def plain_neighbours(clusters: list[np.ndarray], radius: float) -> np.ndarray:
    """Neighbour columns of the clusters of one scan, pair by pair."""
    m = len(clusters)
    cen = [c.mean(axis=0) for c in clusters]
    d = np.array([[np.linalg.norm(clusters[j] - cen[i], axis=1).min() for j in range(m)]
                  for i in range(m)])
    out = np.zeros((m, 17))
    for i in range(m):
        others = [j for j in range(m) if j != i]
        out[i, 0] = min(min((d[i, j] for j in others), default=3.0), 3.0)
        linked = [j for j in others if min(d[i, j], d[j, i]) <= radius]
        out[i, 1] = len(linked)
        u = np.concatenate([clusters[j] for j in sorted([i, *linked])])
        # beam order: bearings relative to the union's own centroid bearing (no cut at +-pi)
        cb = np.arctan2(u[:, 1].mean(), u[:, 0].mean())
        u = u[np.argsort(np.mod(np.arctan2(u[:, 1], u[:, 0]) - cb + np.pi, 2 * np.pi) - np.pi, kind="stable")]
        out[i, 2:] = plain_geometric(u)
    return out


@pytest.fixture(scope="module")
def scans() -> list[LaserScan]:
    """Simulated LMS200 scans of four scenes (rooms and corridors), 12 each."""
    out = []
    for k, name in enumerate(["room_a", "room_b", "ward_corridor", "hospital_corridor"]):
        sim = Simulation(load_scenario(name), scanner=scanner("lms200"), rng=k)
        out += [f.scan for f in sim.run(duration=12 / sim.scanner.rate_hz)][:12]
    return out


@pytest.fixture(scope="module")
def detector() -> LaserDetector:
    return LaserDetector.default()


def test_geometric_and_signed_features_equal_the_per_cluster_formulas(
    scans: list[LaserScan], detector: LaserDetector
) -> None:
    segs = [s for scan in scans for s in detector.segmenter.segment(scan)]
    assert len(segs) > 100
    got_g, got_s = geometric_features(segs), signed_features(segs)
    for k, s in enumerate(segs):
        np.testing.assert_allclose(got_g[k], plain_geometric(s.points), rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(got_s[k], plain_signed(s.points), rtol=1e-7, atol=1e-9)


def test_neighbour_features_equal_the_pairwise_formulation(
    scans: list[LaserScan], detector: LaserDetector
) -> None:
    per_scan = [detector.segmenter.segment(s) for s in scans]
    per_scan = [g for g in per_scan if g]
    segs = [s for g in per_scan for s in g]
    ids = np.repeat(np.arange(len(per_scan)), [len(g) for g in per_scan])
    got = neighbour_features(segs, ids, 0.8)
    want = np.vstack([plain_neighbours([s.points for s in g], 0.8) for g in per_scan])
    assert (want[:, 1] > 0).sum() > 20  # many clusters have a union to describe
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9)


def test_scan_features_through_beams_equal_a_beam_loop(
    scans: list[LaserScan], detector: LaserDetector
) -> None:
    for scan in scans:
        segs = detector.segmenter.segment(scan)
        if not segs:
            continue
        got = scan_features(scan, segs)
        # The context columns are checked by hand in test_legs.py (scan_context_features is
        # these columns); here the through-beam columns against a loop over the beams.
        valid = scan.valid
        for k, s in enumerate(segs):
            b0, b1 = int(s.beam_indices.min()), int(s.beam_indices.max())
            rbar = np.linalg.norm(s.points, axis=1).mean()
            depths = []
            for beam in range(b0, b1 + 1):
                if beam in set(s.beam_indices.tolist()):
                    continue
                dep = min(scan.ranges[beam] - rbar, THROUGH_DEPTH_CAP) if valid[beam] else THROUGH_DEPTH_CAP
                if dep > 0.1:
                    depths.append(dep)
            t = len(depths)
            np.testing.assert_allclose(got[k, 6:], [t, t / (b1 - b0 + 1), np.mean(depths) if t else 0.0],
                                       rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("method", ["dbscan", "jump"])
def test_segmenter_equals_a_cluster_by_cluster_loop(scans: list[LaserScan], method: str) -> None:
    seg = Segmenter(eps=0.3, min_samples=2, min_points=3, max_range=10.0, method=method)
    for scan in scans[::3]:
        xy, beams = scan.cartesian(), np.flatnonzero(scan.valid)
        got = seg.segment(scan)
        # Reference: the same preprocessing, then one boolean mask per label.
        near = np.hypot(xy[:, 0], xy[:, 1]) <= seg.max_range
        from perception.segmentation import jump_distance, remove_lines

        p, b = xy[near], beams[near]
        keep = remove_lines(p, seg.line_residual, seg.min_line_points, seg.line_max_gap)
        p, b = p[keep], b[keep]
        labels = dbscan(p, seg.eps, seg.min_samples) if method == "dbscan" else jump_distance(p, seg.eps)
        want = [(p[labels == c], b[labels == c]) for c in range(labels.max() + 1)
                if (labels == c).sum() >= seg.min_points]
        want.sort(key=lambda pb: int(pb[1][0]))
        assert len(got) == len(want)
        for s, (wp, wb) in zip(got, want, strict=True):
            np.testing.assert_array_equal(s.points, wp)
            np.testing.assert_array_equal(s.beam_indices, wb)
            assert not s.points.flags.writeable and not s.beam_indices.flags.writeable


def test_detect_equals_the_plain_composition_of_the_public_steps(
    scans: list[LaserScan], detector: LaserDetector
) -> None:
    """detect() shares features, links and masks between its steps; composing them plainly gives the same."""
    d = detector
    n_det = 0
    for scan in scans:
        got = d.detect(scan)
        segs = d.segmenter.segment(scan)
        if not segs:
            assert got == []
            continue
        p = d.detector.predict_proba(segs, context=scan_features(scan, segs))[:, d._target_col]
        keep = np.flatnonzero(p >= d.threshold)
        chosen = [segs[i] for i in keep]
        if len(chosen) > 1:
            _, (link,), _ = neighbour_links(chosen, None, d.merge_radius)
            ncomp, comp = connected_components(csr_matrix(link), directed=False)
            groups = [np.flatnonzero(comp == c) for c in range(ncomp)]
        else:
            groups = [np.array([k]) for k in range(len(chosen))]
        assert len(got) == len(groups)
        parts = []
        for g in groups:
            pts = np.concatenate([chosen[k].points for k in g])
            beams = np.concatenate([chosen[k].beam_indices for k in g])
            order = np.argsort(beams, kind="stable")
            parts.append(Segment(pts[order], beams[order]))
        # One orientation call for the scan's detections, as detect() makes: the matrix products
        # of a batch may round differently from those of one row at a time.
        all_probs = d.orientation_model.predict_proba(parts) if parts else []  # type: ignore[union-attr]
        for det, g, part, probs in zip(got, groups, parts, all_probs, strict=True):
            # Sharing (one pack of points, reused signed columns and rotated points, the
            # scan's links) changes no float: the plain composition gives the same bits.
            assert det.class_probability == p[keep[g]].max()
            np.testing.assert_array_equal(det.orientation_probs[d._orient_cols], probs)
            np.testing.assert_array_equal(det.extras["beam_indices"], part.beam_indices)
            # Position and covariance against the docstring's formulas (numpy's mean and cov).
            c = part.points.mean(axis=0)
            u = c / np.linalg.norm(c)
            rot = np.array([[u[0], -u[1]], [u[1], u[0]]])
            ray = np.diag(np.square(d.centre_sigma))
            moved = np.zeros(2)
            if d.centre_offset_by_class is not None:  # the offset of each class, weighted by q
                table, q = np.asarray(d.centre_offset_by_class), det.orientation_probs
                moved = sum(qk * ok for qk, ok in zip(q, table, strict=True))
                ray = ray + sum(qk * np.outer(ok - moved, ok - moved) for qk, ok in zip(q, table, strict=True))
            want = np.cov(part.points.T, bias=True) / part.n_points + rot @ ray @ rot.T
            np.testing.assert_allclose(det.position, c + d.centre_offset * u + rot @ moved, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(det.covariance, want, rtol=1e-9, atol=1e-15)
            n_det += 1
    assert n_det > 5


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(1, 30), min_size=1, max_size=12), st.integers(0, 2**31 - 1))
def test_batching_clusters_does_not_change_their_features(sizes: list[int], seed: int) -> None:
    """Each cluster's columns are the same floats whether it comes alone or with others."""
    rng = np.random.default_rng(seed)
    clusters = [rng.normal([3.0, 0.0], 0.3, size=(n, 2)) for n in sizes]
    g, s = geometric_features(clusters), signed_features(clusters)
    for k, c in enumerate(clusters):
        np.testing.assert_array_equal(g[k], geometric_features([c])[0])
        np.testing.assert_array_equal(s[k], signed_features([c])[0])


def test_feature_matrix_is_the_float32_blocks_side_by_side(scans: list[LaserScan], detector: LaserDetector) -> None:
    """FeatureExtractor writes each block into one matrix; stacking the cast blocks gives the same."""
    ext = detector.orientation_model.extractor  # type: ignore[union-attr]
    assert ext.signed and ext.raster is not None
    segs = [s for scan in scans[:8] for s in detector.segmenter.segment(scan)]
    want = np.hstack((geometric_features(segs).astype(np.float32), signed_features(segs).astype(np.float32),
                      ext.raster.transform(segs, flatten=True)))
    np.testing.assert_array_equal(ext.transform(segs), want)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(1, 20), min_size=1, max_size=10), st.data())
def test_a_subset_of_a_pack_holds_the_rows_a_fresh_pack_computes(sizes: list[int], data: st.DataObject) -> None:
    """_Pack.subset reuses cached centroids, rotated points and signed columns: the floats of a new pack."""
    from perception.features import _Pack

    rng = np.random.default_rng(len(sizes))
    clusters = [rng.normal([2.0, 1.0], 0.4, size=(n, 2)) for n in sizes]
    keep = np.flatnonzero(data.draw(st.lists(st.booleans(), min_size=len(sizes), max_size=len(sizes))))
    if keep.size == 0:
        return
    full = _Pack(clusters)
    _ = full.signed  # computes and caches the centroids, ranges, rotated points and signed columns
    sub, fresh = full.subset(keep), _Pack([clusters[k] for k in keep])
    np.testing.assert_array_equal(sub.p, fresh.p)
    np.testing.assert_array_equal(sub.seg, fresh.seg)
    np.testing.assert_array_equal(sub.starts, fresh.starts)
    np.testing.assert_array_equal(sub.centroid, fresh.centroid)
    np.testing.assert_array_equal(sub.ranges, fresh.ranges)
    np.testing.assert_array_equal(sub.rot, fresh.rot)
    np.testing.assert_array_equal(sub.signed, fresh.signed)
    # The cached centroid is the plain mean point of each cluster.
    np.testing.assert_allclose(fresh.centroid, [clusters[k].mean(axis=0) for k in keep], rtol=1e-13, atol=1e-15)
