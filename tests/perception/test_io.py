"""Tests of perception.io against the real leg_tracker bags and bags written here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from estimation.errors import DataFormatError, ShapeError, ValidationError
from perception.io import (
    LEG_TRACKER_MSGDEFS,
    iter_scans,
    list_topics,
    read_people,
    read_pose_arrays,
    read_scans,
    read_truth_returns,
    scan_topics,
    scan_topics_of,
    write_run,
    write_simulation,
)
from perception.scan import LaserScan

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
LEG = DATA / "leg_tracker"
DEMO = LEG / "demo_stationary_simple_environment.bag"
POSITIVES = sorted((LEG / "training_scans").glob("positive_*_extracted.bag"))
NEGATIVE = LEG / "training_scans" / "negative_2.bag"

needs_data = pytest.mark.skipif(not LEG.is_dir(), reason=f"real bags not found at {LEG}")


@pytest.fixture(scope="module")
def demo_scans() -> list[LaserScan]:
    if not DEMO.exists():
        pytest.skip(f"demo bag not found at {DEMO}")
    return read_scans(DEMO)


@needs_data
def test_demo_bag_matches_its_readme(demo_scans: list[LaserScan]) -> None:
    # data/README.md: 1265 msgs, 512 beams over 179.6 deg, range_max 5.6 m, 10 Hz, 126 s.
    assert len(demo_scans) == 1265
    s = demo_scans[0]
    assert s.n_beams == 512
    assert np.rad2deg(s.angle_max - s.angle_min) == pytest.approx(179.6, abs=0.05)
    assert s.range_max == pytest.approx(5.6, abs=1e-6)
    stamps = np.array([x.stamp for x in demo_scans])
    assert np.all(np.diff(stamps) > 0)
    assert np.median(np.diff(stamps)) == pytest.approx(0.1, abs=0.005)
    assert stamps[-1] - stamps[0] == pytest.approx(126.0, abs=0.1)
    # Walls within 5.6 m return, open directions do not: every scan has both kinds of beam.
    frac = np.array([x.valid.mean() for x in demo_scans])
    assert np.all((frac > 0.0) & (frac < 1.0))


@needs_data
def test_demo_bag_noise_agrees_with_the_urg_preset(demo_scans: list[LaserScan]) -> None:
    # The demo robot stands still: beams on static walls (valid in > 97 % of scans) should
    # spread by the URG-04LX preset's sigma; a robust sigma (1.4826 MAD) ignores passers-by.
    from perception.scan import urg04lx

    r = np.array([s.ranges for s in demo_scans])
    v = np.array([s.valid for s in demo_scans])
    static = np.flatnonzero(v.mean(axis=0) > 0.97)
    assert static.size > 50
    med = np.array([np.median(r[v[:, i], i]) for i in static])
    mad = np.array([1.4826 * np.median(np.abs(r[v[:, i], i] - m)) for i, m in zip(static, med, strict=True)])
    nz = urg04lx().noise
    model = np.hypot(nz.sigma, nz.sigma_rel * med)
    ratio = np.median(mad) / np.median(model)
    assert 1 / 1.5 < ratio < 1.5
    # Returns come in 1 mm steps, as the preset quantises.
    q = r[v] * 1000
    np.testing.assert_allclose(q, np.round(q), atol=1e-3)
    # Dropouts on those beams: within a factor 2 of the preset's 0.5 %.
    assert 0.5 * nz.dropout < 1 - v[:, static].mean() < 2 * nz.dropout


@needs_data
@pytest.mark.parametrize("bag", POSITIVES, ids=lambda p: p.name)
def test_positive_bags_have_scans_and_leg_positions(bag: Path) -> None:
    scans = read_scans(bag, "/training_scan")
    legs = read_pose_arrays(bag, "/leg_cluster_positions")
    assert len(scans) == len(legs) > 0
    for scan, (_, poses) in zip(scans, legs, strict=True):
        assert poses.ndim == 2 and poses.shape[1] == 3
        # Each leg position lies on the scan: some return within 0.15 m of it (a leg radius).
        pts = scan.cartesian()
        for x, y, _ in poses:
            assert np.min(np.hypot(pts[:, 0] - x, pts[:, 1] - y)) < 0.15


@needs_data
def test_all_positive_bags_give_the_readme_counts() -> None:
    # README: 1204 scans with the positions of 1852 leg clusters over the six bags.
    n_scans = sum(len(read_pose_arrays(b, "/leg_cluster_positions")) for b in POSITIVES)
    n_legs = sum(
        sum(len(p) for _, p in read_pose_arrays(b, "/leg_cluster_positions")) for b in POSITIVES
    )
    assert (n_scans, n_legs) == (1204, 1852)


@needs_data
def test_negative_bag_three_scanners() -> None:
    topics = list_topics(NEGATIVE)
    assert set(topics) == {"/left_scan", "/rear_scan", "/right_scan"}
    counts = {t: sum(1 for _ in iter_scans(NEGATIVE, t)) for t in topics}
    # README: ~435 each.
    assert all(430 <= c <= 440 for c in counts.values())


@needs_data
def test_missing_topic_lists_topics_present() -> None:
    with pytest.raises(DataFormatError, match=r"'/scan'.*/left_scan.*/rear_scan.*/right_scan"):
        read_scans(NEGATIVE, "/scan")


@needs_data
def test_topic_of_another_type_is_refused() -> None:
    with pytest.raises(DataFormatError, match="PoseArray"):
        read_scans(POSITIVES[0], "/leg_cluster_positions")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="no such bag"):
        read_scans(tmp_path / "nope.bag")


def test_not_a_bag(tmp_path: Path) -> None:
    p = tmp_path / "text.bag"
    p.write_text("hello\n")
    with pytest.raises(DataFormatError, match="not a readable"):
        read_scans(p)


@needs_data
def test_truncated_bag(tmp_path: Path) -> None:
    p = tmp_path / "half.bag"
    p.write_bytes(DEMO.read_bytes()[:1_000_000])
    with pytest.raises(DataFormatError, match="truncated"):
        read_scans(p)


def _scans(k: int, rng: np.random.Generator) -> list[LaserScan]:
    out = []
    for i in range(k):
        r = rng.uniform(0.1, 8.0, 181).astype(np.float32).astype(float)
        r[rng.integers(0, 181, 5)] = np.inf
        out.append(LaserScan(r, angle_min=-np.pi / 2, angle_increment=np.deg2rad(1.0),
                             range_min=0.01, range_max=8.0, stamp=100.0 + i / 9.0,
                             frame_id="laser", scan_time=1 / 9))
    return out


def test_written_run_reads_back_identically(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    scans = _scans(6, rng)
    truth = [rng.uniform(-3, 3, (i % 3, 3)) for i in range(6)]
    for t in truth:
        t[:, 2] = rng.uniform(-np.pi, np.pi, len(t))
    poses = [np.array([0.1 * i, 0.0, 0.05 * i]) for i in range(6)]
    path = tmp_path / "run.bag"
    write_run(path, scans, {"/wheelchairs": truth}, sensor_poses=poses)
    assert list_topics(path) == {
        "/scan": "sensor_msgs/msg/LaserScan",
        "/wheelchairs": "geometry_msgs/msg/PoseArray",
        "/tf": "tf2_msgs/msg/TFMessage",
    }
    back = read_scans(path)
    assert len(back) == len(scans)
    for a, b in zip(scans, back, strict=True):
        # The ranges were made float32-representable, so float32 storage is exact.
        np.testing.assert_array_equal(a.ranges, b.ranges)
        assert round(a.stamp * 1e9) == round(b.stamp * 1e9)
        # angle fields are float32 in the message: equal to float32 precision.
        assert b.angle_min == pytest.approx(a.angle_min, abs=1e-7)
        assert b.angle_increment == pytest.approx(a.angle_increment, rel=1e-7)
        assert (b.range_min, b.range_max, b.frame_id) == pytest.approx((0.01, 8.0, "laser"))
    gt = read_pose_arrays(path, "/wheelchairs")
    for (stamp, p), want, scan in zip(gt, truth, scans, strict=True):
        assert round(stamp * 1e9) == round(scan.stamp * 1e9)
        assert p.shape == want.shape
        np.testing.assert_allclose(p, want, atol=1e-12)


def test_write_run_refuses_bad_input(tmp_path: Path) -> None:
    scans = _scans(2, np.random.default_rng(0))
    with pytest.raises(ValidationError, match="scans"):
        write_run(tmp_path / "a.bag", [])
    with pytest.raises(ValidationError, match=r"ground_truth\['/w'\]: expected 2"):
        write_run(tmp_path / "b.bag", scans, {"/w": [np.zeros((0, 3))]})
    with pytest.raises(ShapeError, match=r"expected shape \(n, 3\)"):
        write_run(tmp_path / "c.bag", scans, {"/w": [np.zeros((1, 2)), np.zeros((1, 2))]})
    (tmp_path / "d.bag").write_bytes(b"")
    with pytest.raises(ValidationError, match="exists"):
        write_run(tmp_path / "d.bag", scans)


def test_leg_tracker_people_messages(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    for name, text in LEG_TRACKER_MSGDEFS.items():
        store.register(get_types_from_msg(text, name))
    T = store.types
    yaw = 0.5
    person = T["leg_tracker/msg/Person"](
        pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=1.5, y=-0.5, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2)),
        ),
        id=7,
    )
    header = T["std_msgs/msg/Header"](
        seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=12, nanosec=500_000_000), frame_id="map")
    msg = T["leg_tracker/msg/PersonArray"](header=header, people=[person])
    path = tmp_path / "people.bag"
    with Writer(path) as w:
        c = w.add_connection("/people_tracked", "leg_tracker/msg/PersonArray", typestore=store)
        w.write(c, 12_500_000_000, store.serialize_ros1(msg, "leg_tracker/msg/PersonArray"))
    [(stamp, people)] = read_people(path)
    assert stamp == 12.5
    assert (people[0].id, people[0].x, people[0].y) == (7, 1.5, -0.5)
    assert people[0].yaw == pytest.approx(yaw, abs=1e-12)

    # leg_tracker's /detected_leg_clusters: LegArray of positions with a confidence.
    leg = T["leg_tracker/msg/Leg"](position=T["geometry_msgs/msg/Point"](x=2.0, y=0.25, z=0.0),
                                   confidence=0.75)
    legs = T["leg_tracker/msg/LegArray"](header=header, legs=[leg])
    path2 = tmp_path / "legs.bag"
    with Writer(path2) as w:
        c = w.add_connection("/detected_leg_clusters", "leg_tracker/msg/LegArray", typestore=store)
        w.write(c, 12_500_000_000, store.serialize_ros1(legs, "leg_tracker/msg/LegArray"))
    [(_, found)] = read_people(path2, "/detected_leg_clusters")
    assert (found[0].id, found[0].x, found[0].y, found[0].confidence) == (-1, 2.0, 0.25, 0.75)


def test_simulated_run_to_bag_and_back(tmp_path: Path) -> None:
    from perception.simulation import Simulation, load_scenario

    frames = Simulation(load_scenario("room_a"), rng=0).run(duration=1.0)
    path = tmp_path / "sim.bag"
    topics = write_simulation(path, frames)
    back = read_scans(path)
    assert len(back) == len(frames) == 9
    for f, b in zip(frames, back, strict=True):
        # float32 storage: the read ranges are the written ones rounded to float32.
        np.testing.assert_array_equal(b.ranges, f.scan.ranges.astype(np.float32))
    chairs = read_pose_arrays(path, topics["wheelchair"])
    for f, (_, poses) in zip(frames, chairs, strict=True):
        want = [(o.x, o.y, o.heading) for o in f.objects if o.cls == "wheelchair"]
        np.testing.assert_allclose(poses, np.array(want).reshape(-1, 3), atol=1e-12)


@pytest.mark.parametrize("storage", ["SQLITE3", "MCAP"])
def test_ros2_bags_are_read_too(tmp_path: Path, storage: str) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    ranges = np.array([1.0, 2.5, np.inf, 0.0], dtype=np.float32)
    msg = T["sensor_msgs/msg/LaserScan"](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=3, nanosec=250_000_000), frame_id="base"),
        angle_min=-0.1, angle_max=0.2, angle_increment=0.1, time_increment=0.0, scan_time=0.1,
        range_min=0.05, range_max=10.0, ranges=ranges, intensities=np.zeros(0, np.float32))
    path = tmp_path / "ros2bag"
    with Writer(path, version=9, storage_plugin=getattr(StoragePlugin, storage)) as w:
        c = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        w.write(c, 3_250_000_000, store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
    [scan] = read_scans(path)
    assert scan.stamp == 3.25 and scan.frame_id == "base"
    np.testing.assert_array_equal(scan.ranges, ranges.astype(float))
    # 0 and inf mean no return.
    np.testing.assert_array_equal(scan.valid, [True, True, False, False])


def test_ros2_bags_without_message_definitions_are_read(tmp_path: Path) -> None:
    # `ros2 bag record` on Foxy-Humble writes sqlite3 bags (metadata version 5) that hold no message
    # definitions; rosbags then needs a default type store, and without one such a bag was refused as
    # "damaged or truncated". Built here from a version-8 bag, as such a recorder would write it.
    import sqlite3

    import yaml
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    msg = T["sensor_msgs/msg/LaserScan"](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=3, nanosec=250_000_000), frame_id="base"),
        angle_min=-0.1, angle_max=0.2, angle_increment=0.1, time_increment=0.0, scan_time=0.1,
        range_min=0.05, range_max=10.0, ranges=np.array([1.0, 2.5, np.inf, 0.0], np.float32),
        intensities=np.zeros(0, np.float32))
    src, dst = tmp_path / "v8", tmp_path / "humble"
    with Writer(src, version=8) as w:
        c = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        w.write(c, 3_250_000_000, store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
    dst.mkdir()
    old = sqlite3.connect(src / "v8.db3")
    new = sqlite3.connect(dst / "humble.db3")
    new.executescript(
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);"
        "INSERT INTO schema VALUES (3, 'humble');"
        "CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, metadata TEXT NOT NULL);"
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
        "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);"
        "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, "
        "data BLOB NOT NULL);")
    for row in old.execute("select id, name, type, serialization_format, offered_qos_profiles from topics"):
        new.execute("insert into topics values (?,?,?,?,?)", row)
    for row in old.execute("select id, topic_id, timestamp, data from messages"):
        new.execute("insert into messages values (?,?,?,?)", row)
    new.commit()
    new.close()
    old.close()
    meta = yaml.safe_load((src / "metadata.yaml").read_text().replace("v8.db3", "humble.db3"))
    info = meta["rosbag2_bagfile_information"]
    info["version"] = 5
    info.pop("ros_distro", None)
    info.pop("custom_data", None)
    for t in info["topics_with_message_count"]:
        t["topic_metadata"].pop("type_description_hash", None)
    (dst / "metadata.yaml").write_text(yaml.safe_dump(meta))
    [scan] = read_scans(dst)
    assert scan.stamp == 3.25 and scan.frame_id == "base"
    np.testing.assert_array_equal(scan.ranges, [1.0, 2.5, np.inf, 0.0])


@needs_data
def test_scan_topic_default_and_choice(tmp_path: Path) -> None:
    from perception.io import scan_topic

    assert scan_topic(DEMO) == "/scan"
    assert scan_topic(POSITIVES[0]) == "/training_scan"  # the only LaserScan topic
    assert scan_topic(NEGATIVE, "/rear_scan") == "/rear_scan"
    with pytest.raises(DataFormatError, match=r"several LaserScan topics \(/left_scan, /rear_scan, /right_scan\)"):
        scan_topic(NEGATIVE)
    only_truth = tmp_path / "truth.bag"
    write_run(only_truth, [LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1)], scan_topic="/front")
    assert scan_topic(only_truth) == "/front"


@pytest.mark.skipif(not (DATA / "leg_tracker").is_dir(), reason="../shared/data/leg_tracker absent")
def test_scan_topics_lists_and_filters_the_laserscan_topics() -> None:
    neg = DATA / "leg_tracker" / "training_scans" / "negative_2.bag"
    # negative_2.bag has three LaserScan topics (README of the data folder) and nothing else to read.
    assert sorted(scan_topics(neg)) == ["/left_scan", "/rear_scan", "/right_scan"]
    assert scan_topics(neg, ["/rear_scan", "/scan"]) == ["/rear_scan"]
    with pytest.raises(DataFormatError, match="/scan.*left_scan"):
        scan_topics(neg, ["/scan"])


def test_scan_topics_of_refuses_a_topic_that_no_bag_has(tmp_path: Path) -> None:
    # Two hand-made bags with different scanners: a topic missing from one bag is fine, a topic in
    # neither (a typo) raised nothing before and its scans were silently absent from the counts.
    front, rear = tmp_path / "front.bag", tmp_path / "rear.bag"
    write_run(front, [LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1)], scan_topic="/front")
    write_run(rear, [LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1)], scan_topic="/rear")
    assert scan_topics_of([front, rear], ["/front", "/rear"]) == [["/front"], ["/rear"]]
    assert scan_topics_of([front, rear]) == [["/front"], ["/rear"]]
    with pytest.raises(DataFormatError, match=r"topics: \['/frnt'\] is no LaserScan topic of any of the 2 bags"):
        scan_topics_of([front, rear], ["/front", "/rear", "/frnt"])
    with pytest.raises(DataFormatError, match="rear.bag has no sensor_msgs/LaserScan topic among"):
        scan_topics_of([front, rear], ["/front"])


def _write_scan_messages(path: Path, messages: list[dict]) -> None:
    """A ROS1 bag of LaserScan messages: 201 beams over [-1, 1] rad, fields overridden per message."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    t = store.types
    with Writer(path) as w:
        conn = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for k, fields in enumerate(messages):
            d = dict(angle_min=-1.0, angle_max=1.0, angle_increment=0.01, time_increment=0.0, scan_time=0.1,
                     range_min=0.1, range_max=10.0, ranges=np.full(201, 2.0, np.float32),
                     intensities=np.zeros(0, np.float32))
            d.update(fields)
            header = t["std_msgs/msg/Header"](seq=k, stamp=t["builtin_interfaces/msg/Time"](sec=1 + k, nanosec=0),
                                              frame_id="laser")
            msg = t["sensor_msgs/msg/LaserScan"](header=header, **d)
            w.write(conn, (1 + k) * 10**9, store.serialize_ros1(msg, "sensor_msgs/msg/LaserScan"))


