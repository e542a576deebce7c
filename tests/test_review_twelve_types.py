"""Review round twelve, input types: what a robotics engineer has to hand, fed to the public API.

Python lists and tuples, float32 / int64 arrays, 0-d arrays, numpy scalars, Fractions,
read-only arrays (``np.frombuffer``, a ROS message), non-contiguous views, Fortran order and
big-endian arrays (``'>f8'`` from a file). The expected value of every variant is the same
call on a plain contiguous float64 (or Python float) input -- the same computation from clean
input -- or a closed form (the chi-square quantile of two degrees of freedom,
:math:`-2 \\ln(1 - p)`), never the library's own output for the variant itself.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from decision.avoidance import BinaryHistogramController, VFHPlus, binary_histogram
from decision.freespace import BRModel, FreespaceEstimator, evaluate_doorway
from estimation.beliefs import Gaussian
from estimation.discrete.decision import AveragedPosteriorDecision, LastPosteriorDecision
from estimation.errors import ShapeError, ValidationError
from estimation.kalman import ConstantVelocity, KalmanFilter, PositionMeasurement
from estimation.kalman.bank import KalmanFilterBank
from estimation.metrics import ClearMotAccumulator, gospa, match_within
from estimation.tracking import Tracker
from estimation.tracking.gating import chi2_threshold, gate
from estimation.tracking.heading import HeadingModel
from estimation.tracking.tracker import ObjectClass, world_from_sensor
from perception.stereo import SADMatcher, as_gray_pair
from perception.stereo_render import demo_doorway_pair

# --- the variants ---------------------------------------------------------------------------


def _read_only(a: np.ndarray) -> np.ndarray:
    out = np.frombuffer(a.tobytes(), dtype=a.dtype).reshape(a.shape)  # as a ROS message gives it
    assert not out.flags.writeable
    return out


def _strided(a: np.ndarray) -> np.ndarray:
    """The same values as a non-contiguous view (every other column of a wider buffer)."""
    if a.ndim == 0:
        return a.copy()
    buf = np.full(a.shape[:-1] + (2 * a.shape[-1],), 99, dtype=a.dtype)
    buf[..., ::2] = a
    view = buf[..., ::2]
    assert a.size <= 1 or not view.flags.c_contiguous
    return view


VARIANTS: dict[str, Callable[[np.ndarray], Any]] = {
    "list": lambda a: a.tolist(),
    "read-only": _read_only,
    "strided": _strided,
    "fortran": np.asfortranarray,
    "big-endian": lambda a: a.astype(a.dtype.newbyteorder(">")),
}


def _same(x: Any, y: Any) -> bool:
    """Bit-for-bit equality of nested results (arrays, tuples, dataclass fields)."""
    if isinstance(x, tuple | list):
        return len(x) == len(y) and all(_same(u, v) for u, v in zip(x, y, strict=True))
    if isinstance(x, Gaussian):
        return _same((x.mean, x.cov), (y.mean, y.cov))
    return bool(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True))


def _cov(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    a = rng.normal(size=(n, d, d))
    return a @ np.swapaxes(a, 1, 2) + 0.5 * np.eye(d)


# --- controls: array variants across the estimation API (pass before and after) -------------


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), variant=st.sampled_from(sorted(VARIANTS)), n=st.integers(0, 4))
def test_array_variants_give_the_float64_numbers_and_leave_the_input_alone(seed: int, variant: str, n: int) -> None:
    """Control: the Kalman bank, the single filter, gating, GOSPA and world_from_sensor give the
    same numbers for every variant of their array inputs as for a contiguous float64 array, and
    never write to the caller's array (a copy taken before compares equal after)."""
    if variant == "list" and n == 0:
        n = 1  # an empty list has no shape (N, 4): it is (0,)
    rng = np.random.default_rng(seed)
    bank = KalmanFilterBank(ConstantVelocity(0.3), PositionMeasurement(0.01 * np.eye(2)))
    kf = KalmanFilter(ConstantVelocity(0.3), PositionMeasurement(0.01 * np.eye(2)))
    m, c = rng.normal(size=(n, 4)), _cov(rng, n, 4)
    z, pose = rng.normal(size=(n, 2)), rng.normal(size=3)
    calls: list[tuple[Callable[[Any], Any], np.ndarray]] = [
        (lambda a: bank.update(*bank.predict(a, c, 0.1), z), m),
        (lambda a: bank.update(*bank.predict(m, a, 0.1), z), c),
        (lambda a: bank.update(m, c, a), z),
        (lambda a: world_from_sensor(z, c[:, :2, :2], a), pose),
        (lambda a: gospa(a, z[::-1]).distance, z),
        (lambda a: (lambda g: (g.rows, g.cols, g.d2))(gate(a, c[:, :2, :2] + 0.1 * np.eye(2), z, 9.21)), z),
    ]
    if n:
        calls.append((lambda a: kf.update(kf.predict(Gaussian(a, c[0]), 0.1), z[0]), m[0]))
    for fn, arg in calls:
        expected = fn(arg.copy())
        value = VARIANTS[variant](arg)
        before = copy.deepcopy(value)
        assert _same(fn(value), expected), variant
        assert _same(value, before), f"{variant}: input modified"


