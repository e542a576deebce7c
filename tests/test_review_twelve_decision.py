"""Review twelve of the planner-facing decision layer (paper 2's decision and steering, the
closed-loop world, planning), used as a planner would use it.

Every expected value is worked by hand (bin arithmetic, the paper's ">= d_s" rule, plane
geometry), never taken from the library's output.
"""

from __future__ import annotations

import numpy as np
import pytest

from decision.freespace import ChairGeometry, classify_gap
from perception.stereo import DistanceMap, extract_freespace


def _door_map(first_bin: int, n_door_bins: int, n_bins: int = 200, wall: float = 3.0) -> DistanceMap:
    """A hand-made 2D distance map: 2 cm bins over y in [-2, 2] m (``np.linspace``), a wall
    ``wall`` m ahead with an opening of ``n_door_bins`` bins (nothing seen through it) from
    bin ``first_bin`` on."""
    edges = np.linspace(-2.0, 2.0, n_bins + 1)
    depth = np.full(n_bins, wall)
    depth[first_bin:first_bin + n_door_bins] = np.inf
    return DistanceMap(edges, depth, np.full(n_bins, np.inf), np.ones(n_bins, dtype=np.int64))


@pytest.mark.parametrize("first_bin", [40, 100, 149])
def test_a_door_exactly_the_safe_width_reads_fs_wherever_it_lies(first_bin: int) -> None:
    """A door of exactly the chair's safe width d_s = 0.90 m (45 bins of 2 cm) is z_w = "FS":
    the paper's rule is "w greater than, or equal to, d_s" (section 5.2). Its width is a
    difference of two float bin edges, which comes out 0.8999999999999999 m at most places in
    the map (87 of 149 placements), and classify_gap compared it with no tolerance, so the
    door read "OB", too narrow, while the controller (``_WIDTH_TOL``) already allows for
    the same rounding. Expected by hand: 45 x 0.02 m = 0.90 m >= 0.90 m."""
    gaps = extract_freespace(_door_map(first_bin, 45))
    assert len(gaps) == 1
    assert gaps[0].width == pytest.approx(0.90, abs=1e-12)
    assert classify_gap(gaps[0], ChairGeometry())[1] == "FS"


def test_control_a_door_one_bin_short_of_the_safe_width_reads_ob() -> None:
    """Control: 44 bins = 0.88 m < d_s = 0.90 m is "OB" wherever it lies (the tolerance is far
    below a bin)."""
    for first_bin in (40, 100, 149):
        gaps = extract_freespace(_door_map(first_bin, 44))
        assert len(gaps) == 1 and gaps[0].width == pytest.approx(0.88, abs=1e-12)
        assert classify_gap(gaps[0], ChairGeometry())[1] == "OB"


def test_the_controller_chooses_no_gap_narrower_than_the_chairs_safe_width() -> None:
    """BinaryHistogramController documents ``chair``'s ``safe_width`` as "the narrowest gap
    chosen", but never read it: the narrowest gap was always 2 d_s + 0.1 = 1.1 m. A wide
    chair, ChairGeometry(width=1.2, safe_width=1.4), was steered for a 1.2 m gap, as wide as
    the chair itself. Expected by hand: the gap is 60 bins x 0.02 m = 1.20 m < 1.40 m, so no
    gap; the controller heads for the goal instead."""
    from decision.avoidance import BinaryHistogramController

    wide = ChairGeometry(width=1.2, safe_width=1.4)
    dmap = _door_map(70, 60)
    ctl = BinaryHistogramController(chair=wide)
    assert ctl.min_gap_width >= 1.4
    assert ctl.gaps(dmap) == []
    assert ctl.command(dmap, [0.0, 0.0, 0.0], [10.0, 0.0]).mode != "gap"


