"""Review round twelve, real data: the leg detector and people tracking on ROS bags.

Expected values come from the bags themselves read with ``rosbags`` (independent of
``perception.io``), from the scanner's datasheet (a Hokuyo URG-04LX steps 360/1024 deg) and from
counting by hand, never from the library's own output.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from perception.scan import LaserScan
from tests.perception.test_legs import BAGS

ROOT = Path(__file__).resolve().parents[2]


def _training_increments() -> list[float]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    out = []
    for bag in sorted(BAGS.glob("positive_*.bag")):
        with AnyReader([bag], default_typestore=store) as reader:
            conns = [c for c in reader.connections if c.topic == "/training_scan"]
            for conn, _, raw in reader.messages(connections=conns):
                out.append(float(reader.deserialize(raw, conn.msgtype).angle_increment))
                break
    return out


@pytest.mark.skipif(not BAGS.is_dir(), reason="../shared/data/leg_tracker/training_scans absent")
def test_leg_model_angle_step_is_that_of_the_training_bags() -> None:
    """``decision.pipeline.LEG_MODEL_ANGLE_STEP`` said 0.33 deg (copied from the data README), and
    ``wheelsense track --target person`` printed "the leg model was trained on 0.33 deg scans". Every
    positive training bag, read with rosbags, has ``angle_increment`` 0.0061359 rad = 0.3516 deg: the
    URG-04LX's 360/1024 deg step (``perception.scan.urg04lx`` says so too)."""
    from decision.pipeline import LEG_MODEL_ANGLE_STEP

    incs = _training_increments()
    assert len(incs) == 6
    for inc in incs:
        assert LEG_MODEL_ANGLE_STEP == pytest.approx(inc, rel=1e-6)


def test_leg_model_angle_step_by_the_datasheet() -> None:
    """The same without the data: 360/1024 deg (0.3516 deg), not 0.33 deg."""
    from decision.pipeline import LEG_MODEL_ANGLE_STEP

    assert np.rad2deg(LEG_MODEL_ANGLE_STEP) == pytest.approx(360 / 1024, rel=1e-9)


def test_track_bag_note_names_the_training_resolution(tmp_path: Path) -> None:
    """The note on a 1 deg bag names the leg model's 0.35 deg (360/1024), not 0.33 deg."""
    from decision.pipeline import track_bag
    from tests.decision.test_score_bag import _hand_bag

    summary = track_bag(_hand_bag(tmp_path), out_dir=tmp_path / "o", animation=False, progress=False)
    assert "trained on 0.35 deg scans" in summary and "1.00 deg" in summary, summary


def test_tracking_results_table_real_time_factor_is_the_benchmarks() -> None:
    """docs/tracking.md's results table gave "51x real time" for people from legs, the figure of
    the leg model before review round eight; the same page's text and the benchmark page
    (docs/benchmarks/tracking.md, ``bench_tracking``) give 33x for the shipped model (timed here once
    on the demo bag: 300 scans at 25.8x and the whole bag at 40.5x on the shared 2-core host, with
    the documented 1893 legs and 40 confirmed tracks, 23 of them reported in 20+ scans)."""
    table = (ROOT / "docs" / "tracking.md").read_text(encoding="utf-8")
    bench = (ROOT / "docs" / "benchmarks" / "tracking.md").read_text(encoding="utf-8")
    row = re.search(r"^\| real people from legs, faster than real time \|.*\*\*(\d+)x real time\*\*", table, re.M)
    measured = re.search(r"tracking [\d.]+ ms/scan: (\d+)x faster than real time", bench)
    assert row is not None and measured is not None
    assert row.group(1) == measured.group(1)


# Hand-made leg data for the split: 0.35 deg beams over 270 deg, one leg (a 0.055 m circle) per
# positive scan and one post per negative scan, each at its own place, so that every cluster's
# feature row is its own.
def _circle_scan(c: tuple[float, float], radius: float) -> LaserScan:
    inc = 2 * np.pi / 1024
    ang = -383 * inc + inc * np.arange(768)
    u = np.column_stack((np.cos(ang), np.sin(ang)))
    cc = np.asarray(c)
    b = u @ cc
    disc = b * b - (cc @ cc - radius**2)
    hit = disc > 0
    r = np.where(hit, b - np.sqrt(np.where(hit, disc, 0.0)), np.inf)
    return LaserScan(r, -383 * inc, inc, range_min=0.02, range_max=11.0)


