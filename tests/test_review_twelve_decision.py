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

