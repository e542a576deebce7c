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