def test_control_default_chair_keeps_its_narrowest_gap_of_1_1_m() -> None:
    """Control: the default chair (safe width 0.90 m, d_s 0.5 m) keeps 2 x 0.5 + 0.1 = 1.1 m
    as its narrowest gap, so a 1.20 m gap (bins 70-129, y from -0.60 to +0.60 m) is chosen
    and steered for at its centre: by hand the target is 1 m ahead on the axis, (1, 0), so
    the steering is 0."""
    from decision.avoidance import BinaryHistogramController

    ctl = BinaryHistogramController()
    assert ctl.min_gap_width == pytest.approx(1.1)
    gaps = ctl.gaps(_door_map(70, 60))
    assert len(gaps) == 1 and gaps[0].right == pytest.approx(-0.6) and gaps[0].left == pytest.approx(0.6)
    cmd = ctl.command(_door_map(70, 60), [0.0, 0.0, 0.0], [10.0, 0.0])
    assert cmd.mode == "gap" and cmd.steering == pytest.approx(0.0, abs=1e-9)


def test_points_to_distance_map_puts_no_point_in_a_bin_it_does_not_lie_in() -> None:
    """points_to_distance_map documents D_i over the points with y in [y0 + i b, y0 + (i+1) b),
    but with a bin width that does not divide the lateral range it rounded the bin count
    (round(1.0 / 0.4) = 2 bins, edges -0.5, -0.1, 0.3) and clipped every point beyond the last
    edge into the last bin: an obstacle at y = 0.45 m was reported in the bin [-0.1, 0.3),
    centred on y = 0.1 m, 35 cm from where it stands (a controller would steer around the
    wrong place). Expected by hand: 0.45 lies in neither bin, so both are empty (inf), or the
    bins reach it; either way no bin holds a point outside its edges."""
    from decision.world2d import points_to_distance_map

    for points, rng, bw in (([[1.0, 0.45]], (-0.5, 0.5), 0.4), ([[2.0, 2.99]], (-3.0, 3.0), 0.065)):
        m = points_to_distance_map(points, lateral_range=rng, bin_width=bw)
        y = points[0][1]
        for i in np.flatnonzero(np.isfinite(m.depth)):
            assert m.edges[i] <= y < m.edges[i + 1], (m.edges[i], m.edges[i + 1], y)


def test_control_points_to_distance_map_bins_by_hand() -> None:
    """Control: 0.4 m bins from y = -0.5: a point at (1.0, 0.1) lies in [-0.1, 0.3), bin 1,
    and a point at (2.0, -0.3) in [-0.5, -0.1), bin 0; the default 5 cm bins over [-3, 3) are
    120."""
    from decision.world2d import points_to_distance_map

    m = points_to_distance_map([[1.0, 0.1], [2.0, -0.3]], lateral_range=(-0.5, 0.5), bin_width=0.4)
    np.testing.assert_allclose(m.edges[:3], [-0.5, -0.1, 0.3])
    np.testing.assert_array_equal(m.depth[:2], [2.0, 1.0])
    assert points_to_distance_map([[1.0, 0.0]]).depth.size == 120


def _tracker_report():
    """A wheelchair track from the tracker, as a planner holds it before ``track_view``."""
    from estimation.tracking import Detection, ObjectClass, Tracker

    tracker = Tracker([ObjectClass.wheelchair()])
    report = None
    for k in range(5):
        t = k / 9.0
        report = tracker.step([Detection(t, [2.0, 1.0], 0.03**2 * np.eye(2), class_probability=0.95)], t,
                              sensor_pose=[0.0, 0.0, 0.0])
    assert report is not None and len(report) == 1
    return report


