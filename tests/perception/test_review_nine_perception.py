"""Review round nine (perception and the bag / CLI path): frames, mountings and bag layouts the
authors' bags do not have.

Every bag here is written with rosbags' own ROS 2 writer (sqlite3 storage, Humble message
types), as a ROS 2 robot records it; the expected values are derived by hand in each docstring
(planar geometry of a single object), not from the library's output.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")

from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from decision.pipeline import score_bag, track_bag  # noqa: E402
from estimation.errors import DataFormatError  # noqa: E402
from estimation.tracking import TrackWriter  # noqa: E402
from perception.io import iter_scans  # noqa: E402
from perception.poses import sensor_poses  # noqa: E402

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
#: Quaternion (x, y, z, w) of a roll by pi: a laser mounted upside down (under a seat).
ROLL_PI = (1.0, 0.0, 0.0, 0.0)

# ----------------------------------------------------------------------------------------------
# ROS 2 bag writing (rosbags' writer, no library code)


def _time(t: float) -> tuple[int, Any]:
    ns = int(round(t * 1e9))
    return ns, T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _header(t: float, frame: str) -> Any:
    return T["std_msgs/msg/Header"](stamp=_time(t)[1], frame_id=frame)


def _tf(t: float, parent: str, child: str, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
        q: tuple[float, float, float, float] | None = None) -> Any:
    if q is None:
        q = (0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))
    tr = T["geometry_msgs/msg/TransformStamped"](
        header=_header(t, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
            rotation=T["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))))
    return T["tf2_msgs/msg/TFMessage"](transforms=[tr])


def _scan(t: float, frame: str, ranges: Any, angle_min: float, inc: float, range_max: float = 30.0,
          intensities: Any = None) -> Any:
    r = np.asarray(ranges, dtype=np.float32)
    return T["sensor_msgs/msg/LaserScan"](
        header=_header(t, frame), angle_min=float(angle_min), angle_max=float(angle_min + (r.size - 1) * inc),
        angle_increment=float(inc), time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=float(range_max),
        ranges=r, intensities=np.zeros(0, np.float32) if intensities is None else np.asarray(intensities, np.float32))


def _pose_array(t: float, frame: str, xy: Any) -> Any:
    pose, point, quat = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    return T["geometry_msgs/msg/PoseArray"](header=_header(t, frame), poses=[
        pose(position=point(x=float(x), y=float(y), z=0.0), orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0))
        for x, y in xy])


_TYPES = {"scan": "sensor_msgs/msg/LaserScan", "tf": "tf2_msgs/msg/TFMessage",
          "truth": "geometry_msgs/msg/PoseArray"}


def _write(path: Path, messages: list[tuple[str, str, float, Any]],
           plugin: StoragePlugin = StoragePlugin.SQLITE3) -> Path:
    """A ROS 2 bag of ``(topic, kind, t, msg)`` (kind a key of ``_TYPES``), in time order."""
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns: dict[str, Any] = {}
        for topic, kind, _, _ in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, _TYPES[kind], typestore=TS)
        for topic, kind, t, msg in sorted(messages, key=lambda m: m[2]):
            w.write(conns[topic], _time(t)[0], TS.serialize_cdr(msg, _TYPES[kind]))
    return path


# A 1-degree, 180-degree scanner that sees one disc of radius 0.3 m centred at OBJ (laser frame).
INC = float(np.deg2rad(1.0))
A0 = -np.pi / 2
OBJ = np.array([2.0, 1.0])


def _disc_ranges(centre: np.ndarray = OBJ, radius: float = 0.3, n: int = 181) -> np.ndarray:
    """Ranges of the near side of a disc (ray-circle intersection by hand), inf elsewhere."""
    r = np.full(n, np.inf)
    for i, a in enumerate(A0 + INC * np.arange(n)):
        u = np.array([np.cos(a), np.sin(a)])
        b, c = u @ centre, centre @ centre - radius**2
        if b * b - c > 0:
            r[i] = b - np.sqrt(b * b - c)
    return r


STAMPS = [1.0 + 0.1 * k for k in range(10)]


def _scans(frame: str = "laser", ranges: np.ndarray | None = None, **kw: Any) -> list[tuple[str, str, float, Any]]:
    r = _disc_ranges() if ranges is None else ranges
    return [("/scan", "scan", t, _scan(t, frame, r, A0, INC, **kw)) for t in STAMPS]


# ----------------------------------------------------------------------------------------------
# 1. An upside-down laser whose flip sits on a mount link above the scan frame


def test_a_laser_under_an_upside_down_mount_link_is_mirrored(tmp_path: Path) -> None:
    """URDFs often put the flip on a mounting link: base_link -> laser_mount (roll pi) ->
    laser (identity). The laser is then upside down in base_link exactly as if its own edge
    were rolled: R = Rx(pi) Id = Rx(pi), so its point (x, y) is (x, -y) upright, and the scans
    must be mirrored (``SensorPoses.mirrored``), as they are when the roll is on the laser's own
    edge. For a robot standing still (no moving /tf, no odometry) the library only looks at the
    scan frame's own edge and says ``mirrored=False``: the tracks come out with y negated and
    every chair's left/right orientation swapped, without a word."""
    bag = _write(tmp_path / "mount", _scans() + [
        ("/tf_static", "tf", 1.0, _tf(1.0, "base_link", "laser_mount", x=0.2, q=ROLL_PI)),
        ("/tf_static", "tf", 1.0, _tf(1.0, "laser_mount", "laser")),
    ])
    own = _write(tmp_path / "own", _scans() + [
        ("/tf_static", "tf", 1.0, _tf(1.0, "base_link", "laser", x=0.2, q=ROLL_PI))])
    assert sensor_poses(own, "laser", STAMPS).mirrored  # the control: the same rotation on the laser's edge
    assert sensor_poses(bag, "laser", STAMPS).mirrored


