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
from estimation.errors import NonFiniteError, ShapeError, ValidationError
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


def _wall_map(depth: float | list[float], edges: np.ndarray | None = None) -> DistanceMap:
    d = np.atleast_1d(np.asarray(depth, dtype=float))
    e = np.linspace(-2.0, 2.0, d.size + 1) if edges is None else edges
    return DistanceMap(e, d, np.full(d.size, INF), np.ones(d.size, dtype=np.int64))


def test_distance_map_depths_must_be_non_negative_or_plus_inf() -> None:
    # -inf used to pass as free space (free_runs treats every non-finite depth as "far"): a
    # "door" of -inf between two walls 3 m ahead. +inf stays "nothing seen".
    door = np.full(40, 3.0)
    door[14:26] = -INF
    ctl = BinaryHistogramController()
    for bad in (door, np.where(np.arange(40) == 20, -1.0, INF)):
        with pytest.raises(ValidationError, match="depth.*negative"):
            ctl.command(_wall_map(bad), [0.0, 0.0, 0.0], [10.0, 0.0])
        with pytest.raises(ValidationError, match="depth"):
            ctl.gaps(_wall_map(bad))
        with pytest.raises(ValidationError, match="depth"):
            binary_histogram(bad)
        with pytest.raises(ValidationError, match="depth"):
            histogram_gaps(np.linspace(-2, 2, 41), bad)
    open_door = np.where(np.abs(np.arange(40) - 19.5) < 6, INF, 3.0)
    assert len(ctl.gaps(_wall_map(open_door))) == 1


def test_distance_map_needs_bins_and_increasing_edges() -> None:
    ctl = BinaryHistogramController()
    # No data is not free space: an empty map is an error, not full speed.
    with pytest.raises(ShapeError, match="B >= 1"):
        ctl.command(_wall_map([]), [0.0, 0.0, 0.0], [10.0, 0.0])
    flat = np.full(40, INF)
    for edges in (np.linspace(2.0, -2.0, 41), np.zeros(41), np.r_[np.linspace(-2, 0, 21), np.linspace(0, 2, 20)]):
        with pytest.raises(ValidationError, match="edges.*strictly increasing"):
            ctl.command(_wall_map(flat, edges), [0.0, 0.0, 0.0], [10.0, 0.0])
        with pytest.raises(ValidationError, match="edges.*strictly increasing"):
            histogram_gaps(edges, flat)


@pytest.mark.parametrize(("pose", "goal", "field"), [
    ([np.nan, 0.0, 0.0], [10.0, 0.0], "pose"), ([0.0, 0.0, 0.0], [np.nan, 0.0], "goal"),
    ([0.0, 0.0, 0.0], [np.inf, 0.0], "goal"), ([0.0, 0.0], [10.0, 0.0], "pose"),
])
def test_nan_pose_or_goal_is_named(pose, goal, field) -> None:
    err = NonFiniteError if field == "goal" or len(pose) == 3 else ShapeError
    with pytest.raises(err, match=f"^{field}:"):
        BinaryHistogramController().command(_door_map(), pose, goal)
    vfh = VFHPlus()
    vfh.add_points([[1.0, 0.0]] * 3)
    with pytest.raises(err, match=f"^{field}:"):
        vfh.command(pose, goal)


def test_vfh_drops_points_without_a_return() -> None:
    # [nan, 1] used to make the cell (-2**63, 10); inf the same. Only the finite point counts:
    # floor((0.95, 0.05) / 0.1) = (9, 0).
    vfh = VFHPlus(cell=0.1)
    vfh.add_points([[np.nan, 1.0], [np.inf, 0.0], [0.95, 0.05], [0.0, -np.inf], [1e300, 0.0]])
    assert vfh._grid == {(9, 0): 1}
    vfh.add_points([[np.nan, np.nan]])
    assert vfh._grid == {(9, 0): 1}


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"window": np.nan}, "window"), ({"cell": np.nan}, "cell"), ({"n_sectors": 8.5}, "n_sectors"),
    ({"n_sectors": 4}, "n_sectors"), ({"window": 0.15}, "window"), ({"s_max": 0}, "s_max"),
    ({"turn_radius": -1.0}, "turn_radius"), ({"v_max": -1.0}, "v_max"), ({"tau_low": np.inf}, "tau_low"),
    ({"tau_high": 1.0}, "tau_high"), ({"mu": (5.0, -2.0, 2.0)}, r"mu\[1\]"), ({"mu": (1.0, 2.0)}, "mu"),
])
def test_vfh_parameters_are_checked(kwargs, field) -> None:
    with pytest.raises(ValidationError, match=f"^{field}"):
        VFHPlus(**kwargs)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"v_max": -1.0}, "v_max"), ({"v_max": np.nan}, "v_max"), ({"depth_step": -0.5}, "depth_step"),
    ({"depth_step": np.nan}, "depth_step"), ({"min_gap_width": -1.0}, "min_gap_width"),
    ({"min_gap_width": 0.0}, "min_gap_width"), ({"carrot": -1.0}, "carrot"), ({"carrot": 0.0}, "carrot"),
    ({"slow_distance": np.nan}, "slow_distance"), ({"max_range": 0.0}, "max_range"), ({"fov_deg": 400.0}, "fov_deg"),
])
def test_histogram_controller_parameters_are_checked(kwargs, field) -> None:
    with pytest.raises(ValidationError, match=f"^{field}:"):
        BinaryHistogramController(**kwargs)


