"""Tests of decision.freespace: the BR filter worked by hand, the decision rule, the one-call helpers."""

from __future__ import annotations

from fractions import Fraction as F
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decision.freespace import (
    BRModel,
    ChairGeometry,
    FreespaceEstimator,
    classify_gap,
    evaluate_doorway,
    freespace_from_files,
)
from estimation.errors import DataFormatError, ShapeError, UnknownLabelError, ValidationError
from perception.stereo import Gap, SADMatcher, measure_freespace
from perception.stereo_render import RenderNoise, default_camera, demo_doorway_pair, doorway_scene, render_stereo


def test_move_stop_sequence_by_hand() -> None:
    """Default model: a = b = 9/10, T_move stay 19/20, T_stop stay 99/100, prior 1/2.

    t=1, u=stop, z=FS:
      predicted FS = 99/100 * 1/2 + 1/100 * 1/2 = 1/2
      posterior FS = (9/10 * 1/2) / (9/10 * 1/2 + 1/10 * 1/2) = 9/10
    t=2, u=move, z=FS:
      predicted FS = 19/20 * 9/10 + 1/20 * 1/10 = 171/200 + 1/200 = 43/50
      posterior FS = (9/10 * 43/50) / (9/10 * 43/50 + 1/10 * 7/50) = 387/394
    t=3, u=move, z=OB:
      predicted FS = 19/20 * 387/394 + 1/20 * 7/394 = (7353 + 7) / 7880 = 7360/7880 = 184/197
      posterior FS = (1/10 * 184/197) / (1/10 * 184/197 + 9/10 * 13/197) = 184 / (184 + 117) = 184/301
    averaged over the 3 posteriors: (9/10 + 387/394 + 184/301) / 3
    """
    est = FreespaceEstimator(window=3)
    d1 = est.step("stop", "FS", "FS")
    rec = est.height_filter.history[-1]
    assert rec.predicted["FS"] == F(1, 2)
    assert d1.height_posterior["FS"] == F(9, 10)
    d2 = est.step("move", "FS", "OB")
    assert est.height_filter.history[-1].predicted["FS"] == F(43, 50)
    assert d2.height_posterior["FS"] == F(387, 394)
    d3 = est.step("move", "OB", "OB")
    assert est.height_filter.history[-1].predicted["FS"] == F(184, 197)
    assert d3.height_posterior["FS"] == F(184, 301)
    assert d3.height_fs == (F(9, 10) + F(387, 394) + F(184, 301)) / 3
    assert isinstance(d3.height_fs, F)
    # (9/10 + 387/394 + 184/301)/3 = 0.8312... >= 0.8 for the height ...
    assert d3.height_fs >= F(4, 5)
    # ... but the width saw FS, OB, OB: posteriors 9/10, then
    #   predicted 43/50 -> posterior (1/10*43/50)/(1/10*43/50 + 9/10*7/50) = 43/106,
    #   predicted 19/20*43/106 + 1/20*63/106 = (817 + 63)/2120 = 22/53 -> posterior 22/(22 + 279) = 22/301
    assert d3.width_posterior["FS"] == F(22, 301)
    assert d3.width_fs == (F(9, 10) + F(43, 106) + F(22, 301)) / 3
    assert d3.status == "undecided"  # width: mean 0.459 < 0.8 and P_av(OB) = 0.541 < 0.8
    assert not d3.passable


def test_decision_needs_both_filters_and_a_full_window() -> None:
    est = FreespaceEstimator(window=2)
    assert est.step("stop", "FS", "FS").status == "undecided"  # one posterior, window 2
    assert est.step("stop", "FS", "FS").status == "pass"
    est = FreespaceEstimator(window=2)
    est.step("stop", "OB", "FS")
    d = est.step("stop", "OB", "FS")
    assert d.status == "obstacle" and not d.passable


def test_threshold_is_inclusive() -> None:
    """With a = b = 4/5 and static states, one FS gives exactly 4/5 = P_th: a pass (>=)."""
    model = BRModel(p_fs_given_fs=F(4, 5), p_ob_given_ob=F(4, 5), stay_move=1, stay_stop=1)
    d = FreespaceEstimator(model=model, window=1, threshold=F(4, 5)).step("stop", "FS", "FS")
    assert d.height_fs == F(4, 5) and d.status == "pass"


@given(st.lists(st.tuples(st.sampled_from(["move", "stop"]), st.sampled_from(["FS", "OB"])), min_size=1,
                max_size=12))