def test_a_moving_robot_with_an_upside_down_mount_link_gets_its_poses(tmp_path: Path) -> None:
    """The same mounting on a robot driving along x at 1 m/s (odom -> base_link on /tf, 0.1 m a
    scan). By hand: laser in odom = (0.1 k, 0, 0) o (0.2, 0, 0) = (0.1 k + 0.2, 0, 0), mirrored.
    The library refuses the bag (DataFormatError "upside down inside the chain ... only the scan
    frame's own mounting may be"), so ``wheelsense track`` cannot read it at all, although the
    composed rotation base_link -> laser is the planar-upside-down one it supports."""
    msgs = _scans() + [
        ("/tf_static", "tf", 1.0, _tf(1.0, "base_link", "laser_mount", x=0.2, q=ROLL_PI)),
        ("/tf_static", "tf", 1.0, _tf(1.0, "laser_mount", "laser")),
    ] + [("/tf", "tf", t, _tf(t, "odom", "base_link", x=0.1 * k)) for k, t in enumerate(STAMPS)]
    bag = _write(tmp_path / "moving", msgs)
    sp = sensor_poses(bag, "laser", STAMPS)
    expected = np.column_stack([0.1 * np.arange(10) + 0.2, np.zeros(10), np.zeros(10)])
    np.testing.assert_allclose(sp.poses, expected, atol=1e-9)
    assert sp.mirrored


# ----------------------------------------------------------------------------------------------
# 2. /tf under a namespace


def test_tf_on_a_namespaced_topic_is_not_silently_ignored(tmp_path: Path) -> None:
    """Multi-robot and namespaced launches record TF as ``/<robot>/tf`` (tf2_msgs/TFMessage).
    Here odom -> laser moves 0.5 m a scan on ``/robot1/tf`` and the bag has no odometry. By hand
    the laser is at x = 0.5 k. The library reads only the topics named exactly ``/tf`` and
    ``/tf_static``, and the CLI has no flag for another name, so it tracks the robot as standing
    still and says "no moving /tf", although the bag has one. Expected: the poses, or at least a
    ``source`` that names the TF topic it did not read (as it names other Odometry topics)."""
    msgs = _scans() + [("/robot1/tf", "tf", t, _tf(t, "odom", "laser", x=0.5 * k)) for k, t in enumerate(STAMPS)]
    bag = _write(tmp_path / "ns", msgs)
    sp = sensor_poses(bag, "laser", STAMPS)
    found = np.allclose(sp.poses[:, 0], 0.5 * np.arange(10))
    assert found or "/robot1/tf" in sp.source, sp.source


