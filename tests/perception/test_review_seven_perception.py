"""Review round seven: perception fixes, each with the input that showed the bug."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from estimation.errors import DataFormatError, ModelFormatError, NonFiniteError, ValidationError
from perception.datasets import ClusterDataset
from perception.features import NEIGHBOUR_FEATURE_NAMES, SIGNED_FEATURE_NAMES, neighbour_features, signed_features
from perception.pipeline import LaserDetector
from perception.scan import LaserScan

NEAR, FAR = SIGNED_FEATURE_NAMES.index("signed_v_near"), SIGNED_FEATURE_NAMES.index("signed_v_far")


def _polar(r, a):
    return np.column_stack((np.asarray(r) * np.cos(a), np.asarray(r) * np.sin(a)))


def test_tied_nearest_ranges_share_v_and_survive_a_float32_copy() -> None:
    # Five beams 1 degree apart at bearing ~0.3 rad; the two outer-left beams share the nearest
    # range 2.00 m (a 10 mm scanner rounds both to it), the farthest is 2.10 m. With the tie
    # broken by hypot's 1e-16 m, a float32 copy of the ranges picked the other point.
    a = 0.3 + np.deg2rad(np.arange(5) - 2.0)
    r = np.array([2.05, 2.10, 2.03, 2.00, 2.00])
    p64 = _polar(r, a)
    p32 = _polar(r.astype(np.float32).astype(float), a)
    f64, f32 = signed_features([p64])[0], signed_features([p32])[0]
    # by hand: in the bearing frame v of each point; the nearest pair's mean v
    c = p64.mean(axis=0)
    b = np.arctan2(c[1], c[0])
    rot = p64 @ np.array([[np.cos(b), -np.sin(b)], [np.sin(b), np.cos(b)]])
    v = rot[:, 1] - rot[:, 1].mean()
    assert f64[NEAR] == pytest.approx(0.5 * (v[3] + v[4]), abs=1e-12)
    assert f64[FAR] == pytest.approx(v[1], abs=1e-12)
    assert f32[NEAR] == pytest.approx(f64[NEAR], abs=1e-7)
    # mirrored about the bearing axis the signed columns negate, ties included
    m = _polar(r[::-1], 2 * b - a[::-1])
    assert signed_features([m])[0][NEAR] == pytest.approx(-f64[NEAR], abs=1e-12)


def _arc(bearing: float, r: float) -> np.ndarray:
    return _polar(np.full(6, r), bearing + np.linspace(-0.04, 0.04, 6))


@pytest.mark.parametrize("turn", [1.0, np.pi, -np.pi + 0.01])
def test_union_columns_do_not_change_when_the_object_is_behind_the_sensor(turn: float) -> None:
    # Two fragments of one object 3 m ahead; rotated so they straddle the sensor's -x axis,
    # bearings wrapped from +pi to -pi and the union's beam order started mid-object
    # (union_width 0.617 -> 0.158).
    frags = [_arc(-0.06, 3.0), _arc(0.06, 3.1)]
    c, s = np.cos(turn), np.sin(turn)
    rot = np.array([[c, s], [-s, c]])
    ahead = neighbour_features(frags)
    turned = neighbour_features([f @ rot for f in frags])
    cols = [NEIGHBOUR_FEATURE_NAMES.index(k) for k in ("union_width", "union_boundary_length",
                                                         "union_mean_curvature")]
    np.testing.assert_allclose(turned[:, cols], ahead[:, cols], atol=1e-9)


def test_pipeline_file_with_an_unknown_entry_is_refused(tmp_path) -> None:
    det = LaserDetector.default()
    det.save(tmp_path)
    path = tmp_path / "wheelchair_pipeline.json"
    cfg = json.loads(path.read_text())
    cfg["merge_raduis"] = cfg.pop("merge_radius")  # loaded as merge_radius 0: chairs in pieces
    path.write_text(json.dumps(cfg))
    with pytest.raises(ModelFormatError, match="merge_raduis: .* unknown entry"):
        LaserDetector.load(tmp_path)


def test_numpy_settings_save_as_plain_json(tmp_path) -> None:
    from dataclasses import replace

    det = LaserDetector.default()
    det = replace(det, threshold=np.float32(0.55), centre_sigma=(np.float32(0.14), np.float64(0.07)),
                  segmenter=replace(det.segmenter, min_samples=np.int64(det.segmenter.min_samples)))
    det.save(tmp_path)  # raised json's TypeError after the model files were written
    back = LaserDetector.load(tmp_path)
    assert back.threshold == pytest.approx(0.55) and back.segmenter.min_samples == det.segmenter.min_samples


def _dataset(m: int = 3) -> ClusterDataset:
    rng = np.random.default_rng(0)
    return ClusterDataset([rng.random((4, 2)) for _ in range(m)], labels=np.array(["wheelchair"] * m),
                          alpha=np.zeros(m), orient6=np.zeros(m, int), orient8=np.zeros(m, int),
                          ranges=np.ones(m), trial=np.zeros(m, int), frame=np.zeros(m, int),
                          scenario=np.array(["x"] * m), scanner="lms200")


@pytest.mark.parametrize("offsets", [[0, 8, 4, 12], [0, 1, 2, 3], [0, 4, 8, 40], [0, 4, 4, 12], [0, 12]])
def test_dataset_offsets_that_do_not_cut_the_points_are_refused(tmp_path, offsets) -> None:
    p = os.path.join(tmp_path, "ds.npz")
    _dataset().save(p)
    z = dict(np.load(p))
    z["offsets"] = np.array(offsets)
    bad = os.path.join(tmp_path, "bad.npz")
    np.savez(bad, **z)
    with pytest.raises(DataFormatError, match="offsets"):
        ClusterDataset.load(bad)
    assert ClusterDataset.load(p).n_points.tolist() == [4, 4, 4]


def test_caller_columns_are_named_and_detector_parts_checked() -> None:
    det = LaserDetector.default()
    a = np.deg2rad(np.arange(-90.0, 90.5, 1.0))
    r = np.full(a.size, np.inf)
    r[85:95] = 2.0 + 0.05 * np.sin(np.arange(10))
    scan = LaserScan(r, a[0], a[1] - a[0], 0.01, 8.0)
    from perception.features import scan_features

    rolled, segs, _ = det.segmenter.segment_ring(scan)
    ctx = scan_features(rolled, segs)
    bad = ctx.copy()
    bad[0, 3] = np.nan
    with pytest.raises(NonFiniteError, match=r"context: .* row 0, column 3"):
        det.score(segs, context=bad)
    big = ctx.copy()
    big[0, 0] = 1e39  # finite, but inf as the models' float32
    with pytest.raises(NonFiniteError, match="context: expected finite values within float32"):
        det.score(segs, context=big)
    with pytest.raises(ValidationError, match="context"):
        det.score(segs, context=np.full(ctx.shape, "x"))
    with pytest.raises(ValidationError, match="segmenter: expected a Segmenter, got NoneType"):
        LaserDetector(None, det.detector)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="detector: expected a ClusterClassifier"):
        LaserDetector(det.segmenter, None)  # type: ignore[arg-type]


def test_a_single_beam_scan_may_have_no_increment() -> None:
    scan = LaserScan([1.5], 0.0, 0.0)  # a single-beam range sensor published as a LaserScan
    assert scan.n_beams == 1 and LaserDetector.default().detect(scan) == []
    with pytest.raises(ValidationError, match="angle_increment"):
        LaserScan([1.5, 1.6], 0.0, 0.0)
