"""Review round six: the distance map's robust depth and gap plane (hand-made point maps)."""

from __future__ import annotations

import numpy as np
import pytest

from perception.stereo import PointMap, distance_map


def _points(rows: list[tuple[float, float, float]]) -> PointMap:
    xyz = np.array(rows, dtype=float)
    return PointMap(xyz, np.zeros(len(xyz), np.intp), np.zeros(len(xyz), np.intp))


def test_the_robust_depth_skips_one_wrong_match_in_a_small_bin() -> None:
    # One 2 cm bin: 49 wall points at 3.0 m and one wrong match at 1.0 m. By hand, k =
    # max(1, floor(0.02 * 49)) = 1: the second smallest depth, 3.0. Before, k = 0 for every bin
    # of up to 50 points, so the bin's depth was the wrong match's 1.0 m.
    dm = distance_map(_points([(3.0, 0.011, 0.3)] * 49 + [(1.0, 0.011, 0.3)]))
    assert dm.depth[100] == 3.0
    # percentile 0 and None stay the plain minimum
    assert distance_map(_points([(3.0, 0.011, 0.3)] * 49 + [(1.0, 0.011, 0.3)]), percentile=None).depth[100] == 1.0
    assert distance_map(_points([(3.0, 0.011, 0.3)] * 49 + [(1.0, 0.011, 0.3)]), percentile=0.0).depth[100] == 1.0


def test_one_edge_bin_pulled_forward_does_not_move_the_gap_plane() -> None:
    # A door 1 m wide in a wall at 3.0 m with a bar at 1.15 m across it (points at x = 3.0 m).
    # The right frame's edge bin holds wrong matches at 2.4 m. The bar is searched up to the gap
    # plane + 0.3 m: from a plane at 2.4 m (the edge bin alone, before) it is not seen and the gap
    # reads unbounded above; the frame's three bins next to the gap have the median 3.0 m, so the
    # plane is 3.0 m and the bar is found.
    rows: list[tuple[float, float, float]] = []
    for i in range(10):  # right frame: bins of y in [-0.70, -0.50)
        y = -0.69 + 0.02 * i
        rows += [(2.4 if i == 9 else 3.0, y, 0.3)] * 25
    for i in range(10):  # left frame: bins of y in [0.50, 0.70)
        rows += [(3.0, 0.51 + 0.02 * i, 0.3)] * 25
    for i in range(50):  # the bar over the gap, y in [-0.50, 0.50)
        rows += [(3.0, -0.49 + 0.02 * i, 1.15)] * 10
        rows += [(3.5, -0.49 + 0.02 * i, 0.0)] * 3  # the floor seen through the door (DistanceMap.through)
    dm = distance_map(_points(rows))
    gap = slice(75, 125)
    assert np.all(np.isinf(dm.depth[gap]))
    assert dm.depth[74] == 2.4 and dm.depth[73] == 3.0
    assert np.allclose(dm.height[gap], 1.15)
    # the gap itself reports the same plane: 3.0 m, not the pulled edge bin's 2.4 m
    from perception.stereo import extract_freespace

    pts = _points(rows)
    [g] = extract_freespace(dm, pts)
    assert g.depth == 3.0 and g.height == pytest.approx(1.15)


def test_the_bar_seeds_a_reviewer_found_are_obstacles() -> None:
    # Rendered doors with the bar's underside at 1.15 m, lower than the 1.2 m chair (the scene's
    # truth): on these fresh seeds the bar was missed and the single-pair path said "pass".
    from decision.freespace import evaluate_doorway
    from perception.stereo_render import demo_doorway_pair

    for seed in (21, 233):
        left, right, cam, mount = demo_doorway_pair("bar", seed=seed)
        decision = evaluate_doorway(left, right, cam, mount)
        assert decision.status == "obstacle"
        assert decision.gap is not None and abs(decision.gap.height - 1.15) < 0.05