# --- finding: chi2_threshold of a Fraction ---------------------------------------------------


def test_chi2_threshold_takes_a_fraction_and_a_0d_array() -> None:
    """chi2_threshold(Fraction(99, 100)) raised scipy's bare TypeError ("ufunc 'gammaincinv' not
    supported for the input types"): the range check passed the Fraction on to chi2.ppf. Expected:
    the chi-square quantile of two degrees of freedom in closed form, :math:`-2 \\ln(1 - p)`
    (the CDF is :math:`1 - e^{-x/2}`), 9.2103... for p = 0.99, the value of the float 0.99."""
    expected = -2.0 * math.log(1.0 - 0.99)
    assert chi2_threshold(0.99) == pytest.approx(expected, rel=1e-12)  # control: the float
    assert chi2_threshold(Fraction(99, 100)) == pytest.approx(expected, rel=1e-12)
    assert chi2_threshold(np.array(0.99)) == pytest.approx(expected, rel=1e-12)
    with pytest.raises(ValidationError, match="gate_probability"):
        chi2_threshold("0.99")  # type: ignore[arg-type]  # text: named, not '<' not supported


# --- finding: SADMatcher's float parameters as Fractions -------------------------------------


def test_sad_matcher_takes_fraction_thresholds() -> None:
    """SADMatcher(texture_threshold=Fraction(1), uniqueness_ratio=Fraction(10)) raised numpy's
    bare TypeError ("ufunc 'isfinite' not supported") from its finiteness check; both are real
    numbers, and the disparities must be those of the floats 1.0 and 10.0 (the defaults)."""
    left, right, _, _ = demo_doorway_pair("bar", 0, (64, 96))
    expected = SADMatcher(num_disparities=16, block_size=7).compute(left, right)
    m = SADMatcher(num_disparities=16, block_size=7, texture_threshold=Fraction(1), uniqueness_ratio=Fraction(10))
    got = m.compute(left, right)
    assert np.array_equal(got.disparity, expected.disparity, equal_nan=True)
    assert np.array_equal(got.measured, expected.measured)
    with pytest.raises(ValidationError, match="texture_threshold"):
        SADMatcher(texture_threshold="1")  # type: ignore[arg-type]


# --- finding: a stereo pair of the same dtype in two byte orders -----------------------------


@settings(max_examples=8, deadline=None)
@given(left_order=st.sampled_from("<>="), right_order=st.sampled_from("<>="),
       dtype=st.sampled_from(["u2", "f4", "f8", "i4"]))
def test_a_pair_in_two_byte_orders_is_the_native_pair(left_order: str, right_order: str, dtype: str) -> None:
    """A big-endian image ('>u2', a 16-bit PGM or a ROS Image with is_bigendian) beside a native
    one was refused: "right: expected the dtype of left (>u2), got uint16" -- the same type, the
    same numbers. Expected: the grey pair of the two native images."""
    left, right, _, _ = demo_doorway_pair("bar", 0, (32, 48))
    scale = 257 if dtype == "u2" else 1
    native = np.dtype(dtype)
    gl, gr = as_gray_pair(left.astype(native) * scale, right.astype(native) * scale)
    a = (left.astype(native) * scale).astype(native.newbyteorder(left_order))
    b = (right.astype(native) * scale).astype(native.newbyteorder(right_order))
    ga, gb = as_gray_pair(a, b)
    assert np.array_equal(ga, gl) and np.array_equal(gb, gr)