@pytest.mark.parametrize(("clearance", "expected"), [
    # v = v_max clip((c - 0.5)/(1.5 - 0.5), 0, 1) cos(theta); a wall across the view at c leaves no
    # gap. At c <= 0.6 (safety distance + 0.1) the chair turns away, theta = pi/4:
    (0.55, 0.05 * np.cos(np.pi / 4)),  # 0.0354, not the 0.1 m/s floor
    (0.5001, 0.0001 * np.cos(np.pi / 4)),
    (0.5, 0.0),
    (0.7, 0.2),  # theta = 0 towards the goal
])
def test_speed_follows_the_documented_formula_without_a_floor(clearance: float, expected: float) -> None:
    cmd = BinaryHistogramController(v_max=1.0, slow_distance=1.5).command(_wall_map(np.full(40, clearance)),
                                                                          [0.0, 0.0, 0.0], [10.0, 0.0])
    assert cmd.clearance == clearance
    assert cmd.speed == pytest.approx(expected, abs=1e-12)


def test_nothing_measured_in_the_corridor_is_no_data_not_free() -> None:
    # All depths inf (no obstacle point) and, in the bins |y| <= 0.5 m, no point at all (a
    # blank wall the texture check leaves as holes): stop. With the floor measured there the
    # same depths are free: full speed towards the goal.
    edges = np.round(np.arange(-2.0, 2.0001, 0.1), 10)
    c = 0.5 * (edges[1:] + edges[:-1])
    seen = np.where(np.abs(c) <= 0.5, 0, 100).astype(np.int64)
    blind = DistanceMap(edges, np.full(40, INF), np.full(40, INF), np.zeros(40, dtype=np.int64), seen)
    cmd = BinaryHistogramController(v_max=1.0).command(blind, [0.0, 0.0, 0.0], [10.0, 0.0])
    assert (cmd.mode, cmd.speed, cmd.clearance) == ("no data", 0.0, 0.0)
    free = DistanceMap(edges, np.full(40, INF), np.full(40, INF), np.zeros(40, dtype=np.int64),
                       np.full(40, 100, dtype=np.int64))
    cmd = BinaryHistogramController(v_max=1.0).command(free, [0.0, 0.0, 0.0], [10.0, 0.0])
    assert (cmd.mode, cmd.speed) == ("goal", 1.0)
    with pytest.raises(ShapeError, match="dmap.measured"):
        BinaryHistogramController().command(DistanceMap(edges, np.full(40, INF), np.full(40, INF),
                                                        np.zeros(40, dtype=np.int64), np.zeros(3, dtype=np.int64)),
                                            [0.0, 0.0, 0.0], [10.0, 0.0])


def test_an_obstacle_far_to_the_side_is_not_inside_the_safety_distance() -> None:
    # 0.55 m forward but 1.9-2.0 m to the left: 1.55 m beside a 0.7 m chair, hypot = 1.65 m >
    # 0.6 m. Nothing in the corridor: drive straight at full speed (it swerved 45 deg right).
    edges = np.round(np.arange(-2.0, 2.0001, 0.1), 10)
    c = 0.5 * (edges[1:] + edges[:-1])
    depth = np.where(c > 1.85, 0.55, INF)
    dm = DistanceMap(edges, depth, np.full(40, INF), np.ones(40, dtype=np.int64))
    cmd = BinaryHistogramController(v_max=1.0).command(dm, [0.0, 0.0, 0.0], [10.0, 0.0])
    assert cmd.mode != "avoid" and cmd.steering == pytest.approx(0.0) and cmd.speed == pytest.approx(1.0)
    # Just beside the chair's body (0.35 m half width + 0.2 m) it is: 0.55 forward, 0.2 beside.
    near = DistanceMap(edges, np.where(np.abs(c - 0.6) < 0.06, 0.55, INF), np.full(40, INF),
                       np.ones(40, dtype=np.int64))
    assert BinaryHistogramController(v_max=1.0).command(near, [0.0, 0.0, 0.0], [10.0, 0.0]).mode == "avoid"


def test_the_closed_loop_names_bad_settings() -> None:
    # dt <= 0 looped for ever (t never reached max_time) and NaN returned at once as "not passed";
    # a start of two numbers raised numpy's reshape error and an int seed AttributeError
    from decision.world2d import HistogramAgent, doorway_world, points_to_distance_map, run_closed_loop

    w = doorway_world()
    for dt in (0.0, -0.25, float("nan")):
        with pytest.raises(ValidationError, match="dt: expected finite seconds"):
            run_closed_loop(w, HistogramAgent(), [0.5, w.door_centre, 0.0], np.random.default_rng(0), dt=dt)
    with pytest.raises(ShapeError, match=r"start: expected \(x, y, yaw\)"):
        run_closed_loop(w, HistogramAgent(), [0.5, w.door_centre], 0)
    seeded = run_closed_loop(w, HistogramAgent(), [0.5, w.door_centre, 0.0], 3)
    same = run_closed_loop(w, HistogramAgent(), [0.5, w.door_centre, 0.0], np.random.default_rng(3))
    np.testing.assert_array_equal(seeded.trajectory, same.trajectory)
    with pytest.raises(ValidationError, match="bin_width"):
        points_to_distance_map([[1.0, 0.0]], bin_width=0.0)
    with pytest.raises(ValidationError, match="bin_width: expected at most"):
        points_to_distance_map([[1.0, 0.5], [2.0, 0.0]], (-0.1, 0.1), 1.0)  # edges [-0.1, 0.9] before