def test_predict_paths_names_tracks_that_are_no_track_views() -> None:
    """predict_paths given the tracker's own Tracks (not TrackViews) raised a bare
    AttributeError ("'Track' object has no attribute 'track_id'"), and one TrackView (not a
    list) a TypeError, where KeepOutCostmap.cost_at names the field for the same input: bad
    input is a specific exception naming the field (DESIGN.md, Conventions)."""
    from decision.planning import TrackView, predict_paths
    from estimation.errors import ValidationError

    with pytest.raises(ValidationError, match="tracks: expected TrackView items, got Track"):
        predict_paths(_tracker_report())
    with pytest.raises(ValidationError, match="tracks: expected an iterable of TrackView"):
        predict_paths(TrackView(1, "wheelchair", [0.0, 0.0], [0.0, 0.0], np.eye(4)))  # type: ignore[arg-type]


def test_control_predict_paths_of_track_views_by_hand() -> None:
    """Control: the same track through track_view predicts; a view at rest at (2, 1) with a
    zero covariance and q = 1 m^2/s^3 has, 1 s ahead, the mean (2, 1) and the position
    variance q t^3 / 3 = 1/3 m^2 (white-noise acceleration, by hand)."""
    from decision.pipeline import track_view
    from decision.planning import TrackView, predict_paths

    assert len(predict_paths([track_view(t) for t in _tracker_report()])) == 1
    rest = TrackView(7, "wheelchair", [2.0, 1.0], [0.0, 0.0], np.zeros((4, 4)))
    (path,) = predict_paths([rest], horizon=1.0, dt=0.5, accel_psd=1.0)
    np.testing.assert_allclose(path.times, [0.5, 1.0])
    np.testing.assert_allclose(path.means[-1], [2.0, 1.0])
    np.testing.assert_allclose(path.covs[-1], np.eye(2) / 3.0, rtol=1e-12)


def _list_map() -> DistanceMap:
    """A distance map as a planner writes it by hand, in lists: 0.5 m bins from y = -1 to 2 m,
    a wall 3 m ahead with an opening over bins 2-4 (y from 0.0 to 1.5 m)."""
    inf = float("inf")
    return DistanceMap([-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0], [3.0, 3.0, inf, inf, inf, 3.0],  # type: ignore[arg-type]
                       [inf] * 6, [1] * 6)  # type: ignore[arg-type]


def test_a_distance_map_built_from_lists_is_read_as_arrays() -> None:
    """A DistanceMap made from lists crashed every consumer: the controller with a TypeError
    ("can't multiply sequence by non-int of type 'float'": ``centres`` added two lists) and
    extract_freespace with an AttributeError ('list' object has no attribute 'size').
    Expected by hand: one gap from y = 0.0 to 1.5 m (width 1.5, centre 0.75, 3 m deep); the
    controller (narrowest gap 1.0 m) aims at the point 1 m ahead on the gap's axis, (1, 0.75),
    so its steering is atan2(0.75, 1) = 0.6435 rad; the clearance over |y| <= 0.5 m is the
    wall's 3 m, so the speed is 1 m/s x cos(0.6435) = 0.8 m/s."""
    from decision.avoidance import BinaryHistogramController

    (gap,) = extract_freespace(_list_map())
    assert (gap.right, gap.left, gap.depth) == (0.0, 1.5, 3.0)
    cmd = BinaryHistogramController(min_gap_width=1.0).command(_list_map(), [0.0, 0.0, 0.0], [10.0, 0.75])
    assert cmd.mode == "gap"
    assert cmd.steering == pytest.approx(np.arctan2(0.75, 1.0), abs=1e-12)
    assert cmd.speed == pytest.approx(0.8, abs=1e-12)


def test_control_the_same_map_in_arrays_keeps_its_arrays() -> None:
    """Control: a map of float arrays gives the same gap and keeps the very arrays it was
    given (no copy)."""
    edges = np.array([-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0])
    depth = np.array([3.0, 3.0, np.inf, np.inf, np.inf, 3.0])
    m = DistanceMap(edges, depth, np.full(6, np.inf), np.ones(6, dtype=np.int64))
    assert m.edges is edges and m.depth is depth
    (gap,) = extract_freespace(m)
    assert (gap.right, gap.left, gap.depth) == (0.0, 1.5, 3.0)