# ----------------------------------------------------------------------------------------------
# 3. A bag whose every message is skipped


def test_skipping_every_message_says_they_were_invalid(tmp_path: Path) -> None:
    """A driver that publishes intensities one short of the ranges: every message is refused
    (intensities are never used by the detectors). With ``skip_invalid=True`` (``--skip-invalid``)
    all ten are skipped, and the error says "'/scan' holds no LaserScan messages" -- false: it
    holds ten, all skipped as invalid. Expected: a message that says they were skipped and why
    (the first reason, as the summary does when some remain)."""
    r = _disc_ranges()
    bag = _write(tmp_path / "run", [
        ("/scan", "scan", t, _scan(t, "laser", r, A0, INC, intensities=np.ones(r.size - 1))) for t in STAMPS])
    assert len(list(iter_scans(bag, "/scan", skip_invalid=True, skipped=[]))) == 0  # all skipped
    with pytest.raises(DataFormatError, match=r"(?i)skipped|invalid|intensities"):
        track_bag(bag, out_dir=tmp_path / "out", target="wheelchair", animation=False, progress=False,
                  skip_invalid=True)


# ----------------------------------------------------------------------------------------------
# 4. score_bag and the frames of the truth


def _tracks(path: Path, xy: np.ndarray) -> Path:
    with TrackWriter(path, label="wheelchair") as w:
        for t in STAMPS:
            w.write_arrays(t, [1], [xy])
    return path


def test_score_of_an_upside_down_scanner_with_truth_in_the_scan_frame(tmp_path: Path) -> None:
    """An upside-down laser (its own edge rolled by pi on /tf_static), a robot standing still and
    ground truth labelled in the scan's own frame (as leg_tracker's training bags label theirs).
    track_bag writes its tracks in the laser's upright frame, y negated (its docstring; the
    object at (2, 1) of the messages is tracked at (2, -1)). score_bag must compare them in the
    same frame, so a track at (2, -1) on every scan is a perfect match: MOTA 1 (10 matches). The
    library takes the short cut "truth frame == scan frame: zero poses" before it looks at the
    mounting, compares (2, -1) with (2, 1), 2 m apart, and scores MOTA -1 (10 misses, 10 false
    positives). The control (same bag, laser upright, track at (2, 1)) scores 1."""
    def bag(name: str, q: Any) -> Path:
        return _write(tmp_path / name, _scans() + [("/tf_static", "tf", 1.0, _tf(1.0, "base_link", "laser", q=q))] + [
            ("/ground_truth/wheelchair", "truth", t, _pose_array(t, "laser", [OBJ])) for t in STAMPS])

    upright = score_bag(_tracks(tmp_path / "u.jsonl", OBJ), bag("upright", None), "wheelchair")
    assert upright.mota == pytest.approx(1.0)
    flipped = score_bag(_tracks(tmp_path / "f.jsonl", OBJ * [1.0, -1.0]), bag("flipped", ROLL_PI), "wheelchair")
    assert (flipped.mota, flipped.n_matches) == (pytest.approx(1.0), 10)