def test_float_pairs_with_a_little_overshoot_and_deep_integer_pairs_match() -> None:
    # A rendered open door. Before: one float pixel at 1.001 left the pair unscaled (no valid
    # pixel at all); 12- and 16-bit grey levels saturated the prefilter cap (bad pixels doubled).
    from perception.stereo import SADMatcher
    from perception.stereo_render import default_camera, doorway_scene, render_stereo

    fr = render_stereo(doorway_scene("open"), default_camera(), rng=11)
    left, right = fr.left.astype(np.uint8), fr.right.astype(np.uint8)
    m = SADMatcher()
    ref = m.compute(left, right).disparity
    f_left, f_right = left / 255.0, right / 255.0
    f_right[0, 0] = 1.001
    for other in (m.compute(f_left, f_right).disparity,
                  m.compute(left.astype(np.uint16) * 16, right.astype(np.uint16) * 16).disparity,
                  m.compute(left.astype(np.uint16) * 257, right.astype(np.uint16) * 257).disparity):
        both = np.isfinite(ref) & np.isfinite(other)
        assert both.sum() >= 0.99 * np.isfinite(ref).sum()
        assert np.abs(ref[both] - other[both]).mean() < 0.02


def test_the_opencv_backend_does_what_its_settings_say() -> None:
    # Its left-right check was documented as unavailable, though StereoBM has one
    # (disp12MaxDiff), and num_disparities=20 returned disparities up to 31 (StereoBM's 32).
    import pytest

    from perception.stereo import SADMatcher, opencv_available

    if not opencv_available():
        pytest.skip("OpenCV (cv2) is not installed")
    from skimage.data import stereo_motorcycle

    left, right, _ = stereo_motorcycle()
    lg, rg = left.mean(axis=2).astype(np.uint8), right.mean(axis=2).astype(np.uint8)
    on = SADMatcher(num_disparities=64, backend="opencv", lr_max_diff=1, fill_holes=False,
                    median_size=0).compute(lg, rg).disparity
    off = SADMatcher(num_disparities=64, backend="opencv", lr_max_diff=None, fill_holes=False,
                     median_size=0).compute(lg, rg).disparity
    assert np.isfinite(on).sum() < np.isfinite(off).sum()  # the check removes pixels
    narrow = SADMatcher(num_disparities=20, backend="opencv", fill_holes=False, median_size=0).compute(lg, rg)
    assert np.nanmax(narrow.disparity) < 19.5  # the last integer, 19, refined by under half a pixel


def test_point_map_border_and_min_disparity_are_checked() -> None:
    import pytest

    from estimation.errors import ValidationError
    from perception.stereo import SADMatcher, StereoCamera, point_map

    cam = StereoCamera(f=700.0, baseline=0.12, cx=50.0, cy=30.0)
    with pytest.raises(ValidationError, match="border: expected an integer >= 0"):
        point_map(np.full((60, 100), 10.0), cam, 1.0, border=-3)
    img = np.random.default_rng(0).integers(0, 255, (40, 60)).astype(np.uint8)
    with pytest.raises(ValidationError, match="min_disparity: expected less than the image width"):
        SADMatcher(min_disparity=64, num_disparities=16).compute(img, img)


def test_a_hot_pixel_does_not_change_a_deep_pairs_scale() -> None:
    # A 12-bit pair and the same pair with one pixel at 2048 (a hot pixel): the scale came from the
    # largest value, so that one pixel halved every other pixel's contrast and most of a
    # low-contrast frame fell below the texture threshold.
    from perception.stereo import as_gray_pair

    rng = np.random.default_rng(1)
    left = rng.integers(1000, 1051, (60, 80)).astype(np.uint16)
    right = np.roll(left, -5, axis=1)
    a, _ = as_gray_pair(left, right)
    hot = left.copy()
    hot[0, 0] = 2048
    b, _ = as_gray_pair(hot, right)
    assert np.array_equal(a[1:], b[1:])  # every other pixel on the same scale
