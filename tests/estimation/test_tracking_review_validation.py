"""Review findings on the tracker's input checks: a scan that raises leaves the tracker as it
was; orientation probabilities, covariances, report frames, class parameters, ``in_view``,
``detections`` and ``t`` are checked alike on every path and named in the messages."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from estimation.errors import (
    NegativeProbabilityError,
    NonFiniteError,
    NotStochasticError,
    ShapeError,
    TimeOrderError,
    ValidationError,
)
from estimation.kalman import ConstantVelocity
from estimation.tracking import Detection, ObjectClass, Tracker, TrackReport

R = 0.01 * np.eye(2)
UNIFORM6 = [1.0 / 6.0] * 6
FRONT = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def _cv(label: str = "wheelchair", **kw: object) -> ObjectClass:
    return ObjectClass(label, motion=ConstantVelocity(0.5), **kw)  # type: ignore[arg-type]


def _assert_same_report(a: TrackReport, b: TrackReport) -> None:
    """Every field of two reports equal, bit for bit (NaN equal to NaN)."""
    assert (a.stamp, a.frame) == (b.stamp, b.frame)
    for name in ("ids", "means", "covs", "scores", "existence", "age", "hits", "misses",
                 "first_seen", "last_seen", "headings", "heading_spreads"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.labels, a.status, a.orientation_classes) == (b.labels, b.status, b.orientation_classes)
    for name in ("heading_probs", "orientation_probs", "mode_probs"):
        xs, ys = getattr(a, name), getattr(b, name)
        assert len(xs) == len(ys), name
        for x, y in zip(xs, ys, strict=True):
            assert (x is None) == (y is None), name
            if x is not None:
                np.testing.assert_array_equal(x, y, err_msg=name)


def _state(tr: Tracker) -> tuple[object, ...]:
    return tr.time, tr.sensor_pose.tolist(), len(tr), tr.n_ignored, tr.deleted_ids


def _two_good_scans(tr: Tracker) -> None:
    tr.step_arrays([[1.0, 0.0], [3.0, 1.0]], 0.0, R, orientation_probs=[FRONT, UNIFORM6])
    tr.step_arrays([[1.0, 0.05], [3.0, 1.05]], 0.1, R, class_probability=[0.9, 0.8])


# -- finding 1: a raising scan changes nothing ----------------------------------------------

BAD_SCANS: list[tuple[str, Callable[[Tracker], object], type[Exception], str]] = [
    ("negative orientation", lambda tr: tr.step_arrays(
        [[1.0, 0.1]], 0.2, R, orientation_probs=[[-1.0, 2.0, 0, 0, 0, 0]]),
     NegativeProbabilityError, "orientation_probs"),
    ("orientation sums to 3", lambda tr: tr.step_arrays(
        [[1.0, 0.1]], 0.2, R, orientation_probs=[[0.5] * 6]), NotStochasticError, "orientation_probs"),
    ("orientation all zero", lambda tr: tr.step_arrays(
        [[1.0, 0.1]], 0.2, R, orientation_probs=[[0.0] * 6]), NotStochasticError, "orientation_probs"),
    ("orientation of 5 classes", lambda tr: tr.step_arrays(
        [[1.0, 0.1]], 0.2, R, orientation_probs=[[0.2] * 5]), ShapeError, "orientation_probs"),
    ("NaN position", lambda tr: tr.step_arrays([[np.nan, 0.1]], 0.2, R), NonFiniteError, "positions"),
    ("singular covariance", lambda tr: tr.step_arrays([[1.0, 0.1]], 0.2, np.diag([0.01, 0.0])),
     ValidationError, "covariance"),
    ("one singular covariance", lambda tr: tr.step_arrays(
        [[1.0, 0.1], [3.0, 1.1]], 0.2, np.stack([R, np.zeros((2, 2))])), ValidationError, "covariance"),
    ("class probability 1.5", lambda tr: tr.step_arrays(
        [[1.0, 0.1]], 0.2, R, class_probability=[1.5]), ValidationError, "class_probability"),
    ("class probabilities of another length", lambda tr: tr.step_arrays(
        [[1.0, 0.1]], 0.2, R, class_probability=[0.5, 0.5]), ShapeError, "class_probability"),
    ("label not a str", lambda tr: tr.step_arrays([[1.0, 0.1]], 0.2, R, label=["wheelchair"]),  # type: ignore[arg-type]
     ValidationError, "label"),
    ("unknown frame", lambda tr: tr.step_arrays([[1.0, 0.1]], 0.2, R, frame="map"),  # type: ignore[arg-type]
     ValidationError, "frame"),
    ("unknown frame, ignored label", lambda tr: tr.step_arrays(
        [[1.0, 0.1]], 0.2, R, label="person", frame="map"), ValidationError, "frame"),  # type: ignore[arg-type]
    ("bad orientation, ignored label", lambda tr: tr.step_arrays(
        [[1.0, 0.1]], 0.2, R, label="person", orientation_probs=[[0.5, 0.6]]),
     NotStochasticError, "orientation_probs"),
    ("NaN pose", lambda tr: tr.step_arrays([[1.0, 0.1]], 0.2, R, sensor_pose=(0.0, np.nan, 0.0)),
     NonFiniteError, "sensor_pose"),
    ("time backwards", lambda tr: tr.step_arrays([[1.0, 0.1]], 0.05, R), TimeOrderError, "t"),
    ("time a string", lambda tr: tr.step_arrays([[1.0, 0.1]], "0.2", R),  # type: ignore[arg-type]
     ValidationError, "t"),
    ("detections None", lambda tr: tr.step(None, 0.2), ValidationError, "detections"),  # type: ignore[arg-type]
    ("a non-Detection item", lambda tr: tr.step([Detection(0.2, [1.0, 0.1], R), (1.0, 2.0)], 0.2),  # type: ignore[list-item]
     ValidationError, "detections"),
    ("another orientation scheme", lambda tr: tr.step(
        [Detection(0.2, [1.0, 0.1], R, orientation_probs=np.ones(8) / 8, orientation_scheme="eight"),
         Detection(0.2, [9.0, 9.0], R, label="person")], 0.2),
     ValidationError, "orientation_scheme"),
]


@pytest.mark.parametrize(("name", "bad", "error", "field"), BAD_SCANS, ids=[b[0] for b in BAD_SCANS])
def test_a_scan_that_raises_leaves_the_tracker_as_it_was(
    name: str, bad: Callable[[Tracker], object], error: type[Exception], field: str
) -> None:
    tr = Tracker(include_tentative=True)  # wheelchairs: IMM kinematics and a heading filter
    _two_good_scans(tr)
    before, state = tr.report(), _state(tr)
    with pytest.raises(error, match=field):
        bad(tr)
    assert _state(tr) == state
    _assert_same_report(tr.report(), before)
    # and the next, correct scan gives what a tracker that never saw the bad one gives
    ref = Tracker(include_tentative=True)
    _two_good_scans(ref)
    good = ([[1.0, 0.1], [3.0, 1.1], [8.0, 8.0]], 0.2, R)
    _assert_same_report(tr.step_arrays(*good, orientation_probs=[FRONT] * 3),
                        ref.step_arrays(*good, orientation_probs=[FRONT] * 3))
    assert _state(tr) == _state(ref)


def test_the_reviewers_scan_no_longer_half_advances() -> None:
    tr = Tracker(include_tentative=True)
    tr.step_arrays([[1, 0]], 0.0, R)
    with pytest.raises(NegativeProbabilityError, match="orientation_probs: expected probabilities >= 0"):
        tr.step_arrays([[1, 0]], 0.1, R, orientation_probs=[[-1, 2, 0, 0, 0, 0]])
    assert tr.time == 0.0
    assert tr.report()[0].age == 1  # born by the first scan, not predicted by the bad one


@pytest.mark.parametrize("single_model", [True, False], ids=["cv", "imm"])
@pytest.mark.parametrize("failure", ["wrong length", "raises"])
def test_in_view_failing_mid_scan_undoes_the_scan(single_model: bool, failure: str) -> None:
    fail = [False]

    def in_view(xy: np.ndarray) -> np.ndarray:
        if fail[0]:
            if failure == "raises":
                raise RuntimeError("field of view lookup failed")
            return np.ones(xy.shape[0] + 2, dtype=bool)
        return xy[:, 0] < 2.0

    classes = [_cv()] if single_model else [ObjectClass.wheelchair()]
    tr, ref = (Tracker(classes, include_tentative=True, in_view=in_view) for _ in range(2))
    for t in (tr, ref):
        fail[0] = False
        _two_good_scans(t)
    before, state = tr.report(), _state(tr)
    fail[0] = True
    error, field = (ShapeError, "in_view") if failure == "wrong length" else (RuntimeError, "field of view")
    with pytest.raises(error, match=field):
        tr.step_arrays([[1.0, 0.1], [5.0, 5.0]], 0.2, R)  # a detection missed, one born
    assert _state(tr) == state
    _assert_same_report(tr.report(), before)
    fail[0] = False
    good = ([[1.0, 0.1], [5.0, 5.0]], 0.2, R)
    _assert_same_report(tr.step_arrays(*good), ref.step_arrays(*good))
    assert _state(tr) == _state(ref)


@pytest.mark.parametrize("imm", [False, True], ids=["cv", "imm"])
def test_undo_after_another_class_grew_its_arrays(imm: bool) -> None:
    # The first class has no tracks, so its 40 detections are born at once (its blocks and
    # kinematics grow past their 16 rows) before the second class calls in_view, which fails.
    calls = [0]

    def in_view(xy: np.ndarray) -> np.ndarray:
        calls[0] += 1
        if calls[0] == 2:
            raise RuntimeError("in_view failed")
        return np.ones(xy.shape[0], dtype=bool)

    chairs = ObjectClass.wheelchair() if imm else _cv()
    tr, ref = (Tracker([chairs, _cv("person")], include_tentative=True, in_view=in_view) for _ in range(2))
    zc = np.column_stack([np.arange(40.0), np.full(40, 3.0)])
    for t in (tr, ref):
        t.step_arrays([[0.0, -2.0]], 0.0, R, label="person")
    calls[0] = 1  # the next call fails
    before, state = tr.report(), _state(tr)
    with pytest.raises(RuntimeError, match="in_view failed"):
        tr.step([Detection(0.1, z, R) for z in zc] + [Detection(0.1, [0.0, -2.0], R, label="person")], 0.1)
    assert _state(tr) == state
    _assert_same_report(tr.report(), before)
    calls[0] = 10
    scan = [Detection(0.1, z, R) for z in zc] + [Detection(0.1, [0.0, -2.0], R, label="person")]
    _assert_same_report(tr.step(scan, 0.1), ref.step(scan, 0.1))
    assert len(tr) == 41 and _state(tr) == _state(ref)


def test_in_view_of_the_wrong_length_is_named() -> None:
    tr = Tracker([_cv()], in_view=lambda xy: np.ones(3, dtype=bool))
    tr.step_arrays([[1.0, 0.0]], 0.0, R)
    with pytest.raises(ShapeError, match=r"in_view: expected a bool array of shape \(1,\).*got shape \(3,\)"):
        tr.step_arrays([[1.0, 0.0]], 0.1, R)


# -- finding 2: orientation probabilities checked alike on both paths ---------------------

ROWS: list[tuple[list[float], type[Exception]]] = [
    ([0.5] * 6, NotStochasticError),  # sums to 3
    ([0.0] * 6, NotStochasticError),
    ([-1.0, 2.0, 0.0, 0.0, 0.0, 0.0], NegativeProbabilityError),
    ([np.nan, 1.0, 0.0, 0.0, 0.0, 0.0], NonFiniteError),
    ([0.2] * 5, ShapeError),  # the six-class scheme has six
    ([0.5, 0.5 + 2e-6, 0.0, 0.0, 0.0, 0.0], NotStochasticError),  # off by 2e-6 > 1e-6
]


@pytest.mark.parametrize(("row", "error"), ROWS)
def test_orientation_probs_rejected_alike_by_detection_and_step_arrays(
    row: list[float], error: type[Exception]
) -> None:
    with pytest.raises(error, match="orientation_probs"):
        Detection(0.0, [1.0, 0.0], R, orientation_probs=row, orientation_scheme="six")
    with pytest.raises(error, match="orientation_probs"):
        Tracker().step_arrays([[1.0, 0.0]], 0.0, R, orientation_probs=[row])


def test_orientation_probs_within_the_tolerance_pass_both_paths() -> None:
    row = [0.5, 0.5 + 5e-7, 0.0, 0.0, 0.0, 0.0]  # sum 1 + 5e-7: within 1e-6
    det = Detection(0.0, [1.0, 0.0], R, orientation_probs=row, orientation_scheme="six")
    a = Tracker(include_tentative=True).step([det], 0.0)
    b = Tracker(include_tentative=True).step_arrays([[1.0, 0.0]], 0.0, R, orientation_probs=[row])
    _assert_same_report(a, b)


def test_detection_checks_the_scheme_name_and_length() -> None:
    with pytest.raises(ValidationError, match=r"orientation_scheme: expected one of \['eight', 'six'\], got 'seven'"):
        Detection(0.0, [1.0, 0.0], R, orientation_probs=[0.2] * 5, orientation_scheme="seven")
    with pytest.raises(ValidationError, match="orientation_scheme"):
        Detection(0.0, [1.0, 0.0], R, orientation_scheme="seven")
    with pytest.raises(ShapeError, match=r"orientation_probs: expected shape \(6,\) for scheme 'six', got \(5,\)"):
        Detection(0.0, [1.0, 0.0], R, orientation_probs=[0.2] * 5, orientation_scheme="six")
    with pytest.raises(ShapeError, match=r"orientation_probs: expected shape \(8,\) for scheme 'eight'"):
        Detection(0.0, [1.0, 0.0], R, orientation_probs=UNIFORM6, orientation_scheme="eight")
    with pytest.raises(ShapeError, match="orientation_probs"):
        Detection(0.0, [1.0, 0.0], R, orientation_probs=[UNIFORM6], orientation_scheme="six")
    with pytest.raises(ValidationError, match="label: expected a str"):
        Detection(0.0, [1.0, 0.0], R, label=["wheelchair"])  # type: ignore[arg-type]
    eight = Detection(0.0, [1.0, 0.0], R, orientation_probs=np.ones(8) / 8, orientation_scheme="eight")
    assert eight.orientation_probs is not None and eight.orientation_probs.shape == (8,)


def test_step_arrays_orientation_probs_for_a_class_without_heading_are_checked() -> None:
    tr = Tracker([_cv("person")])
    with pytest.raises(NotStochasticError, match="orientation_probs"):
        tr.step_arrays([[1.0, 0.0]], 0.0, R, label="person", orientation_probs=[[0.5, 0.6]])
    assert len(tr.step_arrays([[1.0, 0.0]], 0.0, R, label="person", orientation_probs=[[0.4, 0.6]],
                              )) == 0  # valid rows are accepted (and unused)


# -- finding 3: a measurement covariance must be positive definite ------------------------

SINGULAR = [np.zeros((2, 2)), np.diag([0.01, 0.0]), np.array([[1.0, 1.0], [1.0, 1.0]]),
            1e-200 * np.eye(2)]  # the last: r00 r11 underflows, so |S| of a repeated stamp is 0


@pytest.mark.parametrize("cov", SINGULAR, ids=["zero", "rank-one diagonal", "rank-one full", "underflowing"])
def test_singular_covariances_are_rejected_at_the_edge(cov: np.ndarray) -> None:
    with pytest.raises(ValidationError, match="covariance: expected a positive-definite matrix"):
        Detection(0.0, [1.0, 0.0], cov)
    tr = Tracker()
    with pytest.raises(ValidationError, match="covariance: expected a positive-definite matrix"):
        tr.step_arrays([[1.0, 0.0]], 0.0, cov)
    with pytest.raises(ValidationError, match=r"covariance: expected a positive-definite matrix \(.*\) \(at index 1\)"):
        tr.step_arrays([[1.0, 0.0], [2.0, 0.0]], 0.0, np.stack([R, cov]))
    assert tr.time is None


def test_the_smallest_eigenvalue_is_reported() -> None:
    # diag(0.01, 0): eigenvalues 0 and 0.01
    with pytest.raises(ValidationError, match="got eigenvalues 0, 0.01"):
        Detection(0.0, [1.0, 0.0], np.diag([0.01, 0.0]))


def test_positive_definite_covariances_pass_and_repeat_stamps_work() -> None:
    # correlated, |rho| = 0.5; and a small isotropic one, each repeated at one stamp
    for cov in (np.array([[0.02, 0.01], [0.01, 0.02]]), 1e-8 * np.eye(2)):
        tr = Tracker(include_tentative=True)
        for _ in range(3):
            rep = tr.step([Detection(0.0, [1.0, 0.0], cov)], 0.0)
        assert len(rep) == 1 and rep[0].hits == 3
        assert len(Tracker().step_arrays([[1.0, 0.0]], 0.0, np.stack([cov]))) == 0


def test_legs_of_positive_definite_covariances_still_pair() -> None:
    tr = Tracker([ObjectClass.person(from_legs=True)], include_tentative=True)
    legs = [Detection(0.0, [1.0, 0.0], R, label="leg"), Detection(0.0, [1.0, 0.3], R, label="leg")]
    rep = tr.step(legs, 0.0)
    assert len(rep) == 1
    np.testing.assert_allclose(rep[0].mean[:2], [1.0, 0.15])


# -- finding 4: report frames ---------------------------------------------------------------


def test_report_rejects_an_unknown_frame_like_the_constructor() -> None:
    with pytest.raises(ValidationError, match="report_frame"):
        Tracker(report_frame="map")  # type: ignore[arg-type]
    tr = Tracker()
    tr.step_arrays([[1.0, 0.0]], 0.0, R, sensor_pose=(1.0, 0.0, 0.0))
    with pytest.raises(ValidationError, match="frame: expected 'world', 'sensor' or None, got 'map'"):
        tr.report(frame="map")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="frame"):
        tr.report(frame="")  # type: ignore[arg-type]
    tent = tr.report(frame="sensor", include_tentative=True)
    assert tent.frame == "sensor"
    np.testing.assert_allclose(tent.means[0, :2], [1.0, 0.0])  # 1 m ahead of a sensor at x = 1
    np.testing.assert_allclose(tr.report(frame="world", include_tentative=True).means[0, :2], [2.0, 0.0])


# -- finding 5: class parameters checked at construction ------------------------------------

BAD_CLASSES: list[tuple[dict[str, object], str]] = [
    ({"mode_switch_rate": -1.0}, "mode_switch_rate"),
    ({"mode_switch_rate": float("nan")}, "mode_switch_rate"),
    ({"mode_switch_rate": float("inf")}, "mode_switch_rate"),
    ({"mode_switch_rate": "fast"}, "mode_switch_rate"),
    ({"initial_velocity_std": float("inf")}, "initial_velocity_std"),
    ({"initial_velocity_std": 1e200}, "initial_velocity_std"),
    ({"initial_velocity_std": 0.0}, "initial_velocity_std"),
    ({"initial_velocity_std": float("nan")}, "initial_velocity_std"),
    ({"leg_max_distance": -1.0}, "leg_max_distance"),
    ({"leg_max_distance": float("nan")}, "leg_max_distance"),
    ({"clutter_density": float("inf")}, "clutter_density"),
    ({"detection_probability": "high"}, "detection_probability"),
    ({"gate_probability": "most"}, "gate_probability"),
    ({"stationary": ConstantVelocity(0.5, ndim=3)}, "stationary"),
    ({"motion": "cv"}, "motion"),
    ({"policy": None}, "policy"),
    ({"existence": None}, "existence"),
    ({"heading": 72}, "heading"),
    ({"leg_label": 3}, "leg_label"),
]


@pytest.mark.parametrize(("kw", "field"), BAD_CLASSES, ids=[f"{f}={next(iter(k.values()))!r}" for k, f in BAD_CLASSES])
def test_object_class_rejects_bad_parameters_by_name(kw: dict[str, object], field: str) -> None:
    with pytest.raises(ValidationError, match=field):
        ObjectClass("wheelchair", **kw)  # type: ignore[arg-type]


def test_object_class_limits_are_inclusive_where_documented() -> None:
    ObjectClass("wheelchair", initial_velocity_std=1e4)  # the largest allowed
    ObjectClass.wheelchair(mode_switch_rate=0.0)  # an IMM that never switches is a model
    with pytest.raises(ValidationError, match="label"):
        ObjectClass(3)  # type: ignore[arg-type]


# -- finding 6: detections, t, and one class probability for all ----------------------------


def test_step_names_detections_that_are_not_an_iterable_of_detection() -> None:
    tr = Tracker()
    with pytest.raises(ValidationError, match="detections: expected an iterable of Detection, got NoneType"):
        tr.step(None, 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="detections: .*got one Detection"):
        tr.step(Detection(0.0, [1.0, 0.0], R), 0.0)  # type: ignore[arg-type]
    assert tr.time is None
    rep = tr.step((d for d in [Detection(0.0, [1.0, 0.0], R)]), 0.0)  # any iterable
    assert len(tr) == 1 and rep.stamp == 0.0


@pytest.mark.parametrize("t", ["1.1", None, b"1", True, [1.0]], ids=repr)
def test_t_must_be_a_number(t: object) -> None:
    tr = Tracker()
    with pytest.raises(ValidationError, match="t: expected a finite number of seconds"):
        tr.step([], t)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="t: expected a finite number of seconds"):
        tr.step_arrays(np.zeros((0, 2)), t, R)  # type: ignore[arg-type]
    assert tr.time is None


@pytest.mark.parametrize("t", [float("nan"), float("inf"), 10**400], ids=["nan", "inf", "huge int"])
def test_t_must_be_finite(t: object) -> None:
    with pytest.raises(NonFiniteError, match="t: expected a finite number of seconds"):
        Tracker().step([], t)  # type: ignore[arg-type]


def test_t_of_numpy_and_int_types() -> None:
    tr = Tracker()
    assert tr.step([], 1).stamp == 1.0
    assert tr.step([], np.float32(1.5)).stamp == 1.5
    assert tr.step([], np.int64(2)).stamp == 2.0
    assert tr.step([], np.array(2.5)).stamp == 2.5


def test_one_class_probability_applies_to_every_detection() -> None:
    z = [[1.0, 0.0], [3.0, 0.0], [5.0, 0.0]]
    a = Tracker([_cv()], include_tentative=True)
    b = Tracker([_cv()], include_tentative=True)
    for k in range(3):
        zk = np.asarray(z) + [0.0, 0.05 * k]
        ra = a.step_arrays(zk, 0.1 * k, R, class_probability=0.7)
        rb = b.step_arrays(zk, 0.1 * k, R, class_probability=[0.7, 0.7, 0.7])
        _assert_same_report(ra, rb)
        if k == 0:
            # a newborn's existence: the prior 1/2 updated with p = 0.7,
            # 0.35 / (0.35 + 0.15) = 0.7
            np.testing.assert_allclose(ra.existence, [0.7, 0.7, 0.7], rtol=1e-12)
    with pytest.raises(ValidationError, match="class_probability"):
        a.step_arrays(z, 1.0, R, class_probability=1.2)
    with pytest.raises(ShapeError, match=r"class_probability: expected shape \(\) or \(3,\)"):
        a.step_arrays(z, 1.0, R, class_probability=[[0.7]])
    assert len(a.step_arrays(np.zeros((0, 2)), 1.0, R, class_probability=0.7)) == 3  # no detections


def test_review_two_settings_and_names() -> None:
    # wheelchair(association="jpda") works without a hand-made policy: JPDA has no weak detections.
    from estimation.orientation import wrap_angle
    from estimation.tracking import ExistenceModel, HeadingModel, ObjectClass, Tracker

    assert ObjectClass.wheelchair(association="jpda").policy.strong_probability == 0.0
    assert ObjectClass.wheelchair().policy.strong_probability == 0.6
    assert HeadingModel(scheme="eight").scheme.n_classes == 8  # a scheme's name, as Detection takes it
    for kw, field in ((dict(max_kappa=float("nan")), "max_kappa"), (dict(min_speed=-1.0), "min_speed"),
                      (dict(turn_std="x"), "turn_std"), (dict(scheme=5), "scheme")):
        with pytest.raises(ValidationError, match=field):
            HeadingModel(**kw)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="clip"):
        ExistenceModel(clip=0.7)  # 0.7 would turn p = 0.95 into 0.3
    # legs are paired by step() only; step_arrays refuses them rather than dropping them
    tr = Tracker([ObjectClass.person(from_legs=True)])
    with pytest.raises(ValidationError, match="paired into people"):
        tr.step_arrays([[2.0, 0.0], [2.0, 0.3]], 0.0, 0.01 * np.eye(2), label="leg")
    # [-pi, pi): an angle one ulp below -pi stays in the interval
    w = float(wrap_angle(np.nextafter(-np.pi, -4.0)))
    assert -np.pi <= w < np.pi


def test_frame_helpers_check_their_arrays() -> None:
    from estimation.tracking import sensor_from_world, world_from_sensor

    pose = np.array([1.0, 2.0, np.pi / 2])
    # by hand: R(pi/2) (1, 0) + (1, 2) = (1, 3); one shared covariance is rotated too
    xy, cov = world_from_sensor([[1.0, 0.0]], np.diag([1.0, 4.0]), pose)
    np.testing.assert_allclose(xy, [[1.0, 3.0]], atol=1e-12)
    np.testing.assert_allclose(cov, np.diag([4.0, 1.0]), atol=1e-12)
    with pytest.raises(ShapeError, match="mean"):
        sensor_from_world(np.zeros(4), np.eye(4), pose)  # one state needs shape (1, 4)
    with pytest.raises(ShapeError, match="pose"):
        world_from_sensor([[1.0, 0.0]], np.eye(2), (1.0, 2.0))


def test_a_very_long_coast_predicts_a_uniform_heading_at_once() -> None:
    import time

    from estimation.discrete import GaussianTurnTransition
    from estimation.tracking import HeadingModel

    # sigma sqrt(dt) = 0.3 sqrt(1e12) rad: the wrapped normal is uniform (first moment exp(-s^2/2)).
    p = np.zeros((1, 72))
    p[0, 3] = 1.0
    t0 = time.perf_counter()
    q = HeadingModel().predict(p, 1e12)
    assert time.perf_counter() - t0 < 1.0  # summing 6e7 bins took seconds before
    np.testing.assert_allclose(q, 1.0 / 72, rtol=1e-12)
    # just above and below the switch (s = 10 rad) the kernel is uniform to double precision
    for dt in (1111.0, 1112.0):
        np.testing.assert_allclose(GaussianTurnTransition(72, 0.3).kernel(dt), 1.0 / 72, rtol=1e-12, atol=0)