@settings(max_examples=60, deadline=None)
def test_symmetric_model_mirrors_swapped_measurements(seq: list[tuple[str, str]]) -> None:
    """With a 1/2 prior and symmetric likelihoods and transitions, swapping every FS/OB
    measurement swaps the posterior: P_FS(z_1..t) = 1 - P_FS(swapped z_1..t), exactly."""
    swap = {"FS": "OB", "OB": "FS"}
    a, b = FreespaceEstimator(window=1), FreespaceEstimator(window=1)
    for u, z in seq:
        da = a.step(u, z, z)
        db = b.step(u, swap[z], swap[z])
        assert da.height_posterior["FS"] == 1 - db.height_posterior["FS"]
        assert da.height_posterior["FS"] + da.height_posterior["OB"] == 1


def test_classify_gap_compares_with_the_chair() -> None:
    chair = ChairGeometry(height=1.2, safe_width=0.9)
    assert classify_gap(Gap(-0.45, 0.45, 3.0, 1.2), chair) == ("FS", "FS")  # equal counts as FS
    assert classify_gap(Gap(-0.45, 0.45, 3.0, 1.15), chair) == ("OB", "FS")
    assert classify_gap(Gap(-0.4, 0.4, 3.0, 2.0), chair) == ("FS", "OB")
    assert classify_gap(None, chair) == ("OB", "OB")


def test_nothing_seen_overhead_is_free_only_where_the_camera_could_see_a_bar() -> None:
    chair = ChairGeometry(height=1.2, safe_width=0.9)
    inf = float("inf")
    # the top of the view at the gap plane is below the chair: a bar there is not in the image
    assert classify_gap(Gap(-0.5, 0.5, 1.4, inf, view_top=1.107), chair) == ("OB", "FS")
    assert classify_gap(Gap(-0.5, 0.5, 3.0, inf, view_top=2.05), chair) == ("FS", "FS")
    assert classify_gap(Gap(-0.5, 0.5, 3.0, inf, view_top=1.2), chair) == ("FS", "FS")  # equal: seen
    # a measured height is in view by construction
    assert classify_gap(Gap(-0.5, 0.5, 1.4, 1.25, view_top=1.107), chair)[0] == "FS"
    assert classify_gap(Gap(-0.5, 0.5, 3.0, inf), chair)[0] == "FS"  # view not known: as before


def test_low_camera_near_a_bar_door_does_not_pass() -> None:
    # A camera 0.6 m up, 1.45 m from a door with a bar at 1.15 m: the top row sees
    # h_c + x (c_y - border) / f = 0.6 + 1.45 * 235.5 / 686.2 ~ 1.10 m at the door, under the bar,
    # so the bar is not in the image; the chain read "pass" (review round seven).
    cam = default_camera()
    frame = render_stereo(doorway_scene("bar", distance=1.45), cam, camera_height=0.6,
                          noise=RenderNoise.none(), rng=0)
    m = measure_freespace(frame.left, frame.right, cam, 0.6)
    gap = m.nearest_to(0.0)
    assert gap is not None and np.isinf(gap.height)
    border = SADMatcher().block_size // 2  # measure_freespace skips the matcher's half window
    assert gap.view_top == pytest.approx(0.6 + gap.depth * (cam.cy - border) / cam.f, abs=1e-9)
    assert gap.view_top < 1.2
    assert evaluate_doorway(frame.left, frame.right, cam, 0.6).status == "obstacle"


def test_bad_labels_and_models() -> None:
    est = FreespaceEstimator()
    with pytest.raises(UnknownLabelError, match="u:"):
        est.step("reverse", "FS", "FS")
    with pytest.raises(UnknownLabelError, match="z_width"):
        est.step("move", "FS", "maybe")
    with pytest.raises(ValidationError, match="p_fs_given_fs"):
        BRModel(p_fs_given_fs=1.2)
    with pytest.raises(ValidationError, match="safe_width"):
        ChairGeometry(width=0.8, safe_width=0.7)


@pytest.mark.parametrize("kind,expect_h,expect_w", [("bar", "OB", "FS"), ("open", "FS", "FS"),
                                                     ("narrow", "FS", "OB"), ("fits", "FS", "FS")])
def test_rendered_doorways_measured_within_5cm(kind: str, expect_h: str, expect_w: str) -> None:
    """3 m away, seed 11 (not a calibration seed): width and height within 5 cm of the truth."""
    cam = default_camera()
    scene = doorway_scene(kind)
    frame = render_stereo(scene, cam, rng=11)
    gap = measure_freespace(frame.left, frame.right, cam, 1.0).nearest_to(0.0)
    assert gap is not None
    assert abs(gap.width - scene.door_width) < 0.05
    assert abs(gap.height - scene.clear_height) < 0.05
    assert classify_gap(gap, ChairGeometry()) == (expect_h, expect_w)


