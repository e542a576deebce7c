"""DROW labels as real trajectories: reading, the still-robot rule, unambiguous linking."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import DataFormatError, UnknownLabelError, ValidationError
from perception.simulation.drow import (
    SCAN_RATE,
    drow_robot_moves,
    drow_tracklets,
    link_positions,
    read_drow_labels,
)

DROW = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "drow_labels"


def test_read_labels_polar_to_sensor_frame(tmp_path: Path) -> None:
    f = tmp_path / "a.bag.wc"
    f.write_text(f"10,[[2.0, {np.pi / 2}], [1.0, 0.0]]\n15,[]\n\n20,[[3.0, {-np.pi / 2}]]\n")
    frames = read_drow_labels(f)
    assert [s for s, _ in frames] == [10, 15, 20]
    np.testing.assert_allclose(frames[0][1], [[0.0, 2.0], [1.0, 0.0]], atol=1e-15)  # phi > 0: left
    assert frames[1][1].shape == (0, 2)
    np.testing.assert_allclose(frames[2][1], [[0.0, -3.0]], atol=1e-15)


@pytest.mark.parametrize("line", ["10,[[1.0]]x", "ten,[[1.0, 0.0]]", "10", "10,[[1.0, NaN]]"])
def test_read_labels_bad_lines(tmp_path: Path, line: str) -> None:
    f = tmp_path / "b.bag.wc"
    f.write_text(f"5,[]\n{line}\n")
    with pytest.raises(DataFormatError, match=r"b\.bag\.wc:2"):
        read_drow_labels(f)


def test_read_labels_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="cannot read DROW labels"):
        read_drow_labels(tmp_path / "none.wc")


def test_robot_moves(tmp_path: Path) -> None:
    still = tmp_path / "still.odom2"
    still.write_text("1,0.0,5.0,2.0,0.1\n2,0.05,5.01,2.0,0.12\n")
    moving = tmp_path / "moving.odom2"
    moving.write_text("1,0.0,5.0,2.0,0.1\n2,0.05,5.0,2.0,0.2\n")  # turns by 0.1 rad
    assert not drow_robot_moves(still)
    assert drow_robot_moves(moving)
    bad = tmp_path / "bad.odom2"
    bad.write_text("1,0.0,5.0\n")
    with pytest.raises(DataFormatError, match="seq,time,Tx,Ty,phi"):
        drow_robot_moves(bad)
    with pytest.raises(DataFormatError, match="cannot read DROW odometry"):
        drow_robot_moves(tmp_path / "none.odom2")


def test_link_two_separate_movers() -> None:
    frames = [(0.4 * k, [[0.3 * k, 0.0], [5.0, 0.2 * k]]) for k in range(5)]
    tks = link_positions(frames, gate=0.8, max_gap=0.6)
    assert len(tks) == 2
    np.testing.assert_allclose(tks[0].positions[:, 0], 0.3 * np.arange(5))
    np.testing.assert_allclose(tks[1].positions[:, 1], 0.2 * np.arange(5))


def test_link_breaks_where_ambiguous() -> None:
    # Frame 1 -> 2: from 1.0 both 1.25 and 1.75 lie within the 0.8 m gate (0.25, 0.75 m),
    # and from 2.0 too, so neither link is made there; every other link is unique
    # (0.5 m against 1.5 m, 0.35 m against 0.85 m): four tracklets of 2.
    frames = [(0.0, [[0.5, 0.0], [2.5, 0.0]]), (0.4, [[1.0, 0.0], [2.0, 0.0]]),
              (0.8, [[1.25, 0.0], [1.75, 0.0]]), (1.2, [[0.9, 0.0], [2.1, 0.0]])]
    tks = link_positions(frames, gate=0.8, max_gap=0.6)
    assert sorted(t.positions[:, 0].tolist() for t in tks) == [[0.5, 1.0], [1.25, 0.9], [1.75, 2.1], [2.5, 2.0]]
    assert link_positions(frames, gate=0.8, max_gap=0.6, min_length=3) == []


def test_link_breaks_at_a_gap_and_keeps_order() -> None:
    frames = [(0.0, [[0.0, 0.0]]), (0.4, [[0.1, 0.0]]), (1.6, [[0.2, 0.0]]), (2.0, [[0.3, 0.0]])]
    tks = link_positions(frames, gate=0.8, max_gap=0.6, source="x")
    assert [t.times.tolist() for t in tks] == [[0.0, 0.4], [1.6, 2.0]]
    assert {t.source for t in tks} == {"x"}
    # an empty frame ends every tracklet that is open
    frames[1] = (0.4, np.zeros((0, 2)))
    assert [len(t) for t in link_positions(frames, gate=0.8, max_gap=0.6)] == [2]


def test_link_bad_input() -> None:
    with pytest.raises(ValidationError, match=r"frames\[1\]: expected times after"):
        link_positions([(1.0, [[0, 0]]), (1.0, [[0, 0]])], 0.8, 0.6)
    with pytest.raises(ValidationError, match=r"frames\[0\]: expected a finite"):
        link_positions([(0.0, [[np.nan, 0]])], 0.8, 0.6)
    with pytest.raises(ValidationError, match="gate"):
        link_positions([], 0.0, 0.6)
    with pytest.raises(ValidationError, match="min_length"):
        link_positions([], 0.8, 0.6, min_length=1)


def test_drow_tracklets_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(UnknownLabelError, match="cls"):
        drow_tracklets(tmp_path, cls="bicycle")
    with pytest.raises(DataFormatError, match="no DROW label folder"):
        drow_tracklets(tmp_path / "none")
    with pytest.raises(DataFormatError, match=r"no \.wc files"):
        drow_tracklets(tmp_path)


def test_drow_tracklets_on_the_shared_labels() -> None:
    if not DROW.is_dir():
        pytest.skip(f"DROW labels not found at {DROW}")
    tks = drow_tracklets(DROW)
    assert tks
    interval = 5.0 / SCAN_RATE
    for tk in tks:
        assert len(tk) >= 4
        odom = next(DROW.rglob(tk.source + ".odom2"))
        assert not drow_robot_moves(odom)
        steps = np.diff(tk.times) / interval
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
        assert steps.max() <= 1.5
        assert np.hypot(*np.diff(tk.positions, axis=0).T).max() <= 0.8
    # a recording whose robot drives (lunch_...: odometry spans 14 m) gives none
    assert not any(tk.source.startswith("lunch_") for tk in tks)
    one = tks[0].source
    assert {tk.source for tk in drow_tracklets(DROW, recordings=[one])} == {one}


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 100_000), n_frames=st.integers(1, 12), gate=st.floats(0.1, 2.0))
def test_link_invariants(seed: int, n_frames: int, gate: float) -> None:
    # Each input position is used at most once, linked positions are within the gate and
    # consecutive frames apart, and a tracklet never takes two positions of one frame.
    rng = np.random.default_rng(seed)
    frames = [(0.4 * k, rng.uniform(0, 4, (int(rng.integers(0, 5)), 2))) for k in range(n_frames)]
    tks = link_positions(frames, gate=gate, max_gap=0.6)
    seen: set[tuple[float, float, float]] = set()
    for tk in tks:
        assert len(tk) >= 2
        np.testing.assert_allclose(np.diff(tk.times), 0.4)
        assert (np.hypot(*np.diff(tk.positions, axis=0).T) <= gate).all()
        for t, (x, y) in zip(tk.times, tk.positions, strict=True):
            key = (float(t), float(x), float(y))
            assert key not in seen
            seen.add(key)
            k = int(round(t / 0.4))
            assert any(np.array_equal(p, (x, y)) for p in frames[k][1])


def test_replay_scenes_put_each_chair_on_its_labels_and_park_it_outside() -> None:
    from benchmarks.bench_tracking import _PARKED, drow_replay_scenes
    from estimation.kalman.fitting import Tracklet
    from perception.simulation import Simulation

    a = Tracklet(10.0 + 0.4 * np.arange(6), np.column_stack([2.0 + 0.2 * np.arange(6), np.zeros(6)]), "rec_1")
    b = Tracklet(11.2 + 0.4 * np.arange(4), np.full((4, 2), [3.0, 1.0]), "rec_1")  # overlaps a: one scene
    c = Tracklet(40.0 + 0.4 * np.arange(4), np.full((4, 2), [4.0, -1.0]), "rec_1")  # 28 s later: its own
    scenes = drow_replay_scenes([a, b, c])
    assert len(scenes) == 2
    sim = Simulation(scenes[0], rng=0)
    # scene time 0 is 0.5 s before the first label
    chair_a = sim.frame(0.5 + 0.8).object(100)
    assert (chair_a.x, chair_a.y) == pytest.approx((2.4, 0.0))
    assert chair_a.heading == pytest.approx(0.0)  # moving along +x at 0.5 m/s
    assert (sim.frame(0.2).object(101).x, sim.frame(0.2).object(101).y) == _PARKED  # before b starts
    still = sim.frame(0.5 + 1.6).object(101)
    assert (still.x, still.y) == pytest.approx((3.0, 1.0))
    assert still.heading == pytest.approx(np.arctan2(-1.0, -3.0))  # never moves: faces the sensor
    end = sim.frame(scenes[0].duration).object(100)
    assert (end.x, end.y) == _PARKED  # after its last label