def test_a_pair_of_two_types_is_still_refused() -> None:
    """Control: uint8 beside uint16 (or float32 beside float64) is another dtype, refused by name."""
    left, right, _, _ = demo_doorway_pair("bar", 0, (32, 48))
    with pytest.raises(ValidationError, match="right: expected the dtype of left"):
        as_gray_pair(left, right.astype(">u2"))


# --- finding: an image with no channel -------------------------------------------------------


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_an_image_without_channels_is_a_shape_error(dtype: type) -> None:
    """(H, W, 0) passed the (H, W, C) check and was averaged over no channel into an all-NaN grey
    image (numpy's "Mean of empty slice" warning), silently: every disparity NaN, the doorway an
    obstacle. Expected: the ShapeError of a pair that is not (H, W) or (H, W, C) with C >= 1."""
    img = np.zeros((16, 16, 0), dtype=dtype)
    with pytest.raises(ShapeError, match="left"):
        as_gray_pair(img, img)
    with pytest.raises(ShapeError, match="left"):
        SADMatcher(num_disparities=8, block_size=5).compute(img, img)


# --- finding: evaluate_doorway of nested lists -----------------------------------------------


def test_evaluate_doorway_reads_nested_lists_as_the_image_they_make() -> None:
    """evaluate_doorway(left.tolist(), right.tolist(), ...) took each row of the image for a frame
    and raised "left: expected an image of shape (H, W) or (H, W, C), got (128,)": nested lists of
    numbers are array_like (H, W). Expected: the decision of the same pair as arrays."""
    left, right, camera, height = demo_doorway_pair("fits", 0, (96, 128))
    m = SADMatcher(num_disparities=16, block_size=7)
    expected = evaluate_doorway(left, right, camera, height, matcher=m)
    got = evaluate_doorway(left.tolist(), right.tolist(), camera, height, matcher=m)
    assert (got.status, got.height_fs, got.width_fs, got.n_frames, got.gap) == (
        expected.status, expected.height_fs, expected.width_fs, expected.n_frames, expected.gap)
    # control: a list of arrays stays a sequence of frames (one measurement each)
    frames = evaluate_doorway([left, left], [right, right], camera, height, matcher=m)
    assert frames.n_frames == 2


# --- finding: 0-d arrays for scalar parameters -----------------------------------------------

SCALAR_SITES: dict[str, tuple[float, Callable[[Any], Any]]] = {
    "match_within threshold": (0.75, lambda v: match_within([[0.0, 0.0]], [[0.5, 0.0]], v)),
    "ClearMotAccumulator threshold": (0.75, lambda v: ClearMotAccumulator(v).threshold),
    "AveragedPosteriorDecision threshold": (0.8, lambda v: AveragedPosteriorDecision(threshold=v).threshold),
    "LastPosteriorDecision threshold": (0.8, lambda v: LastPosteriorDecision(threshold=v).threshold),
    "BRModel p_fs_given_fs": (0.9, lambda v: BRModel(p_fs_given_fs=v).floats().p_fs_given_fs),
    "FreespaceEstimator threshold": (0.8, lambda v: FreespaceEstimator(threshold=v).threshold),
    "BinaryHistogramController v_max": (1.0, lambda v: BinaryHistogramController(v_max=v).v_max),
    "BinaryHistogramController depth_step": (0.5, lambda v: BinaryHistogramController(depth_step=v).depth_step),
    "VFHPlus cell": (0.1, lambda v: VFHPlus(cell=v).cell),
    "binary_histogram depth_step": (0.5, lambda v: binary_histogram([1.0, 2.0, 3.5, 1.0], v)),
    "HeadingModel turn_std": (0.3, lambda v: HeadingModel(turn_std=v).turn_std),
    "ObjectClass mode_switch_rate": (0.5, lambda v: ObjectClass("wheelchair", mode_switch_rate=v).mode_switch_rate),
    "ObjectClass initial_velocity_std": (
        0.8, lambda v: ObjectClass("wheelchair", initial_velocity_std=v).initial_velocity_std),
}


