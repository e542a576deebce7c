"""Tests of perception.pipeline.LaserDetector: tiny trained models, bad input, shipped defaults."""

from __future__ import annotations

import dataclasses
import itertools
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from estimation.errors import (
    DataFormatError,
    ModelFormatError,
    NegativeProbabilityError,
    NonFiniteError,
    NotStochasticError,
    UnknownLabelError,
    ValidationError,
)
from estimation.orientation import SIX_CLASS
from estimation.tracking.detection import Detection
from perception.classifiers import Calibrator, ClusterClassifier, OrientationMLP, RandomForestDetector
from perception.classifiers.model import _header_digest
from perception.features import FeatureExtractor, Rasteriser
from perception.pipeline import MODELS_DIR, LaserDetector
from perception.scan import LaserScan
from perception.segmentation import Segmenter, circular_cut

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def _ring(c: np.ndarray, r: float, k: int, rng: np.random.Generator) -> np.ndarray:
    """The sensor-facing half of a circle: the points a laser at the origin would see."""
    t = rng.uniform(0, 2 * np.pi, k)
    p = c + r * np.column_stack((np.cos(t), np.sin(t)))
    return p[np.hypot(p[:, 0], p[:, 1]) < np.hypot(c[0], c[1])]


def _stick(c: np.ndarray, k: int) -> np.ndarray:
    s = np.linspace(-0.25, 0.25, k)
    return c + np.column_stack((0.2 * s, s))


@pytest.fixture(scope="module")
def detector() -> LaserDetector:
    """Rings are 'wheelchair', sticks 'other'; orientation: ring radius decides a class."""
    rng = np.random.default_rng(0)
    pts, lab = [], []
    for i in range(120):
        c = rng.uniform([1.0, -2.0], [4.0, 2.0])
        if i % 2:
            pts.append(_ring(c, 0.3, 40, rng))
            lab.append("wheelchair")
        else:
            pts.append(_stick(c, 12))
            lab.append("other")
    fe = FeatureExtractor(None, True)
    x = fe.transform(pts)
    det = ClusterClassifier(fe, RandomForestDetector(20, random_state=0).fit(x, np.asarray(lab)))
    rings = [_ring(rng.uniform(1, 3, 2), r, 30, rng) for r in np.repeat([0.2, 0.4], 30)]
    oy = np.repeat(["front", "back"], 30)
    ofe = FeatureExtractor(Rasteriser(8, rotate_to_bearing=True), True).fit(rings)
    om = OrientationMLP((10,), max_iter=200, random_state=0).fit(ofe.transform(rings), oy)
    ori = ClusterClassifier(ofe, om, Calibrator("none"), {"validation_confusion": {
        "P_pred_given_true": np.eye(6).tolist()}})
    seg = Segmenter(eps=0.2, min_samples=2, remove_walls=False)
    return LaserDetector(seg, det, ori, target="wheelchair")


def _scan_of(points: list[np.ndarray], stamp: float = 3.0) -> LaserScan:
    inc = np.deg2rad(0.5)
    ranges = np.full(361, np.inf)
    for p in points:
        a = np.arctan2(p[:, 1], p[:, 0])
        i = np.round((a + np.pi / 2) / inc).astype(int)
        r = np.hypot(p[:, 0], p[:, 1])
        ranges[i] = np.minimum(ranges[i], r)
    return LaserScan(ranges, -np.pi / 2, inc, range_max=10.0, stamp=stamp, frame_id="laser")


def test_detect_finds_the_ring_and_not_the_stick(detector: LaserDetector) -> None:
    rng = np.random.default_rng(1)
    ring = _ring(np.array([2.0, 1.0]), 0.3, 40, rng)
    scan = _scan_of([ring, _stick(np.array([2.0, -1.5]), 30)])
    dets = detector.detect(scan)
    assert len(dets) == 1
    d = dets[0]
    assert isinstance(d, Detection)
    assert d.label == "wheelchair" and d.stamp == 3.0
    assert d.frame == "sensor" and d.extras["frame_id"] == "laser"
    assert np.linalg.norm(d.position - [2.0, 1.0]) < 0.35
    assert d.orientation_scheme == "six" and d.orientation_probs is not None
    assert d.orientation_probs.shape == (6,)
    # Only front and back were trained: the other four classes get probability 0.
    assert d.orientation_probs[[SIX_CLASS.index(c) for c in ("right45", "right", "left45",
                                                                "left")]].sum() == 0.0
    assert 0.5 <= d.class_probability <= 1.0
    np.testing.assert_allclose(d.covariance, d.covariance.T)
    assert np.all(np.linalg.eigvalsh(d.covariance) > 0)


def test_covariance_is_radial_and_tangential_sigma_plus_centroid_error(detector: LaserDetector) -> None:
    pts = np.array([[2.0, -0.1], [2.0, 0.1]])  # on the x axis: radial = x, tangential = y
    pos, cov = detector._measurement(pts)
    np.testing.assert_allclose(pos, [2.0, 0.0])
    # scatter/n: y variance 0.01 / 2 = 0.005; plus diag(0.1^2, 0.05^2) = diag(0.01, 0.0025).
    np.testing.assert_allclose(cov, [[0.01, 0.0], [0.0, 0.0075]], atol=1e-12)