def test_renderer_ground_truth_disparity() -> None:
    """Noise-free: the wall 3 m ahead on the optical axis has d = f B / Z = f * 0.12 / 3."""
    cam = default_camera()
    clean = render_stereo(doorway_scene("open"), cam, rng=0, noise=RenderNoise.none())
    v = int(round(cam.cy))  # the optical axis row; column 20 sees the wall left of the door
    # The ray of (v, u) is (1, -(u - cx)/f, -(v - cy)/f); it meets the wall x = 3 at t = 3 = Z.
    assert clean.depth[v, 20] == pytest.approx(3.0, rel=1e-9)
    assert clean.disparity[v, 20] == pytest.approx(cam.f * 0.12 / 3.0, rel=1e-9)
    assert clean.left.dtype == np.uint8 and clean.left.shape == (480, 640)


def test_small_seeded_sweep_is_right() -> None:
    """The benchmark's 1000-run sweep in small: 3 rendered frames per scene, 30 BR runs each
    drawing 8 frames with replacement; every decision must be right."""
    cam = default_camera()
    matcher = SADMatcher(num_disparities=48)
    chair = ChairGeometry()
    rng = np.random.default_rng(7)
    for kind, truth in (("bar", "obstacle"), ("open", "pass")):
        scene = doorway_scene(kind)
        pool = [classify_gap(measure_freespace(f.left, f.right, cam, 1.0, matcher).nearest_to(0.0), chair)
                for f in (render_stereo(scene, cam, rng=rng) for _ in range(3))]
        for _ in range(30):
            est = FreespaceEstimator(chair, window=5)
            d = None
            for t in range(8):
                z_h, z_w = pool[int(rng.integers(len(pool)))]
                d = est.step("stop" if t == 0 else "move", z_h, z_w)
                if d.status != "undecided":
                    break
            assert d is not None and d.status == truth


def test_evaluate_doorway_one_call() -> None:
    left, right, cam, hc = demo_doorway_pair("bar", seed=3)
    d = evaluate_doorway(left, right, cam, hc, n_frames=5)
    assert d.status == "obstacle" and d.n_frames == 5
    assert "obstacle" in str(d)


def test_freespace_from_files(tmp_path: Path) -> None:
    import imageio.v3 as iio

    left, right, cam, hc = demo_doorway_pair("open", seed=4)
    lp, rp = tmp_path / "l.png", tmp_path / "r.png"
    iio.imwrite(lp, left)
    iio.imwrite(rp, right)
    d = freespace_from_files(lp, rp, focal_px=cam.f, baseline_m=cam.baseline, camera_height_m=hc)
    assert d.status == "pass"
    with pytest.raises(DataFormatError, match="right: no such image file"):
        freespace_from_files(lp, tmp_path / "missing.png")
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image")
    with pytest.raises(DataFormatError, match="left: cannot read"):
        freespace_from_files(junk, rp)
    small = tmp_path / "small.png"
    iio.imwrite(small, left[:100, :100])
    with pytest.raises(ShapeError, match="right"):
        freespace_from_files(lp, small)


def test_grey_alpha_images_are_read_as_grey(tmp_path: Path) -> None:
    # A grey + alpha PNG was taken as a stack of 741 frames of shape (W, 2) and refused as an
    # image 2 pixels wide; now its grey channel is the image, and the decision is the grey pair's.
    import imageio.v3 as iio

    left, right, cam, hc = demo_doorway_pair("open", seed=4)
    grey = [np.rint(np.asarray(im, dtype=float).mean(axis=2)).astype(np.uint8) if np.ndim(im) == 3 else im
            for im in (left, right)]
    paths = []
    for name, g in zip(("l", "r"), grey, strict=True):
        p = tmp_path / f"{name}.png"
        iio.imwrite(p, np.stack([g, np.full_like(g, 255)], axis=2))  # LA
        paths.append(p)
    la = freespace_from_files(*paths, focal_px=cam.f, baseline_m=cam.baseline, camera_height_m=hc)
    for name, g in zip(("l", "r"), grey, strict=True):
        iio.imwrite(tmp_path / f"{name}g.png", g)
    plain = freespace_from_files(tmp_path / "lg.png", tmp_path / "rg.png", focal_px=cam.f,
                                 baseline_m=cam.baseline, camera_height_m=hc)
    assert la.status == plain.status == "pass" and la.height_fs == plain.height_fs