def test_a_message_that_is_no_scan_is_named_or_skipped(tmp_path: Path) -> None:
    bag = tmp_path / "bad.bag"
    _write_scan_messages(bag, [{}, {"ranges": np.zeros(0, np.float32)}, {"intensities": np.ones(5, np.float32)}, {}])
    # By default the first bad message stops the read, named by its index and stamp.
    with pytest.raises(DataFormatError, match=r"bad.bag, /scan message 1 \(stamp 2.000 s\).*ranges"):
        read_scans(bag)
    # skip_invalid keeps every good scan, in order, and says what it dropped.
    with pytest.warns(UserWarning, match=r"skipped 2 invalid scan message\(s\).*message 1"):
        scans = list(iter_scans(bag, skip_invalid=True))
    assert [s.stamp for s in scans] == [1.0, 4.0] and all(s.n_beams == 201 for s in scans)
    # A caller's list takes the reasons instead of the warning.
    import warnings

    reasons: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = list(iter_scans(bag, skip_invalid=True, skipped=reasons))
    assert [s.stamp for s in again] == [1.0, 4.0]
    assert len(reasons) == 2 and "message 1" in reasons[0] and "intensities" in reasons[1]


def test_the_command_line_skips_invalid_messages_when_asked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from decision.cli import main

    bag = tmp_path / "bad.bag"
    _write_scan_messages(bag, [{}, {"intensities": np.ones(5, np.float32)}, {}, {}])
    out = tmp_path / "out"
    # Without the flag the message is named, and so is the flag.
    assert main(["track", str(bag), "--out", str(out), "--no-animation", "--quiet"]) == 2
    assert "--skip-invalid" in capsys.readouterr().err
    assert main(["track", str(bag), "--out", str(out), "--no-animation", "--quiet", "--skip-invalid"]) == 0
    said = capsys.readouterr().out
    assert "3 scans over 3.0 s" in said and "skipped 1 messages that are no valid scan" in said
    assert len((out / "tracks.jsonl").read_text().splitlines()) == 3
    assert main(["evaluate", "--wheelchair-free", str(bag), "--quiet", "--skip-invalid"]) == 0
    assert "in 3 scans" in (said := capsys.readouterr().out) and "skipped 1 invalid messages" in said