def test_merge_radius_joins_linked_clusters_into_one_detection(detector: LaserDetector) -> None:
    rng = np.random.default_rng(4)
    # Two rings 0.9 m apart centre to centre: the facing halves (y in [-0.75, -0.15] and [0.15, 0.75])
    # are 0.3 m apart, more than the segmenter's eps 0.2, so DBSCAN gives two clusters; each
    # centroid lies about 0.6 m from the other ring's nearest point, within a 0.8 m link.
    rings = [_ring(np.array([2.5, -0.45]), 0.3, 60, rng), _ring(np.array([2.5, 0.45]), 0.3, 60, rng)]
    scan = _scan_of(rings)
    apart = detector.detect(scan)
    assert len(apart) == 2 and all(d.extras["n_clusters"] == 1 for d in apart)
    merged = LaserDetector(detector.segmenter, detector.detector, detector.orientation_model,
                           merge_radius=0.8)
    (one,) = merged.detect(scan)
    assert one.extras["n_clusters"] == 2
    assert one.n_points == sum(d.n_points for d in apart)
    assert one.class_probability == max(d.class_probability for d in apart)
    # The merged position is the centroid of all points (offset 0): the point-weighted mean.
    w = np.array([d.n_points for d in apart], dtype=float)
    np.testing.assert_allclose(one.position, (w[:, None] * [d.position for d in apart]).sum(0) / w.sum())
    assert np.all(np.diff(one.extras["beam_indices"]) > 0)
    with pytest.raises(ValidationError, match="merge_radius"):
        LaserDetector(detector.segmenter, detector.detector, None, merge_radius=-1.0)


def test_empty_scans_give_no_detections(detector: LaserDetector) -> None:
    nan = LaserScan(np.full(361, np.nan), -np.pi / 2, np.deg2rad(0.5))
    assert detector.detect(nan) == []
    one = np.full(361, np.nan)
    one[100] = 2.0
    assert detector.detect(LaserScan(one, -np.pi / 2, np.deg2rad(0.5))) == []
    far = _scan_of([_stick(np.array([2.0, 0.0]), 30)])
    assert detector.detect(far) == []


def test_bad_arguments_are_named(detector: LaserDetector) -> None:
    with pytest.raises(ValidationError, match="scan"):
        detector.detect(np.zeros(10))  # type: ignore[arg-type]
    with pytest.raises(UnknownLabelError, match="target"):
        LaserDetector(detector.segmenter, detector.detector, None, target="dog")
    with pytest.raises(ValidationError, match="threshold"):
        LaserDetector(detector.segmenter, detector.detector, None, threshold=1.5)


def test_save_load_roundtrip(detector: LaserDetector, tmp_path: Path) -> None:
    detector.save(tmp_path, "wheelchair")
    back = LaserDetector.load(tmp_path, "wheelchair")
    scan = _scan_of([_ring(np.array([2.5, 0.0]), 0.3, 40, np.random.default_rng(2))])
    a, b = detector.detect(scan), back.detect(scan)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.position, y.position)
        assert x.class_probability == y.class_probability
    np.testing.assert_array_equal(back.orientation_confusion, np.eye(6))
    assert back.merge_radius == detector.merge_radius
    with pytest.raises(ModelFormatError, match="pipeline"):
        LaserDetector.load(tmp_path, "nothing")
    (tmp_path / "bad_pipeline.json").write_text('{"format_version": 99}')
    with pytest.raises(ModelFormatError, match="format_version"):
        LaserDetector.load(tmp_path, "bad")


@pytest.mark.skipif(not (MODELS_DIR / "wheelchair_pipeline.json").is_file(),
                    reason="no shipped models in perception/models")
def test_default_models_load_and_run() -> None:
    det = LaserDetector.default()
    conf = det.orientation_confusion
    assert conf is not None and conf.shape == (6, 6)
    np.testing.assert_allclose(conf.sum(axis=0), 1.0)  # columns: P(. | true class)
    assert det.detect(LaserScan(np.full(181, np.nan), -np.pi / 2, np.pi / 180)) == []
    # Over eight-class truth: (6 reported, 8 true), columns sum to one, and its first six
    # columns are the six-class table (the same validation clusters, classified alike).
    eight = det.orientation_confusion_eight
    assert eight is not None and eight.shape == (6, 8)
    np.testing.assert_allclose(eight.sum(axis=0), 1.0)
    np.testing.assert_allclose(eight[:, :6], conf, atol=1e-12)
    from decision.pipeline import detector_heading_model
    from estimation.orientation import EIGHT_CLASS
    hm = detector_heading_model(det)
    assert hm.truth_scheme is EIGHT_CLASS
    np.testing.assert_allclose(hm.confusion.matrix, eight)


@pytest.mark.skipif(not (MODELS_DIR / "wheelchair_pipeline.json").is_file(),
                    reason="no shipped models in perception/models")
def test_shipped_wheelchair_threshold_follows_the_rule_on_its_recorded_table() -> None:
    from perception.classifiers import FlatForest, MeanEnsembleDetector
    from perception.classifiers.train import choose_threshold

    det = LaserDetector.default()
    model = det.detector.model
    # The shipped detector is the forest + MLP mean, the forest still walked by FlatForest;
    # the orientation model the mean of boosted trees (also walked by FlatForest) and the ANN.
    assert isinstance(model, MeanEnsembleDetector)
    assert [m.kind for m in model.members_] == ["random_forest", "mlp"]
    assert isinstance(model.members_[0].forest_, FlatForest)
    ori = det.orientation_model
    assert ori is not None and isinstance(ori.model, MeanEnsembleDetector)
    assert [m.kind for m in ori.model.members_] == ["gradient_boosting", "orientation_mlp"]
    assert isinstance(ori.model.members_[0].trees_, FlatForest)
    # The threshold in the pipeline file is what the rule gives on the CHOICE-scene table
    # stored with the model: best F1 among the rows within the false-detection cap.
    choice = det.detector.metadata["metrics"]["detector_threshold_choice"]
    assert det.threshold == choose_threshold(choice["table"], choice["max_false"])


