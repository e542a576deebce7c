"""Track files (JSON lines) and scoring them against ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from estimation.errors import DataFormatError, NonFiniteError, ShapeError, TimeOrderError, ValidationError
from estimation.tracking import Detection, Tracker, TrackWriter, read_tracks_jsonl, score_tracks_jsonl


def test_round_trip_and_format(tmp_path: Path) -> None:
    path = tmp_path / "tracks.jsonl"
    with TrackWriter(path) as w:
        w.write_arrays(0.0, [], np.zeros((0, 2)))
        w.write_arrays(0.1, [3, 7], [[1.0, 2.0], [3.5, -1.25]])
    lines = path.read_text().splitlines()
    assert json.loads(lines[1]) == {"stamp": 0.1, "tracks": [[3, 1.0, 2.0], [7, 3.5, -1.25]]}
    frames = list(read_tracks_jsonl(path))
    assert frames[0][0] == 0.0 and frames[0][1].size == 0
    assert frames[1][1].tolist() == [3, 7]
    np.testing.assert_allclose(frames[1][2], [[1.0, 2.0], [3.5, -1.25]])


def test_tracker_reports_written_in_the_sensor_frame(tmp_path: Path) -> None:
    # Sensor at world (1, 0) facing +y: a chair at sensor (2, 0) is world (1, 2).
    tr = Tracker(report_frame="sensor")
    path = tmp_path / "t.jsonl"
    with TrackWriter(path) as w:
        for k in range(4):
            d = Detection(0.1 * k, [2.0, 0.0], 0.0025 * np.eye(2))
            w.write(tr.step([d], 0.1 * k, sensor_pose=(1.0, 0.0, np.pi / 2)))
    np.testing.assert_allclose(tr.report(frame="world").positions, [[1.0, 2.0]], atol=1e-9)
    last = list(read_tracks_jsonl(path))[-1]
    np.testing.assert_allclose(last[2], [[2.0, 0.0]], atol=1e-4)
    with pytest.raises(ShapeError, match="frame"):
        TrackWriter(tmp_path / "x.jsonl").write(tr.report(frame="world"))


def test_score_from_file_hand_worked(tmp_path: Path) -> None:
    # Truth a at (1, 0) in three scans. Tracks: scan 0 id 1 at 0.1 m, scan 1 none,
    # scan 2 id 1 at 0.2 m plus id 2 far away (FP).
    # Matches 2, misses 1, FP 1, switches 0; MOTA = 1 - 2/3; MOTP = 0.15.
    path = tmp_path / "t.jsonl"
    with TrackWriter(path) as w:
        w.write_arrays(0.0, [1], [[1.1, 0.0]])
        w.write_arrays(0.1, [], np.zeros((0, 2)))
        w.write_arrays(0.2, [1, 2], [[1.2, 0.0], [5.0, 5.0]])
    truth = [(0.0, {"a": (1.0, 0.0)}), (0.1, {"a": (1.0, 0.0)}), (0.2, {"a": (1.0, 0.0)})]
    r = score_tracks_jsonl(path, truth)
    assert (r.n_matches, r.n_misses, r.n_false_positives, r.n_switches) == (2, 1, 1, 0)
    assert r.mota == pytest.approx(1 / 3) and r.motp == pytest.approx(0.15)
    # A truth frame with no track line within 50 ms counts as all misses.
    r2 = score_tracks_jsonl(path, [(5.0, {"a": (1.0, 0.0)})])
    assert r2.n_misses == 1
    # Frames are scored in order (switches depend on it): unsorted truth is refused.
    with pytest.raises(ValidationError, match=r"truth: expected frames sorted by stamp, frame 2"):
        score_tracks_jsonl(path, [truth[0], truth[2], truth[1]])


def test_score_from_file_with_dont_cares_and_a_range_by_hand(tmp_path: Path) -> None:
    # Truth a at (1, 0) and b at (9, 0); tracks 1 at (1, 0), 2 at (9.2, 0), 3 at (5, 5) beside a
    # hidden object at (5, 5.3).
    path = tmp_path / "t.jsonl"
    with TrackWriter(path) as w:
        w.write_arrays(0.0, [1, 2, 3], [[1.0, 0.0], [9.2, 0.0], [5.0, 5.0]])
    truth = [(0.0, {"a": (1.0, 0.0), "b": (9.0, 0.0)})]
    r = score_tracks_jsonl(path, truth)  # track 3 is a false positive
    assert (r.n_matches, r.n_misses, r.n_false_positives) == (2, 0, 1)
    r = score_tracks_jsonl(path, truth, dont_care=[[(5.0, 5.3)]])  # beside a don't-care: not one
    assert (r.n_matches, r.n_misses, r.n_false_positives) == (2, 0, 0)
    assert r.motp == pytest.approx(0.1)
    # Within 8 m: b (9 m) is a don't-care and track 2 (9.2 m) beyond the range is no FP;
    # track 3 (7.07 m) is inside and a false positive again.
    r = score_tracks_jsonl(path, truth, max_range=8.0)
    assert (r.n_objects, r.n_matches, r.n_misses, r.n_false_positives) == (1, 1, 0, 1)
    with pytest.raises(ValidationError, match="dont_care: expected 1 entries"):
        score_tracks_jsonl(path, truth, dont_care=[])
    with pytest.raises(ValidationError, match="max_range"):
        score_tracks_jsonl(path, truth, max_range=0.0)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="cannot open"):
        list(read_tracks_jsonl(tmp_path / "missing.jsonl"))
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"stamp": 0.0, "tracks": [[1, 2.0]]}\n')
    with pytest.raises(DataFormatError, match=":1:"):
        list(read_tracks_jsonl(bad))
    bad.write_text("not json\n")
    with pytest.raises(DataFormatError, match="stamp"):
        list(read_tracks_jsonl(bad))
    bad.write_text('{"stamp": 1.0, "tracks": []}\n{"stamp": 0.5, "tracks": []}\n')
    with pytest.raises(TimeOrderError, match=":2:"):
        list(read_tracks_jsonl(bad))
    bad.write_text('{"stamp": NaN, "tracks": []}\n')
    with pytest.raises(DataFormatError, match="finite"):
        list(read_tracks_jsonl(bad))
    w = TrackWriter(tmp_path / "c.jsonl")
    w.close()
    with pytest.raises(DataFormatError, match="closed"):
        w.write_arrays(0.0, [], np.zeros((0, 2)))


@pytest.mark.parametrize(("lines", "match"), [
    (['{"stamp": 0.0, "tracks": [[1, 0, 0], [1, 2, 2]]}'], "id 1 appears twice"),
    (['{"stamp": 0.0, "tracks": [[1.7, 0, 0]]}'], "integer id"),
    (['{"stamp": "0.0", "tracks": []}'], "stamp: expected a finite number"),
    (['{"stamp": 0.0, "tracks": [[1, 0, 0, 5]]}'], "3 columns"),
    (['{"stamp": 0.0, "tracks": [[true, 0, 0]]}'], "integer id"),
    (['{"stamp": 0.0, "tracks": []}', '{"stamp": 0.0, "tracks": []}'], "repeats the stamp of line 1"),
])
def test_track_lines_that_cannot_be_scored_exactly_are_refused(tmp_path: Path, lines: list[str], match: str) -> None:
    p = tmp_path / "t.jsonl"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=match):
        list(read_tracks_jsonl(p))


def test_a_track_file_that_is_not_utf8_is_named(tmp_path: Path) -> None:
    p = tmp_path / "t.jsonl"
    p.write_bytes(b'{"stamp": 0.0, "tracks": []}\n\xff\xfe\x00x\n')
    with pytest.raises(DataFormatError, match=r"t.jsonl:2: expected UTF-8"):
        list(read_tracks_jsonl(p))
    # an integral float id is the integer, and extra keys are ignored
    p.write_text('{"stamp": 0.5, "tracks": [[2.0, 1.0, -1.0]], "note": "x"}\n')
    ((stamp, ids, xy),) = list(read_tracks_jsonl(p))
    assert stamp == 0.5 and ids.tolist() == [2] and xy.tolist() == [[1.0, -1.0]]


def test_the_writer_writes_only_what_the_reader_reads(tmp_path: Path) -> None:
    path = tmp_path / "w.jsonl"
    with TrackWriter(path) as w:
        w.write_arrays(0.1, [1, 2], [[1.0, 2.0], [3.0, 4.0]])
        with pytest.raises(ValidationError, match="repeats the line before"):
            w.write_arrays(0.1, [1], [[1.0, 2.0]])  # a second scan at one stamp: one line per stamp
        with pytest.raises(TimeOrderError, match="earlier"):
            w.write_arrays(0.05, [1], [[1.0, 2.0]])
        with pytest.raises(NonFiniteError, match="xy"):
            w.write_arrays(0.2, [1], [[np.nan, 2.0]])
        with pytest.raises(ValidationError, match="twice"):
            w.write_arrays(0.2, [1, 1], [[1.0, 2.0], [3.0, 4.0]])
        with pytest.raises(ValidationError, match="integers"):
            w.write_arrays(0.2, [1.7], [[1.0, 2.0]])  # was written as id 1
        w.write_arrays(0.2, [1.0], [[1.00004, 2.0]])  # refused lines left nothing behind
    frames = list(read_tracks_jsonl(path))
    assert [f[0] for f in frames] == [0.1, 0.2] and frames[1][1].tolist() == [1]
    assert frames[1][2].tolist() == [[1.0, 2.0]]  # rounded to 0.1 mm, as documented
