"""Scoring a track file against a bag's ground truth, and tracking a bag in the fixed frame of its /tf."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from decision.cli import main
from decision.pipeline import scan_visibility, score_bag, track_bag
from estimation.errors import DataFormatError, ValidationError
from estimation.tracking import TrackWriter
from perception.io import write_run
from perception.scan import LaserScan

N_BEAMS = 181  # -90 ... 90 deg in 1 deg steps: beam 90 looks straight ahead


def _scan(stamp: float, hits: dict[int, float]) -> LaserScan:
    r = np.full(N_BEAMS, np.inf)
    for beam, rng in hits.items():
        r[beam] = rng
    return LaserScan(r, angle_min=-np.pi / 2, angle_increment=np.pi / 180, range_max=8.0, stamp=stamp)


def _hand_bag(tmp_path: Path) -> Path:
    # The sensor drives along x: (0.5 k, 0, 0) in map at t = 0.1 k, k = 0, 1, 2. Chair 0 stands
    # at map (2.5, 0): sensor frame (2.5 - 0.5 k, 0), and three beams (89, 90, 91) return from
    # it. Chair 1 stands at map (2.5, 3): no beam returns from it (hidden).
    scans = [_scan(0.1 * k, {89: 2.5 - 0.5 * k, 90: 2.5 - 0.5 * k, 91: 2.5 - 0.5 * k}) for k in range(3)]
    truth = {"/ground_truth/wheelchair": [np.array([[2.5, 0.0, 0.0], [2.5, 3.0, 1.0]])] * 3}
    path = tmp_path / "hand.bag"
    write_run(path, scans, truth, sensor_poses=[(0.5 * k, 0.0, 0.0) for k in range(3)])
    return path


def _hand_tracks(tmp_path: Path) -> Path:
    """The track file of the hand cases: scan 0 ids 1, 2; scan 1 ids 1, 3; scan 2 none."""
    tracks = tmp_path / "t.jsonl"
    with TrackWriter(tracks) as w:
        w.write_arrays(0.0, [1, 2], [[2.45, 0.0], [2.5, 3.1]])
        w.write_arrays(0.1, [1, 3], [[2.0, 0.1], [-1.0, -1.0]])
        w.write_arrays(0.2, [], np.zeros((0, 2)))
    return tracks


def test_score_bag_by_hand(tmp_path: Path) -> None:
    # Tracks (sensor frame): scan 0, id 1 at 0.05 m from chair 0 and id 2 at 0.1 m from the
    # hidden chair 1 (a don't-care, not a false positive); scan 1, id 1 at 0.1 m and id 3 far
    # from everything (false positive); scan 2, nothing (a miss).
    # Visible chair-scans 3: matches 2, misses 1, FP 1, switches 0.
    # MOTA = 1 - (1 + 1) / 3 = 1/3; MOTP = (0.05 + 0.1) / 2 = 0.075.
    bag = _hand_bag(tmp_path)
    tracks = _hand_tracks(tmp_path)
    r = score_bag(tracks, bag)
    assert (r.n_matches, r.n_misses, r.n_false_positives, r.n_switches, r.n_objects) == (2, 1, 1, 0, 3)
    assert r.mota == pytest.approx(1 / 3) and r.motp == pytest.approx(0.075)
    # Within 1.8 m of the sensor only scan 2's chair (1.5 m) counts, and it is missed; the
    # far track of scan 1 (1.41 m) still counts as a false positive.
    near = score_bag(tracks, bag, max_range=1.8)
    assert (near.n_objects, near.n_misses, near.n_false_positives) == (1, 1, 1)
    # The CLI prints the same numbers.
    assert main(["score", str(tracks), str(bag)]) == 0


def test_a_scan_whose_stamp_repeats_is_scored_once(tmp_path: Path) -> None:
    # The hand bag with scan 1 recorded twice (the same stamp 0.1): track_bag drops the second
    # (a track file has one line per stamp), so score_bag must too. Scored twice, the chair of
    # scan 1 counted 4 objects, 3 matches and 2 false positives; once: as by hand above,
    # 3 objects, 2 matches, 1 miss, 1 FP.
    scans = [_scan(0.1 * k, {89: 2.5 - 0.5 * k, 90: 2.5 - 0.5 * k, 91: 2.5 - 0.5 * k}) for k in (0, 1, 1, 2)]
    truth = {"/ground_truth/wheelchair": [np.array([[2.5, 0.0, 0.0], [2.5, 3.0, 1.0]])] * 4}
    bag = tmp_path / "repeated.bag"
    write_run(bag, scans, truth, sensor_poses=[(0.5 * k, 0.0, 0.0) for k in (0, 1, 1, 2)])
    tracks = _hand_tracks(tmp_path)
    r = score_bag(tracks, bag)
    assert (r.n_frames, r.n_matches, r.n_misses, r.n_false_positives, r.n_objects) == (3, 2, 1, 1, 3)


def test_score_bag_cli_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = _hand_bag(tmp_path)
    tracks = tmp_path / "t.jsonl"
    with TrackWriter(tracks) as w:
        for k in range(3):
            w.write_arrays(0.1 * k, [4], [[2.5 - 0.5 * k, 0.0]])
    assert main(["score", str(tracks), str(bag)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("MOTA 1.000, MOTP 0.000 m over 3 scans: 3 matches, 0 misses")


def test_track_bag_scores_only_the_scans_it_tracked(tmp_path: Path) -> None:
    # The hand bag's chair is visible in all three scans; tracking two of them scores two.
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "tracks.gif").write_bytes(b"GIF89a an earlier run")  # removed: not this run's
    summary = track_bag(_hand_bag(tmp_path), out_dir=tmp_path / "o", target="wheelchair", animation=False,
                        progress=False, max_scans=2)
    assert "2 scans over" in summary and "misses of 2" in summary, summary
    assert not (tmp_path / "o" / "tracks.gif").exists()


def test_track_bag_says_when_the_leg_model_meets_coarse_scans(tmp_path: Path) -> None:
    summary = track_bag(_hand_bag(tmp_path), out_dir=tmp_path / "o", animation=False, progress=False)
    assert "trained on 0.35 deg scans" in summary and "1.00 deg" in summary


def test_track_bag_puts_scans_recorded_out_of_order_in_time_order(tmp_path: Path) -> None:
    # Header stamps 1, 1.1, 1.3, 1.2, 1.4 s, recorded at 1, 1.1, 1.2, 1.3, 1.4 s.
    from rosbags.rosbag1 import Writer

    from perception.io import _typestore

    store = _typestore()
    T = store.types
    bag = tmp_path / "late.bag"
    with Writer(bag) as w:
        c = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for rec, k in enumerate((0, 1, 3, 2, 4)):
            s = _scan(0.1 * k, {89: 2.5, 90: 2.5, 91: 2.5})
            msg = T["sensor_msgs/msg/LaserScan"](
                header=T["std_msgs/msg/Header"](seq=rec, stamp=T["builtin_interfaces/msg/Time"](
                    sec=1, nanosec=int(round(1e8 * k))), frame_id="laser"),
                angle_min=s.angle_min, angle_max=s.angle_max, angle_increment=s.angle_increment,
                time_increment=0.0, scan_time=0.0, range_min=0.0, range_max=8.0,
                ranges=np.asarray(s.ranges, dtype=np.float32), intensities=np.zeros(0, dtype=np.float32))
            w.write(c, 1_000_000_000 + rec * 100_000_000, store.serialize_ros1(msg, "sensor_msgs/msg/LaserScan"))
    summary = track_bag(bag, out_dir=tmp_path / "o", target="wheelchair", animation=False, progress=False)
    assert "1 scans recorded out of time order" in summary
    stamps = [json.loads(x)["stamp"] for x in (tmp_path / "o" / "tracks.jsonl").read_text().splitlines()]
    assert stamps == sorted(stamps) and len(stamps) == 5


def test_scan_visibility_by_hand() -> None:
    s = _scan(0.0, {90: 2.0, 91: 2.0, 89: 2.0, 10: 1.0})
    # three returns within 0.1 m of (2, 0); one return near (0.17, -0.98)
    got = scan_visibility(s, np.array([[2.0, 0.0], [0.17, -0.98], [5.0, 5.0]]), radius=0.1)
    assert got.tolist() == [True, False, False]
    assert scan_visibility(s, np.array([[0.17, -0.98]]), radius=0.1, min_returns=1).tolist() == [True]
    assert scan_visibility(s, np.zeros((0, 2)), radius=0.1).shape == (0,)


def test_score_bag_errors(tmp_path: Path) -> None:
    bag = _hand_bag(tmp_path)
    tracks = tmp_path / "t.jsonl"
    TrackWriter(tracks).close()
    with pytest.raises(ValidationError, match="target: 'bed' has no default visibility radius"):
        score_bag(tracks, bag, "bed")
    with pytest.raises(DataFormatError, match="/ground_truth/person"):
        score_bag(tracks, bag, "person")
    changing = tmp_path / "changing.bag"
    write_run(changing, [_scan(0.0, {}), _scan(0.1, {})],
              {"/ground_truth/wheelchair": [np.zeros((1, 3)), np.zeros((2, 3))]})
    with pytest.raises(DataFormatError, match="1 to 2 poses.*no ids"):
        score_bag(tracks, changing)
    assert main(["score", str(tracks), str(changing)]) == 2


def test_track_bag_follows_a_turning_robot(tmp_path: Path) -> None:
    # The robot spins on the spot at 1 rad/s for 3 s in front of a still wheelchair. In the
    # fixed frame of the bag's /tf the chair stays put: its track, written in each scan's
    # sensor frame and moved back to the map with the true sensor pose, stays within a few
    # centimetres of one place. Tracked in the sensor frame instead (poses ignored), the
    # chair sweeps round at 2.5 m/s and the track's map positions wander by decimetres.
    from perception.io import write_simulation
    from perception.poses import compose
    from perception.simulation import Scenario, Simulation

    scenario = Scenario.from_dict({
        "name": "spin", "duration": 3.0, "scanner": "lms200",
        "sensor": {"keyframes": [[0.0, 0.0, 0.0, -0.6], [3.0, 0.0, 0.0, 2.4]]},
        "objects": [{"cls": "wheelchair", "id": 1, "pose": [2.5, 0.0, np.pi]}],
    })
    frames = Simulation(scenario, rng=0).run(duration=3.0)
    bag = tmp_path / "spin.bag"
    write_simulation(bag, frames)

    def map_spread(source: str) -> tuple[float, set[int]]:
        out = tmp_path / source
        summary = track_bag(bag, out_dir=out, target="wheelchair", animation=False, progress=False,
                            pose_source=source)  # type: ignore[arg-type]
        assert "MOTA" in summary  # the bag has /ground_truth/wheelchair
        lines = [json.loads(x) for x in (out / "tracks.jsonl").read_text().splitlines()]
        assert len(lines) == len(frames)
        xy = np.array([compose(f.sensor_pose, (*line["tracks"][0][1:], 0.0))[:2]
                       for f, line in zip(frames, lines, strict=True) if line["tracks"]])
        assert len(xy) >= 20
        return float(np.hypot(*(xy - np.median(xy, axis=0)).T).max()), {t[0] for x in lines for t in x["tracks"]}

    spread_tf, ids = map_spread("auto")
    assert spread_tf < 0.06 and len(ids) == 1
    spread_none, _ = map_spread("none")
    assert spread_none > 0.3
    # On the bag's simulated odometry (which drifts) instead of /tf; scored in the truth's frame.
    summary = track_bag(bag, out_dir=tmp_path / "odom", target="wheelchair", animation=False, progress=False,
                        pose_source="odom")
    assert "sensor poses: /odom, laser in odom" in summary, summary
    r = score_bag(tmp_path / "odom" / "tracks.jsonl", bag)
    # one still chair, one track: only the scans before its confirmation may be misses
    assert (r.n_false_positives, r.n_switches) == (0, 0) and r.n_misses <= 3, r


def _lines(path: Path, *lines: str | bytes) -> Path:
    path.write_bytes(b"".join((x if isinstance(x, bytes) else x.encode()) + b"\n" for x in lines))
    return path


@pytest.mark.parametrize(("lines", "message"), [
    ((b'\xff\xfe\x00x',), r":1: expected UTF-8"),
    (('{"stamp": 0.0, "tracks": []}', b'{"stamp": 0.1, "tracks": [[1, 2.0, 1.0]]} \xe9'), r":2: expected UTF-8"),
    (('{"stamp": 0.0, "tracks": [[1, 2.0, 1.0], [1, 2.1, 1.0]]}',), r":1: tracks: id 1 appears twice"),
    (('{"stamp": 0.0, "tracks": [[1.7, 2.0, 1.0]]}',), r":1: tracks\[0\]: expected an integer id"),
    (('{"stamp": "0.0", "tracks": []}',), r":1: stamp: expected a finite number"),
    (('{"stamp": 0.0, "tracks": [[1, 2.0, 1.0, 99, "extra"]]}',), r":1: tracks\[0\]: expected \[id, x, y\] \(3 col"),
    (('{"stamp": 0.0, "tracks": []}', '', '{"stamp": 0.0, "tracks": [[1, 2.36, 1.65]]}'),
     r":3: stamp 0.0 repeats the stamp of line 1"),
    (('{"stamp": 0.0, "tracks": [[true, 2.0, 1.0]]}',), r":1: tracks\[0\]: expected an integer id"),
    (('{"stamp": 0.0, "tracks": [[1, NaN, 1.0]]}',), r":1: tracks\[0\]: expected finite x, y"),
    (('{"stamp": 0.0, "tracks": [[100000000000000000000000, 2.0, 1.0]]}',), r":1: tracks\[0\]: expected an integer"),
])
def test_malformed_track_lines_are_named(tmp_path: Path, lines, message) -> None:
    bag = _hand_bag(tmp_path)
    tracks = _lines(tmp_path / "t.jsonl", *lines)
    with pytest.raises(DataFormatError, match=r"t\.jsonl" + message):
        score_bag(tracks, bag)
    assert main(["score", str(tracks), str(bag)]) == 2


def test_track_stamps_going_back_are_a_time_order_error(tmp_path: Path) -> None:
    from estimation.errors import TimeOrderError

    tracks = _lines(tmp_path / "t.jsonl", '{"stamp": 0.1, "tracks": []}', '{"stamp": 0.0, "tracks": []}')
    with pytest.raises(TimeOrderError, match=r"t\.jsonl:2"):
        score_bag(tracks, _hand_bag(tmp_path))


def test_integral_float_ids_and_other_keys_are_accepted(tmp_path: Path) -> None:
    # Id 4.0 is track 4; an extra key is ignored. Scans at 0, 0.1, 0.2 s, chair 0 at (2.5 - 0.5 k, 0)
    # exactly: 3 matches at distance 0.
    tracks = _lines(tmp_path / "t.jsonl", *(f'{{"stamp": {0.1 * k}, "tracks": [[4.0, {2.5 - 0.5 * k}, 0.0]], '
                                            f'"note": "x"}}' for k in range(3)))
    r = score_bag(tracks, _hand_bag(tmp_path))
    assert (r.n_matches, r.n_misses, r.n_false_positives) == (3, 0, 0)


@pytest.mark.parametrize("content", [b"", b"  \n\n \t\n"])
def test_an_empty_track_file_is_an_error(tmp_path: Path, content: bytes, capsys) -> None:
    bag = _hand_bag(tmp_path)
    tracks = tmp_path / "t.jsonl"
    tracks.write_bytes(content)
    with pytest.raises(DataFormatError, match=r"t\.jsonl: holds no track lines"):
        score_bag(tracks, bag)
    assert main(["score", str(tracks), str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds no track lines" in err[0]


def test_tracks_of_another_recording_are_an_error(tmp_path: Path, capsys) -> None:
    # The hand bag's scans with truth are at 0, 0.1, 0.2 s; these lines 1000 s later, and a
    # line 0.06 s after the last scan (more than the 0.05 s tolerance), match none of them.
    bag = _hand_bag(tmp_path)
    tracks = tmp_path / "t.jsonl"
    with TrackWriter(tracks) as w:
        w.write_arrays(0.26, [1], [[1.5, 0.0]])
        for k in range(3):
            w.write_arrays(1000.0 + 0.1 * k, [1], [[2.5 - 0.5 * k, 0.0]])
    with pytest.raises(DataFormatError, match=r"t\.jsonl: no track line is within 0.05 s of a scan with truth: "
                       r"track stamps 0\.260 to 1000\.200 s \(4 lines\), scans with truth in hand\.bag "
                       r"0\.000 to 0\.200 s \(3 scans\)"):
        score_bag(tracks, bag)
    assert main(["score", str(tracks), str(bag)]) == 2
    assert "no track line is within" in capsys.readouterr().err
    # one line within the tolerance is enough to score; the scans outside the file's span
    # (0.24 +- 0.05 s holds only the scan at 0.2 s) are left out, with a warning
    with TrackWriter(tracks) as w:
        w.write_arrays(0.24, [1], [[1.5, 0.0]])
    with pytest.warns(UserWarning, match="2 of 3 scans with truth lie outside it"):
        r = score_bag(tracks, bag)
    assert (r.n_matches, r.n_misses) == (1, 0)


@pytest.mark.parametrize("radius", [-1.0, 0.0, float("nan"), float("inf")])
def test_score_radius_must_be_positive(tmp_path: Path, radius: float) -> None:
    # -1 used to act as +1 (it is squared) and 0 / nan gave MOTA nan with exit status 0.
    tracks = tmp_path / "t.jsonl"
    TrackWriter(tracks).close()
    with pytest.raises(ValidationError, match="radius: expected a finite distance > 0"):
        score_bag(tracks, _hand_bag(tmp_path), radius=radius)


def test_non_utf8_track_file_is_one_line_on_the_real_bag(tmp_path: Path, capsys) -> None:
    bag = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "leg_tracker" / \
        "demo_stationary_simple_environment.bag"
    if not bag.exists():
        pytest.skip("the leg_tracker demo bag is not here")
    tracks = _lines(tmp_path / "t.jsonl", b"\xff\xfe\x00x")
    assert main(["score", str(tracks), str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "t.jsonl:1: expected UTF-8" in err[0]


def test_track_bag_drops_scans_with_a_repeated_stamp(tmp_path: Path) -> None:
    # Stamps 0, 0.1, 0.1, 0.2: the second 0.1 is dropped; the track file stays scorable.
    scans = [_scan(t, {89: 2.5, 90: 2.5, 91: 2.5}) for t in (0.0, 0.1, 0.1, 0.2)]
    bag = tmp_path / "rep.bag"
    write_run(bag, scans)
    summary = track_bag(bag, out_dir=tmp_path / "o", target="wheelchair", animation=False, progress=False)
    assert "dropped 1 scans whose stamp repeats the one before" in summary and summary.startswith("3 scans")
    stamps = [json.loads(x)["stamp"] for x in (tmp_path / "o" / "tracks.jsonl").read_text().splitlines()]
    assert stamps == [0.0, 0.1, 0.2]


def test_a_chair_hidden_right_behind_a_wall_is_not_scored(tmp_path):
    # By hand: the wall x = 3, y in [-2.5, -0.5] covers bearings -39.8 to -9.5 deg from the
    # origin; a chair at (3.62, -1.5) spans x 3.10-4.15 and bearings -31 to -13 deg: hidden in
    # every scan, yet 0.62 m from the wall, so the radius rule saw wall returns "on" it.
    from decision.cli import main
    from perception.io import read_scans, read_truth_returns

    sc = tmp_path / "hug.yaml"
    sc.write_text(
        "name: hug\nduration: 1.0\nscanner: lms200\nsensor: {pose: [0.0, 0.0, 0.0]}\n"
        "walls:\n  - points: [[-1, -5], [7, -5], [7, 6], [-1, 6], [-1, -5]]\n"
        "  - points: [[3.0, -2.5], [3.0, -0.5]]\n"
        "objects:\n  - {cls: wheelchair, id: 1, pose: [3.62, -1.5, 0.0]}\n"
        "  - {cls: wheelchair, id: 2, pose: [3.0, 1.5, 3.14159]}\n")
    bag = tmp_path / "hug.bag"
    assert main(["simulate", str(bag), "--scenario", str(sc), "--quiet"]) == 0
    owned = np.array([n for _, n in read_truth_returns(bag, "/ground_truth/wheelchair/returns")])
    assert owned.shape == (9, 2) and (owned[:, 0] == 0).all() and (owned[:, 1] >= 3).all()
    tracks = tmp_path / "t.jsonl"
    with TrackWriter(tracks) as w:  # no tracks at all: every visible chair-scan is a miss
        for s in read_scans(bag):
            w.write_arrays(s.stamp, [], np.zeros((0, 2)))
    r = score_bag(tracks, bag, "wheelchair")
    assert (r.n_objects, r.n_misses) == (9, 9)  # the visible chair only (18 with the radius rule)


def test_a_track_file_of_another_class_is_refused(tmp_path: Path) -> None:
    # wheelsense track defaults to people, score to wheelchairs: following the README, people
    # tracks were scored against wheelchair truth (MOTA 0, no word). The file now says its class.
    bag = _hand_bag(tmp_path)
    tracks = tmp_path / "people.jsonl"
    with TrackWriter(tracks, label="person") as w:
        w.write_arrays(0.0, [1], [[2.45, 0.0]])
    assert json.loads(tracks.read_text().splitlines()[0])["label"] == "person"
    with pytest.raises(ValidationError, match="people.jsonl holds person tracks, scored against wheelchair truth"):
        score_bag(tracks, bag)
    chairs = tmp_path / "chairs.jsonl"
    with TrackWriter(chairs, label="wheelchair") as w:
        for k in range(3):
            w.write_arrays(0.1 * k, [1], [[2.5 - 0.5 * k, 0.0]])
    r = score_bag(chairs, bag)
    assert (r.n_matches, r.n_misses, r.n_false_positives) == (3, 0, 0)
    with pytest.raises(ValidationError, match="label: expected a class name"):
        TrackWriter(tmp_path / "x.jsonl", label=3)  # type: ignore[arg-type]


def test_scans_beyond_the_track_file_are_not_scored(tmp_path: Path) -> None:
    # The hand case's file without its last line (a run stopped early, `track --max-scans 2`):
    # scan 2's chair was a miss only because nothing tracked it at all. Scored over the file's
    # span, scans 0 and 1: matches 2, misses 0, FP 1 (id 3), objects 2: MOTA = 1 - 1/2.
    bag = _hand_bag(tmp_path)
    tracks = tmp_path / "short.jsonl"
    with TrackWriter(tracks) as w:
        w.write_arrays(0.0, [1, 2], [[2.45, 0.0], [2.5, 3.1]])
        w.write_arrays(0.1, [1, 3], [[2.0, 0.1], [-1.0, -1.0]])
    with pytest.warns(UserWarning, match="1 of 3 scans with truth lie outside it"):
        r = score_bag(tracks, bag)
    assert (r.n_matches, r.n_misses, r.n_false_positives, r.n_objects) == (2, 0, 1, 2)
    assert r.mota == pytest.approx(0.5)