def test_a_header_fan_that_disagrees_with_the_beams_warns(tmp_path: Path) -> None:
    bag = tmp_path / "fan.bag"
    _write_scan_messages(bag, [{"angle_max": 3.0}, {"angle_max": 3.0}])
    with pytest.warns(UserWarning, match="angle_max 3 rad") as record:
        scans = read_scans(bag)
    assert len(scans) == 2 and scans[0].angle_max == pytest.approx(1.0)
    assert sum("angle_max" in str(w.message) for w in record) == 1  # once per read, not per message


def test_odometry_carries_the_twist_in_the_child_frame(tmp_path: Path) -> None:
    # A sensor driving along its heading of 90 deg at 0.3 m/s while turning at 0.1 rad/s:
    # in the child frame the linear twist is (0.3, 0) by central differences of the
    # straight-line part, the angular 0.1 rad/s (it was always zero).
    from rosbags.highlevel import AnyReader

    from perception.io import write_run
    from perception.scan import LaserScan

    stamps = np.arange(6) * 0.1
    poses = [(0.0, 0.3 * t, np.pi / 2 + 0.1 * t) for t in stamps]
    scans = [LaserScan(np.full(11, 2.0), -0.5, 0.1, stamp=float(t)) for t in stamps]
    bag = tmp_path / "odom.bag"
    write_run(bag, scans, odom_poses=poses)
    with AnyReader([bag]) as r:
        msgs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(
            connections=[c for c in r.connections if c.topic == "/odom"])]
    tw = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z] for m in msgs])
    # v_child = R(phi)^T (0, 0.3): at phi = 90 deg + 0.1 t, x = 0.3 cos(0.1 t), y = -0.3 sin(0.1 t)
    phi = 0.1 * stamps
    np.testing.assert_allclose(tw[:, 0], 0.3 * np.cos(phi), atol=1e-9)
    np.testing.assert_allclose(tw[:, 1], -0.3 * np.sin(phi), atol=1e-9)
    np.testing.assert_allclose(tw[:, 2], 0.1, atol=1e-9)