def _wall_map(door: bool, body_height: float) -> DistanceMap:
    """2 cm bins over [-2, 2] m, a wall 3 m ahead (across the whole map, so no open edge:
    its outermost bins lie 33.7 deg off the axis, outside the 22 deg limit), with a door from
    y = 0.6 to 1.8 m if ``door``; ``body_depth`` the same, measured for ``body_height``."""
    edges = np.linspace(-2.0, 2.0, 201)
    centres = 0.5 * (edges[1:] + edges[:-1])
    depth = np.full(200, 3.0)
    if door:
        depth[(centres > 0.6) & (centres < 1.8)] = np.inf
    return DistanceMap(edges, depth, np.full(200, np.inf), np.ones(200, dtype=np.int64), body_depth=depth.copy(),
                       body_height=body_height)


def test_a_map_the_controller_refuses_latches_no_gap() -> None:
    """With ``overhang=True`` the controller refuses a map measured for a body lower than the
    chair (body_height 1.0 m < 1.2 m), but only after it had latched that map's door; the
    next, valid frame (a plain wall, no gap) then steered for the refused door: mode "gap",
    steering atan2(1.2, 1) = 0.876 rad. Expected by hand: a call that raises changes nothing,
    so the wall frame heads for the goal straight ahead, mode "goal", steering 0 and, with
    the wall 3 m ahead (clearance >= 1.5 m), full speed 1 m/s."""
    from decision.avoidance import BinaryHistogramController
    from estimation.errors import ValidationError

    ctl = BinaryHistogramController(overhang=True)
    with pytest.raises(ValidationError, match="dmap.body_height"):
        ctl.command(_wall_map(True, 1.0), [0.0, 0.0, 0.0], [10.0, 0.0])
    cmd = ctl.command(_wall_map(False, 1.2), [0.0, 0.0, 0.0], [10.0, 0.0])
    assert (cmd.mode, cmd.steering, cmd.speed) == ("goal", 0.0, 1.0)


def test_control_a_valid_door_map_is_latched_and_followed() -> None:
    """Control: the same door measured for the chair's height is latched, and the wall frame
    after it still steers for it: the target 1 m ahead on the door's axis is (1, 1.2), so the
    steering is atan2(1.2, 1) and the speed 1 m/s x cos of it (clearance 3 m)."""
    from decision.avoidance import BinaryHistogramController

    ctl = BinaryHistogramController(overhang=True)
    ctl.command(_wall_map(True, 1.2), [0.0, 0.0, 0.0], [10.0, 0.0])
    cmd = ctl.command(_wall_map(False, 1.2), [0.0, 0.0, 0.0], [10.0, 0.0])
    assert cmd.mode == "gap"
    assert cmd.steering == pytest.approx(np.arctan2(1.2, 1.0), abs=1e-9)
    assert cmd.speed == pytest.approx(np.cos(np.arctan2(1.2, 1.0)), abs=1e-9)


def _near_map(depths: dict[tuple[float, float], float]) -> DistanceMap:
    """2 cm bins over [-2, 2] m, nothing seen (inf) but the bins whose centre lies in each
    ``(y_low, y_high)`` open interval, at the given depth."""
    edges = np.linspace(-2.0, 2.0, 201)
    centres = 0.5 * (edges[1:] + edges[:-1])
    depth = np.full(200, np.inf)
    for (lo, hi), d in depths.items():
        depth[(centres > lo) & (centres < hi)] = d
    return DistanceMap(edges, depth, np.full(200, np.inf), np.ones(200, dtype=np.int64))