def test_observe_and_the_camera_name_bad_input() -> None:
    with pytest.raises(ValidationError, match="measurement: expected a FreespaceMeasurement, got NoneType"):
        FreespaceEstimator().observe(None)  # type: ignore[arg-type]
    left, right, cam, hc = demo_doorway_pair("open", seed=4)
    fm = measure_freespace(left, right, cam, camera_height=hc)
    with pytest.raises(ValidationError, match="bearing"):
        FreespaceEstimator().observe(fm, bearing=float("nan"))  # NaN picked the first gap
    from perception.stereo import StereoCamera

    # f B = inf: every depth inf and every X, Y NaN, with a RuntimeWarning only
    with pytest.raises(ValidationError, match=r"f \* baseline: expected a finite product"):
        StereoCamera(f=1e308, baseline=1e308, cx=10.0, cy=10.0)
    from decision.avoidance import BinaryHistogramController

    with pytest.raises(ValidationError, match="chair: expected a ChairGeometry or None, got str"):
        BinaryHistogramController(chair="x")  # type: ignore[arg-type]


@pytest.mark.parametrize("threshold", [0.05, 0.3, 0.5, F(1, 2)])
def test_threshold_must_exceed_one_half(threshold) -> None:
    # window 1, one (OB, OB) frame: P_av(FS) = 1/10. With P_th = 0.05 the old rule passed it
    # ("pass" is tested first); FS and OB averages sum to 1, so only P_th > 1/2 keeps them apart.
    with pytest.raises(ValidationError, match=r"threshold: expected a probability in \(0.5, 1\]"):
        FreespaceEstimator(window=1, threshold=threshold)
    d = FreespaceEstimator(window=1, threshold=F(1, 2) + F(1, 10**9)).step("stop", "OB", "OB")
    assert d.height_fs == F(1, 10) and d.status == "obstacle"


@pytest.mark.parametrize("window", [2.7, None, 0, -3, True, "5"])
def test_window_must_be_a_positive_integer(window) -> None:
    with pytest.raises(ValidationError, match="window: expected an integer >= 1"):
        FreespaceEstimator(window=window)
    assert FreespaceEstimator(window=np.int64(3)).window == 3


def test_model_takes_any_real_number_type() -> None:
    # float32(0.9) is 0.89999997615814208984375 exactly; the model keeps it as a Python float.
    m = BRModel(p_fs_given_fs=np.float32(0.9), p_ob_given_ob=np.float64(0.9), stay_move=np.int64(1))
    assert m.p_fs_given_fs == 0.89999997615814208984375 and type(m.p_fs_given_fs) is float
    assert m.stay_move == F(1) and isinstance(m.stay_move, F)
    # one stop/FS step from the 1/2 prior (a stop keeps it at 1/2): a / (a + 1 - b), a = float32(0.9), b = 0.9
    a = 0.89999997615814208984375
    d = FreespaceEstimator(model=m, window=1).step("stop", "FS", "FS")
    assert float(d.height_posterior["FS"]) == pytest.approx(a / (a + 0.1))
    for bad in ("0.9", True, None):
        with pytest.raises(ValidationError, match="p_fs_given_fs"):
            BRModel(p_fs_given_fs=bad)


@pytest.mark.parametrize("height", [-1.0, 0.0, float("nan"), float("inf")])
def test_camera_height_must_be_positive(height: float) -> None:
    left, right, cam, _ = demo_doorway_pair("bar", seed=3)
    with pytest.raises(ValidationError, match="camera_height"):
        evaluate_doorway(left, right, cam, height)


def test_evaluate_doorway_takes_a_stack_of_grey_frames() -> None:
    # (N, H, W) is N grey frames, the same as a list of them; (H, W, 3) stays one colour image.
    left, right, cam, hc = demo_doorway_pair("bar", seed=3)
    assert left.ndim == 2
    as_list = evaluate_doorway([left, left], [right, right], cam, hc)
    stacked = evaluate_doorway(np.stack([left, left]), np.stack([right, right]), cam, hc)
    assert stacked.n_frames == as_list.n_frames == 2
    assert (stacked.status, stacked.height_fs, stacked.width_fs) == (as_list.status, as_list.height_fs,
                                                                    as_list.width_fs)
    colour = evaluate_doorway(np.repeat(left[..., None], 3, axis=2), np.repeat(right[..., None], 3, axis=2), cam, hc,
                              n_frames=2)
    assert colour.n_frames == 2 and colour.status == as_list.status
    with pytest.raises(ShapeError, match="left: expected an image"):
        evaluate_doorway(np.zeros((1, 2, 8, 8, 3)), np.zeros((1, 2, 8, 8, 3)), cam, hc)
    with pytest.raises(ValidationError, match="right: expected one image"):
        evaluate_doorway(left, [right, right], cam, hc)