@settings(max_examples=40, deadline=None)
@given(site=st.sampled_from(sorted(SCALAR_SITES)), order=st.sampled_from("<>="))
def test_a_0d_array_is_the_number_it_holds(site: str, order: str) -> None:
    """A 0-d array (``np.load`` of a saved scalar, ``arr[()]``'s array sibling) is taken for a
    scalar by Detection, Tracker.step, the Kalman models, gospa, GaussianTurnTransition,
    ChairGeometry, LaserScan and point_map, but was refused by these with messages that misread
    the value ("threshold: expected a finite distance > 0, got array(0.75)", "expected a
    probability in [0, 1], got array(0.8)"). Expected: the result of the Python float."""
    value, fn = SCALAR_SITES[site]
    expected = fn(value)
    got = fn(np.array(value, dtype=np.dtype("f8").newbyteorder(order)))
    assert np.array_equal(np.asarray(got, dtype=float), np.asarray(expected, dtype=float)), site


def test_evaluate_doorway_takes_a_0d_camera_height() -> None:
    """evaluate_doorway(..., camera_height=np.array(1.0)) raised "camera_height: expected the
    camera's height above the floor in metres, > 0, got array(1.)" while point_map and
    measure_freespace take it. Expected: the decision of camera_height=1.0."""
    left, right, camera, height = demo_doorway_pair("fits", 0, (96, 128))
    m = SADMatcher(num_disparities=16, block_size=7)
    expected = evaluate_doorway(left, right, camera, float(height), matcher=m)
    got = evaluate_doorway(left, right, camera, np.array(float(height)), matcher=m)
    assert (got.status, got.height_fs, got.width_fs, got.gap) == (
        expected.status, expected.height_fs, expected.width_fs, expected.gap)


@pytest.mark.parametrize("bad", [np.array([0.75]), np.array(True), np.array(np.nan), np.array("0.75")])
def test_arrays_that_are_not_one_real_number_are_still_refused(bad: np.ndarray) -> None:
    """Control: a 1-element 1-D array, a bool, a NaN and text are no matching threshold."""
    with pytest.raises(ValidationError, match="threshold"):
        match_within([[0.0, 0.0]], [[0.5, 0.0]], bad)  # type: ignore[arg-type]


def test_tracker_steps_with_0d_arrays_as_before() -> None:
    """Control: Tracker.step already took a 0-d stamp; the result is that of the float."""
    from estimation.tracking import Detection

    a, b = Tracker(), Tracker()
    for k in range(4):
        det = Detection(0.1 * k, [2.0, 0.1 * k], 0.0025 * np.eye(2))
        ra = a.step([det], 0.1 * k)
        rb = b.step([det], np.array(0.1 * k))
    assert np.array_equal(ra.means, rb.means) and ra.ids.tolist() == rb.ids.tolist()


# --- finding: decision.avoidance.wrap_angle's +pi --------------------------------------------


@settings(max_examples=50, deadline=None)
@given(k=st.integers(-3, 3), steps=st.integers(1, 3), dtype=st.sampled_from(["f8", ">f8"]))
def test_avoidance_wrap_angle_stays_in_its_half_open_interval(k: int, steps: int, dtype: str) -> None:
    """decision.avoidance.wrap_angle of an angle a few rounding steps below -pi (+ 2 pi k) gave
    +pi: (a + pi) mod 2 pi is 2 pi - ulp, which rounds to 2 pi. Its docstring says [-pi, pi), and
    the steering it feeds reads +pi as a full left turn, -pi as a full right one. Expected: a
    value in [-pi, pi), within a few ulps of the true wrap -pi (which the float -pi stands for),
    the number estimation.orientation.wrap_angle gives."""
    from decision.avoidance import wrap_angle
    from estimation.orientation import wrap_angle as reference

    a = -np.pi + 2.0 * np.pi * k
    for _ in range(steps):
        a = np.nextafter(a, -np.inf)
    x = np.array([a, 0.5, -0.5], dtype=dtype)
    w = wrap_angle(x)
    assert np.all(w >= -np.pi) and np.all(w < np.pi), w
    assert min(abs(w[0] + np.pi), abs(w[0] - np.pi)) < 1e-13  # the true value is near +-pi (ulps of 7 pi)
    assert np.array_equal(w, reference(x))