def test_grouped_split_puts_neighbouring_frames_of_test_blocks_in_training(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The leg module's docstring says the grouped split leaves "no test cluster [with] a
    neighbouring frame in training". The split unit is a block of BLOCK_SCANS = 40 consecutive scans,
    so the first and last scan of a held-out block have their neighbour scan (0.13 s away at the
    bags' 7.5 Hz) in training whenever the next block is a training one. Counted by hand on fake
    bags of 200 positive and 200 negative scans (5 + 5 blocks, 5 test folds): every held-out block
    that is not at a bag's end has two such edge scans. (On the real bags, seed 0, fold 0: 8 edges of
    the 5 held-out blocks.) Expected after the docstring's fix: it says so."""
    import perception.classifiers.legs as legs
    from perception.classifiers.forest import RandomForestDetector
    from tests.perception.test_legs import _fake_bags

    n = 200
    rng = np.random.default_rng(0)
    pos_at = np.column_stack((rng.uniform(1.0, 4.0, n), rng.uniform(-2.0, 2.0, n)))
    neg_at = np.column_stack((rng.uniform(1.0, 4.0, n), rng.uniform(-2.0, 2.0, n)))
    positive = [(_circle_scan(tuple(p), 0.055), p[None, :]) for p in pos_at]
    negative = [_circle_scan(tuple(p), 0.2) for p in neg_at]
    root = _fake_bags(monkeypatch, tmp_path, positive, negative)
    data = legs.leg_data(root)
    assert len(data.clusters) == 2 * n and set(data.labels) == {"leg", "other"}
    fitted: list[np.ndarray] = []

    class Recording(RandomForestDetector):
        def fit(self, x, y):  # type: ignore[no-untyped-def]
            fitted.append(np.asarray(x))
            return super().fit(x, y)

    legs.fit_leg_detector(data, 0, n_test_folds=5, n_splits=2,
                          make_model=lambda s: Recording(5, random_state=s, n_jobs=1))
    ext = legs.leg_extractor()
    x = ext.transform(data.clusters, legs.geometric_features(data.clusters), data.context)
    train_rows = {r.tobytes() for r in np.asarray(fitted[-1], dtype=x.dtype)}  # the refit's
    in_train = np.array([r.tobytes() in train_rows for r in x])
    assert 0 < in_train.sum() < len(x)
    edges = 0
    for src in np.unique(data.source):
        where = np.flatnonzero(data.source == src)  # one cluster a scan, in scan order
        tr = in_train[where]
        edges += int(np.sum(~tr[:-1] & tr[1:]) + np.sum(tr[:-1] & ~tr[1:]))
    assert edges > 0  # held-out scans whose neighbouring frame was trained on
    doc = legs.__doc__ or ""
    assert "no test cluster has a neighbouring frame in training" not in " ".join(doc.split())


@pytest.mark.parametrize("which", ["leg_data", "leg_dataset"])
def test_positive_bag_with_a_lost_annotation_message_is_refused(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, which: str) -> None:
    """The scans of a positive bag are paired with the ``/leg_cluster_positions`` messages by index
    (``zip(..., strict=False)``). A bag with one annotation message fewer than scans (one lost in
    recording: here the first) paired every later scan with the previous scan's legs and was read
    without a word. By hand: three scans with a leg at x = 1, 2, 3 m, annotations only for the last
    two. Paired by index, the leg at 1 m got the annotation at 2 m (1 m away: not a leg), the leg at
    2 m that at 3 m, and the third scan was dropped: zero legs among 3 annotated. Expected: a
    DataFormatError naming the bag and both counts."""
    import perception.classifiers.legs as legs
    import perception.io as pio
    from estimation.errors import DataFormatError
    from perception.classifiers.train import leg_dataset
    from tests.perception.test_legs import _fake_bags

    positive = [(_circle_scan((x, 0.0), 0.055), np.array([[x + 0.03, 0.0]])) for x in (1.0, 2.0, 3.0)]
    root = _fake_bags(monkeypatch, tmp_path, positive, [_circle_scan((2.0, 1.0), 0.2)])
    lost_first = [(0.1 * (i + 1), np.column_stack((at, np.zeros(len(at))))) for i, (_, at) in enumerate(positive[1:])]
    monkeypatch.setattr(pio, "read_pose_arrays", lambda path, topic: lost_first)
    with pytest.raises(DataFormatError, match=r"positive_1\.bag.*3 .*2 "):
        if which == "leg_data":
            legs.leg_data(root)
        else:
            leg_dataset(root)


def test_positive_bag_in_lock_step_is_read_as_before(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Control: the same three scans with their three annotations give three legs, one a scan."""
    import perception.classifiers.legs as legs
    from tests.perception.test_legs import _fake_bags

    positive = [(_circle_scan((x, 0.0), 0.055), np.array([[x + 0.03, 0.0]])) for x in (1.0, 2.0, 3.0)]
    root = _fake_bags(monkeypatch, tmp_path, positive, [_circle_scan((2.0, 1.0), 0.2)])
    data = legs.leg_data(root)
    at = np.array([s.centroid for s in data.clusters])[data.labels == "leg"]
    assert np.sum(data.labels == "leg") == 3
    assert at[:, 0] == pytest.approx([1.0, 2.0, 3.0], abs=0.06)


@pytest.mark.skipif(not BAGS.is_dir(), reason="../shared/data/leg_tracker/training_scans absent")
def test_mirror_symmetry_figures_name_the_model_they_were_measured_with() -> None:
    """docs/detection.md ("The leg detector is not mirror-symmetric") gave 99.5 % of the labelled
    legs found as recorded, 76.4 % mirrored and 1247 demo-bag detections as the shipped detector's:
    they are the model's before review round eight. Counted here with the shipped model (an accepted
    detection within 0.2 m of each ``/leg_cluster_positions`` pose, scipy's cKDTree): 1848 of 1852 as
    recorded and 1719 (92.8 %) mirrored over the six bags, 1893 legs on the demo bag. Measured in
    the test on positive_2 alone (as a control of the counting): all 116 legs as recorded."""
    from scipy.spatial import cKDTree

    from perception.io import read_pose_arrays, read_scans
    from perception.pipeline import LaserDetector

    det = LaserDetector.default("leg")
    bag = BAGS / "positive_2_extracted.bag"
    found = total = 0
    for scan, (_, poses) in zip(read_scans(bag, "/training_scan"), read_pose_arrays(bag, "/leg_cluster_positions"),
                                strict=True):
        at = [d.position for d in det.detect(scan) if d.class_probability >= det.threshold]
        total += len(poses)
        if at:
            dist, _ = cKDTree(np.array(at)).query(poses[:, :2])
            found += int(np.sum(dist < 0.2))
    assert (found, total) == (116, 116)
    text = " ".join((ROOT / "docs" / "detection.md").read_text(encoding="utf-8").split())
    bullet = text[text.index("**The leg detector is not mirror-symmetric**"):]
    bullet = bullet[: bullet.index("76.4 %") + 200]
    assert "before review round eight" in bullet
