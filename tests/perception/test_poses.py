"""Sensor poses from a bag's /tf, /tf_static and odometry: hand-composed cases and round trips."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import DataFormatError, ShapeError, ValidationError
from estimation.orientation import wrap_angle
from perception.io import _typestore, write_simulation
from perception.poses import (
    PoseSeries,
    TransformTree,
    compose,
    invert,
    read_odometry,
    read_transforms,
    sensor_poses,
)

HALF_PI = np.pi / 2
# (stamp, parent, child, x, y, yaw[, roll])
Tf = tuple[float, str, str, float, float, float] | tuple[float, str, str, float, float, float, float]


def _quat(T, yaw: float, roll: float = 0.0):
    # roll about x, then yaw about z: q = q_z(yaw) q_x(roll)
    cy, sy, cr, sr = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(roll / 2), np.sin(roll / 2)
    return T["geometry_msgs/msg/Quaternion"](x=cy * sr, y=sy * sr, z=sy * cr, w=cy * cr)


def write_bag(path: Path, tf: Sequence[Tf] = (), static: Sequence[Tf] = (),
              odom: Sequence[tuple[float, float, float, float]] = (), odom_frames=("odom", "base_link"),
              scans: Sequence = ()) -> Path:
    """A bag with /tf, /tf_static and /odom messages, one transform or pose per message, and /scan."""
    from rosbags.rosbag1 import Writer

    store = _typestore()
    T = store.types

    def header(t: float, frame: str):
        sec = int(np.floor(t))
        return T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](
            sec=sec, nanosec=int(round((t - sec) * 1e9))), frame_id=frame)

    def transform(item: Tf):
        t, parent, child, x, y, yaw, *roll = item
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(t, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.3),
                rotation=_quat(T, yaw, roll[0] if roll else 0.0)))

    with Writer(path) as w:
        for topic, items in (("/tf", tf), ("/tf_static", static)):
            if items:
                c = w.add_connection(topic, "tf2_msgs/msg/TFMessage", typestore=store)
                for item in items:
                    msg = T["tf2_msgs/msg/TFMessage"](transforms=[transform(item)])
                    w.write(c, int(round(item[0] * 1e9)) + 1, store.serialize_ros1(msg, "tf2_msgs/msg/TFMessage"))
        if odom:
            c = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
            for t, x, y, yaw in odom:
                pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                                   orientation=_quat(T, yaw))
                msg = T["nav_msgs/msg/Odometry"](
                    header=header(t, odom_frames[0]), child_frame_id=odom_frames[1],
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                           angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                        covariance=np.zeros(36)))
                w.write(c, int(round(t * 1e9)) + 1, store.serialize_ros1(msg, "nav_msgs/msg/Odometry"))
        if scans:
            c = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
            for sc in scans:
                msg = T["sensor_msgs/msg/LaserScan"](
                    header=header(sc.stamp, sc.frame_id), angle_min=sc.angle_min, angle_max=sc.angle_max,
                    angle_increment=sc.angle_increment, time_increment=0.0, scan_time=0.0,
                    range_min=sc.range_min, range_max=sc.range_max, ranges=np.asarray(sc.ranges, dtype=np.float32),
                    intensities=np.zeros(0, dtype=np.float32))
                w.write(c, int(round(sc.stamp * 1e9)), store.serialize_ros1(msg, "sensor_msgs/msg/LaserScan"))
    return path


def assert_poses(actual, expected, atol=1e-9):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    np.testing.assert_allclose(actual[..., :2], expected[..., :2], atol=atol)
    np.testing.assert_allclose(wrap_angle(actual[..., 2] - expected[..., 2]), 0.0, atol=atol)


# --- planar algebra, worked by hand ----------------------------------------------------------

def test_compose_and_invert_by_hand() -> None:
    # (1, 0, 90 deg) then 1 m forward: (1, 1, 90 deg); then 0.2 m forward: (1, 1.2, 90 deg).
    assert_poses(compose((1.0, 0.0, HALF_PI), (1.0, 0.0, 0.0)), (1.0, 1.0, HALF_PI))
    assert_poses(compose((1.0, 1.0, HALF_PI), (0.2, 0.0, 0.0)), (1.0, 1.2, HALF_PI))
    # inverse of (1, 2, 90 deg): (-x c - y s, x s - y c, -phi) = (-2, 1, -90 deg)
    assert_poses(invert((1.0, 2.0, HALF_PI)), (-2.0, 1.0, -HALF_PI))


angles = st.floats(-np.pi, np.pi)
coords = st.floats(-50.0, 50.0)
poses = st.tuples(coords, coords, angles)


@settings(max_examples=200, deadline=None)
@given(poses, poses, poses)
def test_composition_is_associative_with_inverses(a, b, c) -> None:
    assert_poses(compose(compose(a, b), c), compose(a, compose(b, c)), atol=1e-7)
    assert_poses(compose(a, invert(a)), (0.0, 0.0, 0.0), atol=1e-9)
    assert_poses(compose(invert(a), a), (0.0, 0.0, 0.0), atol=1e-9)


# --- interpolation --------------------------------------------------------------------------

def test_series_interpolates_holds_and_refuses_by_hand() -> None:
    s = PoseSeries("odom", "base", np.array([1.0, 0.0]), np.array([[1.0, 2.0, HALF_PI], [0.0, 0.0, 0.0]]))
    np.testing.assert_array_equal(s.stamps, [0.0, 1.0])  # sorted
    got = s.at([0.5, 1.05, -0.05, 1.2, -0.2], tolerance=0.1)
    assert_poses(got[0], (0.5, 1.0, HALF_PI / 2))
    assert_poses(got[1], (1.0, 2.0, HALF_PI))  # held within the tolerance
    assert_poses(got[2], (0.0, 0.0, 0.0))
    assert np.isnan(got[3:]).all()  # beyond it: unknown


def test_series_unwraps_yaw_across_pi() -> None:
    # 3.0 rad then -3.0 rad is a turn of 2 pi - 6 = 0.28 rad through pi, not of -6 rad through 0.
    s = PoseSeries("a", "b", np.array([0.0, 1.0]), np.array([[0.0, 0.0, 3.0], [0.0, 0.0, -3.0]]))
    assert abs(float(wrap_angle(s.at([0.5])[0, 2]))) == pytest.approx(np.pi, abs=1e-12)


def test_series_keeps_the_last_of_equal_stamps_and_static_holds() -> None:
    s = PoseSeries("a", "b", np.array([0.0, 0.0, 1.0]), np.array([[5.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]]))
    assert_poses(s.at([0.0]), [(1.0, 0.0, 0.0)])
    st_ = PoseSeries("a", "b", np.array([3.0]), np.array([[0.2, 0.0, np.pi]]), static=True)
    assert_poses(st_.at([-100.0, 1e6]), [(0.2, 0.0, np.pi)] * 2)


def test_series_bad_input() -> None:
    with pytest.raises(ValidationError, match="poses"):
        PoseSeries("a", "b", np.array([0.0, 1.0]), np.zeros((3, 3)))
    with pytest.raises(ValidationError, match="stamps"):
        PoseSeries("a", "b", np.array([0.0, np.nan]), np.zeros((2, 3)))
    with pytest.raises(ValidationError, match="at least one"):
        PoseSeries("a", "b", np.zeros(0), np.zeros((0, 3)))


def test_tree_refuses_loops_and_unlinked_frames() -> None:
    one = np.zeros(1)
    loop = TransformTree({"a": PoseSeries("b", "a", one, np.zeros((1, 3)), True),
                          "b": PoseSeries("a", "b", one, np.zeros((1, 3)), True)})
    with pytest.raises(DataFormatError, match="loop"):
        loop.chain("a")
    apart = TransformTree({"laser": PoseSeries("base", "laser", one, np.zeros((1, 3)), True)})
    with pytest.raises(DataFormatError, match="no chain.*map"):
        apart.pose("map", "laser", [0.0])


# --- from bags ------------------------------------------------------------------------------

TREE_TF: list[Tf] = [(0.0, "map", "odom", 1.0, 0.0, HALF_PI), (1.0, "map", "odom", 1.0, 0.0, HALF_PI),
                     (0.0, "odom", "base_link", 0.0, 0.0, 0.0), (1.0, "odom", "base_link", 1.0, 0.0, 0.0)]
MOUNT: list[Tf] = [(0.0, "base_link", "laser", 0.2, 0.0, 0.0)]


def test_tf_chain_from_a_bag_by_hand(tmp_path: Path) -> None:
    # laser in map = (1, 0, 90 deg) o (s, 0, 0) o (0.2, 0, 0) with s = t: (1, 0.2 + s, 90 deg)
    bag = write_bag(tmp_path / "tf.bag", tf=TREE_TF, static=MOUNT)
    tree = read_transforms(bag)
    assert tree.root("laser") == "map" and tree.is_moving("laser") and tree.edges["laser"].static
    sp = sensor_poses(bag, "laser", [0.0, 0.5, 1.0])
    assert sp.frame == "map" and sp.source.startswith("/tf")
    assert_poses(sp.poses, [(1.0, 0.2, HALF_PI), (1.0, 0.7, HALF_PI), (1.0, 1.2, HALF_PI)])
    in_odom = sensor_poses(bag, "laser", [1.0], source="tf", fixed_frame="odom")
    assert in_odom.frame == "odom"
    assert_poses(in_odom.poses, [(1.2, 0.0, 0.0)])
    # more than 0.1 s past the last transform: no pose
    assert not sensor_poses(bag, "laser", [1.5]).known[0]


def test_odometry_with_the_static_mount_by_hand(tmp_path: Path) -> None:
    # base at (1, 1, 90 deg) at t = 1; laser mounted 0.2 m ahead, turned 180 deg:
    # (1, 1 + 0.2, 270 deg)
    bag = write_bag(tmp_path / "odom.bag", static=[(0.0, "base_link", "laser", 0.2, 0.0, np.pi)],
                    odom=[(0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0, HALF_PI)])
    series = read_odometry(bag)
    assert (series.parent, series.child) == ("odom", "base_link")
    sp = sensor_poses(bag, "laser", [1.0])  # auto: /tf does not move, so the odometry
    assert sp.frame == "odom" and "/odom" in sp.source and "mounting" in sp.source
    assert_poses(sp.poses, [(1.0, 1.2, 1.5 * np.pi)])


def test_odometry_without_a_mount_assumes_the_laser_at_the_base(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "odom.bag", odom=[(0.0, 0.0, 0.0, 0.0), (1.0, 2.0, 0.0, 0.0)])
    sp = sensor_poses(bag, "laser", [0.5])
    assert "assumed at base_link" in sp.source
    assert_poses(sp.poses, [(1.0, 0.0, 0.0)])


def test_a_missing_mount_falls_back_to_the_moving_base(tmp_path: Path) -> None:
    # /tf moves base_link but nothing links the laser (the latched /tf_static was not recorded)
    bag = write_bag(tmp_path / "tf.bag", tf=TREE_TF)
    sp = sensor_poses(bag, "laser", [1.0])
    assert "laser assumed at base_link" in sp.source and sp.frame == "map"
    assert_poses(sp.poses, [(1.0, 1.0, HALF_PI)])


def test_auto_falls_back_to_a_still_sensor(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "static.bag", static=MOUNT)  # only the mounting: nothing moves
    sp = sensor_poses(bag, "laser", [0.0, 3.0])
    assert sp.frame == "" and "stationary" in sp.source
    np.testing.assert_array_equal(sp.poses, 0.0)


def test_bag_errors(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "tf.bag", tf=TREE_TF, static=MOUNT)
    static_only = write_bag(tmp_path / "static.bag", static=MOUNT)
    with pytest.raises(DataFormatError, match="'lidar'.*frames: base_link, laser"):
        sensor_poses(static_only, "lidar", [0.0], source="tf")
    with pytest.raises(DataFormatError, match="'/odom' is not in"):
        sensor_poses(bag, "laser", [0.0], source="odom")
    with pytest.raises(ValidationError, match="source"):
        sensor_poses(bag, "laser", [0.0], source="gps")  # type: ignore[arg-type]
    tilted = write_bag(tmp_path / "tilt.bag", static=[(0.0, "base_link", "laser", 0.0, 0.0, 0.0, np.pi / 2)])
    with pytest.raises(DataFormatError, match="base_link -> laser tilts by 90.0 deg.*planar"):
        read_transforms(tilted)
    flipped_base = write_bag(tmp_path / "flip.bag", tf=[(0.0, "odom", "base_link", 0, 0, 0, np.pi),
                                                        (1.0, "odom", "base_link", 1, 0, 0, np.pi)], static=MOUNT)
    with pytest.raises(DataFormatError, match="odom -> base_link is upside down inside the chain.*moves"):
        sensor_poses(flipped_base, "laser", [0.5])
    twice = write_bag(tmp_path / "two.bag", static=[(0.0, "base_link", "laser", 0, 0, 0),
                                                     (0.0, "mount", "laser", 0, 0, 0)])
    with pytest.raises(DataFormatError, match="two parents"):
        read_transforms(twice)
    with pytest.raises(DataFormatError, match="no such bag"):
        sensor_poses(tmp_path / "missing.bag", "laser", [0.0])


def test_a_non_finite_pose_message_is_named(tmp_path: Path) -> None:
    # A NaN in one /odom or /tf message was refused later by the pose series, naming neither
    # the bag, the topic nor the message.
    odom = write_bag(tmp_path / "nanodom.bag", odom=[(0.0, 0.0, 0.0, 0.0), (0.1, float("nan"), 0.0, 0.0),
                                                      (0.2, 0.2, 0.0, 0.0)])
    with pytest.raises(DataFormatError, match=r"/odom: message 1 \(stamp 0.100000, odom -> base_link\) in "
                                              r"nanodom.bag has a non-finite pose \(position nan"):
        read_odometry(odom)
    tf = write_bag(tmp_path / "inftf.bag", tf=[(0.0, "odom", "base_link", 0.0, 0.0, 0.0),
                                               (0.5, "odom", "base_link", float("inf"), 0.0, 0.0)], static=MOUNT)
    with pytest.raises(DataFormatError, match=r"/tf: message 1 \(stamp 0.500000, odom -> base_link\) in inftf.bag"):
        read_transforms(tf)
    with pytest.raises(DataFormatError, match="non-finite pose"):
        sensor_poses(tf, "laser", [0.25])


def test_a_simulated_bag_gives_back_the_simulator_poses(tmp_path: Path) -> None:
    from perception.simulation import Simulation, load_scenario

    frames = Simulation(load_scenario("hospital_corridor"), rng=5).run(duration=2.0)
    bag = tmp_path / "sim.bag"
    write_simulation(bag, frames)
    sp = sensor_poses(bag, frames[0].scan.frame_id, [f.stamp for f in frames])
    assert sp.frame == "map"
    assert_poses(sp.poses, np.array([f.sensor_pose for f in frames]), atol=1e-9)
    assert np.ptp(sp.poses[:, 0]) > 0.3  # the robot drives
    # /odom carries the simulated odometry of the laser itself (no mounting), drift included
    od = sensor_poses(bag, frames[0].scan.frame_id, [f.stamp for f in frames], source="odom")
    assert od.frame == "odom" and od.source == "/odom, laser in odom"
    assert_poses(od.poses, np.array([f.odom_pose for f in frames]), atol=1e-9)
    assert np.abs(od.poses - sp.poses).max() > 1e-4  # it is not the true pose


def test_an_upside_down_laser_by_hand(tmp_path: Path) -> None:
    # base_link at (s, 0, 0) in odom at t = s; the laser 0.2 m ahead, turned 90 deg and rolled
    # 180 deg (under the seat). Upright, the laser frame is (s + 0.2, 0, 90 deg); its scans are
    # mirror images.
    bag = write_bag(tmp_path / "flip.bag", tf=[(0.0, "odom", "base_link", 0.0, 0.0, 0.0),
                                               (1.0, "odom", "base_link", 1.0, 0.0, 0.0)],
                    static=[(0.0, "base_link", "laser", 0.2, 0.0, HALF_PI, np.pi)])
    tree = read_transforms(bag)
    assert tree.edges["laser"].flipped and not tree.edges["base_link"].flipped
    sp = sensor_poses(bag, "laser", [0.5, 1.0])
    assert sp.mirrored and "upside down" in sp.source
    assert_poses(sp.poses, [(0.7, 0.0, HALF_PI), (1.2, 0.0, HALF_PI)])


def test_laser_scan_mirrored_by_hand() -> None:
    from perception.scan import LaserScan

    s = LaserScan(np.array([1.0, 2.0]), angle_min=0.1, angle_increment=0.5)  # beams at 0.1 and 0.6 rad
    m = s.mirrored()
    assert (m.angle_min, m.angle_increment) == (-0.1, -0.5)
    np.testing.assert_allclose(m.cartesian(), s.cartesian() * (1.0, -1.0), atol=1e-15)
    np.testing.assert_array_equal(m.mirrored().ranges, s.ranges)


def test_tracking_an_upside_down_laser_gives_the_upright_tracks(tmp_path: Path) -> None:
    # The same simulated run, recorded by an upright laser and by one rolled 180 deg (scans
    # mirrored, /tf carrying the roll): the same tracks, to the float.
    from decision.pipeline import track_bag
    from perception.simulation import Simulation, load_scenario

    frames = Simulation(load_scenario("ward_corridor"), rng=2).run(duration=3.0)
    poses = [(f.stamp, "map", "laser", *map(float, f.sensor_pose)) for f in frames]
    upright = write_bag(tmp_path / "up.bag", tf=poses, scans=[f.scan for f in frames])
    flipped = write_bag(tmp_path / "down.bag", tf=[(*p, np.pi) for p in poses],
                        scans=[f.scan.mirrored() for f in frames])
    out = {}
    for name, bag in (("up", upright), ("down", flipped)):
        summary = track_bag(bag, out_dir=tmp_path / name, target="wheelchair", animation=False, progress=False)
        assert ("upside down" in summary) == (name == "down")
        out[name] = (tmp_path / name / "tracks.jsonl").read_text()
    assert out["up"] == out["down"] and '"tracks": [[' in out["up"]


def test_a_bag_without_scans_names_what_is_missing(tmp_path: Path) -> None:
    from perception.io import scan_topic

    bag = write_bag(tmp_path / "tf_only.bag", static=MOUNT)
    with pytest.raises(DataFormatError, match="no sensor_msgs/LaserScan topic"):
        scan_topic(bag)


def test_sensor_pose_settings_are_checked(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "tf.bag", tf=TREE_TF, static=MOUNT)
    for tol in (-1.0, float("nan")):  # -1 lost the first and last stamps; NaN held a pose 1000 s on
        with pytest.raises(ValidationError, match="tolerance"):
            sensor_poses(bag, "laser", [0.5], tolerance=tol)
    with pytest.raises(ShapeError, match="stamps"):
        sensor_poses(bag, "laser", [[0.0, 0.5], [1.0, 1.5]])  # was flattened silently
    with pytest.raises(ValidationError, match="scan_frame"):
        sensor_poses(bag, None, [0.5])  # type: ignore[arg-type]



def test_gap_at_by_hand() -> None:
    s = PoseSeries("odom", "base_link", [0.0, 0.1, 0.2, 5.2, 5.3], np.zeros((5, 3)))
    np.testing.assert_allclose(s.gap_at([-1.0, 0.05, 0.1, 1.0, 5.25, 6.0]), [0.0, 0.1, 0.0, 5.0, 0.1, 0.0])
    assert PoseSeries("a", "b", [0.0, 9.0], np.zeros((2, 3)), static=True).gap_at([4.0]).tolist() == [0.0]


def test_scans_inside_an_odometry_dropout_are_said(tmp_path: Path) -> None:
    # Odometry at 10 Hz, then nothing for 3 s while the robot turns: the poses inside the gap
    # are linear guesses, and the source says how many scans have one.
    odom = [(0.1 * k, 0.0, 0.0, 0.0) for k in range(11)] + [(4.0 + 0.1 * k, 0.0, 0.0, 1.0) for k in range(5)]
    bag = write_bag(tmp_path / "gap.bag", odom=odom)
    sp = sensor_poses(bag, "base_link", [0.55, 2.0, 3.0, 4.15])
    assert "2 scans interpolated across pose gaps of up to 3.0 s" in sp.source
    assert sp.known.all()  # still interpolated: said, not dropped
    assert "gap" not in sensor_poses(bag, "base_link", [0.55, 4.15]).source


def test_a_still_robot_keeps_its_upside_down_mounting(tmp_path: Path) -> None:
    # Only /tf_static base_link -> laser, rolled by pi: a parked robot. "auto" chose a stationary
    # sensor and dropped the flip, so its tracks came out mirrored (y = +0.968 for -0.968).
    bag = write_bag(tmp_path / "parked.bag", static=[(0.0, "base_link", "laser", 0.2, 0.0, 0.0, np.pi)])
    sp = sensor_poses(bag, "laser", [0.0, 3.0])
    assert sp.frame == "" and sp.mirrored and "upside down" in sp.source
    np.testing.assert_array_equal(sp.poses, 0.0)


def test_a_transform_published_once_on_tf_holds_at_every_time(tmp_path: Path) -> None:
    # One /tf sample of base_link -> laser: every scan more than 0.1 s from it had no pose (NaN)
    # and was skipped. One sample holds at every time, as a static transform does; a one-scan
    # simulated bag keeps its map pose (frame "map", not a stationary sensor).
    once = write_bag(tmp_path / "once.bag", tf=[(0.0, "base_link", "laser", 0.2, 0.0, 0.0)])
    sp = sensor_poses(once, "laser", [0.0, 5.0, 10.0])
    assert sp.known.all()
    assert_poses(sp.poses, [(0.2, 0.0, 0.0)] * 3)
    loc = write_bag(tmp_path / "loc.bag", tf=[(0.0, "map", "laser", 1.0, 2.0, 0.5)])
    sp = sensor_poses(loc, "laser", [5.0])
    assert sp.frame == "map"
    assert_poses(sp.poses, [(1.0, 2.0, 0.5)])
    # an explicit "none" keeps an upside-down mounting too
    flip = write_bag(tmp_path / "flip.bag", static=[(0.0, "base_link", "laser", 0.2, 0.0, 0.0, np.pi)])
    assert sensor_poses(flip, "laser", [0.0], source="none").mirrored