@pytest.mark.skipif(not (DATA / "leg_tracker").is_dir(), reason="../shared/data/leg_tracker absent")
@pytest.mark.skipif(not (MODELS_DIR / "leg_pipeline.json").is_file(), reason="no shipped leg model")
def test_leg_detector_on_the_demo_bag_finds_legs() -> None:
    from perception.io import iter_scans

    det = LaserDetector.default("leg")
    n = 0
    for i, scan in enumerate(iter_scans(DATA / "leg_tracker" / "demo_stationary_simple_environment.bag")):
        if i % 50 == 0:
            n += len(det.detect(scan))
        if i >= 500:
            break
    # People walk past the robot through the whole recording: some of 11 sampled scans show legs.
    assert n > 0


@pytest.mark.skipif(not (DATA / "leg_tracker").is_dir(), reason="../shared/data/leg_tracker absent")
def test_leg_dataset_labels_clusters_near_the_annotated_legs(tmp_path: Path) -> None:
    from perception.classifiers.train import leg_dataset

    src = DATA / "leg_tracker" / "training_scans"
    for name in ("positive_1_extracted.bag", "negative_2.bag"):
        (tmp_path / name).symlink_to(src / name)
    clusters, labels, scan_id = leg_dataset(tmp_path)
    assert set(labels) == {"leg", "other"}
    assert len(clusters) == labels.size == scan_id.size
    # positive_1 holds 197 scans with one annotated leg position each (read by perception.io):
    # at most one positive per annotation, and most annotations are matched.
    from perception.io import read_pose_arrays

    n_legs = sum(p.shape[0] for _, p in read_pose_arrays(src / "positive_1_extracted.bag",
                                                           "/leg_cluster_positions"))
    n_pos = int(np.sum(labels == "leg"))
    assert 0.5 * n_legs < n_pos <= n_legs
    # A zero matching radius accepts nothing.
    _, none, _ = leg_dataset(tmp_path, match_radius=0.0)
    assert not np.any(none == "leg")


@pytest.mark.slow
def test_train_default_models_rebuilds_a_loadable_detector(tmp_path: Path) -> None:
    from perception.classifiers.train import train_default_models

    summary = train_default_models(tmp_path / "models", seed=0, progress=False,
                                   data_cache=tmp_path / "cache")
    det = LaserDetector.load(tmp_path / "models", "wheelchair")
    assert det.orientation_confusion is not None
    assert det.orientation_confusion_eight is not None
    assert det.centre_offset_by_class is not None and len(det.centre_offset_by_class) == 6
    # a chair facing the sensor shows its footrests, about 0.2 m in front of its centre
    assert 0.1 < det.centre_offset_by_class[0][0] < 0.35
    assert summary["detector_validation_accuracy"] > 0.9


def _two_rings() -> LaserScan:
    rng = np.random.default_rng(4)
    return _scan_of([_ring(np.array([2.5, -0.45]), 0.3, 60, rng), _ring(np.array([2.5, 0.45]), 0.3, 60, rng)])


@pytest.mark.parametrize("merge_radius", [0.0, 0.8])
def test_detections_equal_what_the_validating_constructor_builds(detector: LaserDetector,
                                                                 merge_radius: float) -> None:
    """detect() skips Detection's per-field checks; the public constructor gives the same object."""
    d = LaserDetector(detector.segmenter, detector.detector, detector.orientation_model,
                      merge_radius=merge_radius)
    dets = d.detect(_two_rings())
    assert len(dets) == (2 if merge_radius == 0 else 1)
    for det in dets:
        ref = Detection(det.stamp, det.position.copy(), det.covariance.copy(), det.label,
                        det.class_probability, np.array(det.orientation_probs), det.orientation_scheme,
                        det.frame, det.n_points, det.extras)
        for f in dataclasses.fields(Detection):
            got, want = getattr(det, f.name), getattr(ref, f.name)
            assert type(got) is type(want), f.name
            if isinstance(want, np.ndarray):
                assert got.dtype == want.dtype and got.shape == want.shape and not got.flags.writeable
                np.testing.assert_array_equal(got, want)
            else:
                assert got == want, f.name


