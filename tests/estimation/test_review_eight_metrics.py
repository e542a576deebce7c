"""Review round eight: metrics and track files, each against a value worked by hand."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from estimation.metrics import ClearMotAccumulator, accuracy_over_time, angular_error, clear_mot, gospa, ospa
from estimation.tracking import TrackWriter, score_tracks_jsonl


def _one_track_file(tmp_path: Path) -> Path:
    """Track 1 at sensor (1, 0) at 0.0 s and 0.1 s."""
    path = tmp_path / "t.jsonl"
    with TrackWriter(path) as w:
        w.write_arrays(0.0, [1], [[1.0, 0.0]])
        w.write_arrays(0.1, [1], [[1.0, 0.0]])
    return path


def test_score_tracks_jsonl_reads_a_generator_of_truth_like_a_list(tmp_path: Path) -> None:
    # the stamp check used the generator up: nothing was scored (MOTA NaN, 0 frames)
    path = _one_track_file(tmp_path)
    truth = [(0.0, {7: (1.0, 0.0)}), (0.1, {7: (1.0, 0.0)})]
    r = score_tracks_jsonl(path, (f for f in truth))
    assert (r.mota, r.n_matches, r.n_frames, r.n_objects) == (1.0, 2, 2, 2)
    assert score_tracks_jsonl(path, truth) == r


def test_score_tracks_jsonl_refuses_dont_care_rows_that_are_not_pairs(tmp_path: Path) -> None:
    # (x, y, yaw) rows were reshaped: [[0,1,0],[0,1,0]] became (0,1), (0,0), (1,0), a made-up
    # don't-care on the track; [[3,3,0],[1,0,0]] lost the real one at (1, 0)
    path = _one_track_file(tmp_path)
    truth = [(0.0, {}), (0.1, {})]
    with pytest.raises(ShapeError, match=r"dont_care\[0\]: expected positions of shape \(k, 2\)"):
        score_tracks_jsonl(path, truth, dont_care=[np.array([[0, 1, 0], [0, 1, 0]]), []])
    # pairs work: one don't-care on the track exempts it (0 false positives), none gives 1
    assert score_tracks_jsonl(path, truth, dont_care=[[[1.0, 0.0]], [(1.0, 0.0)]]).n_false_positives == 0
    assert score_tracks_jsonl(path, truth, dont_care=[[], np.zeros((0, 2))]).n_false_positives == 2
    with pytest.raises(NonFiniteError, match=r"dont_care\[1\]"):
        score_tracks_jsonl(path, truth, dont_care=[[], [[np.nan, 0.0]]])


def test_score_tracks_jsonl_checks_its_settings_and_truth(tmp_path: Path) -> None:
    path = _one_track_file(tmp_path)
    truth = [(0.0, {7: (1.0, 0.0)}), (0.1, {7: (1.0, 0.0)})]
    for bad in (math.nan, -1.0, "0.05", True):  # NaN / -1 scored every truth as a miss
        with pytest.raises(ValidationError, match="max_time_offset: expected finite seconds >= 0"):
            score_tracks_jsonl(path, truth, max_time_offset=bad)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="max_range: expected a distance > 0"):
        score_tracks_jsonl(path, truth, max_range="4")  # type: ignore[arg-type]
    with pytest.raises(NonFiniteError, match=r"truth\[1\] stamp: expected finite seconds"):
        score_tracks_jsonl(path, [(0.0, {}), (math.nan, {})])  # was an IndexError
    with pytest.raises(ShapeError, match=r"truth\[0\]\[7\]: expected shape \(2,\)"):
        score_tracks_jsonl(path, [(0.0, {7: (1.0, 0.0, 0.3)})])  # an (x, y, yaw) pose


def _owner_change_frames(order: list[int]) -> list[tuple[list[int], np.ndarray, list[int], np.ndarray]]:
    """Chair 1 is tracked by 7; chair 1 hidden, chair 2 takes 7 over; then both are there, 7
    between them (0.3 m from each) and 8 at 1.2 m, beyond 0.75 m of chair 1."""
    pos = {1: (0.0, 0.0), 2: (0.6, 0.0)}
    third = ([o for o in order], np.array([pos[o] for o in order]), [7, 8], np.array([[0.3, 0.0], [1.2, 0.0]]))
    return [([1], np.array([[0.0, 0.0]]), [7], np.array([[0.0, 0.0]])),
            ([2], np.array([[0.6, 0.0]]), [7], np.array([[0.6, 0.0]])),
            third]


@pytest.mark.parametrize("order", [[1, 2], [2, 1]])
def test_clear_mot_keeps_a_track_with_its_latest_truth_whatever_the_order(order: list[int]) -> None:
    # Bernardin & Stiefelhagen: the last frame's correspondence (2, 7) stands, so in frame 3
    # chair 2 keeps 7 (0.3 m), chair 1 is a miss (8 is 1.2 m away) and 8 a false positive:
    # 4 objects, 3 matches, 1 miss, 1 FP, 0 switches: MOTA 1 - 2/4 = 0.5, MOTP 0.3 / 3 = 0.1.
    # Listed [1, 2], chair 1 had reclaimed 7 and chair 2 switched to 8: MOTA 0.75 (motmetrics too).
    acc = ClearMotAccumulator(0.75)
    for frame in _owner_change_frames(order):
        acc.update(*frame)
    r = acc.result()
    assert (r.n_objects, r.n_matches, r.n_misses, r.n_false_positives, r.n_switches) == (4, 3, 1, 1, 0)
    assert r.mota == pytest.approx(0.5, abs=1e-15) and r.motp == pytest.approx(0.1, abs=1e-15)


def test_clear_mot_a_hidden_chair_reclaims_its_track_when_nobody_took_it() -> None:
    # chair 1 hidden for a frame and track 7 unmatched meanwhile: 7 is still chair 1's
    acc = ClearMotAccumulator(0.75)
    acc.update([1], [[0.0, 0.0]], [7], [[0.0, 0.0]])
    acc.update([], np.zeros((0, 2)), [7], [[0.1, 0.0]])
    acc.update([1, 2], [[0.0, 0.0], [0.5, 0.0]], [7, 8], [[0.25, 0.0], [0.6, 0.0]])
    r = acc.result()
    # frame 3: chair 1 keeps 7 (0.25); chair 2 gets 8 (0.1); frame 2's track 7 was a false positive
    assert (r.n_matches, r.n_misses, r.n_false_positives, r.n_switches) == (3, 0, 1, 0)
    assert r.motp == pytest.approx(0.35 / 3, abs=1e-15)


def test_clear_mot_names_positions_of_mixed_dimension() -> None:
    with pytest.raises(ShapeError, match=r"position of 'b': expected 2 coordinates like 'a''s, got 3"):
        clear_mot([{"a": (0.0, 0.0), "b": (1.0, 0.0, 0.0)}], [{}])


def test_gospa_and_ospa_refuse_a_miss_cost_past_the_float_range() -> None:
    # c**p overflowed to a bare OverflowError (2**1100) or inf (1e200**2)
    for c, p in ((2.0, 1100.0), (1e200, 2.0)):
        with pytest.raises(ValidationError, match=r"c, p: expected c\*\*p finite"):
            gospa([[0.0, 0.0]], [[1.0, 0.0]], c=c, p=p)
        with pytest.raises(ValidationError, match=r"c, p: expected c\*\*p finite"):
            ospa([[0.0, 0.0]], [[1.0, 0.0]], c=c, p=p)
    assert gospa([[0.0, 0.0]], [[1.0, 0.0]], c=2.0, p=2.0).distance == pytest.approx(1.0)  # |1 - 0|


def test_angular_error_refuses_inf_and_passes_nan_through() -> None:
    with pytest.raises(NonFiniteError, match="a: expected finite angles"):
        angular_error(math.inf, 0.0)
    with pytest.raises(NonFiniteError, match="b: expected finite angles"):
        angular_error([0.0, 1.0], [0.0, -math.inf])
    out = angular_error([math.nan, 3.0], [0.0, -3.0])
    assert math.isnan(out[0]) and out[1] == pytest.approx(2 * math.pi - 6.0, abs=1e-15)


def test_accuracy_over_time_with_edges_between_scans_counts_every_scan_once() -> None:
    # tau as differences of stamps k / 9 - j / 9: on edges at k / 9 round-off moved samples
    # to the neighbouring bin; with edges half a scan either side each bin holds its own
    dt = 1.0 / 9.0
    j = np.repeat(np.arange(20), 30)
    k = j + np.tile(np.arange(30), 20)
    tau = k * dt - j * dt
    edges = np.arange(0.0, 3.0 + 1e-9, dt) - dt / 2
    _, _, counts = accuracy_over_time(tau, np.ones(tau.size, bool), edges)
    assert counts.tolist() == [20] * (edges.size - 1)


def test_the_benchmark_reads_the_scan_at_one_second_within_half_a_scan() -> None:
    from benchmarks.bench_tracking import DT, _at_one_second, _from_one_second

    j = np.arange(200)
    nine, ten = (j + 9) * DT - j * DT, (j + 10) * DT - j * DT
    assert _at_one_second(nine).all() and not _at_one_second(ten).any()
    assert _from_one_second(nine).all() and not _from_one_second((j + 8) * DT - j * DT).any()
    assert np.count_nonzero(nine >= 1.0) < nine.size  # the old test dropped some of them


def test_gospa_refuses_a_miss_cost_below_the_float_range() -> None:
    # 0.5**2000 underflowed to 0: a pair 0.2 m apart and a single miss both read distance 0
    with pytest.raises(ValidationError, match=r"c, p: expected c\*\*p finite and above 1e-300"):
        gospa([[0.0, 0.0]], [[0.2, 0.0]], c=0.5, p=2000.0)