def test_truth_in_the_base_frame_is_reached_through_the_static_mount(tmp_path: Path) -> None:
    """Ground truth in base_link (a robot-frame annotation), a rear laser at (0.3, 0) turned by
    pi on /tf_static, nothing moving. The static transform relates the frames exactly: the
    object at (2, 1) of the laser is at (0.3 - 2, 0 - 1) = (-1.7, -1) in base_link, so a track
    at (2, 1) in the laser frame is a perfect match, MOTA 1 -- what ``pose_source='tf'`` gives.
    With the default ``pose_source='auto'`` (and in ``wheelsense score`` / ``track``) nothing
    *moves*, so auto picks a stationary sensor and score_bag raises "the bag has no sensor pose
    between them", which is false, and suggests ``--poses none``, which would put the laser at
    base_link's origin facing forward (the object at (2, 1), 4.2 m from the truth)."""
    truth_xy = np.array([0.3 - OBJ[0], -OBJ[1]])
    bag = _write(tmp_path / "rear", _scans() + [
        ("/tf_static", "tf", 1.0, _tf(1.0, "base_link", "laser", x=0.3, yaw=np.pi))] + [
        ("/ground_truth/wheelchair", "truth", t, _pose_array(t, "base_link", [truth_xy])) for t in STAMPS])
    tracks = _tracks(tmp_path / "t.jsonl", OBJ)
    assert score_bag(tracks, bag, "wheelchair", pose_source="tf").mota == pytest.approx(1.0)  # the control
    assert score_bag(tracks, bag, "wheelchair").mota == pytest.approx(1.0)


# ----------------------------------------------------------------------------------------------
# 5. A full turn and one beam (the first direction repeated at the end)


def _turn_and_a_beam(n: int = 360) -> Any:
    """A ring of ``n`` beams spanning exactly one turn from first to last beam, increment
    2 pi / (n - 1): rplidar_ros' convention (angle_min -pi, angle_max pi, increment (max - min) /
    (n - 1)), which LaserScan documents as accepted ("one turn and one beam"). Distinct ranges,
    so every beam's point is its own."""
    from perception.scan import LaserScan

    inc = 2 * np.pi / (n - 1)
    return LaserScan(2.0 + 0.002 * np.arange(n), angle_min=-np.pi, angle_increment=inc, range_max=30.0)


def test_rolling_a_turn_and_a_beam_keeps_every_point_where_it_was() -> None:
    """``LaserScan.rolled(k)``: "beam i becomes beam (i - k) mod B ... the points are the same".
    By hand, beam i of the rolled scan is beam j = (i + k) mod B of the scan, so its point is
    (r_j cos theta_j, r_j sin theta_j). The rolled scan gives the wrapped beams (j < k) the angle
    angle_min + k inc + i inc = theta_j + B inc, which is theta_j + 2 pi only when B inc = 2 pi.
    For this ring B inc = 2 pi + inc: each of the k wrapped points turns by one beam (1.003 deg,
    3.5 cm at 2 m)."""
    s = _turn_and_a_beam()
    k = 100
    rolled = s.rolled(k)
    # The 360th beam repeats the first direction (359 * inc = 2 pi): rolled, it is dropped, and
    # the 359 directions are taken modulo 359.
    assert s.turn_beams == rolled.n_beams == s.n_beams - 1
    m = rolled.n_beams
    j = (np.arange(m) + k) % m
    expected = np.column_stack([s.ranges[j] * np.cos(s.angles[j]), s.ranges[j] * np.sin(s.angles[j])])
    np.testing.assert_allclose(rolled.cartesian(), expected, atol=1e-9)