def test_bad_model_outputs_are_refused_as_detection_would(detector: LaserDetector,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    scan = _two_rings()
    ori = detector.orientation_model
    assert ori is not None
    good = ori._predict_proba_packed

    def scaled(factor: float, shift: float = 0.0):  # type: ignore[no-untyped-def]
        return lambda *a: good(*a) * factor + shift

    for fn, err, field in ((scaled(np.nan), NonFiniteError, "orientation_probs"),
                           (scaled(1.0, -0.5), NegativeProbabilityError, "orientation_probs"),
                           (scaled(2.0), NotStochasticError, "orientation_probs")):
        monkeypatch.setattr(ori, "_predict_proba_packed", fn)
        with pytest.raises(err, match=field):
            detector.detect(scan)
    monkeypatch.setattr(ori, "_predict_proba_packed", good)
    # A detector "probability" above one (a broken calibrator) is refused as well.
    monkeypatch.setattr(detector.detector, "_predict_proba_packed", lambda *a: np.full((2, 2), 1.5))
    with pytest.raises(ValidationError, match="class_probability"):
        detector.detect(scan)


def test_segmenter_config_is_the_shipped_segmenters() -> None:
    # the datasets' configuration read from the pipeline file matches the loaded segmenter
    from perception.classifiers.train import segmenter_config

    cfg = segmenter_config()
    seg = LaserDetector.default().segmenter
    assert list(cfg) == sorted(cfg)
    assert cfg == {k: getattr(seg, k) for k in cfg}


def test_ascending_reverses_a_clockwise_scan_by_hand() -> None:
    # Beams at +0.2, +0.1, 0.0 rad (clockwise): reversed, beam 0 is at 0.0 rad and the last at 0.2.
    s = LaserScan(np.array([1.0, 2.0, 3.0]), angle_min=0.2, angle_increment=-0.1, intensities=[7.0, 8.0, 9.0],
                  time_increment=-1e-4, stamp=4.0, frame_id="front")
    a = s.ascending()
    np.testing.assert_array_equal(a.ranges, [3.0, 2.0, 1.0])
    np.testing.assert_array_equal(a.intensities, [9.0, 8.0, 7.0])
    assert (a.angle_min, a.angle_increment, a.time_increment) == (pytest.approx(0.0), 0.1, 1e-4)
    assert (a.stamp, a.frame_id) == (4.0, "front")
    np.testing.assert_allclose(a.cartesian(), s.cartesian()[::-1], atol=1e-15)
    assert a.ascending() is a


def _clockwise(s: LaserScan) -> LaserScan:
    return LaserScan(s.ranges[::-1], angle_min=s.angle_max, angle_increment=-s.angle_increment,
                     range_min=s.range_min, range_max=s.range_max, stamp=s.stamp, frame_id=s.frame_id)


def _same_detections(a: list[Detection], b: list[Detection], n_beams: int) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.position, y.position)
        assert x.class_probability == y.class_probability
        if x.orientation_probs is not None:
            np.testing.assert_array_equal(x.orientation_probs, y.orientation_probs)
        # the same beams, numbered in each scan's own order
        np.testing.assert_array_equal(np.sort(x.extras["beam_indices"]),
                                      np.sort(n_beams - 1 - np.asarray(y.extras["beam_indices"])))


def test_a_clockwise_scanner_gives_the_same_wheelchair_detections() -> None:
    # The signed features (first minus last range) and the scan context on each side of a
    # cluster read points counter-clockwise; before LaserScan.ascending a reversed scan gave
    # another orientation class for 14 % of the detections in four simulated scenes.
    from perception.simulation import Simulation, load_scenario

    det = LaserDetector.default("wheelchair")
    n = 0
    for f in Simulation(load_scenario("ward_corridor"), rng=5).run(duration=6.0)[::4]:
        a = det.detect(f.scan)
        _same_detections(a, det.detect(_clockwise(f.scan)), f.scan.n_beams)
        n += len(a)
    assert n >= 10


@pytest.mark.skipif(not (DATA / "leg_tracker").is_dir(), reason="real bags not found")
def test_a_clockwise_real_scan_gives_the_same_legs() -> None:
    from perception.io import iter_scans

    det = LaserDetector.default("leg")
    scans = list(itertools.islice(iter_scans(DATA / "leg_tracker" / "demo_stationary_simple_environment.bag"), 0,
                                  600, 30))
    n = 0
    for s in scans:
        a = det.detect(s)
        _same_detections(a, det.detect(_clockwise(s)), s.n_beams)
        n += len(a)
    assert n >= 10


def test_seam_and_rolled_by_hand() -> None:
    # Eight beams round the circle (45 deg apart) with returns at 0, 45 and 315 deg, all at 1 m:
    # one object across the first and last beam. Gaps between returns in beam order: 0 -> 45 deg
    # 0.765 m, 45 -> 315 deg 1.414 m, 315 -> 0 deg (round the end) 0.765 m. The widest follows
    # beam 1, so the seam is beam 2, and the rolled scan starts at 90 deg.
    r = np.full(8, np.inf)
    r[[0, 1, 7]] = 1.0
    s = LaserScan(r, angle_min=0.0, angle_increment=np.pi / 4, range_max=5.0)
    assert s.full_circle and s.seam() == 2
    rolled = s.rolled(2)
    np.testing.assert_array_equal(rolled.ranges, [np.inf] * 5 + [1.0, 1.0, 1.0])
    assert rolled.angle_min == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(rolled.cartesian(), s.cartesian()[[2, 0, 1]], atol=1e-12)  # 315, 0, 45 deg
    assert rolled.seam() == 0 and s.rolled(8) is s
    assert s.seam(min_gap=0.7) == 0 and s.seam(min_gap=0.8) == 2  # the gap round the end is 0.765 m
    half = LaserScan(r[:5], angle_min=0.0, angle_increment=np.pi / 4, range_max=5.0)  # 180 deg: no seam
    assert not half.full_circle and half.seam() == 0


