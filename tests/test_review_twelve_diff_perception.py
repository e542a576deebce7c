"""Review twelve, a second pair of eyes on the day's diff in perception/ and decision/:
regressions the day's checks and fixes brought in for ordinary input.

Every expected value is worked by hand (bin arithmetic, the controller's documented speed
law) or comes from the sibling function's documented rule, never from the library's output.
"""

from __future__ import annotations

import numpy as np
import pytest

# ---------------------------------------------------------------------------------------------
# points_to_distance_map: the part of the lateral range past the last whole bin


def test_points_to_distance_map_sees_an_obstacle_inside_its_lateral_range() -> None:
    """points_to_distance_map((-0.5, 0.5), bin_width 0.4) now keeps floor(1.0 / 0.4) = 2 whole
    bins, edges -0.5, -0.1, 0.3, and drops every point with y in [0.3, 0.5): an obstacle at
    (0.7, 0.45), inside the lateral range asked for and inside the chair's corridor
    (|y| <= max(d_s, width / 2) = 0.5 m), is in no bin, so the map reads free space there and
    the controller reports clearance inf and drives at full speed. (Before the day's change it
    was clipped into the bin [-0.1, 0.3): seen, at the wrong place.) The sibling
    ``perception.stereo.distance_map`` covers its whole lateral range (its last bin is cut from
    ceil((y1 - y0) / b) bins). Expected by hand: some bin holds y = 0.45 m with depth 0.7 m, the
    map spans the whole range [-0.5, 0.5], and the controller's clearance is 0.7 m."""
    from decision.avoidance import BinaryHistogramController
    from decision.world2d import points_to_distance_map

    m = points_to_distance_map([[0.7, 0.45]], lateral_range=(-0.5, 0.5), bin_width=0.4)
    assert m.edges[0] == pytest.approx(-0.5) and m.edges[-1] == pytest.approx(0.5)
    holding = [i for i in range(m.depth.size) if m.edges[i] <= 0.45 < m.edges[i + 1]]
    assert len(holding) == 1 and m.depth[holding[0]] == pytest.approx(0.7)
    assert m.counts.sum() == 1
    cmd = BinaryHistogramController().command(m, [0.0, 0.0, 0.0], [5.0, 0.0])
    assert cmd.clearance == pytest.approx(0.7)


def test_control_points_to_distance_map_whole_bins_unchanged() -> None:
    """Control: where the bin width divides the range nothing changes: 0.25 m bins over
    [-0.5, 0.5) are 4, edges -0.5, -0.25, 0, 0.25, 0.5 by hand, a point at (1.0, 0.3) in bin 3;
    the closed loop's 5 cm bins over [-3, 3) are 120 and no point at y = 3.0 is kept."""
    from decision.world2d import points_to_distance_map

    m = points_to_distance_map([[1.0, 0.3]], lateral_range=(-0.5, 0.5), bin_width=0.25)
    np.testing.assert_allclose(m.edges, [-0.5, -0.25, 0.0, 0.25, 0.5])
    np.testing.assert_array_equal(m.depth, [np.inf, np.inf, np.inf, 1.0])
    m = points_to_distance_map([[1.0, 3.0], [1.0, -3.0]])
    assert m.depth.size == 120 and m.counts.tolist() == [1] + [0] * 119


# ---------------------------------------------------------------------------------------------
# distance_map: max_height = inf ("no ceiling")


def _wall_points():
    """A hand-made point map: 2 cm bins over y in [-1, 1) m; a wall 3 m ahead (30 points a bin
    from z = 0.15 to 0.55 m) with a door over y in [-0.5, 0.5) (no wall points) under a lintel
    at z = 2.70-2.72 m (10 points a bin), above distance_map's default 2.5 m ceiling."""
    from perception.stereo import PointMap

    centres = -1.0 + 0.02 * np.arange(100) + 0.01
    wall = centres[np.abs(centres) > 0.5]
    door = centres[np.abs(centres) < 0.5]
    y = np.concatenate([np.repeat(wall, 30), np.repeat(door, 10)])
    z = np.concatenate([np.tile(np.linspace(0.15, 0.55, 30), wall.size),
                        np.tile(np.linspace(2.70, 2.72, 10), door.size)])
    xyz = np.column_stack([np.full(y.size, 3.0), y, z])
    idx = np.arange(y.size)
    return PointMap(xyz, idx, idx)