def test_segments_of_a_turn_and_a_beam_hold_the_scans_own_points() -> None:
    """What ``LaserDetector.detect`` reads: ``Segmenter.segment_ring`` starts the ring where no
    cluster is cut. Every point of every segment must be the point of its beam in the scan
    (beam b of the rolled scan is beam (b + k) mod B of the scan, by the docstring). Here a wall
    round the whole ring (r = 2 + 0.1 cos theta) with a 40-beam gap after beam 120 (no return),
    so the seam falls in the gap and the ring is rolled: the points after the wrap come back
    displaced by one beam's angle. Measured through ``LaserDetector.detect`` on simulated
    ``ring1440`` scans of ward_corridor (seed 2), each rolled so that a detected chair sits at the
    start, then given a 1441st beam *without a return* (NaN: the very same points, only
    B inc = 2 pi + inc): detections moved by up to 4.5 cm, class probabilities by up to 0.30 and
    orientation probabilities by up to 0.2 against the 1440-beam scan."""
    from perception.segmentation import Segmenter

    s = _turn_and_a_beam()
    r = 2.0 + 0.1 * np.cos(s.angles)  # continuous round the ring: the first and last beam meet
    r[120:160] = np.inf
    from dataclasses import replace

    s = replace(s, ranges=r)
    seg = Segmenter(eps=0.5, min_samples=2, remove_walls=False)
    rolled, segs, k = seg.segment_ring(s)
    assert k != 0  # the ring was rolled (the case under test)
    for sg in segs:
        j = (np.asarray(sg.beam_indices) + k) % (s.n_beams - 1)  # the repeated last beam dropped
        own = np.column_stack([r[j] * np.cos(s.angles[j]), r[j] * np.sin(s.angles[j])])
        np.testing.assert_allclose(sg.points, own, atol=1e-9)


# ----------------------------------------------------------------------------------------------
# 6. range_max and float32 ranges


def test_a_float32_reading_of_range_max_is_no_return() -> None:
    """A driver's "no return" is a reading of exactly ``range_max`` (the module docstring; it took
    the leg detector on the demo bag from 45 detections to 1 when read as a return). Ranges come
    as float32 (the message's type, or a .npy of a recording) while ``range_max`` is typed from
    the scanner's data sheet (5.6 m, the URG of leg_tracker's bags). float32(5.6) =
    5.599999904632568 < 5.6, so all 512 "no return" beams below read as returns 5.6 m away:
    an arc of false points round the robot. Expected: no valid beam (the reading is range_max to
    the ranges' own precision). Measured on simulated room_a (LMS200 0.5 deg, 5.6 m, 90 scans):
    wheelchair detections 145 with range_max given as float32(5.6), 111 with 5.6; leg
    detections 14 and 32."""
    from perception.scan import LaserScan

    inc = float(np.deg2rad(0.352))
    ranges = np.full(512, 5.6, dtype=np.float32)
    s = LaserScan(ranges, angle_min=-256 * inc, angle_increment=inc, range_min=0.02, range_max=5.6)
    assert not s.valid.any()


# ----------------------------------------------------------------------------------------------
# 7. A scanner finer than any the wheelchair models saw


def test_tracking_wheelchairs_in_a_bag_finer_than_the_training_scanners_says_so(tmp_path: Path) -> None:
    """The wheelchair models saw 1, 0.5 and 0.25 deg scans (LMS200, S300); safety scanners of
    wheelchair-sharing robots run finer (SICK microScan3 0.1 deg, nanoScan3 0.17 deg). Simulated
    with the library's own ray caster (270 deg, 1 cm noise, 1 mm steps, seed 5, 5 m, the
    `wheelsense evaluate` rule): ward_corridor precision 0.995 at 0.5 deg against 0.716 at
    0.1 deg (390 false detections in 600 scans), room_a 1.000 -> 0.886, hospital_corridor
    0.846 at 0.1 deg -- below the 0.94-0.98 the docs give for unseen scanners. ``track_bag``
    notes it for people (the leg model's 0.33 deg) but says nothing for wheelchairs. Expected:
    a note in the summary, as for legs, when the bag's step is finer than the finest training
    scanner (0.25 deg)."""
    inc = float(np.deg2rad(0.1))
    n = 2701
    a0 = -np.deg2rad(135.0)
    r = np.full(n, np.inf)
    for i, a in enumerate(a0 + inc * np.arange(n)):
        u = np.array([np.cos(a), np.sin(a)])
        b, c = u @ OBJ, OBJ @ OBJ - 0.09
        if b * b - c > 0:
            r[i] = b - np.sqrt(b * b - c)
    bag = _write(tmp_path / "fine", [("/scan", "scan", t, _scan(t, "laser", r, a0, inc)) for t in STAMPS])
    summary = track_bag(bag, out_dir=tmp_path / "out", target="wheelchair", animation=False, progress=False)
    assert "note" in summary, summary