@pytest.mark.parametrize("clockwise", [False, True])
def test_a_wheelchair_behind_a_360_degree_scanner_is_found(clockwise: bool) -> None:
    # ring1440's first and last beams look straight back (+-180 deg). A chair there was cut in
    # two at the seam and never detected (p = 0 in five scans, before LaserScan.seam).
    from perception.simulation import Scenario, Simulation

    det = LaserDetector.default("wheelchair")
    sc = Scenario.from_dict({"name": "behind", "duration": 1.0, "scanner": "ring1440", "sensor": {"pose": [0, 0, 0]},
                             "objects": [{"cls": "wheelchair", "id": 1, "pose": [-2.5, 0.0, -np.pi / 2]}]})
    for f in Simulation(sc, rng=0).run(duration=0.5)[:3]:
        scan = _clockwise(f.scan) if clockwise else f.scan
        [d] = [d for d in det.detect(scan) if np.hypot(*(d.position - (-2.5, 0.0))) < 0.75]
        assert d.class_probability >= det.threshold
        # the beam indices are the scan's own: their returns are the detection's points
        b = np.asarray(d.extras["beam_indices"])
        assert scan.valid[b].all()
        pts = scan.ranges[b][:, None] * np.column_stack((np.cos(scan.angles[b]), np.sin(scan.angles[b])))
        assert np.hypot(*(pts - (-2.5, 0.0)).T).max() < 0.8
        assert (np.sign(pts[:, 1]) > 0).any() and (np.sign(pts[:, 1]) < 0).any()  # both sides of the seam


def test_circular_cut_by_hand() -> None:
    # Ten beams round. One cluster on beams 8, 9, 0, 1 wraps round the end: its widest gap is
    # 1 -> 8 (7 beams) against 2 round the end, so it covers 8 .. 1 and starts 9, 0 and 1 cut
    # it. The starts that cut nothing are 2 .. 8, a run of 7 whose middle is 2 + 7 // 2 = 5.
    assert circular_cut([[8, 9, 0, 1]], 10) == 5
    # Add a cluster on beams 2, 3 (cut only by start 3): the free runs are 1 .. 2 and 4 .. 8;
    # the longest, 4 .. 8, has its middle at 6.
    assert circular_cut([[8, 9, 0], [2, 3]], 10) == 6
    # Nothing wraps round the end: keep the scan's own start.
    assert circular_cut([[2, 3, 4], [6, 7]], 10) == 0
    assert circular_cut([], 10) == 0 and circular_cut([[4]], 10) == 0
    # A cluster on every other beam all round: every start cuts it; 0 is as good as any.
    assert circular_cut([np.arange(0, 10, 2)], 10) == 0
    with pytest.raises(ValidationError, match="n_beams"):
        circular_cut([[0, 1]], 0)


def test_a_360_degree_scan_is_read_the_same_whatever_its_start() -> None:
    # A chair 2.5 m behind or in front of a 0.5-degree ring scanner in a 12 x 8 m room. The scan's
    # widest gap between returns can be a ray through the see-through chair to the wall, and the
    # clusters can link round the end through other points: starting the scan there cut the
    # chair in two and lost it (7 of 36 found in front, before Segmenter.segment_ring).
    from perception.scan import NoiseModel, ScannerModel
    from perception.simulation.motion import Trajectory
    from perception.simulation.objects import manual_wheelchair, walls
    from perception.simulation.world import Simulation, World, WorldObject

    det = LaserDetector.default("wheelchair")
    room = walls([(-6, -4), (6, -4), (6, 4), (-6, 4), (-6, -4)])
    for start in (-np.pi, 0.0, 2.0):
        ring = ScannerModel("ring", start, np.deg2rad(0.5), 720, 0.05, 10.0, 10.0,
                            NoiseModel(sigma=0.005, resolution=0.0))
        for x, psi in ((2.5, 0.0), (2.5, 2.0), (-2.5, 1.0), (-2.5, -2.5)):
            objs = [WorldObject(0, manual_wheelchair(), Trajectory.static((x, 0.0, psi)))]
            objs += [WorldObject(i + 1, w, Trajectory.static((0, 0, 0))) for i, w in enumerate(room)]
            scan = Simulation(World(objs), scanner=ring, rng=3).frame(0.0).scan
            rolled, segs, k = det.segmenter.segment_ring(scan)
            # no cluster wraps round the new start, and the beams are the scan's own rolled by k
            assert circular_cut([s.beam_indices for s in segs], scan.n_beams) == 0
            np.testing.assert_array_equal(rolled.ranges, np.roll(scan.ranges, -k))
            found = [d for d in det.detect(scan) if np.hypot(*(d.position - (x, 0.0))) < 0.6]
            assert len(found) == 1, (start, x, psi)


