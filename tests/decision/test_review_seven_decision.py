"""Review round seven: freespace and steering fixes, each with the scene that showed the bug."""

from __future__ import annotations

import numpy as np
import pytest

from decision.avoidance import BinaryHistogramController
from decision.freespace import BRModel
from estimation.errors import ValidationError
from perception.stereo import DistanceMap, free_runs, measure_freespace
from perception.stereo_render import Box, DoorwayScene, RenderNoise, default_camera, render_stereo

INF = np.inf
TOP = 2.7
FLOOR = [Box((0.0, -12, -0.2), (20, 12, 0.0), 1, 0.8), Box((0, -12, TOP), (20, 12, TOP + 0.2), 2, 0.9)]


def _measure(boxes, rng: int):
    cam = default_camera()
    frame = render_stereo(DoorwayScene("bar", tuple(FLOOR + boxes), 3.0, 0.0, 1.2, 1.15), cam,
                          noise=RenderNoise.none(), rng=rng)
    return measure_freespace(frame.left, frame.right, cam, 1.0)


def test_the_controller_does_not_steer_for_a_door_with_a_bar_below_the_chair() -> None:
    # Two 1.15 m doors in a wall at 3 m: A (y -1.25 .. -0.1) with a bar at 1.15-1.23 m, B
    # (0.1 .. 1.25) open. The goal lies a little right, behind A; the chair (1.2 m) fits only B.
    x0, x1 = 3.0, 3.12
    walls = [Box((x0, 1.25, 0), (x1, 6, TOP), 3), Box((x0, -0.1, 0), (x1, 0.1, TOP), 4),
             Box((x0, -6, 0), (x1, -1.25, TOP), 5), Box((x0, -1.25, 2.0), (x1, -0.1, TOP), 8),
             Box((x0, 0.1, 2.0), (x1, 1.25, TOP), 9), Box((x0, -1.25, 1.15), (x0 + 0.05, -0.1, 1.23), 7, 0.9),
             Box((x1 + 3, -12, 0), (x1 + 3.2, 12, TOP), 6, 0.7)]
    m = _measure(walls, rng=1)
    heights = sorted(round(g.height, 1) for g in m.gaps)
    assert heights[0] == pytest.approx(1.1, abs=0.06) and heights[-1] > 1.9  # both doors measured
    cmd = BinaryHistogramController().command(m.distance, np.zeros(3), np.array([10.0, -1.0]))
    assert cmd.mode == "gap" and cmd.steering > 0  # left, door B (it steered right, for A)


def test_a_table_top_is_an_obstacle_for_the_controller_with_overhang() -> None:
    # A table top 0.70-0.76 m high, 1.6-2.4 m ahead, no legs: above the 0.6 m floor band, so the
    # distance map's depth has nothing there, and the controller drove at it with clearance inf.
    m = _measure([Box((1.6, -0.6, 0.70), (2.4, 0.6, 0.76), 10), Box((6.0, -12, 0), (6.2, 12, TOP), 6, 0.7)], rng=2)
    ahead = np.abs(m.distance.centres) < 0.3
    assert np.all(np.isinf(m.distance.depth[ahead]) | (m.distance.depth[ahead] > 5.5))
    assert np.all(np.abs(m.distance.body_depth[ahead] - 1.6) < 0.1)
    goal = np.array([10.0, 0.0])
    assert np.isinf(BinaryHistogramController().command(m.distance, np.zeros(3), goal).clearance)  # default
    ctl = BinaryHistogramController(overhang=True)
    assert ctl.command(m.distance, np.zeros(3), goal).clearance == pytest.approx(1.6, abs=0.1)
    # 1 m from the edge (the chair 0.6 m on): speed (c - d_s) / (d_slow - d_s) = 0.5 / 1.0
    near = DistanceMap(m.distance.edges, m.distance.depth, m.distance.height, m.distance.counts,
                       m.distance.measured, body_depth=m.distance.body_depth - 0.6, body_height=1.2)
    assert BinaryHistogramController(overhang=True).command(near, np.zeros(3), goal).speed == pytest.approx(
        0.5, abs=0.1)


def test_a_map_measured_for_a_lower_body_than_the_chair_is_refused() -> None:
    m = _measure([Box((6.0, -12, 0), (6.2, 12, TOP), 6, 0.7)], rng=3)
    low = DistanceMap(m.distance.edges, m.distance.depth, m.distance.height, m.distance.counts,
                      m.distance.measured, body_depth=m.distance.body_depth, body_height=0.9)
    with pytest.raises(ValidationError, match="body_height"):
        BinaryHistogramController(overhang=True).command(low, np.zeros(3), np.array([10.0, 0.0]))


@pytest.mark.parametrize(("depth", "want"), [
    # a 0.84 m door (bins 6-8) in a wall at 3 m, a plant at 2.3 m right of it and a cabinet at
    # 2.4 m left: one way the run from the plant went on over the wall to the cabinet (a
    # 1.34 m door read "wide enough"); only bins free both ways count
    ([2.3, 2.3, INF, INF, 3.0, 3.0, INF, INF, INF, 3.0, 3.0, 2.4, 2.4], [(2, 3), (6, 8)]),
    # things seen through a door in its outer bins: the door reads narrower (the safe side)
    ([3, 3, 3, 4, 4, INF, INF, INF, 4, 4, 3, 3, 3], [(5, 7)]),
    # a near obstacle, then a wall with a door: two gaps, the door not swallowed
    ([1, INF, INF, 3, 3, INF, INF, 3], [(1, 2), (5, 6)]),
    ([4, INF, 4.2, INF, 3], [(1, 1), (3, 3)]),
    ([3, INF, INF, 3], [(1, 2)]),
])
def test_free_runs_are_the_same_scanned_either_way(depth, want) -> None:
    assert free_runs(depth) == want
    n = len(depth)  # the same gaps scanned the other way
    assert sorted((n - 1 - e, n - 1 - s) for s, e in free_runs(depth[::-1])) == want