def test_distance_map_takes_max_height_inf_as_no_ceiling() -> None:
    """distance_map's NaN checks of the day (``_finite_scalar`` on every setting) also refuse
    ``max_height=np.inf`` (NonFiniteError), which before kept every point above the floor
    clearance: :math:`z_f < z < z_{max}` with :math:`z_{max} = \\infty` is a plain "no ceiling",
    as ``extract_freespace(max_depth=np.inf)`` is "no limit" in the same module. Expected from
    the equations' point sets: with no point above 1e6 m, ``max_height=inf`` selects the same
    points as ``max_height=1e6``, so the maps are equal: the wall's depth 3.0 m and the
    lintel's height 2.70 m over the door (which the default 2.5 m ceiling leaves out)."""
    from perception.stereo import distance_map

    pts = _wall_points()
    ref = distance_map(pts, lateral_range=(-1.0, 1.0), max_height=1e6)
    door = np.abs(ref.centres) < 0.5
    # by hand: the wall 3 m ahead beside the door, the lintel at 2.70 m over it (kept: below 1e6 m)
    assert np.all(ref.depth[~door] == 3.0) and np.all(np.isinf(ref.depth[door]))
    assert ref.height[door] == pytest.approx(np.full(door.sum(), 2.70))
    m = distance_map(pts, lateral_range=(-1.0, 1.0), max_height=np.inf)
    np.testing.assert_array_equal(m.depth, ref.depth)
    np.testing.assert_array_equal(m.height, ref.height)
    np.testing.assert_array_equal(m.body_depth, ref.body_depth)


def test_control_distance_map_still_refuses_a_nan_ceiling() -> None:
    """Control: a NaN max_height (it compared False and kept no point) stays a NonFiniteError
    naming it, and -inf (no point below it) is no ceiling either."""
    from estimation.errors import NonFiniteError
    from perception.stereo import distance_map

    for bad in (np.nan, -np.inf):
        with pytest.raises(NonFiniteError, match="max_height"):
            distance_map(_wall_points(), lateral_range=(-1.0, 1.0), max_height=bad)


# ---------------------------------------------------------------------------------------------
# manual_wheelchair: spoke_pass as a 0-d array


def test_manual_wheelchair_takes_a_0d_spoke_pass_as_its_siblings_take_lengths() -> None:
    """The day's spoke_pass check (``is_finite_real``, to refuse YAML's true and text) also
    refuses ``np.array(0.6)`` (a saved scalar, what ``np.load`` gives), which was accepted
    before and which every other parameter of the same function takes (``wheel_diameter=
    np.array(0.6)`` goes through ``as_finite_array(value, name, ())``). Expected: the chair
    built from the 0-d array is the chair built from 0.6, spokes passing 60 % of the beams."""
    from perception.simulation.objects import manual_wheelchair

    a = manual_wheelchair(spoke_pass=np.array(0.6))
    b = manual_wheelchair(spoke_pass=0.6)
    assert a.params["spoke_pass"] == pytest.approx(0.6)
    assert repr(a.shape) == repr(b.shape)


def test_control_manual_wheelchair_still_refuses_true_and_text_spoke_pass() -> None:
    """Control: YAML's true (read as 1: no spokes at all), text, a 0-d bool array and 1.5 stay
    ValidationErrors naming spoke_pass."""
    from estimation.errors import ValidationError
    from perception.simulation.objects import manual_wheelchair

    for bad in (True, "0.5", np.array(True), 1.5, np.array(1.5)):
        with pytest.raises(ValidationError, match="spoke_pass"):
            manual_wheelchair(spoke_pass=bad)


# ---------------------------------------------------------------------------------------------
# distance_map: a point whose height is NaN


def test_distance_map_puts_a_point_with_a_nan_height_in_no_bin() -> None:
    """distance_map's docstring (new today) says "A point with a NaN coordinate (an organised
    cloud's invalid pixel) is no error: it falls in no bin". A point with valid x, y and a NaN
    z was counted in ``DistanceMap.measured``: a corridor holding only such points read as
    measured, and the controller, whose "no data" rule reads ``measured``, drove at full speed
    (1.0 m/s, clearance inf) where nothing was measured. Expected from the docstring: the
    points are in no bin, so the map is the map of no points (measured all 0) and the
    command is the "no data" stop, speed 0 (docs/freespace.md: no data is not free space)."""
    from decision.avoidance import BinaryHistogramController
    from perception.stereo import PointMap, distance_map

    xyz = np.array([[2.0, 0.01, np.nan]] * 30 + [[2.0, 0.51, np.nan]])
    m = distance_map(PointMap(xyz, np.arange(31), np.arange(31)), lateral_range=(-1.0, 1.0))
    assert int(m.measured.sum()) == 0 and int(m.through.sum()) == 0
    cmd = BinaryHistogramController().command(m, [0.0, 0.0, 0.0], [5.0, 0.0])
    assert cmd.mode == "no data" and cmd.speed == 0.0


def test_control_distance_map_counts_a_finite_point_as_measured() -> None:
    """Control: the same points with a height of 1.0 m (above the wall band: floor-standing
    depth stays inf) are measured, 30 in the bin of y = 0.01 m and 1 in that of 0.51 m, and
    the corridor is not "no data"."""
    from decision.avoidance import BinaryHistogramController
    from perception.stereo import PointMap, distance_map

    xyz = np.array([[2.0, 0.01, 1.0]] * 30 + [[2.0, 0.51, 1.0]])
    m = distance_map(PointMap(xyz, np.arange(31), np.arange(31)), lateral_range=(-1.0, 1.0))
    assert sorted(m.measured[m.measured > 0].tolist()) == [1, 30]
    assert BinaryHistogramController().command(m, [0.0, 0.0, 0.0], [5.0, 0.0]).mode != "no data"
