"""Tests of perception.stereo: camera model, SAD matcher, point and distance maps, gaps."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from perception.stereo import (
    DisparityMap,
    DistanceMap,
    PointMap,
    SADMatcher,
    StereoCamera,
    as_gray_pair,
    distance_map,
    extract_freespace,
    free_runs,
    opencv_available,
    point_map,
    subpixel_offset,
)


def _texture(h: int, w: int, seed: int) -> np.ndarray:
    """Smooth random texture: Gaussian-blurred noise, 0..255 (sigma 1.2 px keeps it matchable)."""
    rng = np.random.default_rng(seed)
    img = ndimage.gaussian_filter(rng.random((h, w + 64)), 1.2)
    img = (img - img.min()) / (img.max() - img.min())
    return 255.0 * img


def _shifted_pair(d: int, h: int = 60, w: int = 120, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Left = base[:, 0:w], right = base[:, d:d+w]: left pixel u shows what right pixel u - d shows."""
    base = _texture(h, w, seed)
    left = base[:, :w]
    right = base[:, d:d + w]
    return left.astype(np.uint8), right.astype(np.uint8)


# ---------------------------------------------------------------- camera


def test_camera_depth_hand_computed() -> None:
    cam = StereoCamera(f=700.0, baseline=0.12, cx=320.0, cy=240.0)
    # Z = f B / d = 700 * 0.12 / 28 = 84 / 28 = 3.0 m
    assert cam.depth(28.0) == pytest.approx(3.0)
    cam2 = StereoCamera(f=700.0, baseline=0.12, cx=320.0, cy=240.0, doffs=2.0)
    # Z = 84 / (28 + 2) = 2.8 m
    assert cam2.depth(28.0) == pytest.approx(2.8)
    assert cam.depth(0.0) == np.inf


@pytest.mark.parametrize("baseline", [0.0, -0.1])
def test_camera_rejects_non_positive_baseline(baseline: float) -> None:
    with pytest.raises(ValidationError, match="baseline"):
        StereoCamera(f=700.0, baseline=baseline, cx=0.0, cy=0.0)


def test_camera_rejects_bad_focal_and_nan() -> None:
    with pytest.raises(ValidationError, match="f:"):
        StereoCamera(f=0.0, baseline=0.1, cx=0.0, cy=0.0)
    with pytest.raises(NonFiniteError, match="cx"):
        StereoCamera(f=1.0, baseline=0.1, cx=float("nan"), cy=0.0)


@given(st.floats(0.5, 40.0), st.floats(100.0, 2000.0), st.floats(0.05, 0.5))
@settings(max_examples=50, deadline=None)
def test_camera_depth_disparity_round_trip(z: float, f: float, b: float) -> None:
    cam = StereoCamera(f=f, baseline=b, cx=0.0, cy=0.0, doffs=1.5)
    assert cam.depth(cam.disparity(z)) == pytest.approx(z, rel=1e-9)


# ---------------------------------------------------------------- matcher


@pytest.mark.parametrize("d", [3, 11])
def test_integer_shift_is_recovered_exactly(d: int) -> None:
    left, right = _shifted_pair(d)
    disp = SADMatcher(num_disparities=16, subpixel=False, n_threads=1).compute(left, right)
    inner = disp.disparity[8:-8, 24:-8]
    ok = np.isfinite(inner)
    assert ok.mean() > 0.95
    assert np.all(inner[ok] == d)