def test_wrap_angles_refuse_text_by_name() -> None:
    """Both wrap_angle functions raised numpy's bare ValueError ("could not convert string to
    float") for text; angular_error, beside them, already names its argument (control)."""
    from decision.avoidance import wrap_angle
    from estimation.metrics import angular_error
    from estimation.orientation import wrap_angle as wrap_heading

    with pytest.raises(ValidationError, match="a"):
        wrap_angle("north")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="angle"):
        wrap_heading("north")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="a"):
        angular_error("north", 0.0)  # type: ignore[arg-type]


# --- finding: shapes that do not broadcast ---------------------------------------------------


def test_angular_error_of_shapes_that_do_not_broadcast_is_a_shape_error() -> None:
    """angular_error([1, 2, 3], [1, 2]) raised numpy's bare ValueError ("operands could not be
    broadcast together"); its docstring asks for broadcastable angles. Expected: ShapeError. The
    broadcast that works (3,) against () stays |wrap(a - b)| by hand (control)."""
    from estimation.metrics import angular_error

    with pytest.raises(ShapeError, match="b"):
        angular_error([1.0, 2.0, 3.0], [1.0, 2.0])
    got = angular_error([0.5, 3.5, -3.0], 0.5)
    assert got == pytest.approx([0.0, 3.0, 2 * np.pi - 3.5], abs=1e-12)