def test_avoid_turns_away_from_the_nearer_side_not_the_side_with_more_bins() -> None:
    """Inside the safety distance with no gap, the chair "turns away from the nearer side"
    (docs/freespace.md, the command's docstring). A pole on the right (bins centred at
    y = -0.39, -0.37 m, 0.10 m ahead: 0.10 m from the body of a 0.70 m chair) and a wall on
    the left (y from 0.41 m, 0.5 m ahead: 0.51 m from the body) put 2 near bins on the right
    and 14 on the left; the code turned away from the mean of their y (+0.425 m), right,
    into the pole. Expected by hand: the nearer side is the pole's (0.10 < 0.51 m), so the
    steering is +pi/4 (left), at speed 0 (the pole is 0.10 m ahead in the corridor)."""
    from decision.avoidance import BinaryHistogramController

    cmd = BinaryHistogramController().command(_near_map({(-0.40, -0.36): 0.10, (0.40, 1.0): 0.5}),
                                              [0.0, 0.0, 0.0], [10.0, 0.0])
    assert cmd.mode == "avoid"
    assert cmd.steering == pytest.approx(np.pi / 4)
    assert cmd.speed == 0.0 and cmd.clearance == pytest.approx(0.10)


@pytest.mark.parametrize("wall", [0.40, 0.45, 0.50, 0.55, 0.60])
def test_avoid_turns_one_way_for_a_wall_straight_ahead(wall: float) -> None:
    """A wall straight ahead across the whole map is symmetric about the chair's axis: the
    code's own rule for that is +pi/4 (``lateral == 0``), but the mean of the near bins' y
    was a rounding error of either sign, so the turn depended on the bins and the distance
    (these 2 cm bins: left at 0.40 m, right at 0.45-0.60 m; bins from np.arange: right at
    0.40 and 0.60 m, left at 0.50 m). Expected by hand: +pi/4 at every distance; speed
    v_max clip((D - 0.5) / 1, 0, 1) cos(pi/4)."""
    from decision.avoidance import BinaryHistogramController

    cmd = BinaryHistogramController().command(_near_map({(-2.1, 2.1): wall}), [0.0, 0.0, 0.0], [10.0, 0.0])
    assert cmd.mode == "avoid" and cmd.steering == pytest.approx(np.pi / 4)
    assert cmd.speed == pytest.approx(max(0.0, wall - 0.5) * np.cos(np.pi / 4), abs=1e-12)


def test_control_avoid_turns_away_from_a_single_obstacle_on_either_side() -> None:
    """Control: one obstacle 0.3 m ahead at y = +0.41..+0.49 m (left) turns the chair right,
    -pi/4; mirrored to the right, left, +pi/4. Its bins lie inside the |y| <= 0.5 m
    corridor, so the clearance is 0.3 m and the speed 0."""
    from decision.avoidance import BinaryHistogramController

    left = BinaryHistogramController().command(_near_map({(0.40, 0.50): 0.3}), [0.0, 0.0, 0.0], [10.0, 0.0])
    right = BinaryHistogramController().command(_near_map({(-0.50, -0.40): 0.3}), [0.0, 0.0, 0.0], [10.0, 0.0])
    assert (left.mode, right.mode) == ("avoid", "avoid")
    assert left.steering == pytest.approx(-np.pi / 4) and right.steering == pytest.approx(np.pi / 4)
    assert left.speed == 0.0 and right.speed == 0.0


def test_the_clearance_corridor_covers_a_wide_chairs_body() -> None:
    """The speed follows the clearance in "the chair's corridor" (docs/freespace.md), taken as
    |y| <= d_s = 0.5 m whatever the chair: for a chair 1.2 m wide (half width 0.6 m) an
    obstacle 1.0 m ahead of its left side (bins y = 0.53-0.57 m) was outside the corridor and
    the chair drove at it at full speed, 1 m/s. Expected by hand: the obstacle is in front of
    the body, so the clearance is 1.0 m and the speed 1 m/s x clip((1.0 - 0.5) / (1.5 - 0.5),
    0, 1) = 0.5 m/s, straight on (it is 1.0 m away, beyond the 0.6 m of the avoid rule)."""
    from decision.avoidance import BinaryHistogramController

    wide = ChairGeometry(width=1.2, safe_width=1.4)
    cmd = BinaryHistogramController(chair=wide).command(_near_map({(0.52, 0.58): 1.0}), [0.0, 0.0, 0.0],
                                                        [10.0, 0.0])
    assert cmd.mode == "goal" and cmd.steering == 0.0
    assert cmd.clearance == pytest.approx(1.0) and cmd.speed == pytest.approx(0.5)


