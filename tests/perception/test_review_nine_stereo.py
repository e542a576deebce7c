"""Review nine of the stereo freespace chain: failing tests for bugs on unseen stereo data.

Every expected value is derived by hand (the scene geometry) or from an independent
library, never from the library's own output.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from decision.avoidance import BinaryHistogramController
from decision.freespace import evaluate_doorway
from perception.stereo import (
    DistanceMap,
    StereoCamera,
    as_gray_pair,
    distance_map,
    extract_freespace,
    measure_freespace,
    point_map,
)

F, B, H, W = 500.0, 0.12, 480, 640
CAM = StereoCamera(f=F, baseline=B, cx=(W - 1) / 2, cy=(H - 1) / 2)


def _closed_blank_door_pair() -> tuple[np.ndarray, np.ndarray]:
    """A fronto-parallel textured wall at Z = 3 m (d = fB/Z = 20 px) filling the whole view,
    with a closed, plain (textureless) door panel for |y| <= 0.5 m, i.e. columns
    u = cx - y f / Z in [236, 403] of the left image (and 20 px further left in the right)."""
    rng = np.random.default_rng(1)
    big = ndimage.gaussian_filter(rng.uniform(0, 255, (H, W + 40)), 1.0)
    big = (big - big.min()) / (big.max() - big.min()) * 255
    left, right = big[:, 20:20 + W].copy(), big[:, 40:40 + W].copy()  # right[u - 20] = left[u]
    left[:, 236:404] = 128
    right[:, 216:384] = 128
    return left.astype(np.uint8), right.astype(np.uint8)


def test_a_closed_textureless_door_is_not_an_open_gap() -> None:
    # The whole view is a wall 3 m away; the door in it is closed (a plain panel). The texture
    # check leaves the panel unmeasured (DistanceMap.measured == 0 there), and "not seen" must
    # not be read as "free": there is no opening to pass through.
    left, right = _closed_blank_door_pair()
    meas = measure_freespace(left, right, CAM, 1.0)
    unseen = [g for g in meas.gaps if g.right > -0.6 and g.left < 0.6]
    assert unseen == [], f"a gap through a closed blank door: {unseen}"
    decision = evaluate_doorway(left, right, CAM, 1.0, n_frames=5)
    assert decision.status != "pass", str(decision)


def _hand_map_with_unmeasured_panel() -> DistanceMap:
    # A wall at 3 m across the map, every bin measured (200 points), except the bins of a
    # 1.2 m plain panel at y in [0.2, 1.4] m: nothing measured there (measured = 0, depth inf).
    edges = np.round(np.arange(-2.0, 2.0001, 0.02), 10)
    c = 0.5 * (edges[1:] + edges[:-1])
    panel = (c > 0.2) & (c < 1.4)
    depth = np.where(panel, np.inf, 3.0)
    measured = np.where(panel, 0, 200)
    return DistanceMap(edges, depth, np.full(c.size, np.inf), np.where(panel, 0, 100), measured=measured)


def test_extract_freespace_does_not_cut_gaps_out_of_unmeasured_bins() -> None:
    assert extract_freespace(_hand_map_with_unmeasured_panel()) == ()


def test_the_histogram_controller_does_not_steer_into_an_unmeasured_panel() -> None:
    cmd = BinaryHistogramController().command(_hand_map_with_unmeasured_panel(), [0.0, 0.0, 0.0], [6.0, 0.0])
    # The only measured thing is a wall 3 m ahead; the chair must not latch a "gap" into
    # the unmeasured bins and drive for it.
    assert cmd.mode != "gap", cmd


def test_one_blank_frame_does_not_crash_the_doorway_decision() -> None:
    # A frame with no texture at all (lens covered, a plain wall filling the view, a dark frame)
    # is a frame in which nothing passable was seen, not an error about a "disparity" the
    # caller never passed.
    left, right = _closed_blank_door_pair()
    blank = np.full_like(left, 128)
    decision = evaluate_doorway([left, blank, left], [right, blank, right], CAM, 1.0)
    assert decision.status != "pass"


def test_a_grey_image_with_a_channel_axis_is_one_image() -> None:
    # (H, W, 1) is how several readers return a grey image; as_gray_pair accepts it, but
    # evaluate_doorway splits it into H "frames" of shape (W, 1) and fails with a message about
    # an image of shape (640, 1) the caller never passed.
    left, right = _closed_blank_door_pair()
    d1 = evaluate_doorway(left, right, CAM, 1.0, n_frames=1)
    d2 = evaluate_doorway(left[..., None], right[..., None], CAM, 1.0, n_frames=1)
    assert d2.status == d1.status


def test_a_float_pair_on_the_16_bit_scale_gets_8_bit_grey_levels() -> None:
    # A 16-bit camera's frames converted to float32 (e.g. after rectification with cv2.remap)
    # hold the same intensities as the uint16 frames; by hand, the 8-bit grey level of
    # v * 257 on the 16-bit scale is v * 257 * 255 / 65535 = v. The uint16 pair gets that,
    # the float pair is left at 0..65535 and the +-31 prefilter saturates on every gradient.
    rng = np.random.default_rng(2)
    v = ndimage.gaussian_filter(rng.uniform(0, 255, (40, 60)), 2.0).astype(np.float32)
    ga, _ = as_gray_pair(v * 257.0, v * 257.0)
    np.testing.assert_allclose(ga, v, rtol=1e-4, atol=1e-3)


def test_the_freespace_cli_takes_the_principal_point_and_doffs(tmp_path, capsys) -> None:
    # freespace_from_files takes cx, cy and doffs, but `wheelsense freespace` offers only
    # --focal, --baseline and --camera-height: every pair whose principal point is not at the
    # image centre (KITTI: cy = 172.9 for H = 375, centre 187) or whose doffs is not 0 (every
    # Middlebury pair, doffs of tens to hundreds of px) is triangulated with the wrong
    # geometry, silently. By hand: a cy error of 60 px moves every height by 60 Z / f = 0.26 m
    # at Z = 3 m, f = 686 px (a bar at 1.14 m reads 0.88 m).
    import imageio.v3 as iio

    from decision.cli import main
    from perception.stereo_render import doorway_scene, render_stereo

    cam = StereoCamera(f=686.24, baseline=0.12, cx=319.5, cy=300.0)
    frame = render_stereo(doorway_scene("open", distance=3.0), cam, (480, 640), rng=0)
    lp, rp = tmp_path / "l.png", tmp_path / "r.png"
    iio.imwrite(lp, frame.left)
    iio.imwrite(rp, frame.right)
    status = main(["freespace", str(lp), str(rp), "--focal", "686.24", "--baseline", "0.12",
                   "--cx", "319.5", "--cy", "300", "--doffs", "0"])
    assert status == 0
    assert "pass" in capsys.readouterr().out


def _door_disparity(w: int, h: int, f: float, baseline: float, hc: float = 1.0, wall: float = 3.0,
                    half_width: float = 0.45, back: float = 4.6, lintel: float = 2.0,
                    bar: tuple[float, float] | None = (1.15, 1.23)) -> tuple[np.ndarray, StereoCamera]:
    """Exact disparities d = f B / Z of a hand-built scene seen by a level camera hc above the
    floor, principal point at the centre: a wall at Z = ``wall`` with a door |y| <= half_width
    up to ``lintel``, a bar across the door at heights ``bar``, a back wall at Z = ``back``,
    the floor elsewhere. Ray of pixel (u, v): y = -(u - cx) Z / f, z = hc - (v - cy) Z / f."""
    cam = StereoCamera(f=f, baseline=baseline, cx=(w - 1) / 2, cy=(h - 1) / 2)
    v, u = np.mgrid[0:h, 0:w].astype(float)
    ya, za = -(u - cam.cx) / f, -(v - cam.cy) / f
    y, z = ya * wall, hc + za * wall
    solid = (np.abs(y) > half_width) | (z > lintel)
    if bar is not None:
        solid |= (z >= bar[0]) & (z <= bar[1])
    on_wall = (z >= 0) & solid
    on_back = ~on_wall & (hc + za * back >= 0)
    with np.errstate(divide="ignore"):
        floor = np.where(za < 0, -hc / za, np.inf)
    depth = np.where(on_wall, wall, np.where(on_back, back, floor))
    return f * baseline / depth, cam


@pytest.mark.parametrize("size", [(160, 120), (128, 96)])
def test_a_bar_below_the_chair_is_seen_at_low_resolution(size: tuple[int, int]) -> None:
    # Exact disparities, no matcher: a bar 8 cm high at 1.15 m across a 0.9 m door 3 m away.
    # At 160 x 120 (f = 171.6 px, 50 deg) the bar covers 0.08 f / Z = 4.6 rows and the top of
    # the view at the door is 1 + 3 (59.5 - 4) / 171.6 = 1.97 m, so the bar is in the image;
    # the gap's clear height must be the bar's 1.15 m. The fixed cluster_points = 8 (points
    # per 2 cm bin, sized for 640 x 480) drops it: height inf, view_top 1.97 >= 1.2, "FS".
    w, h = size
    f = (w / 2) / np.tan(np.deg2rad(50) / 2)
    disp, cam = _door_disparity(w, h, f, 0.12)
    pts = point_map(disp, cam, 1.0, border=4)
    dmap = distance_map(pts)
    gaps = extract_freespace(dmap, pts)
    assert len(gaps) == 1
    assert gaps[0].height == pytest.approx(1.15, abs=0.05)


def test_a_narrow_door_does_not_pass_at_low_resolution() -> None:
    # A 0.84 m door (safe width 0.9 m) 3 m away, rendered at 160 x 120: the scene's width is
    # fixed by construction, so every frame must be "obstacle" for the width. At 320 x 240
    # all three seeds read 0.84-0.87 m; at 160 x 120 seeds 1 and 2 read 0.93 and 0.91 m, "pass".
    from perception.stereo_render import default_camera, doorway_scene, render_stereo

    cam = default_camera(160, 120)
    statuses = []
    for seed in range(3):
        frame = render_stereo(doorway_scene("narrow", distance=3.0), cam, (120, 160), rng=seed)
        statuses.append(evaluate_doorway(frame.left, frame.right, cam, 1.0, n_frames=1).status)
    assert "pass" not in statuses, statuses


def test_a_closed_plain_door_over_a_seen_floor_is_no_gap() -> None:
    """The exact disparities of a wall 3 m away with a 0.9 m door, the floor in front of it
    seen, but the door closed by a plain panel that the matcher leaves unmeasured (NaN where
    the opening would be). By construction nothing beyond the wall's plane is seen in the
    panel's bins (the floor points there lie at x < 3 m), so there is no gap to pass: the
    panel's bins have ``measured > 0`` (the floor) and ``through == 0``. The open door (the same
    scene, the back wall and the floor behind the door seen) keeps its 0.9 m gap."""
    w, h = 640, 480
    f = (w / 2) / np.tan(np.deg2rad(50) / 2)
    disp, cam = _door_disparity(w, h, f, 0.12, bar=None)
    v, u = np.mgrid[0:h, 0:w].astype(float)
    y, z = -(u - cam.cx) / f * 3.0, 1.0 + -(v - cam.cy) / f * 3.0
    panel = (np.abs(y) <= 0.45) & (z >= 0) & (z <= 2.0)
    closed = np.where(panel, np.nan, disp)
    open_gaps = extract_freespace(distance_map(pts := point_map(disp, cam, 1.0, border=4)), pts)
    assert [round(g.left - g.right, 1) for g in open_gaps if abs(g.centre) < 0.2] == [0.9]
    dmap = distance_map(pts := point_map(closed, cam, 1.0, border=4))
    door = np.abs(dmap.centres) < 0.4
    assert (np.asarray(dmap.measured)[door] > 0).all() and (np.asarray(dmap.through)[door] == 0).all()
    assert [g for g in extract_freespace(dmap, pts) if abs(g.centre) < 0.45] == []