@pytest.mark.parametrize("extra", [np.nan, "repeat"])
def test_a_ring_with_a_repeated_last_beam_gives_the_rings_own_detections(extra: Any) -> None:
    """The same 1440 directions with a 1441st beam at 2 pi (rplidar_ros' convention; no return,
    or repeating beam 0's range): the points are the same, so by hand the detections are those
    of the 1440-beam ring, to rounding, with the same beam indices (the repeated beam dropped)."""
    from dataclasses import replace

    from perception.pipeline import LaserDetector
    from perception.simulation import Scenario, Simulation

    det = LaserDetector.default("wheelchair")
    sc = Scenario.from_dict({"name": "seam", "duration": 1.0, "scanner": "ring1440", "sensor": {"pose": [0, 0, 0]},
                             "objects": [{"cls": "wheelchair", "id": 1, "pose": [-2.5, 0.3, -np.pi / 2]},
                                         {"cls": "wheelchair", "id": 2, "pose": [1.5, -2.0, 0.4]}]})
    for f in Simulation(sc, rng=3).run(duration=0.3)[:2]:
        ring = f.scan
        r = np.append(ring.ranges, ring.ranges[0] if extra == "repeat" else extra)
        inc = 2 * np.pi / 1440
        longer = replace(ring, ranges=r, angle_increment=inc)
        a, b = det.detect(ring), det.detect(longer)
        assert len(a) == len(b) >= 2
        for da, db in zip(sorted(a, key=lambda d: d.position[0]), sorted(b, key=lambda d: d.position[0]),
                          strict=True):
            np.testing.assert_allclose(db.position, da.position, atol=1e-9)
            assert db.class_probability == pytest.approx(da.class_probability, abs=1e-9)
            np.testing.assert_array_equal(np.sort(db.extras["beam_indices"]), np.sort(da.extras["beam_indices"]))


@pytest.mark.parametrize("flips", [(True, True), (True, False), (False, True)])
def test_a_chain_of_mountings_is_composed_as_the_3d_transforms_are(tmp_path: Path, flips: tuple[bool, bool]) -> None:
    """base_link -> mount -> laser, each edge turned by a yaw and (or not) rolled by pi. The oracle
    composes the 3-D rotations (scipy) and translations: a laser point p lands at
    R1 (R2 p + t2) + t1 in base_link. The library's planar pose (x, y, phi) and ``mirrored`` must
    place it at R(phi) D p + (x, y), D = diag(1, -1) when mirrored (two flips cancel)."""
    from scipy.spatial.transform import Rotation

    from perception.poses import read_transforms

    edges = [("base_link", "mount", np.array([0.2, 0.05, 0.0]), 0.7, flips[0]),
             ("mount", "laser", np.array([-0.1, 0.3, 0.0]), -0.4, flips[1])]
    msgs = _scans()
    rot = []
    for parent, child, t, yaw, flip in edges:
        r = Rotation.from_euler("ZX", [yaw, np.pi if flip else 0.0])
        rot.append((r.as_matrix(), t))
        msgs.append(("/tf_static", "tf", 1.0, _tf(1.0, parent, child, x=t[0], y=t[1], q=tuple(r.as_quat()))))
    bag = _write(tmp_path / "chain", msgs)
    p = np.array([1.0, 0.5, 0.0])
    (r1, t1), (r2, t2) = rot
    want = r1 @ (r2 @ p + t2) + t1
    tree = read_transforms(bag)
    x, y, phi = tree.pose("base_link", "laser", [1.0])[0]
    m = tree.mirrored("base_link", "laser")
    assert m == (flips[0] != flips[1])
    q = p[:2] * (1.0, -1.0 if m else 1.0)
    got = np.array([x + np.cos(phi) * q[0] - np.sin(phi) * q[1], y + np.sin(phi) * q[0] + np.cos(phi) * q[1]])
    np.testing.assert_allclose(got, want[:2], atol=1e-9)
    assert sensor_poses(bag, "laser", STAMPS).mirrored == m