def test_subpixel_offset_of_costs_of_different_shapes_is_a_shape_error() -> None:
    """subpixel_offset([1, 2], [1], [1, 2, 3]) raised numpy's bare ValueError; the costs must be
    of one shape. Expected: ShapeError. Control: the parabola through (−1, 4), (0, 1), (1, 2) has
    its vertex at (4 - 2) / (2 (4 + 2 - 2)) = 0.25 by hand, and the V through them at
    (4 - 2) / (2 max(3, 1)) = 1/3."""
    from perception.stereo import subpixel_offset

    with pytest.raises(ShapeError, match="c_minus"):
        subpixel_offset([1.0, 2.0], [1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ShapeError, match="interior"):
        subpixel_offset([4.0, 4.0], [1.0, 1.0], [2.0, 2.0], "parabola", [True, False, True])
    assert subpixel_offset([4.0], [1.0], [2.0], "parabola")[0] == pytest.approx(0.25, abs=1e-15)
    assert subpixel_offset([4.0], [1.0], [2.0], "equiangular")[0] == pytest.approx(1 / 3, abs=1e-15)


# --- finding: distance_map's settings and hand-built point maps ------------------------------


def _wall_points() -> Any:
    """A wall 2 m ahead from y = -0.5 to 0.5 m, 0.2 to 0.5 m high, five points per 2 cm bin."""
    from perception.stereo import PointMap

    y = np.repeat(np.arange(-0.49, 0.5, 0.02), 5)
    z = np.tile(np.linspace(0.2, 0.5, 5), y.size // 5)
    xyz = np.column_stack([np.full(y.size, 2.0), y, z])
    idx = np.zeros(y.size, dtype=np.intp)
    return PointMap(xyz, idx, idx)


def test_distance_map_of_a_hand_built_wall_by_hand() -> None:
    """Control: the wall's bins read 2.0 m (the plain minimum of x = 2), the others inf."""
    from perception.stereo import distance_map

    d = distance_map(_wall_points(), (-1.0, 1.0), 0.02, percentile=None, min_points=1)
    centres = 0.5 * (d.edges[1:] + d.edges[:-1])
    inside = np.abs(centres) < 0.5
    assert np.all(d.depth[inside] == 2.0) and np.all(np.isinf(d.depth[~inside]))


@pytest.mark.parametrize("name", ["floor_clearance", "wall_height", "max_height", "slab", "cluster_size"])
def test_distance_map_refuses_a_nan_setting_by_name(name: str) -> None:
    """A NaN setting compared False everywhere and gave a map, silently: floor_clearance = NaN kept
    no point at all, so the wall above (2.0 m by hand) read inf, "nothing there" -- free space in
    front of a wall. measure_freespace already refuses a non-finite max_range and wall_height.
    Expected: NonFiniteError naming the setting."""
    from estimation.errors import NonFiniteError
    from perception.stereo import distance_map

    with pytest.raises(NonFiniteError, match=name):
        distance_map(_wall_points(), (-1.0, 1.0), **{name: float("nan")})


@pytest.mark.parametrize("name", ["max_range", "bin_width"])
def test_distance_map_nan_range_or_width_stays_refused(name: str) -> None:
    """Control: a NaN max_range or bin_width was already a ValidationError naming them."""
    from perception.stereo import distance_map

    with pytest.raises(ValidationError, match=name):
        distance_map(_wall_points(), (-1.0, 1.0), **{name: float("nan")})


def test_distance_map_with_an_infinite_range_and_a_known_focal_is_named() -> None:
    """max_range = inf for a point map of known focal raised a bare OverflowError ("cannot convert
    float infinity to integer": the automatic bin width max_range / f and the point counts it
    scales became inf). Expected: the NonFiniteError of measure_freespace, naming max_range."""
    from dataclasses import replace

    from estimation.errors import NonFiniteError
    from perception.stereo import distance_map

    with pytest.raises(NonFiniteError, match="max_range"):
        distance_map(replace(_wall_points(), focal=100.0), (-1.0, 1.0), max_range=float("inf"))


def test_distance_map_reads_a_hand_built_point_map_of_lists_and_refuses_2d_points() -> None:
    """points.xyz as nested lists raised a bare TypeError ("list indices must be integers"), and of
    shape (N, 2) a bare IndexError. Expected: the lists give the map of the array (2.0 m, by hand
    above); (N, 2) is a ShapeError naming points.xyz; min_points = 2.5 a ValidationError."""
    from dataclasses import replace

    from perception.stereo import distance_map

    pts = _wall_points()
    expected = distance_map(pts, (-1.0, 1.0), 0.02, percentile=None, min_points=1)
    got = distance_map(replace(pts, xyz=pts.xyz.tolist()), (-1.0, 1.0), 0.02, percentile=None, min_points=1)
    assert np.array_equal(got.depth, expected.depth) and np.array_equal(got.counts, expected.counts)
    with pytest.raises(ShapeError, match="points.xyz"):
        distance_map(replace(pts, xyz=pts.xyz[:, :2]), (-1.0, 1.0))
    with pytest.raises(ValidationError, match="min_points"):
        distance_map(pts, (-1.0, 1.0), min_points=2.5)


# --- finding: the motion models' axis counts -------------------------------------------------


@pytest.mark.parametrize("bad", [float("nan"), None, True, "2"])
def test_motion_model_ndim_that_is_no_count_is_named(bad: Any) -> None:
    """ConstantVelocity(q, ndim=nan) raised a bare ValueError ("cannot convert float NaN to
    integer") and ndim=None a bare TypeError from int(); ndim=True made a 1-axis model (int(True)
    == True). PositionMeasurement's state_dim likewise. Expected: ValidationError naming the field."""
    from estimation.kalman.models import ConstantAcceleration, NearlyStationary, RandomWalk

    for make in (lambda v: ConstantVelocity(0.1, v), lambda v: ConstantAcceleration(0.1, v),
                 lambda v: RandomWalk(0.1, v), lambda v: NearlyStationary(ndim=v),
                 lambda v: PositionMeasurement(0.1, ndim=v)):
        with pytest.raises(ValidationError, match="ndim"):
            make(bad)
    with pytest.raises(ValidationError, match="state_dim"):
        PositionMeasurement(0.1, state_dim=bad)


@pytest.mark.parametrize("ndim", [2, 2.0, np.int64(2), np.array(2)])
def test_motion_model_ndim_of_any_integer_type_is_the_int(ndim: Any) -> None:
    """Control: 2, 2.0, np.int64(2) and a 0-d array all make the 2-axis model: F(dt) of constant
    velocity is [[I, dt I], [0, I]] by hand."""
    dt = 0.5
    expected = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
    assert np.array_equal(ConstantVelocity(0.1, ndim).F(dt), expected)
    assert PositionMeasurement(0.1, state_dim=np.array(4), ndim=ndim).H.shape == (2, 4)


# --- finding: a birth threshold that is no probability ---------------------------------------


@pytest.mark.parametrize("bad", [1.5, -0.1, float("nan")])
def test_min_birth_probability_outside_0_1_is_refused(bad: float) -> None:
    """ManagementPolicy(min_birth_probability=1.5) was taken, and then no detection (class
    probabilities are <= 1) ever started a track: the tracker reported nothing, silently. Its
    sibling strong_probability is checked to lie in [0, 1]. Expected: ValidationError naming it."""
    from estimation.tracking import ManagementPolicy

    with pytest.raises(ValidationError, match="min_birth_probability"):
        ManagementPolicy(min_birth_probability=bad)


def test_min_birth_probability_of_one_still_starts_certain_tracks() -> None:
    """Control: 1.0 is a probability; a detection of class probability 1 starts a track that four
    hits in a row confirm (M = 3 of N = 4)."""
    from estimation.tracking import Detection, ManagementPolicy

    tr = Tracker([ObjectClass("wheelchair", policy=ManagementPolicy(min_birth_probability=1.0))])
    for k in range(4):
        report = tr.step([Detection(0.1 * k, [2.0, 0.1 * k], 0.0025 * np.eye(2))], 0.1 * k)
    assert [t.status.value for t in report] == ["confirmed"]


# --- finding: extract_freespace's settings ---------------------------------------------------


def _doorway_map() -> Any:
    """Frames 2 m away on bins 0-2 and 7-9 of 10 cm bins from -0.5 m, 5 m seen through bins 3-6."""
    from perception.stereo import DistanceMap

    depth = np.array([2.0, 2.0, 2.0, 5.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0])
    return DistanceMap(np.linspace(-0.5, 0.5, 11), depth, np.full(10, np.inf), np.full(10, 30))


def test_extract_freespace_of_a_hand_built_doorway() -> None:
    """Control: one gap from the inner edge of bin 2 (-0.2 m) to that of bin 7 (+0.2 m), 2 m
    deep (the frames' depth), by hand; and for the settings of it that work, as 0-d arrays."""
    from perception.stereo import extract_freespace

    (gap,) = extract_freespace(_doorway_map())
    assert (gap.right, gap.left, gap.depth) == pytest.approx((-0.2, 0.2, 2.0), abs=1e-12)
    assert extract_freespace(_doorway_map(), max_depth=float("inf")) == (gap,)
    assert extract_freespace(_doorway_map(), min_width=np.array(0.2), max_depth=np.array(3.0)) == (gap,)


@pytest.mark.parametrize("setting", [{"min_width": float("nan")}, {"max_depth": float("nan")},
                                     {"fattening_px": float("nan"), "focal_px": 500.0},
                                     {"frame_band": (float("nan"), 0.6)}, {"min_width": float("inf")}])
def test_extract_freespace_refuses_a_nan_setting(setting: dict[str, Any]) -> None:
    """min_width = NaN (or max_depth = NaN) compared False and dropped the 0.4 m gap above: a
    doorway read as an obstacle, silently; fattening_px = NaN applied no correction and a NaN
    frame band took the bin edges. Expected: NonFiniteError naming the setting."""
    from estimation.errors import NonFiniteError
    from perception.stereo import extract_freespace

    with pytest.raises(NonFiniteError, match=next(iter(setting))):
        extract_freespace(_doorway_map(), **setting)


def test_extract_freespace_fattening_without_focal_is_refused_without_a_gap_too() -> None:
    """fattening_px > 0 without focal_px was refused only once a gap was found: a map without
    one (a wall) took the invalid call. Expected: its documented ValidationError either way."""
    from perception.stereo import DistanceMap, extract_freespace

    wall = DistanceMap(np.linspace(-0.5, 0.5, 11), np.full(10, 2.0), np.full(10, np.inf), np.full(10, 30))
    assert extract_freespace(wall) == ()
    with pytest.raises(ValidationError, match="focal_px"):
        extract_freespace(wall, fattening_px=2.0)
