"""Review round eight: scoring bags without poses, topics of two lasers, the CLI on a disk that
cannot be written, and bags written under a name no reader takes."""

from __future__ import annotations

import errno
from pathlib import Path

import numpy as np
import pytest

from decision import cli
from decision.pipeline import score_bag, track_bag
from estimation.errors import DataFormatError, ValidationError
from estimation.tracking import HeadingModel, TrackWriter
from perception.io import write_run
from perception.scan import LaserScan

N_BEAMS = 181


def _scan(stamp: float, rng: float, frame_id: str = "laser") -> LaserScan:
    r = np.full(N_BEAMS, np.inf)
    r[89:92] = rng
    return LaserScan(r, angle_min=-np.pi / 2, angle_increment=np.pi / 180, range_max=8.0, stamp=stamp,
                     frame_id=frame_id)


def _tracks(tmp_path: Path) -> Path:
    """One track at sensor (1.0, 0) in each of the three scans: where the chair is."""
    path = tmp_path / "t.jsonl"
    with TrackWriter(path, label="wheelchair") as w:
        for k in range(3):
            w.write_arrays(0.1 * k, [1], [[1.0, 0.0]])
    return path


def test_score_bag_refuses_truth_in_a_frame_no_pose_reaches(tmp_path: Path) -> None:
    # The sensor stands at map (1.5, 0) looking along x; the chair at map (2.5, 0) is 1 m ahead.
    # Without /tf or /odom the truth was taken as sensor coordinates: 1.5 m off, every scan a
    # miss and a false positive, MOTA -1, no word.
    bag = tmp_path / "no_poses.bag"
    truth = {"/ground_truth/wheelchair": [np.array([[2.5, 0.0, 0.0]])] * 3}
    write_run(bag, [_scan(0.1 * k, 1.0) for k in range(3)], truth)
    with pytest.raises(DataFormatError, match=r"truth is in frame 'map' and the scans in 'laser'.*--poses none"):
        score_bag(_tracks(tmp_path), bag)
    # asked for explicitly, the scanner is taken at the origin of map: the chair would stand
    # 2.5 m ahead, where no beam returns (hidden: a don't-care), and the track 1.5 m from it is a
    # false positive in each of the 3 scans
    r = score_bag(_tracks(tmp_path), bag, pose_source="none")
    assert (r.n_matches, r.n_misses, r.n_false_positives, r.n_objects) == (0, 0, 3, 0)


def test_track_bag_notes_a_score_it_cannot_make_after_writing_the_tracks(tmp_path: Path) -> None:
    bag = tmp_path / "no_poses.bag"
    truth = {"/ground_truth/wheelchair": [np.array([[2.5, 0.0, 0.0]])] * 3}
    write_run(bag, [_scan(0.1 * k, 1.0) for k in range(3)], truth)
    out = tmp_path / "out"
    summary = track_bag(bag, out_dir=out, target="wheelchair", animation=False, progress=False)
    assert "not scored against /ground_truth/wheelchair" in summary and "--poses none" in summary
    assert (out / "tracks.jsonl").read_text().count("\n") == 3


def test_a_topic_of_two_lasers_is_refused(tmp_path: Path) -> None:
    # a front and a rear laser on one topic were all tracked in the first scan's frame
    bag = tmp_path / "two.bag"
    write_run(bag, [_scan(0.0, 1.0, "front_laser"), _scan(0.1, 1.0, "rear_laser"), _scan(0.2, 1.0, "front_laser")])
    with pytest.raises(DataFormatError, match=r"holds scans of 2 frames \['front_laser', 'rear_laser'\]"):
        track_bag(bag, out_dir=tmp_path / "o", target="wheelchair", animation=False, progress=False)


def test_write_run_refuses_a_name_no_reader_takes(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match=r"path: expected a file name ending in \.bag.*'noext'"):
        write_run(tmp_path / "noext", [_scan(0.0, 1.0)])
    assert not (tmp_path / "noext").exists()


def test_the_cli_reports_a_disk_it_cannot_write_in_one_line(monkeypatch: pytest.MonkeyPatch,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    import decision.pipeline as pipeline

    def read_only(*args: object, **kwargs: object) -> Path:
        raise OSError(errno.EROFS, "Read-only file system", "rofs/x.bag")

    monkeypatch.setattr(pipeline, "simulate_to_bag", read_only)
    code = cli.main(["simulate", "rofs/x.bag", "--duration", "1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Read-only file system: 'rofs/x.bag'" in err
    assert "Traceback" not in err


def test_heading_model_refuses_a_transposed_confusion() -> None:
    # P(reported | true) with the truth along the columns (what confusion_table and
    # LaserDetector.orientation_confusion give): its columns sum to 1, its rows not
    rows_truth = np.full((6, 6), 0.02) + 0.88 * np.eye(6)  # each row 0.9 + 5 * 0.02 = 1
    rows_truth[0] = [0.5, 0.5, 0.0, 0.0, 0.0, 0.0]  # front read as right45 half the time
    conf = rows_truth.T  # columns sum to 1; row 1 to 0.5 + 0.9 + 4 * 0.02 = 1.48
    assert np.allclose(conf.sum(axis=0), 1.0) and conf.sum(axis=1)[1] == pytest.approx(1.48)
    with pytest.raises(ValidationError, match="confusion: expected rows = true class.*pass its transpose"):
        HeadingModel(confusion=conf)
    assert HeadingModel(confusion=rows_truth).confusion.matrix[1][0] == pytest.approx(0.5)  # P(right45 | front)
    HeadingModel(confusion=100 * conf)  # counts: rows of any sum


def test_the_freespace_command_says_one_pair_is_one_frame_repeated(monkeypatch: pytest.MonkeyPatch,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    # "P_av(w=FS)=0.976 after 5 frame(s)" read as five frames of evidence; it is one pair's, fed 5 times
    import decision.pipeline as pipeline

    monkeypatch.setattr(pipeline, "freespace_from_files", lambda *a, **k: "passable: ... after 5 frame(s)")
    assert cli.main(["freespace", "l.png", "r.png"]) == 0
    out = capsys.readouterr().out
    assert "one image pair" in out and "not that many frames" in out


def test_score_names_a_target_without_a_default_radius(tmp_path: Path) -> None:
    bag = tmp_path / "b.bag"
    write_run(bag, [_scan(0.1 * k, 1.0) for k in range(3)], {"/ground_truth/foo": [np.zeros((1, 3))] * 3},
              sensor_poses=[(0.0, 0.0, 0.0)] * 3)
    path = tmp_path / "t.jsonl"
    with TrackWriter(path, label="foo") as w:
        w.write_arrays(0.0, [1], [[1.0, 0.0]])
    with pytest.raises(ValidationError, match="target: 'foo' has no default visibility radius.*misspelt"):
        score_bag(path, bag, "foo")


def test_track_with_poses_none_scores_as_asked(tmp_path: Path) -> None:
    # --poses none on a bag without poses: the score was refused with advice to pass --poses none
    bag = tmp_path / "no_poses.bag"
    truth = {"/ground_truth/wheelchair": [np.array([[2.5, 0.0, 0.0]])] * 3}
    write_run(bag, [_scan(0.1 * k, 1.0) for k in range(3)], truth)
    summary = track_bag(bag, out_dir=tmp_path / "o", target="wheelchair", animation=False, progress=False,
                        pose_source="none")
    assert "against /ground_truth/wheelchair" in summary and "not scored" not in summary
