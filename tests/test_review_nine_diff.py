"""Review of 30876a1..HEAD (round nine): failing tests for bugs the diff introduced.

Expected values are derived by hand in each docstring, not from the library's output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from decision.avoidance import BinaryHistogramController
from estimation.errors import DataFormatError, ShapeError
from perception.stereo import REFERENCE_FOCAL, DistanceMap, PointMap, distance_map


def test_distance_map_min_points_default_is_20_at_the_reference_focal_for_any_bin_width() -> None:
    """distance_map's docstring: ``min_points`` None is "20 scaled by (f / f_ref)^2 ... at least 3,
    for a point map of known focal". At f = f_ref that is 20, whatever ``bin_width`` the caller
    passes. A wall bin of 25 standing points (z = 0.3 m, between floor_clearance 0.1 and
    wall_height 0.6) at x = 3 m has 25 >= 20 points, so its depth is 3 m (percentile 0: the
    nearest, all at 3 m). The code also multiplies by bin_width / 0.02: with bin_width 0.04
    min_points becomes 40 and the wall bin reads empty (inf); with the focal unknown (None) the
    same points give 3 m, so a caller that passed bin_width=0.04 before the diff (min_points 20)
    now loses every wall of 20-39 points a bin."""
    n = 25
    xyz = np.column_stack([np.full(n, 3.0), np.full(n, 0.01), np.full(n, 0.3)])
    rows = np.zeros(n, dtype=np.intp)
    kw = dict(lateral_range=(-0.2, 0.2), bin_width=0.04, percentile=0.0)
    unknown = distance_map(PointMap(xyz, rows, rows), **kw)
    k = int((0.01 + 0.2) // 0.04)
    assert unknown.depth[k] == 3.0  # focal None: min_points 20
    known = distance_map(PointMap(xyz, rows, rows, focal=REFERENCE_FOCAL), **kw)
    assert known.depth[k] == 3.0


def test_hand_made_map_with_a_through_of_the_wrong_length_is_a_shape_error() -> None:
    """The controller checks a hand-made DistanceMap's ``measured`` shape (ShapeError, one count a
    bin) but not the new ``through``, which DistanceMap.unseen now reads for every gap: a through
    of B - 1 counts fails inside numpy (a broadcast ValueError), not as the documented
    ShapeError of "a distance map gaps() rejects"."""
    edges = np.linspace(-1.0, 1.0, 11)
    depth = np.array([2.0, 2.0, 2.0, np.inf, np.inf, np.inf, np.inf, 2.0, 2.0, 2.0])
    dmap = DistanceMap(edges, depth, np.full(10, np.inf), np.full(10, 50), np.full(10, 50),
                       through=np.full(9, 5))
    with pytest.raises(ShapeError):
        BinaryHistogramController().gaps(dmap)


def test_two_namespaced_tf_topics_with_the_same_frames_are_not_merged_silently(tmp_path: Path) -> None:
    """Two robots recorded in one bag, each with its own namespaced TF (/robot1/tf, /robot2/tf)
    and, as ROS 2 namespacing leaves them without a frame_prefix, the same frame names
    odom -> laser. The diff reads every topic ending in /tf into one tree, keyed by
    (parent, child): the two robots' samples are interleaved into one edge. Robot 1 is at
    x = 0.5 k at t_k, robot 2 at x = 10 + 0.5 k at t_k + 0.01 s. By hand the laser of either
    robot at t_k + 0.005 is at x = 0.5 k (+ 10 for robot 2), within 0.005 m; the merged edge
    interpolates between the two robots, 10 m apart (x = 5 + 0.5 k). Expected: one robot's poses,
    or a DataFormatError that names the ambiguity (as a frame with two parents is refused)."""
    from perception.poses import sensor_poses
    from tests.perception.test_review_nine_perception import STAMPS, _scans, _tf, _write

    msgs = _scans()
    msgs += [("/robot1/tf", "tf", t, _tf(t, "odom", "laser", x=0.5 * k)) for k, t in enumerate(STAMPS)]
    msgs += [("/robot2/tf", "tf", t + 0.01, _tf(t + 0.01, "odom", "laser", x=10.0 + 0.5 * k))
             for k, t in enumerate(STAMPS)]
    msgs.sort(key=lambda m: m[2])
    bag = _write(tmp_path / "two", msgs)
    try:
        sp = sensor_poses(bag, "laser", np.asarray(STAMPS) + 0.005)  # between t_k and t_k + 0.01
    except DataFormatError:
        return
    x = sp.poses[:, 0]
    k = np.arange(len(STAMPS))
    assert np.allclose(x, 0.5 * k, atol=0.2) or np.allclose(x, 10.0 + 0.5 * k, atol=0.2), x


def test_distance_map_of_a_point_map_with_focal_zero_is_a_validation_error() -> None:
    """PointMap.focal is new and unchecked; distance_map divides by it (bin_width None:
    max_range / focal). A hand-made PointMap with focal 0 (a placeholder for "unknown", where
    None is meant) fails as a bare ZeroDivisionError from inside distance_map, not as the
    library's ValidationError (every other bad setting of distance_map raises one)."""
    from estimation.errors import ValidationError

    xyz = np.array([[3.0, 0.0, 0.3]])
    rows = np.zeros(1, dtype=np.intp)
    with pytest.raises(ValidationError):
        distance_map(PointMap(xyz, rows, rows, focal=0.0))