@pytest.mark.skipif(not (DATA / "leg_tracker").is_dir(), reason="../shared/data/leg_tracker absent")
def test_real_negative_splits_partition_the_scans_in_time(tmp_path: Path) -> None:
    from perception.classifiers.train import REAL_NEGATIVE_TRAIN_SHARE, real_negative_clusters
    from perception.io import read_scans

    src = DATA / "leg_tracker"
    (tmp_path / "training_scans").mkdir()
    for name in ("positive_1_extracted.bag", "positive_6_extracted.bag", "negative_2.bag"):
        (tmp_path / "training_scans" / name).symlink_to(src / "training_scans" / name)
    (tmp_path / "demo_stationary_simple_environment.bag").symlink_to(src / "demo_stationary_simple_environment.bag")
    seg = {"eps": 0.5, "min_samples": 2, "line_residual": 0.02}
    train = {name: (p, c, i) for name, p, c, i in real_negative_clusters(seg, "train", tmp_path)}
    report = {name: (p, c, i) for name, p, c, i in real_negative_clusters(seg, "report", tmp_path)}
    neg = [f"negative_2.bag:{t}" for t in ("/left_scan", "/rear_scan", "/right_scan")]
    # positive_1 is a training bag, positive_6 and the demo bag are left to the reports; negative_2
    # is in both, cut in time.
    assert set(train) == {"positive_1_extracted.bag:/training_scan", *neg}
    assert set(report) == {"demo_stationary_simple_environment.bag:/scan",
                           "positive_6_extracted.bag:/training_scan", *neg}
    for name in neg:
        scans = read_scans(tmp_path / "training_scans" / "negative_2.bag", name.split(":")[1])
        cut = int(round(REAL_NEGATIVE_TRAIN_SHARE * len(scans)))
        assert 0 < cut < len(scans)
        (tp, tc, ti), (rp, rc, ri) = train[name], report[name]
        assert len(tp) == tc.shape[0] == ti.size and len(rp) == rc.shape[0] == ri.size
        assert tc.shape[1] == rc.shape[1] == 9 and np.isfinite(tc).all()
        assert ti.max() < cut and ri.max() < len(scans) - cut  # scan indices within each part
        # The two parts hold every cluster of the scanner's scans, each once.
        segmenter = Segmenter(**seg)
        assert len(tp) == sum(len(segmenter.segment(s.ascending())) for s in scans[:cut])
        assert len(rp) == sum(len(segmenter.segment(s.ascending())) for s in scans[cut:])
    with pytest.raises(ValidationError, match="split"):
        real_negative_clusters(seg, "test", tmp_path)
    with pytest.raises(FileNotFoundError, match="training_scans"):
        real_negative_clusters(seg, "train", tmp_path / "nowhere")


def test_train_with_real_negatives_but_no_real_data_fails_before_training(tmp_path: Path, monkeypatch) -> None:
    import perception.classifiers.train as train

    monkeypatch.setattr(train, "DATA_DIR", tmp_path / "no_data")
    monkeypatch.setattr(train, "tuned_segmenter", lambda *a: pytest.fail("training started"))
    with pytest.raises(FileNotFoundError, match="real_negatives"):
        train.train_default_models(tmp_path / "m", progress=False, real_negatives=True)


def test_train_with_an_unreadable_negative_bag_fails_before_training(tmp_path: Path, monkeypatch) -> None:
    # Only the file's existence was checked: `wheelsense train --negatives junk.png` trained for
    # minutes before the bag was read.
    import perception.classifiers.train as train

    junk = tmp_path / "junk.png"
    junk.write_bytes(b"\x89PNG not a bag")
    monkeypatch.setattr(train, "tuned_segmenter", lambda *a: pytest.fail("training started"))
    with pytest.raises(DataFormatError, match="junk.png"):
        train.train_default_models(tmp_path / "m", progress=False, negative_bags=[junk])


def test_train_into_a_file_fails_before_training(tmp_path: Path, monkeypatch) -> None:
    # `wheelsense train --out afile.txt` trained for minutes and then failed in LaserDetector.save
    import perception.classifiers.train as train

    afile = tmp_path / "afile.txt"
    afile.write_text("x")
    monkeypatch.setattr(train, "tuned_segmenter", lambda *a: pytest.fail("training started"))
    for out in (afile, afile / "models"):
        with pytest.raises(ValidationError, match="out_dir: .*afile.txt'? is a file"):
            train.train_default_models(out, progress=False)


def test_bag_negative_clusters_reads_every_scan_of_a_recording(tmp_path: Path) -> None:
    import dataclasses as dc

    from perception.classifiers.train import bag_negative_clusters
    from perception.io import read_scans, write_simulation
    from perception.simulation import Simulation, load_scenario

    # A 360-degree scanner, so that the seam cut is exercised too (as LaserDetector.detect reads it).
    scenario = dc.replace(load_scenario("room_a"), scanner="ring1440")
    frames = Simulation(scenario, rng=5).run(duration=1.0)
    bag = tmp_path / "free.bag"
    write_simulation(bag, frames)
    seg = {"eps": 0.5, "min_samples": 2, "line_residual": 0.02}
    ((name, pts, ctx, idx),) = bag_negative_clusters([bag], seg)
    assert name == "free.bag:/scan"
    scans = read_scans(bag, "/scan")
    segmenter = Segmenter(**seg)
    expected = []
    for s in scans:
        expected.append(len(segmenter.segment_ring(s.ascending())[1]))
    assert len(pts) == sum(expected) == ctx.shape[0] == idx.size > 0
    np.testing.assert_array_equal(np.bincount(idx, minlength=len(scans)), expected)
    assert ctx.shape[1] == 9 and np.isfinite(ctx).all()
    with pytest.raises(ValidationError, match="bags"):
        bag_negative_clusters([], seg)
    with pytest.raises(DataFormatError, match="/front_scan"):
        bag_negative_clusters([bag], seg, topics=["/front_scan"])