def test_a_step_that_raises_moves_neither_filter() -> None:
    # A degenerate model (certain sensors, certain prior): z_width = OB has zero evidence.
    from estimation.errors import ZeroEvidenceError

    m = BRModel(p_fs_given_fs=1, p_ob_given_ob=1, stay_stop=1, stay_move=1, prior_fs=1)
    est = FreespaceEstimator(model=m, window=1)
    est.step("stop", "FS", "FS")
    before = (est.height_filter.belief, est.height_filter.history, est.n_frames, est.decision)
    with pytest.raises(ZeroEvidenceError):
        est.step("stop", "FS", "OB")
    assert (est.height_filter.belief, est.height_filter.history, est.n_frames, est.decision) == before
    assert len(est.width_filter.history) == len(est.height_filter.history) == 1


def test_rollback_restores_a_full_history() -> None:
    # max_history = 2 and full: the undone call had pushed the oldest record out.
    from estimation.beliefs import Categorical
    from estimation.discrete import DiscreteBayesFilter, LikelihoodTable

    lik = LikelihoodTable({"x": [0.9, 0.2], "y": [0.1, 0.8]}, ["a", "b"])
    f = DiscreteBayesFilter(Categorical([0.5, 0.5], ["a", "b"]), None, lik, max_history=2)
    f.update("x")
    f.update("y")
    saved = (f.belief, f.history, f.log_marginal_likelihood)
    cp = f._checkpoint()
    f.update("x")
    f._rollback(cp)
    assert (f.belief, f.history, f.log_marginal_likelihood) == saved


def test_an_exact_posterior_of_four_fifths_reaches_the_threshold_0_8() -> None:
    # By hand: prior 1/2 (a symmetric stop model keeps it), P(FS | FS) = 4/5, P(FS | OB) = 1/5:
    # P(FS | z = FS) = (4/5 * 1/2) / (4/5 * 1/2 + 1/5 * 1/2) = 4/5, which reaches the paper's
    # P_th = 0.8 (>=). The float 0.8 is 0.8000000000000000444 and 4/5 fell short of it.
    from estimation.discrete.decision import averaged_posterior_decision

    est = FreespaceEstimator(model=BRModel(p_fs_given_fs=F(4, 5), p_ob_given_ob=F(4, 5)), window=1)
    d = est.step("stop", "FS", "FS")
    assert d.height_posterior["FS"] == F(4, 5) and d.status == "pass"
    assert averaged_posterior_decision([F(7, 10), F(9, 10)], threshold=0.8, window=2) is True
    assert averaged_posterior_decision([0.7, 0.9], threshold=0.8, window=2) is True  # floats as before
    assert averaged_posterior_decision([F(7, 10), F(89, 100)], threshold=0.8, window=2) is False


def test_the_float_model_decides_as_the_exact_one_at_a_constant_cost() -> None:
    # 300 random frames: exact Fractions (the default) and BRModel().floats() give the same status
    # every frame and posteriors within 1e-12; the float model's numbers do not grow.
    rng = np.random.default_rng(3)
    exact, fast = FreespaceEstimator(window=5), FreespaceEstimator(model=BRModel().floats(), window=5)
    for _ in range(300):
        u = "move" if rng.random() < 0.5 else "stop"
        zh, zw = ("FS" if rng.random() < 0.7 else "OB"), ("FS" if rng.random() < 0.7 else "OB")
        a, b = exact.step(u, zh, zw), fast.step(u, zh, zw)
        assert a.status == b.status
        assert abs(float(a.height_posterior["FS"]) - b.height_posterior["FS"]) < 1e-12
    assert isinstance(b.height_posterior["FS"], float)
    assert isinstance(a.height_posterior["FS"], F)
    assert BRModel().floats().p_fs_given_fs == 0.9


def test_chair_geometry_names_text_lengths() -> None:
    # ChairGeometry(height="1.2") passed float() but kept the text, and classify_gap raised TypeError
    with pytest.raises(ValidationError, match="height: expected a real number"):
        ChairGeometry(height="1.2")  # type: ignore[arg-type]
    assert ChairGeometry(height=np.float32(1.25)).height == pytest.approx(1.25)
    assert type(ChairGeometry(height=2).height) is float  # an int length is stored as a float
