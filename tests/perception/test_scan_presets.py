"""Scanner presets and the noise model of perception.scan."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import ShapeError, UnknownLabelError, ValidationError
from perception.scan import PRESETS, NoiseModel, ScannerModel, lms200, scanner


@pytest.mark.parametrize(
    ("name", "n_beams", "fov_deg", "rate"),
    [
        # LMS200: 180 deg / 1 deg + 1 = 181; 180 / 0.5 + 1 = 361; 100 / 0.25 + 1 = 401 (manual).
        ("lms200", 181, 180.0, 9.0),
        ("lms200_0.5deg", 361, 180.0, 9.0),
        ("lms200_0.25deg", 401, 100.0, 9.0),
        # S300: 270 / 0.5 + 1 = 541.
        ("s300", 541, 270.0, 12.5),
        # URG-04LX: SCIP steps AMIN 44 to AMAX 725 (PP reply), 682 beams of 360/1024 deg:
        # 681 * 0.3515625 = 239.41 deg.
        ("urg04lx", 682, 681 * 360 / 1024, 10.0),
        # 1440 beams over the full turn: 1439 * 0.25 = 359.75 deg.
        ("ring1440", 1440, 359.75, 10.0),
    ],
)
def test_preset_geometry(name: str, n_beams: int, fov_deg: float, rate: float) -> None:
    s = scanner(name)
    assert s.n_beams == n_beams
    assert s.fov_deg == pytest.approx(fov_deg, abs=1e-9)
    assert s.rate_hz == rate
    # Symmetric about straight ahead (except the full circle, which starts at -180 deg, and the
    # URG-04LX, whose front step 384 has 340 steps to its right and 341 to its left).
    if name == "urg04lx":
        assert (s.angles[0], s.angles[-1]) == pytest.approx((-340 * np.pi / 512, 341 * np.pi / 512), abs=1e-12)
    elif name != "ring1440":
        assert s.angles[0] == pytest.approx(-s.angles[-1], abs=1e-12)


def test_lms200_matches_the_paper() -> None:
    s = lms200()
    # Paper, Section IV: 180 deg field of view, 1 deg resolution, 9 Hz.
    assert (s.n_beams, np.rad2deg(s.angle_increment), s.rate_hz) == (181, pytest.approx(1.0), 9.0)
    assert s.noise.sigma == 0.01 and s.noise.resolution == 0.01
    assert lms200(range_max=10.0).range_max == 10.0


def test_unknown_preset_and_mode() -> None:
    with pytest.raises(UnknownLabelError, match="lms201"):
        scanner("lms201")
    with pytest.raises(ValidationError, match="resolution_deg"):
        lms200(0.3)


def _quiet(**kw: float) -> NoiseModel:
    base = dict(sigma=0.0, resolution=0.0)
    base.update(kw)
    return NoiseModel(**base)  # type: ignore[arg-type]


def test_gaussian_noise_has_the_stated_sigma() -> None:
    rng = np.random.default_rng(0)
    r = np.full(40_000, 3.0)
    out = _quiet(sigma=0.01, sigma_rel=0.01).apply(r, 10.0, rng)
    # sd = sqrt(0.01^2 + (0.01 * 3)^2) = sqrt(0.0001 + 0.0009) = 0.0316228
    # the sample sd of 40k normals is within 2 % of it (its relative sd is 1/sqrt(2n) = 0.35 %).
    assert np.std(out - 3.0) == pytest.approx(np.sqrt(0.001), rel=0.02)
    assert abs(np.mean(out - 3.0)) < 4 * np.sqrt(0.001 / 40_000)


def test_quantisation_rounds_to_the_resolution() -> None:
    rng = np.random.default_rng(1)
    out = _quiet(sigma=0.02, resolution=0.01).apply(rng.uniform(0.5, 5, 1000), 10.0, rng)
    np.testing.assert_allclose(out / 0.01, np.round(out / 0.01), atol=1e-9)


def test_dropouts_and_max_range_returns_at_their_rates() -> None:
    rng = np.random.default_rng(2)
    n = 20_000
    out = _quiet(dropout=0.1).apply(np.full(n, 2.0), 8.0, rng)
    # Binomial(20000, 0.1): mean 2000, sd sqrt(20000 * 0.1 * 0.9) = 42.4; allow 4 sd.
    assert abs(np.count_nonzero(np.isinf(out)) - 2000) < 4 * 42.4
    out = _quiet(max_range=0.05).apply(np.full(n, 2.0), 8.0, rng)
    # Binomial(20000, 0.05): mean 1000, sd 30.8.
    assert abs(np.count_nonzero(out == 8.0) - 1000) < 4 * 30.8


def test_no_return_beyond_range_and_zero_reporting() -> None:
    rng = np.random.default_rng(3)
    out = _quiet().apply(np.array([1.0, 9.0, np.inf]), 8.0, rng)
    assert out[0] == 1.0 and np.isinf(out[1]) and np.isinf(out[2])
    out = _quiet(no_return=0.0).apply(np.array([1.0, 9.0, np.inf]), 8.0, rng)
    np.testing.assert_array_equal(out, [1.0, 0.0, 0.0])


def test_mixed_pixel_lies_between_the_two_surfaces() -> None:
    rng = np.random.default_rng(4)
    r = np.r_[np.full(50, 1.0), np.full(50, 3.0)]
    out = _quiet(mixed_pixel=1.0, edge_jump=0.5).apply(r, 8.0, rng)
    # Only the far beam at the edge (index 50) moves, to 1 + u * (3 - 1), u in (0, 1).
    assert 1.0 < out[50] < 3.0
    np.testing.assert_array_equal(np.delete(out, 50), np.delete(r, 50))


def test_noise_is_deterministic_for_a_seed() -> None:
    s = lms200()
    r = np.full(181, 2.0)
    a = s.make_scan(r, 0.0, np.random.default_rng(7)).ranges
    b = s.make_scan(r, 0.0, np.random.default_rng(7)).ranges
    c = s.make_scan(r, 0.0, np.random.default_rng(8)).ranges
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_make_scan_fields_and_shape_check() -> None:
    s = lms200()
    scan = s.make_scan(np.full(181, 2.0), 1.5, None)
    assert scan.n_beams == 181 and scan.stamp == 1.5 and scan.scan_time == pytest.approx(1 / 9)
    np.testing.assert_array_equal(scan.ranges, 2.0)
    with pytest.raises(ShapeError, match=r"true_ranges: expected shape \(181,\)"):
        s.make_scan(np.ones(180), 0.0, None)


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"sigma": -0.1}, "sigma"), ({"dropout": 1.5}, "dropout"), ({"mixed_pixel": -1}, "mixed"),
     ({"no_return": 5.0}, "no_return"), ({"sigma": float("nan")}, "sigma")],
)
def test_bad_noise_parameters(kw: dict[str, float], match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        NoiseModel(**kw)  # type: ignore[arg-type]


def test_bad_scanner_parameters() -> None:
    with pytest.raises(ValidationError, match="n_beams"):
        ScannerModel("x", 0.0, 0.01, 0, 0.0, 5.0, 10.0)
    with pytest.raises(ValidationError, match="range_min"):
        ScannerModel("x", 0.0, 0.01, 10, 5.0, 1.0, 10.0)
    with pytest.raises(ValidationError, match="rate_hz"):
        ScannerModel("x", 0.0, 0.01, 10, 0.0, 5.0, 0.0)


def test_every_preset_builds() -> None:
    for name in PRESETS:
        assert scanner(name).n_beams > 100


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.05), st.sampled_from([0.0, 0.001, 0.01]),
       st.floats(0.0, 0.5), st.floats(0.0, 1.0))
def test_noisy_ranges_are_returns_or_no_return(seed: int, sigma: float, res: float,
                                               drop: float, mixed: float) -> None:
    # Whatever the noise, each output is the no-return value or a range in [0, range_max],
    # a multiple of the resolution unless it is range_max itself.
    rng = np.random.default_rng(seed)
    true = rng.uniform(0.1, 9.0, 200)
    true[rng.random(200) < 0.2] = np.inf
    nm = NoiseModel(sigma=sigma, resolution=res, dropout=drop, mixed_pixel=mixed, max_range=0.01)
    out = nm.apply(true, 8.0, rng)
    ret = np.isfinite(out)
    assert np.all((out[ret] >= -5 * sigma) & (out[ret] <= 8.0))
    if res > 0:
        q = out[ret & (out != 8.0)] / res
        np.testing.assert_allclose(q, np.round(q), atol=1e-6)
    # Beams without a true hit stay without a return unless a max-range reading replaced them.
    assert np.all(np.isinf(out[np.isinf(true)]) | (out[np.isinf(true)] == 8.0))


def test_a_scan_may_have_no_upper_range_limit() -> None:
    # Some drivers publish range_max = inf; then every finite positive range above range_min
    # is a return. NaN and -inf are refused, naming the field.
    from estimation.errors import NonFiniteError
    from perception.scan import LaserScan

    s = LaserScan(np.array([1.0, 50.0, np.inf, 0.0, np.nan]), angle_min=0.0, angle_increment=0.1,
                  range_max=np.inf)
    assert s.valid.tolist() == [True, True, False, False, False]
    for bad in (np.nan, -np.inf):
        with pytest.raises(NonFiniteError, match="range_max"):
            LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1, range_max=bad)


def test_a_reading_of_range_max_is_no_return() -> None:
    # Gazebo's ray sensor and many drivers report a beam that hit nothing as range_max (the
    # failed reading of Probabilistic Robotics' beam model); REP 117's inf and 0 mean the same.
    from perception.scan import LaserScan

    s = LaserScan(np.array([1.0, 5.6, 5.59, 5.61, 0.0, np.inf]), angle_min=0.0, angle_increment=0.1,
                  range_min=0.02, range_max=5.6)
    assert s.valid.tolist() == [True, False, True, False, False, False]
    # float32 ranges and range_max, as a ROS message holds them, agree on the value
    r32 = np.float32(5.6)
    s32 = LaserScan(np.array([r32, 1.0], dtype=np.float32), angle_min=0.0, angle_increment=0.1,
                    range_max=float(r32))
    assert s32.valid.tolist() == [False, True]


def test_angles_in_degrees_are_refused() -> None:
    # 181 beams "1 apart" span 180 rad, about 28.6 turns: the angles were given in degrees.
    from perception.scan import LaserScan

    ok = LaserScan(np.ones(181), angle_min=-np.pi / 2, angle_increment=np.deg2rad(1.0))
    assert ok.n_beams == 181
    with pytest.raises(ValidationError, match="angle_increment.*degrees"):
        LaserScan(np.ones(181), angle_min=-90.0, angle_increment=1.0)
    with pytest.raises(ValidationError, match="angle_increment"):
        LaserScan(np.ones(2), angle_min=0.0, angle_increment=10.0)  # one step of more than a turn
    # a full circle, with or without the first beam repeated at the end, is one turn
    for n in (1440, 1441):
        assert LaserScan(np.ones(n), angle_min=-np.pi, angle_increment=2 * np.pi / 1440).n_beams == n
    with pytest.raises(ValidationError, match="angle_increment"):
        LaserScan(np.ones(1443), angle_min=-np.pi, angle_increment=2 * np.pi / 1440)
    with pytest.raises(ValidationError, match="frame_id"):
        LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1, frame_id=5)  # type: ignore[arg-type]


def test_make_scan_takes_a_seed_and_checks_surfaces() -> None:
    s = scanner("lms200")
    true = np.full(s.n_beams, 3.0)
    a = s.make_scan(true, 0.0, 7)  # an int seed, as Simulation takes; AttributeError before
    b = s.make_scan(true, 0.0, np.random.default_rng(7))
    np.testing.assert_array_equal(a.ranges, b.ranges)
    with pytest.raises(ValidationError, match="rng: expected a numpy Generator"):
        s.make_scan(true, 0.0, "seven")  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match=f"surface: expected {s.n_beams} surface ids"):
        s.make_scan(true, 0.0, 7, surface=np.zeros(5, dtype=int))


def test_stamps_in_nanoseconds_or_as_datetimes_are_named() -> None:
    from perception.scan import LaserScan

    ok = LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1, stamp=1403201183.698857)
    assert ok.stamp == 1403201183.698857
    with pytest.raises(ValidationError, match="a ROS stamp in nanoseconds"):
        LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1, stamp=1403201183698857000)
    with pytest.raises(ValidationError, match="numpy datetime"):
        LaserScan(np.ones(3), angle_min=0.0, angle_increment=0.1,
                  stamp=np.datetime64("2014-06-19T18:06:23.698"))  # type: ignore[arg-type]