_PIPELINE_DAMAGE = {
    "a JSON list": (lambda c: [1, 2], "holds list, expected a JSON object"),
    "no threshold": (lambda c: {k: v for k, v in c.items() if k != "threshold"}, "threshold: .* has no 'threshold'"),
    "has_orientation as a string": (lambda c: {**c, "has_orientation": "false"}, "has_orientation: .*'false'"),
    "no has_orientation": (lambda c: {k: v for k, v in c.items() if k != "has_orientation"}, "has_orientation"),
    "an unknown segmenter setting": (lambda c: {**c, "segmenter": {**c["segmenter"], "foo": 1}}, "foo"),
    "a threshold string": (lambda c: {**c, "threshold": "high"}, "threshold: expected a number"),
    "a null threshold": (lambda c: {**c, "threshold": None}, "threshold: expected a number"),
    "one centre_sigma": (lambda c: {**c, "centre_sigma": [0.1]}, "centre_sigma: expected two"),
    "an unknown target": (lambda c: {**c, "target": "cat"}, "target: 'cat'"),
    "a NaN centre_offset": (lambda c: {**c, "centre_offset": float("nan")}, "centre_offset"),
}


@pytest.mark.parametrize("damage", sorted(_PIPELINE_DAMAGE))
def test_a_damaged_pipeline_file_raises_model_format_error(tmp_path: Path, damage: str) -> None:
    import json

    LaserDetector.default("leg").save(tmp_path, "leg")
    path = tmp_path / "leg_pipeline.json"
    mutate, match = _PIPELINE_DAMAGE[damage]
    path.write_text(json.dumps(mutate(json.loads(path.read_text()))))
    with pytest.raises(ModelFormatError, match=match):
        LaserDetector.load(tmp_path, "leg")


@pytest.mark.parametrize("name", ["leg_detector", "wheelchair_detector", "wheelchair_orientation"])
def test_every_shipped_model_carries_the_digest_of_its_arrays(name: str) -> None:
    # The digest is checked on load, so damaged shipped bytes raise instead of loading; the
    # SHA-256 is recomputed here with hashlib over the arrays in name order (name, dtype,
    # shape, then the bytes), not with the loader's helper.
    import hashlib
    import json

    from safetensors.numpy import load_file

    path = MODELS_DIR / f"{name}.safetensors"
    doc = ClusterClassifier.read_header(path)
    arrays = load_file(str(path))
    h = hashlib.sha256()
    for key in sorted(arrays):
        a = np.ascontiguousarray(arrays[key])
        h.update(f"{key}|{a.dtype.str}|{a.shape}|".encode())  # e.g. "trees.value|<f8|(300, 4)|"
        h.update(a.tobytes())
    assert doc["sha256"] == h.hexdigest()
    # and the header: the canonical JSON (sorted keys, no spaces) of everything but its own digest
    rest = {k: v for k, v in doc.items() if k != "header_sha256"}
    text = json.dumps(rest, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    assert doc["header_sha256"] == hashlib.sha256(text.encode()).hexdigest()


def _rewrite_header(src: Path, dst: Path, edit: Callable[[dict], None]) -> None:
    """Copy the safetensors file ``src`` to ``dst`` with its wheelsense header edited in place."""
    import struct

    raw = src.read_bytes()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    doc = json.loads(header["__metadata__"]["wheelsense"])
    edit(doc)
    header["__metadata__"]["wheelsense"] = json.dumps(doc)
    hb = json.dumps(header).encode()
    hb += b" " * ((8 - len(hb) % 8) % 8)
    dst.write_bytes(struct.pack("<Q", len(hb)) + hb + raw[8 + n:])


@pytest.mark.parametrize(("key", "table", "match"), [
    ("validation_confusion", np.eye(5).tolist(), r"validation_confusion: expected P_pred_given_true of shape \(6, 6\)"),
    ("validation_confusion", (2 * np.eye(6)).tolist(), r"column sums \[2.0, 2.0"),
    ("validation_confusion_eight", np.full((6, 6), 1 / 6).tolist(), r"shape \(6, 8\)"),
    ("validation_confusion_eight", [["a"] * 8] * 6, "no readable P_pred_given_true"),
])
def test_a_damaged_orientation_confusion_is_refused_at_load(key: str, table: list, match: str) -> None:
    # The table becomes the heading filter's likelihood; a wrong one loaded silently.
    det = LaserDetector.default()
    om = det.orientation_model
    assert om is not None
    bad = ClusterClassifier(om.extractor, om.model, om.calibrator, {**om.metadata, key: {"P_pred_given_true": table}})
    with pytest.raises(ModelFormatError, match=match):
        dataclasses.replace(det, orientation_model=bad)


def test_an_edited_model_header_is_refused(tmp_path: Path) -> None:
    # Swapping the class order loaded a leg model whose "leg" column held P(other): every label
    # inverted, and no error (the arrays' digest cannot see the header).
    src = MODELS_DIR / "leg_detector.safetensors"
    bad = tmp_path / "swapped.safetensors"
    _rewrite_header(src, bad, lambda d: d["params"].update(classes=d["params"]["classes"][::-1]))
    with pytest.raises(ModelFormatError, match=r"header_sha256: the header of .*swapped.safetensors does not match"):
        ClusterClassifier.load(bad)
    _rewrite_header(src, bad, lambda d: d["calibrator"].update(method="temperature"))
    with pytest.raises(ModelFormatError, match="header_sha256"):
        ClusterClassifier.load(bad)
    # the same header, stored with other spacing and key order, still loads
    _rewrite_header(src, bad, lambda d: None)
    assert ClusterClassifier.load(bad).classes_.tolist() == ClusterClassifier.load(src).classes_.tolist()

    def old_version(d: dict) -> None:  # True == 1 in Python: a bool is no version
        d["format_version"] = True
        d["header_sha256"] = _header_digest(d)

    _rewrite_header(src, bad, old_version)
    with pytest.raises(ModelFormatError, match="format_version"):
        ClusterClassifier.load(bad)

    def other_kind(d: dict) -> None:
        d["kind"] = "svm"
        d["header_sha256"] = _header_digest(d)  # a consistent header, so the kind check is reached

    _rewrite_header(src, bad, other_kind)
    with pytest.raises(ModelFormatError, match=r"kind: .*swapped.safetensors holds a model of kind 'svm'"):
        ClusterClassifier.load(bad)


def test_damaged_model_files_raise_model_format_error(tmp_path: Path) -> None:
    import json

    from safetensors import safe_open
    from safetensors.numpy import save_file

    leg = LaserDetector.default("leg")
    leg.save(tmp_path, "leg")
    (tmp_path / "leg_pipeline.json").write_bytes(b"\xff\xfe\x00not json")
    with pytest.raises(ModelFormatError, match="not valid JSON"):
        LaserDetector.load(tmp_path, "leg")
    # A model written by save carries a SHA-256 of its arrays: flipped bytes in the tensor data
    # are found (safetensors alone would load them).
    det = tmp_path / "leg_detector.safetensors"
    raw = bytearray(det.read_bytes())
    for i in range(len(raw) - 2000, len(raw) - 1000):
        raw[i] ^= 0xFF
    bad = tmp_path / "flipped.safetensors"
    bad.write_bytes(bytes(raw))
    with pytest.raises(ModelFormatError, match="sha256"):
        ClusterClassifier.load(bad)
    assert ClusterClassifier.load(det).metadata == leg.detector.metadata
    # Headers that are valid JSON but not a model's.
    with safe_open(str(det), framework="numpy") as f:
        arrays = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open is no mapping)
        doc = json.loads(f.metadata()["wheelsense"])
    # each edited header with its own digest recomputed, so the parser's own checks are reached
    for header, match in (([1, 2], "expected a JSON object"),
                          ({**doc, "calibrator": "x"}, "calibrator"),
                          ({k: v for k, v in doc.items() if k != "calibrator"}, "calibrator"),
                          ({**doc, "metadata": [1, 2]}, "metadata"),
                          ({**doc, "layout": 3}, "layout")):
        if isinstance(header, dict):
            header = {**header, "header_sha256": _header_digest(header)}
        p = tmp_path / "header.safetensors"
        save_file(arrays, str(p), metadata={"wheelsense": json.dumps(header)})
        with pytest.raises(ModelFormatError, match=match):
            ClusterClassifier.load(p)
    with pytest.raises(ValidationError, match="folder"):
        leg.save(det)  # a file, not a folder