def test_a_sensor_model_no_better_than_chance_is_refused() -> None:
    with pytest.raises(ValidationError, match="a \\+ b > 1"):
        BRModel(p_fs_given_fs=0.1, p_ob_given_ob=0.1)  # error rates given for hit rates
    with pytest.raises(ValidationError, match="better than chance"):
        BRModel(p_fs_given_fs=0.5, p_ob_given_ob=0.5)
    BRModel(p_fs_given_fs=0.6, p_ob_given_ob=0.5)


def _wall(x: float, y0: float, y1: float, z0: float, z1: float, step: float = 0.005) -> np.ndarray:
    y, z = np.meshgrid(np.arange(y0, y1 + 1e-9, step), np.arange(z0, z1 + 1e-9, step))
    return np.stack([np.full(y.size, x), y.ravel(), z.ravel()], 1)


def _floor(x0: float, x1: float, y0: float, y1: float, step: float = 0.01) -> np.ndarray:
    x, y = np.meshgrid(np.arange(x0, x1 + 1e-9, step), np.arange(y0, y1 + 1e-9, step))
    return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1)


@pytest.mark.parametrize("over", [None, (2.0, 2.2), (1.15, 1.25)])
def test_a_lintel_or_bar_is_no_door_edge(over) -> None:
    # A hand-made 1.00 m door (y -0.455 .. 0.545) in a wall at 3 m, points every 5 mm. The
    # lintel's points lay within 0.3 m of the gap plane above the opening and narrowed it to 0.99 m.
    from perception.stereo import PointMap, distance_map, extract_freespace

    # the floor seen through the door (z = 0, below the floor band: it only shows the opening
    # is seen through, DistanceMap.through)
    parts = [_wall(3, -2, -0.455, 0, 2.2), _wall(3, 0.545, 2, 0, 2.2), _floor(3.2, 4.5, -0.45, 0.54)]
    if over is not None:
        parts.append(_wall(3, -0.455, 0.545, *over))
    xyz = np.concatenate(parts)
    pts = PointMap(xyz, np.zeros(len(xyz), int), np.zeros(len(xyz), int))
    gap = extract_freespace(distance_map(pts), pts)[0]
    assert (gap.right, gap.left) == pytest.approx((-0.455, 0.545), abs=1e-9)


def test_a_gap_whose_overhead_search_passes_the_range_is_not_free() -> None:
    # A 1.00 m door in a wall at 4.9 m with a bar at 1.15 m just behind it (5.05 m): the map
    # keeps points to max_range 5 m, so the bar's points are gone and the gap read height inf,
    # "pass" (a review's rendered door at 5 m). The height search needs the slab behind the plane.
    from decision.freespace import ChairGeometry, classify_gap
    from perception.stereo import PointMap, distance_map, extract_freespace

    parts = [_wall(4.9, -2, -0.5, 0, 2.2), _wall(4.9, 0.5, 2, 0, 2.2), _wall(5.05, -0.5, 0.5, 1.15, 1.25),
             _floor(4.93, 4.99, -0.49, 0.49)]
    xyz = np.concatenate(parts)
    pts = PointMap(xyz, np.zeros(len(xyz), int), np.zeros(len(xyz), int))
    dmap = distance_map(pts)
    assert dmap.overhead_reach == pytest.approx(4.7)
    gap = extract_freespace(dmap, pts)[0]
    assert np.isinf(gap.height) and gap.view_top == 0.0
    assert classify_gap(gap, ChairGeometry())[0] == "OB"
    # the same door at 3 m is measured, bar and all
    near = np.concatenate([_wall(3.0, -2, -0.5, 0, 2.2), _wall(3.0, 0.5, 2, 0, 2.2),
                           _wall(3.15, -0.5, 0.5, 1.15, 1.25)])
    pn = PointMap(near, np.zeros(len(near), int), np.zeros(len(near), int))
    g3 = extract_freespace(distance_map(pn), pn)[0]
    assert g3.height == pytest.approx(1.15, abs=0.02) and classify_gap(g3, ChairGeometry())[0] == "OB"


def test_a_map_whose_heights_do_not_match_its_bins_is_refused() -> None:
    from estimation.errors import ShapeError

    edges = np.linspace(-1.0, 1.0, 11)
    depth = np.array([2.0, 2.0, INF, INF, INF, INF, INF, INF, 2.0, 2.0])
    ctl = BinaryHistogramController(min_gap_width=0.5)
    ok = DistanceMap(edges, depth, np.full(10, INF), np.ones(10, dtype=np.int64))
    assert len(ctl.gaps(ok)) == 1
    low = DistanceMap(edges, depth, np.full(10, 1.0), np.ones(10, dtype=np.int64))  # a bar at 1 m
    assert ctl.gaps(low) == []
    with pytest.raises(ShapeError, match="dmap.height"):
        ctl.gaps(DistanceMap(edges, depth, np.full(9, INF), np.ones(10, dtype=np.int64)))
    with pytest.raises(ValidationError, match="dmap.height"):
        ctl.gaps(DistanceMap(edges, depth, np.full(10, np.nan), np.ones(10, dtype=np.int64)))
