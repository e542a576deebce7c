"""The end-to-end pipelines on short runs: files written, metrics sane, the real bag tracked."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from decision.pipeline import DemoConfig, run_demo, track_bag, track_view
from estimation.errors import DataFormatError, ValidationError
from estimation.tracking import Detection, ObjectClass, Tracker

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
DEMO_BAG = DATA / "leg_tracker" / "demo_stationary_simple_environment.bag"


@pytest.fixture(scope="module")
def short_demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    cfg = DemoConfig(duration=8.0, seed=3, animation=True, animation_stride=8, freespace_frames=5)
    return run_demo(out, cfg, progress=False)


def test_demo_writes_its_report(short_demo):
    names = {p.name for p in short_demo.files}
    assert {"scene.png", "orientation_accuracy.png", "tracking_metrics.png", "freespace.png",
            "animation.gif", "metrics.json", "tracks.jsonl"} <= names
    for p in short_demo.files:
        assert p.exists() and p.stat().st_size > 0
    # 1/3 s per image: imageio's GIF writer takes milliseconds, and duration=1/3 wrote no delay
    from PIL import Image

    assert Image.open(short_demo.out_dir / "animation.gif").info.get("duration") == 330  # GIF: 1/100 s
    # strict JSON (jq, JSON.parse): the freespace averages of the first frames held bare NaN

    def no_constants(name: str) -> None:
        raise AssertionError(f"metrics.json holds {name}, which is not JSON")

    metrics = json.loads((short_demo.out_dir / "metrics.json").read_text(), parse_constant=no_constants)
    assert metrics["run"]["n_scans"] == 72  # 8 s at 9 Hz
    assert 0.0 <= metrics["detection"]["precision"] <= 1.0
    assert metrics["tracking"]["truth_objects"] > 0
    assert len(metrics["freespace"]["scenes"]) == 3


def test_demo_doorways_are_decided_right(short_demo):
    for scene in short_demo.metrics["freespace"]["scenes"]:
        assert scene["passable"] == scene["truth_passable"], scene["scene"]


def test_demo_tracks_file_is_json_lines_in_the_sensor_frame(short_demo):
    lines = (short_demo.out_dir / "tracks.jsonl").read_text().splitlines()
    assert len(lines) == 72
    first = json.loads(lines[-1])
    assert set(first) == {"stamp", "tracks", "label"} and first["label"] == "wheelchair"
    assert all(len(t) == 3 for t in first["tracks"])


def test_summary_table_names_the_headline_numbers(short_demo):
    table = short_demo.summary_table()
    for key in ("MOTA", "orientation", "doorway 'bar'", "time per scan"):
        assert key in table


def test_track_view_carries_heading_belief():
    tr = Tracker([ObjectClass.wheelchair()])
    for k in range(6):
        report = tr.step([Detection(k / 9, [2.0 + 0.05 * k, 0.0], 0.01 * np.eye(2))], k / 9)
    (view,) = [track_view(t) for t in report]
    assert view.heading_probs is not None and view.heading_centres is not None
    assert view.heading_centres.shape == view.heading_probs.shape
    np.testing.assert_allclose(view.heading_probs.sum(), 1.0)


def test_bad_config_is_named():
    with pytest.raises(ValidationError, match="duration"):
        DemoConfig(duration=0.0)


def test_track_bag_errors(tmp_path):
    with pytest.raises(DataFormatError, match="no such bag"):
        track_bag(tmp_path / "nope.bag", out_dir=tmp_path)
    if DEMO_BAG.exists():
        with pytest.raises(DataFormatError, match="/no_such_topic"):
            track_bag(DEMO_BAG, topic="/no_such_topic", out_dir=tmp_path)


@pytest.mark.parametrize(("kw", "match"), [
    ({"max_scans": 0}, "max_scans: expected an int >= 1 or None, got 0"),  # said "holds no LaserScan"
    ({"max_scans": -1}, "max_scans"),
    ({"max_scans": 2.5}, "max_scans"),
    ({"max_scans": True}, "max_scans"),
    ({"report_window": float("nan")}, "report_window: expected finite seconds >= 0 or None, got nan"),
    ({"report_window": -1.0}, "report_window"),
    ({"report_window": "1"}, "report_window"),
])
def test_track_bag_settings_are_checked_before_anything_is_written(tmp_path, kw, match):
    # A bad report_window failed in the scan loop, after tracks.jsonl had been opened (emptied).
    out = tmp_path / "out"
    out.mkdir()
    (out / "tracks.jsonl").write_text("a previous run\n")
    with pytest.raises(ValidationError, match=match):
        track_bag(tmp_path / "nope.bag", out_dir=out, **kw)
    assert (out / "tracks.jsonl").read_text() == "a previous run\n"


@pytest.mark.skipif(not DEMO_BAG.exists(), reason="../shared/data/leg_tracker is not present")
def test_track_bag_on_the_real_demo_bag(tmp_path):
    summary = track_bag(DEMO_BAG, out_dir=tmp_path, animation=False, progress=False, max_scans=150)
    assert "150 scans" in summary
    lines = (tmp_path / "tracks.jsonl").read_text().splitlines()
    assert len(lines) == 150
    assert any(json.loads(line)["tracks"] for line in lines), "people walk past the robot: expect tracks"
    assert (tmp_path / "tracks.png").exists()


def test_detection_counts_leave_out_chairs_that_are_not_scored():
    """Worked by hand: truths at (1, 0) and (3, 0), a don't-care chair at (6, 0), scored disc 5 m.

    (1.1, 0) matches (1, 0); (3, 0) is missed; (6.2, 0) lies 0.2 m from the don't-care (and beyond
    5 m); (9, 0) lies beyond 5 m; (2, 2) is 2.8 m from the sensor and more than 0.75 m from
    everything: the one false positive. TP 1, FP 1, FN 1 (precision 1/2, recall 1/2).
    """
    from decision.pipeline import _detection_counts, _exempt

    found = np.array([[1.1, 0.0], [6.2, 0.0], [2.0, 2.0], [9.0, 0.0]])
    truth = np.array([[1.0, 0.0], [3.0, 0.0]])
    exempt = _exempt(found, np.array([[6.0, 0.0]]), (0.0, 0.0), 0.75, 5.0)
    assert exempt.tolist() == [False, True, False, True]
    tp, fp, fn, assignment = _detection_counts(found, truth, 0.75, exempt)
    assert (tp, fp, fn) == (1, 1, 1)
    assert assignment.tolist() == [0, -1]
    # Without don't-cares every unmatched detection is false (the rule before).
    assert _detection_counts(found, truth, 0.75)[:3] == (1, 3, 1)
    # A detection near both a scored chair and a don't-care matches the scored one first.
    tp, fp, fn, _ = _detection_counts(np.array([[3.3, 0.0]]), truth, 0.75,
                                      _exempt(np.array([[3.3, 0.0]]), np.array([[3.6, 0.0]]), (0, 0), 0.75, 5.0))
    assert (tp, fp, fn) == (1, 0, 1)


def test_scored_truth_splits_scored_chairs_from_dont_cares():
    from decision.pipeline import _scored_truth
    from perception.simulation import Simulation, load_scenario

    frame = Simulation(load_scenario("ward_corridor"), rng=1).run(duration=0.5)[0]
    scored, rest = _scored_truth(frame, ("wheelchair",), 5.0)
    assert len(scored) == 2 and len(rest) == 2  # two chairs near, two beyond 5 m or hidden
    chairs = [o for o in frame.objects if o.cls == "wheelchair"]
    assert len(scored) + len(rest) == len(chairs)
    counts = frame.returns_per_object()
    x, y = frame.sensor_pose[:2]
    for o in chairs:
        seen = o.id < counts.size and counts[o.id] >= 3 and np.hypot(o.x - x, o.y - y) <= 5.0
        assert seen == any(s.id == o.id for s in scored)
        assert seen != any(np.allclose(r, (o.x, o.y)) for r in rest)


def test_evaluate_detector_refuses_an_unknown_scanner():
    from decision.pipeline import evaluate_detector

    with pytest.raises(ValidationError, match="scanner: 'lms999'"):
        evaluate_detector(scanner="lms999", progress=False)
    with pytest.raises(ValidationError, match="max_range"):
        evaluate_detector(max_range=0.0, progress=False)


def _chair_run(report_frame: str, pose: tuple[float, float, float]) -> tuple[Tracker, list]:
    """The README's chair, rolling along world +x at 0.5 m/s from (2, 1), seen by a still sensor at
    ``pose``: detections are given in the sensor frame, tracks reported in ``report_frame``."""
    x0, y0, yaw = pose
    rot_t = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])  # R(yaw)^T: world -> sensor
    tr = Tracker([ObjectClass.wheelchair()], report_frame=report_frame)
    for k in range(18):
        t = k / 9.0
        z = rot_t @ (np.array([2.0 + 0.5 * t, 1.0]) - (x0, y0))
        tracks = tr.step([Detection(t, z, 0.03**2 * np.eye(2), class_probability=0.95)], t, sensor_pose=pose)
    return tr, list(tracks)


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (0.0, 0.0, np.pi / 2), (0.0, 0.0, np.pi), (1.0, -2.0, -2.3)])
def test_track_view_keeps_the_front_in_the_sensor_frame(pose):
    # One scene, tracked in the world frame and in the sensor frame. The world-frame view is the
    # reference: a point 0.9 m ahead of the chair (along world +x, its heading) costs more than one
    # 0.9 m behind. The same two points moved into the sensor frame,
    # q_s = R(yaw)^T (q_w - t), must cost the same against the sensor-frame view: the cost is a
    # function of the offset in the chair's own frame, which a change of frame does not change.
    from decision.planning import KeepOutCostmap

    x0, y0, yaw = pose
    _, (world,) = _chair_run("world", pose)
    tracker, (sensor,) = _chair_run("sensor", pose)
    cm = KeepOutCostmap()
    w_view = track_view(world)
    q_w = w_view.position + np.array([[0.9, 0.0], [-0.9, 0.0]])
    rot_t = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
    q_s = (q_w - (x0, y0)) @ rot_t.T
    ahead, behind = cm.cost_at([w_view], q_w)
    assert ahead > behind + 0.3  # ~0.70 against ~0.14 (README)
    np.testing.assert_allclose(cm.cost_at([track_view(sensor)], q_s), [ahead, behind], rtol=0, atol=1e-9)
    # the report carries the frame's yaw: the sensor's, as the tracker knows it
    assert sensor.frame_yaw == tracker.sensor_pose[2] and world.frame_yaw == 0.0


def test_track_view_rotates_bins_by_the_sensor_yaw():
    # B bins at 2 pi b / B in the world; in the frame of a sensor at yaw pi/2 they sit at
    # 2 pi b / B - pi/2, wrapped: bin 0 (world +x) is at -pi/2 (the sensor's right).
    import dataclasses

    _, (sensor,) = _chair_run("sensor", (0.0, 0.0, np.pi / 2))
    view = track_view(sensor)
    n = sensor.heading_probs.size
    expected = (2 * np.pi * np.arange(n) / n - np.pi / 2 + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(view.heading_centres, expected, atol=1e-9)
    np.testing.assert_array_equal(view.heading_probs, sensor.heading_probs)
    # An even split between two opposite headings, which has no circular mean, is moved all the same.
    split = np.zeros(n)
    split[[0, n // 2]] = 0.5
    got = track_view(dataclasses.replace(sensor, heading_probs=split))
    np.testing.assert_allclose(got.heading_centres[[0, n // 2]], [-np.pi / 2, np.pi / 2], atol=1e-9)


def test_run_demo_out_must_not_be_a_file(tmp_path):
    f = tmp_path / "taken"
    f.write_text("x")
    with pytest.raises(ValidationError, match="out_dir.*existing file"):
        run_demo(f, DemoConfig(duration=1.0, animation=False), progress=False)
    with pytest.raises(ValidationError, match="out_dir"):
        run_demo(f / "sub", DemoConfig(duration=1.0, animation=False), progress=False)



NEGATIVE_BAG = DATA / "leg_tracker" / "training_scans" / "negative_2.bag"


@pytest.mark.skipif(not NEGATIVE_BAG.exists(), reason="../shared/data/leg_tracker is not present")
def test_the_detector_is_scored_without_its_weak_detections(tmp_path):
    # A model saved with a weak_threshold (weak detections only feed the tracker) had them
    # scored as false alarms: 35 became 259 on negative_2.bag's /left_scan.
    import dataclasses

    from decision.pipeline import evaluate_false_alarms
    from perception.pipeline import LaserDetector

    dataclasses.replace(LaserDetector.default("wheelchair"), weak_threshold=0.2).save(tmp_path, "wheelchair")
    plain = evaluate_false_alarms([NEGATIVE_BAG], topics=["/left_scan"], progress=False)
    weak = evaluate_false_alarms([NEGATIVE_BAG], models=tmp_path, topics=["/left_scan"], progress=False)
    assert weak[0]["false_detections"] == plain[0]["false_detections"]


@pytest.mark.parametrize(("kw", "match"), [
    ({"seed": -1}, "seed: expected an integer >= 0"),
    ({"freespace_frames": 0}, "freespace_frames: expected an integer >= 1"),
    ({"animation_stride": 1.5}, "animation_stride: expected an integer"),
    ({"match_threshold": -1.0}, "match_threshold: expected a finite distance > 0 m"),
])
def test_demo_settings_are_checked_before_the_run(kw, match):
    # freespace_frames = 0 and a fractional stride failed after the whole run (a partial report)
    with pytest.raises(ValidationError, match=match):
        DemoConfig(**kw)


def test_scan_visibility_names_its_arguments():
    from decision.pipeline import scan_visibility
    from estimation.errors import ShapeError
    from perception.scan import LaserScan

    scan = LaserScan(np.full(181, 2.0), -np.pi / 2, np.pi / 180, range_max=8.0)
    assert scan_visibility(scan, [[2.0, 0.0]], 0.3).tolist() == [True]  # beams 89-91 return within 0.3 m
    with pytest.raises(ValidationError, match="radius: expected a finite distance > 0 m, got -1"):
        scan_visibility(scan, [[2.0, 0.0]], -1.0)  # was squared into 1 m: True
    with pytest.raises(ShapeError, match=r"xy: expected object positions of shape \(n, 2\)"):
        scan_visibility(scan, [[2.0, 0.0, 1.0]], 0.3)
    with pytest.raises(ValidationError, match="scan: expected a LaserScan"):
        scan_visibility(None, [[2.0, 0.0]], 0.3)
    with pytest.raises(ValidationError, match="min_returns"):
        scan_visibility(scan, [[2.0, 0.0]], 0.3, min_returns=0)


def test_measures_over_no_samples_are_null(tmp_path):
    # One scan, no detection: precision and the single-frame orientation have no samples. They
    # read 0.000 (a measured zero) where tracked accuracy was already null.
    import json

    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "animation.gif").write_bytes(b"GIF89a an earlier run")  # not this run's: removed
    res = run_demo(tmp_path / "r", DemoConfig(duration=0.12, animation=False, freespace_frames=5), progress=False)
    assert not (tmp_path / "r" / "animation.gif").exists()
    doc = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert doc["orientation"]["single_frame_n"] == 0  # two scans: no oriented chair matched yet
    assert doc["orientation"]["single_frame_accuracy"] is None
    assert res.metrics["run"]["n_scans"] == 2
    from decision.pipeline import _share

    assert math.isnan(_share(0, 0)) and _share(1, 4) == 0.25  # precision over no detection: null


def test_the_measured_detection_probability_keeps_a_sparse_chairs_existence() -> None:
    # A chair 4.5 m ahead, confirmed, then three scans without a detection. By hand, per scan the
    # existence leaks, a = (1 - exp(-dt / 20)) / 2: p <- (1 - a) p + a (1 - p), then a miss
    # multiplies its odds by (1 - P_D) / (1 - P_R), P_R = 0.3: with the flat P_D 0.9 that is 1/7,
    # with LMS200_DETECTABILITY at 4.5 m (P_D 0.346) 0.654 / 0.7.
    from decision.pipeline import LMS200_DETECTABILITY, wheelchair_tracking
    from estimation.tracking import Detection

    assert LMS200_DETECTABILITY(np.array([4.5]))[0] == pytest.approx(0.346)
    dt = 1 / 9
    for pd, tracker in ((0.9, wheelchair_tracking()[1]),
                        (0.346, wheelchair_tracking(detectability=LMS200_DETECTABILITY)[1])):
        for k in range(6):
            rep = tracker.step([Detection(k * dt, [4.5, 0.0], 0.03**2 * np.eye(2), class_probability=0.95)],
                               k * dt, sensor_pose=[0.0, 0.0, 0.0])
        p = float(rep.existence[0])
        for k in range(6, 9):
            rep = tracker.step([], k * dt, sensor_pose=[0.0, 0.0, 0.0])
            a = 0.5 * (1.0 - np.exp(-dt / 20.0))
            q = (1 - a) * p + a * (1 - p)
            odds = q / (1 - q) * (1 - pd) / (1 - 0.3)
            p = odds / (1 + odds)
            assert float(rep.existence[0]) == pytest.approx(p, rel=1e-9)


def test_a_far_miss_never_raises_existence() -> None:
    # At 7 m LMS200_DETECTABILITY gives P_D 0.18, below the clutter's repeat probability 0.3: with
    # P_D itself each miss multiplied the odds by 0.82 / 0.7 and a lost far track grew surer.
    from decision.pipeline import LMS200_DETECTABILITY, wheelchair_tracking
    from estimation.tracking import Detection

    tracker = wheelchair_tracking(detectability=LMS200_DETECTABILITY)[1]
    dt = 1 / 9
    for k in range(4):
        rep = tracker.step([Detection(k * dt, [7.0, 0.0], 0.05**2 * np.eye(2), class_probability=0.7)],
                           k * dt, sensor_pose=[0.0, 0.0, 0.0])
    assert len(rep) == 1  # confirmed
    last = float(rep.existence[0])
    for k in range(4, 12):
        rep = tracker.step([], k * dt, sensor_pose=[0.0, 0.0, 0.0])
        assert len(rep) == 1 and float(rep.existence[0]) <= last  # the leak only: never up
        last = float(rep.existence[0])