def test_detector_settings_are_checked_when_built() -> None:
    leg = LaserDetector.default("leg")
    for field, bad in (("centre_offset", np.nan), ("centre_offset", np.inf), ("centre_offset", -5.0),
                       ("centre_sigma", (np.inf, 0.1)), ("centre_sigma", (0.1,))):
        with pytest.raises(ValidationError, match=field):
            dataclasses.replace(leg, **{field: bad})


def test_a_model_file_without_its_digests_is_refused(tmp_path: Path) -> None:
    # Removing both digests turned every tamper check off: the shipped leg model with its class
    # order reversed then loaded and P(leg) read as P(other).
    src = MODELS_DIR / "leg_detector.safetensors"
    bad = tmp_path / "stripped.safetensors"

    def strip(d: dict) -> None:
        d.pop("sha256")
        d.pop("header_sha256")
        d["params"]["classes"] = d["params"]["classes"][::-1]

    _rewrite_header(src, bad, strip)
    with pytest.raises(ModelFormatError, match=r"header_sha256/sha256: .*stripped.safetensors carries no digest"):
        ClusterClassifier.load(bad)
    _rewrite_header(src, bad, lambda d: d.pop("sha256"))
    with pytest.raises(ModelFormatError, match=r"sha256: .* carries no digest of its arrays"):
        ClusterClassifier.load(bad)


def test_settings_given_as_text_are_named() -> None:
    from perception.segmentation import Segmenter

    with pytest.raises(ValidationError, match="eps: expected a real number"):
        Segmenter(eps="0.2")  # type: ignore[arg-type]
    det = LaserDetector.default()
    for field, bad, match in (("threshold", "0.5", "threshold: expected a real number"),
                              ("merge_radius", "0.8", "merge_radius: expected a real number"),
                              ("centre_sigma", 0.1, "centre_sigma: expected two lengths"),
                              ("centre_sigma", ("0.1", 0.05), "centre_sigma: expected a real number"),
                              ("centre_sigma", np.array(0.1), "centre_sigma: expected two lengths")):
        with pytest.raises(ValidationError, match=match):
            dataclasses.replace(det, **{field: bad})
    # the six-class model under the eight-class scheme: the setting is wrong, not the file
    with pytest.raises(ValidationError, match="orientation_scheme: 'eight' has 8 classes, but the orientation model"):
        dataclasses.replace(det, orientation_scheme="eight")


def test_the_real_data_folder_can_be_named(tmp_path: Path) -> None:
    # an installed wheel has no ../shared/data beside it: WHEELSENSE_DATA names the folder
    import os
    import subprocess
    import sys

    env = {**os.environ, "WHEELSENSE_DATA": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", "from perception.classifiers.train import DATA_DIR; print(DATA_DIR)"],
                         env=env, capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == str(tmp_path)
