"""Tests of decision.avoidance (binary histogram steering, VFH+) and the closed loop of decision.world2d."""

from __future__ import annotations

import numpy as np
import pytest

from decision.avoidance import (
    BinaryHistogramController,
    HistogramGap,
    VFHPlus,
    binary_histogram,
    histogram_gaps,
)
from decision.freespace import ChairGeometry
from decision.world2d import (
    HistogramAgent,
    RangeSensor,
    VFHAgent,
    doorway_world,
    points_to_distance_map,
    random_start,
    run_closed_loop,
)
from estimation.errors import ShapeError, ValidationError
from perception.stereo import DistanceMap

INF = np.inf


def _door_map(centre: float = 0.0, width: float = 1.2, depth: float = 3.0) -> DistanceMap:
    edges = np.round(np.arange(-2.0, 2.0001, 0.1), 10)
    c = 0.5 * (edges[1:] + edges[:-1])
    d = np.where(np.abs(c - centre) < width / 2, INF, depth)
    return DistanceMap(edges, d, np.full(c.size, INF), np.ones(c.size, dtype=np.int64))


def test_binary_histogram_and_gaps_by_hand() -> None:
    depth = np.array([3.0, 3.0, INF, INF, INF, 3.0, 2.0, 5.0, 2.0])
    edges = np.arange(10) * 0.1
    assert list(binary_histogram(depth, 0.5)) == [False, False, True, True, True, False, False, True, False]
    gaps = histogram_gaps(edges, depth, 0.5)
    assert [(g.right, g.left, g.depth) for g in gaps] == [pytest.approx((0.2, 0.5, 3.0)),
                                                          pytest.approx((0.7, 0.8, 2.0))]
    assert gaps[0].width == pytest.approx(0.3) and gaps[0].centre == pytest.approx(0.35)


def test_gap_normal() -> None:
    # Frames at (3, -0.5) and (3, 0.5): the normal is straight ahead.
    np.testing.assert_allclose(HistogramGap(-0.5, 0.5, 3.0, 3.0).normal, [1.0, 0.0])
    # Frames at (3, -0.5) and (4, 0.5): the door line runs along (1, 1); its normal is (1, -1)/sqrt(2).
    np.testing.assert_allclose(HistogramGap(-0.5, 0.5, 3.0, 4.0).normal, np.array([1.0, -1.0]) / np.sqrt(2))


def test_steering_towards_the_gap_axis_by_hand() -> None:
    """Door centre (3, 0.5), axis (1, 0); chair at the origin facing +x, carrot 1 m:
    along = (p - C).n = -3, carrot point C + n (along + 1) = (1, 0.5), steering atan2(0.5, 1)."""
    ctl = BinaryHistogramController(carrot=1.0)
    cmd = ctl.command(_door_map(centre=0.5), pose=[0.0, 0.0, 0.0], goal=[10.0, 0.5])
    assert cmd.mode == "gap"
    assert cmd.steering == pytest.approx(np.arctan2(0.5, 1.0))


def test_speed_falls_with_clearance_by_hand() -> None:
    """A wall 1.0 m ahead across the whole view: no gap, steering 0 (towards the goal),
    v = v_max (1.0 - 0.5)/(1.5 - 0.5) * cos(0) = 0.5."""
    edges = np.round(np.arange(-2.0, 2.0001, 0.1), 10)
    depth = np.full(40, 1.0)
    dm = DistanceMap(edges, depth, np.full(40, INF), np.ones(40, dtype=np.int64))
    cmd = BinaryHistogramController(v_max=1.0, slow_distance=1.5).command(dm, [0.0, 0.0, 0.0], [10.0, 0.0])
    assert cmd.clearance == 1.0
    assert cmd.speed == pytest.approx(0.5)


def test_histogram_bad_input() -> None:
    with pytest.raises(ShapeError, match="edges"):
        histogram_gaps(np.arange(4), np.ones(4), 0.5)
    with pytest.raises(ValidationError, match="NaN"):
        binary_histogram(np.array([1.0, np.nan]), 0.5)
    with pytest.raises(ValidationError, match="slow_distance"):
        BinaryHistogramController(slow_distance=0.4)
    with pytest.raises(ShapeError, match="points_world"):
        VFHPlus().add_points(np.zeros((3, 3)))


def test_vfh_polar_histogram_by_hand() -> None:
    """One cell with certainty 2 whose centre is 1 m straight ahead.

    a = 1 + b R^2 = 1 + 9 = 10 (b = 1, R = 3): m = c^2 (a - b d^2) = 4 * (10 - 1) = 36,
    enlargement gamma = asin(0.5 / 1) = 30 deg: sectors at 0, +-5, ..., +-30 deg get 36.
    """
    vfh = VFHPlus(cell=0.1)
    vfh.add_points(np.array([[0.95, 0.05], [0.96, 0.04]]))  # both in cell (9, 0), centre (0.95, 0.05)
    h = vfh.polar_histogram([-0.05, 0.05, 0.0])
    expected = np.zeros(72)
    for k in range(-6, 7):
        expected[k % 72] = 36.0
    np.testing.assert_allclose(h, expected)


def test_vfh_turns_away_from_a_wall_ahead() -> None:
    vfh = VFHPlus(tau_low=10.0, tau_high=20.0)
    wall = np.stack([np.full(21, 1.5), np.linspace(-1.0, 0.3, 21)], axis=1)
    for _ in range(3):
        vfh.add_points(wall)
    cmd = vfh.command([0.0, 0.0, 0.0], [5.0, 0.0])
    assert cmd.steering > np.deg2rad(20)  # the free side is to the left


@pytest.mark.parametrize("agent_cls", [HistogramAgent, VFHAgent])
def test_closed_loop_small_sweep(agent_cls: type) -> None:
    """20 seeded runs (the benchmark runs 1000): the chair passes and keeps 0.5 m in every one."""
    rng = np.random.default_rng(123)
    chair = ChairGeometry()
    ok = 0
    for _ in range(20):
        world = doorway_world(door_width=rng.uniform(1.2, 1.5))
        res = run_closed_loop(world, agent_cls(), random_start(rng, world), rng, RangeSensor(), chair)
        ok += res.success
    assert ok == 20


def test_world_clearance_and_sensor() -> None:
    world = doorway_world(door_width=1.2, wall_x=5.0)
    # The door jamb corner (5, 0.6) is 0.6 m from the door centre line at (5, 0).
    assert world.clearance([5.0, 0.0]) == pytest.approx(0.6)
    rng = np.random.default_rng(0)
    pts = RangeSensor(dropout=0.0, sigma_d=0.0).scan(world, [2.0, 0.0, 0.0], rng)
    wall = pts[np.abs(pts[:, 1]) > 0.65]
    np.testing.assert_allclose(wall[:, 0], 3.0, atol=1e-9)  # the wall face is 3 m ahead
    dm = points_to_distance_map(pts)
    gaps = BinaryHistogramController().gaps(dm)
    assert len(gaps) == 1 and abs(gaps[0].centre) < 0.06 and abs(gaps[0].width - 1.2) < 0.11