def test_control_the_default_chairs_corridor_is_the_safety_distance() -> None:
    """Control: for the default chair (0.70 m wide) the corridor stays |y| <= d_s = 0.5 m: the
    same obstacle at y = 0.53-0.57 m is outside it (clearance inf, full speed 1 m/s), and
    one at y = 0.43-0.47 m inside it (clearance 1.0 m, speed 0.5 m/s)."""
    from decision.avoidance import BinaryHistogramController

    outside = BinaryHistogramController().command(_near_map({(0.52, 0.58): 1.0}), [0.0, 0.0, 0.0], [10.0, 0.0])
    inside = BinaryHistogramController().command(_near_map({(0.42, 0.48): 1.0}), [0.0, 0.0, 0.0], [10.0, 0.0])
    assert outside.clearance == np.inf and outside.speed == pytest.approx(1.0)
    assert inside.clearance == pytest.approx(1.0) and inside.speed == pytest.approx(0.5)


def test_a_broken_pipe_inside_a_subcommand_is_the_quiet_141(monkeypatch: pytest.MonkeyPatch, tmp_path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    """``wheelsense score TRACKS BAG | true``: the sub-command's print to a pipe whose reader
    is gone raises BrokenPipeError. main documents that as status 141 (128 + SIGPIPE), a
    quiet stop, but _main caught it first as an OSError (BrokenPipeError is one) and printed
    "wheelsense score: error: [Errno 32] Broken pipe" with status 2 (seen in a shell). The
    earlier test replaced _main itself, so it never went through that handler. Expected: 141
    and nothing on stderr."""
    import sys

    import decision.cli as cli
    import decision.pipeline as pipeline

    def score_bag(*args: object, **kwargs: object) -> object:
        raise BrokenPipeError(32, "Broken pipe")  # what print raises when the reader has gone

    monkeypatch.setattr(pipeline, "score_bag", score_bag)
    with open(tmp_path / "stdout", "w") as out:
        monkeypatch.setattr(sys, "stdout", out)
        assert cli.main(["score", "tracks.jsonl", "run.bag"]) == 141
    assert "error" not in capsys.readouterr().err


def test_control_an_os_error_inside_a_subcommand_is_still_one_line_and_2(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """Control: any other OSError from a sub-command (a full disk) stays one line on stderr
    naming the command, status 2."""
    import decision.cli as cli
    import decision.pipeline as pipeline

    def score_bag(*args: object, **kwargs: object) -> object:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pipeline, "score_bag", score_bag)
    assert cli.main(["score", "tracks.jsonl", "run.bag"]) == 2
    assert capsys.readouterr().err.strip() == "wheelsense score: error: [Errno 28] No space left on device"


def test_a_one_ray_sensor_looks_straight_ahead() -> None:
    """RangeSensor spreads ``n_rays`` evenly over the field of view; one ray came out of
    np.linspace(-25 deg, 25 deg, 1) as the right edge of the view, -25 deg, so a chair facing a
    wall 3 m ahead saw it at (3, -3 tan 25 deg) = (3, -1.40), 3.31 m along the ray. Expected
    by hand: the one ray looks straight ahead and returns (3, 0) (no noise, no drop-out)."""
    from decision.world2d import RangeSensor, doorway_world

    world = doorway_world(door_width=0.5, wall_x=3.0, door_centre=2.0)  # wall ahead, door aside
    pts = RangeSensor(n_rays=1, sigma_d=0.0, dropout=0.0).scan(world, [0.0, 0.0, 0.0], np.random.default_rng(0))
    np.testing.assert_allclose(pts, [[3.0, 0.0]], atol=1e-12)


def test_control_three_rays_span_the_view_edge_to_edge() -> None:
    """Control: three rays over 50 deg are -25, 0 and +25 deg; against the wall 3 m ahead they
    hit (3, -3 tan 25), (3, 0) and (3, 3 tan 25) by hand (3 / cos 25 = 3.31 m < 5 m)."""
    from decision.world2d import RangeSensor, doorway_world

    world = doorway_world(door_width=0.5, wall_x=3.0, door_centre=2.0)
    pts = RangeSensor(n_rays=3, sigma_d=0.0, dropout=0.0).scan(world, [0.0, 0.0, 0.0], np.random.default_rng(0))
    t = 3.0 * np.tan(np.deg2rad(25.0))
    np.testing.assert_allclose(pts, [[3.0, -t], [3.0, 0.0], [3.0, t]], atol=1e-12)


def test_a_door_past_the_end_of_the_wall_is_refused() -> None:
    """doorway_world(door_width=1.3, door_centre=5.5) with the default half length L = 6 m
    built the left wall block over y from L = 6.0 to y_c + w/2 = 6.15 m, which lies inside the
    door (4.85-6.15 m): the world said door_width 1.3 m while 0.15 m of it was wall, and the
    door's centre point (5.06, 5.5) was 0.50 m from a wall, not 0.65 m. Expected: a door
    that does not lie inside the wall (|y_c| + w/2 >= L) is a ValidationError naming
    door_centre."""
    from decision.world2d import doorway_world
    from estimation.errors import ValidationError

    with pytest.raises(ValidationError, match="door_centre"):
        doorway_world(door_width=1.3, door_centre=5.5)
    with pytest.raises(ValidationError, match="door_centre"):
        doorway_world(door_width=1.3, door_centre=-5.5)


def test_control_an_off_centre_door_inside_the_wall_is_built() -> None:
    """Control: a 1.3 m door centred at y = 5.0 m (4.35-5.65 m, inside L = 6 m): its centre
    in the door plane, (5.06, 5.0), is 0.65 m from the frames by hand (half the width)."""
    from decision.world2d import doorway_world

    w = doorway_world(door_width=1.3, door_centre=5.0)
    assert w.clearance([5.06, 5.0]) == pytest.approx(0.65)


def test_the_estimator_refuses_a_model_passed_as_its_chair() -> None:
    """FreespaceEstimator(BRModel().floats()), the docs' float model passed positionally,
    took the model as ``chair`` without a word: step() then ran the default Fraction model
    (posteriors came out as Fractions, the cost the float model is for) and only observe()
    failed later, with an AttributeError ('BRModel' object has no attribute 'height').
    Expected: a ValidationError naming ``chair`` at construction."""
    from decision.freespace import BRModel, FreespaceEstimator
    from estimation.errors import ValidationError

    with pytest.raises(ValidationError, match="chair: expected a ChairGeometry"):
        FreespaceEstimator(BRModel().floats())  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="model: expected a BRModel"):
        FreespaceEstimator(model=ChairGeometry())  # type: ignore[arg-type]


def test_control_the_float_model_by_keyword_runs_in_floats_by_hand() -> None:
    """Control: model=BRModel().floats() steps in floats; one "stop" frame reading FS from the
    prior 1/2 gives P(FS) = 0.9 x 0.5 / (0.9 x 0.5 + 0.1 x 0.5) = 0.9 (equation 7, by hand)."""
    from decision.freespace import BRModel, FreespaceEstimator

    d = FreespaceEstimator(model=BRModel().floats(), window=1).step("stop", "FS", "FS")
    p = d.height_posterior["FS"]
    assert isinstance(p, float) and p == pytest.approx(0.9)
    assert d.status == "pass"