def _brute_force_wta(m: SADMatcher, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """argmin_d (the first on ties) of a SAD computed independently: an exact integer box sum
    (scipy.ndimage.correlate with a block of ones, int64) over |I_L - I_R(u - d)| of the same
    prefiltered images, d in [min_disparity, min_disparity + num_disparities). (A float box mean,
    uniform_filter, breaks exact ties by rounding.)"""
    r = m.block_size // 2
    pl = np.pad(m._prefilter(left.astype(np.float32)).astype(np.int64), r, mode="reflect")
    pr = np.pad(m._prefilter(right.astype(np.float32)).astype(np.int64), r, mode="reflect")
    costs = []
    ds = range(m.min_disparity, m.min_disparity + m.num_disparities)
    ones = np.ones((m.block_size, m.block_size), dtype=np.int64)
    for d in ds:
        diff = np.full_like(pl, 10**9)
        diff[:, d:] = np.abs(pl[:, d:] - pr[:, : pl.shape[1] - d])
        costs.append(ndimage.correlate(diff, ones, mode="constant")[r:-r, r:-r])
    return m.min_disparity + np.argmin(np.stack(costs), axis=0).astype(float)


def _noisy_pair() -> tuple[np.ndarray, np.ndarray]:
    left, right = _shifted_pair(5, h=40, w=80, seed=3)
    noise = np.random.default_rng(1).integers(0, 12, left.shape)
    return left, np.clip(right.astype(int) + noise, 0, 255).astype(np.uint8)


@pytest.mark.parametrize(("block", "cap"), [(5, 31), (9, 31), (7, 100)])
def test_wta_matches_brute_force_sad_oracle(block: int, cap: int) -> None:
    """With every check off, the disparity is the argmin of the brute-force SAD. Cap 31 keeps the
    differences (<= 62) in int8 and sums of up to 4 of them (<= 248) in uint8; cap 100 (differences up
    to 200) takes the plain uint8 difference and uint16 sums throughout."""
    left, right = _noisy_pair()
    m = SADMatcher(num_disparities=12, block_size=block, prefilter_cap=cap, texture_threshold=0,
                   uniqueness_ratio=0, lr_max_diff=None, subpixel=False, n_threads=1)
    got = m.compute(left, right).disparity
    want = _brute_force_wta(m, left, right)
    # Columns u < d + M see the padding differently; compare where every candidate is inside.
    assert np.array_equal(got[:, 16:], want[:, 16:])


def test_min_disparity_matches_brute_force_sad_oracle() -> None:
    """min_disparity = 3 searches d in [3, 15): the same oracle over that range. Columns 0-2 have
    no partner at any candidate (u - d < 0) and must be holes, with the checks on as well."""
    left, right = _noisy_pair()
    m = SADMatcher(num_disparities=12, min_disparity=3, block_size=5, texture_threshold=0,
                   uniqueness_ratio=0, lr_max_diff=None, subpixel=False, n_threads=1)
    got = m.compute(left, right).disparity
    assert np.array_equal(got[:, 19:], _brute_force_wta(m, left, right)[:, 19:])
    assert np.all(np.isnan(got[:, :3]))
    checked = SADMatcher(num_disparities=12, min_disparity=3, n_threads=1).compute(left, right).disparity
    assert np.all(np.isnan(checked[:, :3]))
    assert np.nanmedian(checked[8:-8, 24:-8]) == pytest.approx(5.0, abs=0.25)


def _brute_force_costs(m: SADMatcher, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The SAD cost volume (D, H, W) of :func:`_brute_force_wta`, 10**9-scale where u < d."""
    r = m.block_size // 2
    pl = np.pad(m._prefilter(left.astype(np.float32)).astype(np.int64), r, mode="reflect")
    pr = np.pad(m._prefilter(right.astype(np.float32)).astype(np.int64), r, mode="reflect")
    ones = np.ones((m.block_size, m.block_size), dtype=np.int64)
    out = []
    for d in range(m.min_disparity, m.min_disparity + m.num_disparities):
        diff = np.full_like(pl, 10**9)
        diff[:, d:] = np.abs(pl[:, d:] - pr[:, : pl.shape[1] - d])
        out.append(ndimage.correlate(diff, ones, mode="constant")[r:-r, r:-r])
    return np.stack(out)


@pytest.mark.parametrize("d0", [0, 1, 3])
def test_left_right_check_matches_brute_force_with_a_min_disparity(d0: int) -> None:
    """The left winner d_L(u) = argmin_d C(d, u) must agree within lr_max_diff with the right
    winner d_R(u') = argmin_d C(d, u' + d) at its partner u' = u - d_L(u), both computed here from
    an independent cost volume. With min_disparity d0 > 0 the check read C(d, u' + d - d0): a
    pixel d0 columns off (Motorcycle lost 9 % of its valid pixels at d0 = 7, where no true
    disparity is below 7.2)."""
    h, w = 60, 140
    bg, fg = _texture(h, w, 5), _texture(h, w, 6)
    left, right = bg[:, :w].copy(), bg[:, 4:4 + w].copy()  # background at d = 4
    left[:, 70:100] = fg[:, 10:40]
    right[:, 58:88] = fg[:, 10:40]  # foreground at d = 12
    m = SADMatcher(num_disparities=16, min_disparity=d0, block_size=5, texture_threshold=0,
                   uniqueness_ratio=0, subpixel=False, n_threads=1, lr_max_diff=0)
    got = m.compute(left, right).disparity
    cost = _brute_force_costs(m, left, right)
    k_left = np.argmin(cost, axis=0)
    n_d = m.num_disparities
    u = np.arange(w)
    diag = np.full((n_d, h, w), 10**12)  # diag[k, r, u'] = C(d0 + k, u' + d0 + k)
    for k in range(n_d):
        cols = u + d0 + k
        inside = cols < w
        diag[k][:, inside] = cost[k][:, cols[inside]]
    k_right = np.argmin(diag, axis=0)
    partner = u[None, :] - (k_left + d0)
    ok = (partner >= 0) & (np.abs(np.take_along_axis(k_right, np.clip(partner, 0, w - 1), axis=1) - k_left) == 0)
    # rows and columns where every window and candidate lies inside the image
    region = (slice(4, -4), slice(d0 + n_d + 4, w - n_d - 4))
    assert np.array_equal(np.isfinite(got)[region], ok[region])
    assert np.array_equal(got[region][ok[region]], (k_left + d0)[region][ok[region]])


def test_subpixel_disparities_stay_in_range_and_keep_a_partner() -> None:
    """At u = d (the partner is the right image's first column) the next disparity has no
    partner; its cost (the window against padding) was fed to the curve fit, which gave offsets
    of up to 8 px (equiangular) and 93 px (parabola) on Motorcycle, past d0 + n_d - 1 and past u."""
    from skimage import data

    left, right, _ = data.stereo_motorcycle()
    for fit in ("equiangular", "parabola"):
        m = SADMatcher(num_disparities=64, subpixel_fit=fit)
        d = m.compute(left, right).disparity
        u = np.broadcast_to(np.arange(d.shape[1])[None, :], d.shape)
        fin = np.isfinite(d)
        assert np.all(d[fin] >= -0.5) and np.all(d[fin] <= 63.5)
        assert np.all(d[fin] <= u[fin] + 0.5)
        integer = dataclasses.replace(m, subpixel=False).compute(left, right).disparity
        assert np.nanmax(np.abs(d - integer)) <= 0.5


def test_subpixel_offset_is_exact_for_its_own_cost_shape() -> None:
    # V-shaped cost 10 |d - 0.3| at d = -1, 0, 1: 13, 3, 7. Equiangular: (13 - 7) / (2 max(10, 4))
    # = 0.3 exactly; the parabola: 6 / (2 (13 + 7 - 6)) = 6 / 28 = 0.2142857 (pulled towards 0).
    assert subpixel_offset(13.0, 3.0, 7.0, "equiangular") == pytest.approx(0.3)
    assert subpixel_offset(13.0, 3.0, 7.0, "parabola") == pytest.approx(6 / 28)
    # Quadratic cost 10 (d - 0.3)^2: 16.9, 0.9, 4.9. Parabola: 12 / (2 (16.9 + 4.9 - 1.8)) = 0.3;
    # equiangular: 12 / (2 x 16) = 0.375.
    assert subpixel_offset(16.9, 0.9, 4.9, "parabola") == pytest.approx(0.3)
    assert subpixel_offset(16.9, 0.9, 4.9, "equiangular") == pytest.approx(0.375)
    # Mirror images give opposite offsets; flat costs and non-interior winners give 0.
    np.testing.assert_allclose(subpixel_offset([7.0, 13.0], [3.0, 3.0], [13.0, 7.0]), [-0.3, 0.3])
    assert subpixel_offset(5.0, 5.0, 5.0, "equiangular") == 0.0
    assert subpixel_offset(13.0, 3.0, 7.0, interior=False) == 0.0
    with pytest.raises(ValidationError, match="fit"):
        subpixel_offset(1.0, 0.0, 1.0, "cubic")
    with pytest.raises(ValidationError, match="subpixel_fit"):
        SADMatcher(subpixel_fit="cubic")  # type: ignore[arg-type]


@given(st.floats(-0.5, 0.5), st.floats(0.1, 100.0))
@settings(max_examples=60, deadline=None)
def test_equiangular_recovers_any_v_shaped_minimum(x0: float, slope: float) -> None:
    c = slope * np.abs(np.array([-1.0, 0.0, 1.0]) - x0)
    assert subpixel_offset(c[0], c[1], c[2], "equiangular") == pytest.approx(x0, abs=1e-9)


@pytest.mark.parametrize("fit", ["parabola", "equiangular"])
def test_subpixel_shift(fit: str) -> None:
    """A smooth texture shifted by 4.5 px: either fit puts the disparity within 0.25 px."""
    h, w = 50, 100
    x = np.arange(w + 20, dtype=float)
    rng = np.random.default_rng(2)
    base = ndimage.gaussian_filter(rng.random((h, w + 20)), 2.0)
    shifted = np.array([np.interp(x + 4.5, x, row) for row in base])
    # right[u'] = base(u' + 4.5), so right[u - 4.5] = base(u) = left[u]: disparity 4.5.
    left = (255 * (base - base.min()) / np.ptp(base))[:, :w]
    right = (255 * (shifted - base.min()) / np.ptp(base))[:, :w]
    disp = SADMatcher(num_disparities=16, n_threads=1, subpixel_fit=fit).compute(left, right).disparity[6:-6, 24:-6]
    ok = np.isfinite(disp)
    assert ok.mean() > 0.8
    assert np.median(np.abs(disp[ok] - 4.5)) < 0.25


def test_threads_do_not_change_the_result() -> None:
    left, right = _shifted_pair(7, h=70)
    a = SADMatcher(num_disparities=16, n_threads=1, strip_rows=8).compute(left, right).disparity
    b = SADMatcher(num_disparities=16, n_threads=2, strip_rows=8).compute(left, right).disparity
    assert np.array_equal(np.nan_to_num(a, nan=-1), np.nan_to_num(b, nan=-1))


def test_texture_check_rejects_flat_region() -> None:
    left, right = _shifted_pair(4)
    left[:, 40:80] = 128
    right[:, 36:76] = 128
    disp = SADMatcher(num_disparities=16, n_threads=1).compute(left, right)
    assert not disp.measured[10:-10, 50:70].any()


def test_uniqueness_rejects_periodic_texture() -> None:
    """Stripes of period 6 px match equally well at d and d +- 6: ambiguous, so rejected."""
    u = np.arange(120)
    row = 128 + 100 * np.sin(2 * np.pi * u / 6)
    img = np.tile(row, (40, 1))
    left, right = img[:, 3:103].astype(np.uint8), img[:, 0:100].astype(np.uint8)
    on = SADMatcher(num_disparities=16, n_threads=1, lr_max_diff=None).compute(left, right)
    off = SADMatcher(num_disparities=16, n_threads=1, lr_max_diff=None, uniqueness_ratio=0).compute(left, right)
    assert on.measured[5:-5, 20:-5].mean() < 0.05
    assert off.measured[5:-5, 20:-5].mean() > 0.9


def test_left_right_check_removes_occluded_pixels() -> None:
    """Background at d = 2 with a foreground block at d = 10: the left image's band of
    10 - 2 = 8 px just left of the block is not visible in the right image."""
    h, w = 60, 140
    bg = _texture(h, w, 5)
    fg = _texture(h, w, 6)
    left = bg[:, :w].copy()
    right = bg[:, 2:2 + w].copy()
    left[:, 70:100] = fg[:, 10:40]
    right[:, 60:90] = fg[:, 10:40]
    occluded = (slice(10, -10), slice(63, 69))
    on = SADMatcher(num_disparities=16, n_threads=1, block_size=5).compute(left, right)
    off = SADMatcher(num_disparities=16, n_threads=1, block_size=5, lr_max_diff=None).compute(left, right)
    assert on.measured[occluded].mean() < off.measured[occluded].mean()
    assert on.measured[occluded].mean() < 0.35


def test_fill_holes_uses_background_disparity() -> None:
    disp = np.array([[2.0, np.nan, np.nan, 9.0], [np.nan, 5.0, np.nan, np.nan]], dtype=np.float32)
    from perception.stereo import _fill_background

    out = _fill_background(disp)
    # Row 0: holes between 2 and 9 take min(2, 9) = 2; row 1: only 5 is valid.
    assert np.array_equal(out, np.array([[2, 2, 2, 9], [5, 5, 5, 5]], dtype=np.float32))


@pytest.mark.skipif(not opencv_available(), reason="OpenCV (cv2) is not installed")
def test_opencv_backend_agrees_on_integer_shift() -> None:
    left, right = _shifted_pair(6, h=80, w=160)
    ours = SADMatcher(num_disparities=16, n_threads=1).compute(left, right).disparity
    cv = SADMatcher(num_disparities=16, backend="opencv").compute(left, right).disparity
    both = np.isfinite(ours) & np.isfinite(cv)
    both[:, :40] = False
    assert both.sum() > 3000
    assert np.median(np.abs(cv[both] - 6)) < 0.1
    assert np.median(np.abs(ours[both] - 6)) < 0.1


def test_motorcycle_accuracy_regression() -> None:
    """Middlebury Motorcycle (quarter size): holes filled, < 31% of valid pixels off by > 0.5 px
    (StereoBM measured 31.0% with holes counted; docs/benchmarks/stereo.md)."""
    from skimage.data import stereo_motorcycle

    left, right, gt = stereo_motorcycle()
    disp = SADMatcher(num_disparities=64, fill_holes=True).compute(left, right).disparity
    valid = np.isfinite(gt)
    err = np.abs(np.where(np.isfinite(disp), disp, np.inf) - gt)[valid]
    assert np.mean(err > 0.5) < 0.31


# ---------------------------------------------------------------- bad input


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 7), st.sampled_from(["uint8", "uint16", "float32", "float64"]), st.integers(0, 2**31))
def test_colour_to_grey_equals_numpy_channel_mean(n_ch: int, dtype: str, seed: int) -> None:
    """The grey image is numpy's float32 channel mean, to the bit (oracle: ndarray.mean)."""
    rng = np.random.default_rng(seed)
    img = (rng.random((5, 6, n_ch)) * 255).astype(dtype)
    grey, _ = as_gray_pair(img, img)
    # grey + alpha and RGBA: the alpha channel (the last) is no intensity and is left out
    colour = img[..., : n_ch - 1] if n_ch in (2, 4) else img
    want = colour.astype(np.float32).mean(axis=2)
    assert grey.dtype == np.float32
    assert np.array_equal(grey, want)


def test_pair_of_different_sizes_is_rejected() -> None:
    with pytest.raises(ShapeError, match="right"):
        SADMatcher().compute(np.zeros((10, 12), np.uint8), np.zeros((10, 13), np.uint8))


def test_pair_of_different_dtypes_is_rejected() -> None:
    with pytest.raises(ValidationError, match="dtype"):
        SADMatcher().compute(np.zeros((10, 12), np.uint8), np.zeros((10, 12), np.float32))


def test_bad_images_are_rejected() -> None:
    with pytest.raises(ShapeError, match="left"):
        as_gray_pair(np.zeros(12), np.zeros(12))
    bad = np.zeros((8, 8), np.float32)
    bad[2, 2] = np.nan
    with pytest.raises(NonFiniteError):
        as_gray_pair(bad, np.zeros((8, 8), np.float32))
    with pytest.raises(ValidationError, match="dtype"):
        as_gray_pair(np.zeros((8, 8), bool), np.zeros((8, 8), bool))


@pytest.mark.parametrize("kwargs", [{"block_size": 4}, {"num_disparities": 1}, {"backend": "gpu"},
                                    {"lr_max_diff": -1}, {"median_size": 2}])
def test_bad_matcher_parameters(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        SADMatcher(**kwargs)  # type: ignore[arg-type]


def test_all_zero_disparity_is_rejected() -> None:
    cam = StereoCamera(f=100.0, baseline=0.1, cx=5.0, cy=5.0)
    with pytest.raises(ValidationError, match="every disparity is 0"):
        point_map(np.zeros((10, 10)), cam, 1.0)


def test_no_valid_pixel_is_rejected() -> None:
    cam = StereoCamera(f=100.0, baseline=0.1, cx=5.0, cy=5.0)
    with pytest.raises(ValidationError, match="no valid pixel"):
        point_map(np.full((10, 10), np.nan), cam, 1.0)
    unmeasured = DisparityMap(np.full((4, 4), 3.0, np.float32), np.zeros((4, 4), bool))
    with pytest.raises(ValidationError, match="no valid pixel"):
        point_map(unmeasured, cam, 1.0)


# ---------------------------------------------------------------- point map


def test_point_map_hand_computed() -> None:
    cam = StereoCamera(f=100.0, baseline=0.1, cx=50.0, cy=40.0)
    disp = np.full((80, 100), np.nan)
    disp[40, 60] = 10.0  # Z = 100 * 0.1 / 10 = 1 m; X = (60 - 50) * 1 / 100 = 0.1 m; Y = 0
    disp[20, 50] = 5.0  # Z = 2 m; X = 0; Y = (20 - 40) * 2 / 100 = -0.4 m (up)
    pts = point_map(disp, cam, camera_height=1.2)
    got = {(int(r), int(c)): p for r, c, p in zip(pts.rows, pts.cols, pts.xyz, strict=True)}
    # body frame: x = Z, y = -X, z = h_c - Y
    np.testing.assert_allclose(got[(40, 60)], [1.0, -0.1, 1.2])
    np.testing.assert_allclose(got[(20, 50)], [2.0, 0.0, 1.6])


def test_point_map_border_skips_padded_windows() -> None:
    cam = StereoCamera(f=100.0, baseline=0.1, cx=5.0, cy=5.0)
    disp = np.full((10, 10), 4.0)
    # border 2 keeps rows and columns 2..7: 6 x 6 = 36 of the 100 pixels
    assert len(point_map(disp, cam, 1.0, border=2)) == 36
    assert len(point_map(disp, cam, 1.0)) == 100


# ---------------------------------------------------------------- distance map and gaps


def _points(xyz: list[list[float]]) -> PointMap:
    a = np.array(xyz, dtype=float)
    idx = np.arange(len(a))
    return PointMap(a, idx, idx)


def test_distance_map_minimum_and_percentile() -> None:
    # bin width 0.5 over [-1, 1): bins [-1,-.5), [-.5,0), [0,.5), [.5,1)
    xyz = [[3.0, -0.8, 0.3], [2.5, -0.7, 0.3], [4.0, -0.6, 0.3],  # bin 0
           [1.0, 0.2, 0.3], [1.5, 0.3, 0.3], [2.0, 0.4, 0.3], [9.0, 0.1, 0.3],  # bin 2 (9 m: out of range)
           [1.0, 0.7, 0.05]]  # bin 3, on the floor: ignored
    pts = _points(xyz)
    dm = distance_map(pts, lateral_range=(-1.0, 1.0), bin_width=0.5, percentile=None, min_points=1)
    np.testing.assert_allclose(dm.edges, [-1.0, -0.5, 0.0, 0.5, 1.0])
    assert list(dm.depth) == [2.5, np.inf, 1.0, np.inf]
    assert list(dm.counts) == [3, 0, 3, 0]
    dm50 = distance_map(pts, lateral_range=(-1.0, 1.0), bin_width=0.5, percentile=50.0, min_points=1)
    # numpy's "lower" percentile as the oracle: bin 0 {2.5, 3, 4} -> 3; bin 2 {1, 1.5, 2} -> 1.5
    assert dm50.depth[0] == np.percentile([3.0, 2.5, 4.0], 50, method="lower")
    assert dm50.depth[2] == np.percentile([1.0, 1.5, 2.0], 50, method="lower")


def test_overhead_height_needs_a_cluster() -> None:
    """Bin 1 is a gap between frames at 3 m: one stray point at 0.7 m does not lower it,
    a cluster of 8 points from 1.15 m up does."""
    wall = [[3.0, y, z] for y in (-0.9, -0.8, 0.8, 0.9) for z in np.linspace(0.2, 0.5, 10)]
    bar = [[3.0, y, 1.15 + 0.002 * k] for y in (-0.2, 0.0, 0.2) for k in range(8)]
    stray = [[3.1, 0.1, 0.7]]
    pts = _points(wall + bar + stray)
    dm = distance_map(pts, lateral_range=(-1.0, 1.0), bin_width=0.5, min_points=5, percentile=None)
    assert np.isinf(dm.depth[1]) and np.isinf(dm.depth[2])
    assert dm.height[1] == pytest.approx(1.15)
    assert dm.height[2] == pytest.approx(1.15)


def test_free_runs_hand_examples() -> None:
    inf = np.inf
    assert free_runs([3, 3, inf, inf, 3, 3], 0.5) == [(2, 3)]
    # A back wall at 5 m behind a 3 m door still makes a gap; 3.3 m does not (step 0.5).
    assert free_runs([3, 3, 5, 5, 3.2, 3], 0.5) == [(2, 3)]
    assert free_runs([3, 3, 3.3, 3.3, 3, 3], 0.5) == []
    # An oblique wall: depth grows by 0.2 m per bin, no jump.
    assert free_runs(np.linspace(2.0, 4.0, 11), 0.5) == []
    # Open at the end (no frame on the left): not a gap.
    assert free_runs([3, 3, inf, inf], 0.5) == []


@given(st.lists(st.one_of(st.floats(0.5, 6.0), st.just(np.inf)), min_size=2, max_size=40))
@settings(max_examples=100, deadline=None)
def test_free_runs_invariants(depth: list[float]) -> None:
    d = np.array(depth)
    runs = free_runs(d, 0.5)
    last = -1
    for s, e in runs:
        assert 0 < s <= e < d.size - 1 and s > last
        frame = min(d[s - 1], d[e + 1])
        assert np.all(d[s:e + 1] > frame + 0.5)
        last = e


def test_extract_freespace_from_hand_map() -> None:
    edges = np.linspace(-1.0, 1.0, 11)  # 0.2 m bins
    depth = np.array([3.0, 3.0, 3.0, np.inf, np.inf, np.inf, np.inf, 3.1, 3.0, 3.0])
    height = np.array([0.0, 0.0, 0.0, 2.0, 2.0, 2.0, 2.0, 0.0, 0.0, 0.0])
    dm = DistanceMap(edges, depth, height, np.full(10, 50))
    (gap,) = extract_freespace(dm)
    # Free bins 3..6 -> right edge = edges[3] = -0.4, left edge = edges[7] = 0.4
    assert gap.right == pytest.approx(-0.4) and gap.left == pytest.approx(0.4)
    assert gap.width == pytest.approx(0.8) and gap.centre == pytest.approx(0.0)
    assert gap.depth == 3.0 and gap.height == 2.0
    # Edge correction: 2 px at 3 m with f = 600 px is 1 cm per side.
    (wider,) = extract_freespace(dm, fattening_px=2.0, focal_px=600.0)
    assert wider.width == pytest.approx(0.82)
    with pytest.raises(ValidationError, match="focal_px"):
        extract_freespace(dm, fattening_px=2.0)


def test_dim_and_unit_float_images_are_matched_like_bright_uint8() -> None:
    # A rendered doorway at full brightness, at 1/8 of it (grey levels about 0-30, a dark
    # corridor) and as floats in [0, 1]. The prefilter is OpenCV's unnormalised x-Sobel, so a dim
    # pair keeps its texture; it once divided by 8 and matched 2.7 % of such a pair's pixels.
    from perception.stereo_render import demo_doorway_pair

    left, right, _, _ = demo_doorway_pair("open", shape=(120, 160))
    m = SADMatcher(num_disparities=32, n_threads=1)
    bright = m.compute(left, right)
    assert bright.valid.mean() > 0.8
    dim = m.compute(left // 8, right // 8)
    assert dim.valid.mean() > 0.6
    both = bright.valid & dim.valid
    assert np.median(np.abs(bright.disparity[both] - dim.disparity[both])) < 0.25
    unit = m.compute(left / 255.0, right / 255.0)
    agree = np.isclose(unit.disparity, bright.disparity, atol=1e-3) | (np.isnan(unit.disparity) & ~bright.valid)
    assert agree.mean() > 0.99


@pytest.mark.parametrize(("field", "bad"), [("block_size", 9.0), ("prefilter_cap", 31.5), ("lr_max_diff", 0.5),
                                            ("n_threads", 0), ("n_threads", -1), ("texture_threshold", np.nan),
                                            ("uniqueness_ratio", np.nan), ("num_disparities", True)])
def test_matcher_settings_of_the_wrong_kind_are_refused(field: str, bad: object) -> None:
    with pytest.raises(ValidationError, match=field):
        SADMatcher(**{field: bad})  # type: ignore[arg-type]


def test_images_smaller_than_the_block_are_refused() -> None:
    rng = np.random.default_rng(0)
    a, b = (rng.integers(0, 255, (3, 3)).astype(np.uint8) for _ in range(2))
    with pytest.raises(ShapeError, match="block_size"):
        SADMatcher(num_disparities=2, block_size=15).compute(a, b)


def test_distance_map_counts_every_measured_point_per_bin() -> None:
    # Three points in bin 0 (y in [-2, -1.98)): floor, obstacle, overhead; one in the last bin;
    # one behind the camera and one beyond max_range, not counted.
    from perception.stereo import PointMap, distance_map

    xyz = np.array([[1.0, -1.99, 0.0], [1.0, -1.99, 0.3], [1.0, -1.99, 2.0], [2.0, 1.99, 0.0],
                    [-1.0, 0.0, 0.3], [9.0, 0.0, 0.3]])
    dm = distance_map(PointMap(xyz, np.zeros(6, dtype=np.intp), np.zeros(6, dtype=np.intp)), min_points=1)
    assert dm.measured is not None and dm.measured[0] == 3 and dm.measured[-1] == 1
    assert int(dm.measured.sum()) == 4 and int(dm.counts.sum()) == 1


def test_a_camera_at_or_below_the_floor_is_refused() -> None:
    from perception.stereo import StereoCamera, point_map

    cam = StereoCamera(f=700.0, baseline=0.12, cx=2.0, cy=2.0)
    for h in (0.0, -1.0):
        with pytest.raises(ValidationError, match="camera_height"):
            point_map(np.full((5, 5), 10.0), cam, h)