def test_write_run_checks_truth_returns(tmp_path: Path) -> None:
    scans = [LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1, stamp=float(k)) for k in range(2)]
    truth = {"/gt/wheelchair": [np.zeros((1, 3)), np.zeros((1, 3))]}
    cases = [
        ({"/gt/wheelchar": [[3], [3]]}, ValidationError, "is no topic of ground_truth"),  # a typo
        ({"/gt/wheelchair": [[3]]}, ValidationError, "expected 2 count arrays, got 1"),
        ({"/gt/wheelchair": [[3], [-1]]}, ValidationError, r"expected counts in \[0, 2\^32\)"),
        ({"/gt/wheelchair": [[3], [2**32 + 5]]}, ValidationError, "2\\^32"),  # was written as 5
        ({"/gt/wheelchair": [[3], [np.inf]]}, ValidationError, "2\\^32"),  # was written as 0
        ({"/gt/wheelchair": [[3], [2.7]]}, ValidationError, "expected whole counts"),
    ]
    for k, (returns, error, match) in enumerate(cases):
        path = tmp_path / f"r{k}.bag"
        with pytest.raises(error, match=match):
            write_run(path, scans, truth, truth_returns=returns)
        assert not path.exists()
    write_run(tmp_path / "ok.bag", scans, truth, truth_returns={"/gt/wheelchair": [[3], [4.0]]})
    assert [int(n[0]) for _, n in read_truth_returns(tmp_path / "ok.bag", "/gt/wheelchair/returns")] == [3, 4]
