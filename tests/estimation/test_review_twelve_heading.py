"""Review round twelve: the heading and existence filters of a track, against hand-worked values.

Geometry by hand (DESIGN.md: alpha = wrap(psi - bearing chair -> sensor)), the turning kernel
against a circular convolution written with ``np.fft``, the belief's circular mean / spread
against ``scipy.stats.circmean`` / ``circstd``, and the existence filter's posterior against
Bayes' rule worked by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats

from estimation.errors import NegativeProbabilityError, NonFiniteError, ShapeError, ValidationError
from estimation.orientation import SIX_CLASS, relative_orientation, wrap_angle
from estimation.tracking import Detection, HeadingModel, ObjectClass, Tracker
from estimation.tracking.existence import ExistenceModel

# --- controls: what held ------------------------------------------------------------------


@pytest.mark.parametrize(("chair", "psi", "label"), [
    ((2.0, 0.0), math.pi, "front"),  # sensor at -x of the chair, chair faces -x: its front
    ((2.0, 0.0), 0.0, "back"),
    ((2.0, 0.0), math.pi / 2, "left"),  # faces +y: its left hand points to -x, at the sensor
    ((2.0, 0.0), -math.pi / 2, "right"),
    ((0.0, 2.0), 0.0, "right"),  # sensor at -y of the chair, chair faces +x: right side
    ((-2.0, 0.0), 0.0, "front"),
    ((0.0, -2.0), 0.0, "left"),
])
def test_control_quadrants_give_the_class_design_says(chair: tuple[float, float], psi: float,
                                                       label: str) -> None:
    """A chair in each quadrant around a sensor at the origin, its heading known, classified by
    hand from which of its sides faces the sensor (x the way the user faces, y its left)."""
    assert SIX_CLASS.labels[int(SIX_CLASS.classify(relative_orientation(psi, chair)))] == label


def test_control_turning_kernel_is_a_circular_convolution() -> None:
    """HeadingModel.predict against an FFT circular convolution with the discretised wrapped
    Gaussian N(0, sigma^2 dt) (bin masses from scipy.stats.norm over +-60 turns), dt = 0,
    tiny, ordinary; a huge dt gives the uniform belief."""
    hm = HeadingModel(n_bins=36, turn_std=0.3)
    p = np.random.default_rng(3).dirichlet(np.ones(36))
    w = 2 * np.pi / 36
    for dt in (1e-9, 1e-3, 0.1, 1.0, 30.0):
        s = 0.3 * math.sqrt(dt)
        n = np.arange(-36 * 60, 36 * 60 + 1)
        ref = np.zeros(36)
        np.add.at(ref, n % 36, scipy.stats.norm.cdf((n + 0.5) * w, scale=s)
                  - scipy.stats.norm.cdf((n - 0.5) * w, scale=s))
        ref /= ref.sum()
        expected = np.real(np.fft.ifft(np.fft.fft(p) * np.fft.fft(ref)))
        np.testing.assert_allclose(hm.predict(p[None], dt)[0], expected, atol=1e-12)
    np.testing.assert_array_equal(hm.predict(p[None], 0.0)[0], p)
    np.testing.assert_allclose(hm.predict(p[None], 1e6)[0], np.full(36, 1 / 36), atol=1e-15)


@pytest.mark.parametrize("n_bins", [36, 72])
def test_control_summary_is_scipy_circmean_and_circstd(n_bins: int) -> None:
    """Circular mean and sqrt(-2 ln R) of a belief with mass across the 0 / 2 pi seam, against
    scipy.stats.circmean / circstd of the bin centres repeated by integer counts."""
    hm = HeadingModel(n_bins=n_bins)
    counts = np.zeros(n_bins, dtype=int)
    counts[[0, 1, 2, n_bins - 1, n_bins - 3]] = [5, 3, 1, 4, 2]
    samples = np.repeat(hm.centres, counts)
    mean, spread = hm.summary((counts / counts.sum())[None])
    assert mean[0] == pytest.approx(scipy.stats.circmean(samples, high=np.pi, low=-np.pi), abs=1e-12)
    assert spread[0] == pytest.approx(scipy.stats.circstd(samples), rel=1e-12)


def test_control_robot_turned_and_away_from_origin() -> None:
    """A still chair at (5, 1) facing 'front' seen from a sensor at (3, -2) with yaw 1 rad: the
    bearing is world-frame, so the world heading settles on bearing + 0 and the sensor-frame
    heading on that minus the yaw (eight classes, sectors symmetric about their centres)."""
    pose = np.array([3.0, -2.0, 1.0])
    chair = np.array([5.0, 1.0])
    beta = math.atan2(pose[1] - chair[1], pose[0] - chair[0])
    c, s = math.cos(pose[2]), math.sin(pose[2])
    z = np.array([[c, s], [-s, c]]) @ (chair - pose[:2])
    tr = Tracker([ObjectClass.wheelchair(HeadingModel(n_bins=72, scheme="eight"))], report_frame="sensor")
    for i in range(20):
        rep = tr.step([Detection(0.1 * i, z, np.eye(2) * 0.01, "wheelchair", 0.95, np.eye(8)[0], "eight")],
                      0.1 * i, pose)
    # 72 bins are not symmetric about an arbitrary bearing: within half a bin (2.5 deg)
    assert float(wrap_angle(rep.headings[0] - (beta - pose[2]))) == pytest.approx(0.0, abs=np.deg2rad(2.5))
    assert rep.orientation_classes[0] == "front"


def test_control_velocity_evidence_sign_and_still_chair() -> None:
    """A chair driving +x at 1 m/s has psi = 0 (velocity evidence only); a chair at 0.1 m/s
    (below min_speed 0.3) gets none: its belief stays uniform (spread > 1.5 rad)."""
    for speed, moving in ((1.0, True), (0.1, False)):
        tr = Tracker([ObjectClass.wheelchair(HeadingModel(n_bins=72))])
        for i in range(40):
            t = 0.1 * i
            rep = tr.step([Detection(t, (3.0 + speed * t, 2.0), np.eye(2) * 4e-4, "wheelchair", 0.95)], t)
        if moving:
            assert rep.headings[0] == pytest.approx(0.0, abs=1e-9)
        else:
            assert rep.heading_spreads[0] > 1.5


def test_control_existence_after_k_detections_by_hand() -> None:
    """k detections of p = 0.7 at 10 Hz: birth p_0 = c (prior 1/2), then per scan the leak
    a = (1 - exp(-dt / tau)) / 2 and Bayes p <- c p / (c p + (1 - c)(1 - p))."""
    tr = Tracker([ObjectClass.wheelchair(HeadingModel(n_bins=36))])
    a = 0.5 * (1 - math.exp(-0.1 / 20.0))
    p = 0.7
    for i in range(6):
        tr.step([Detection(0.1 * i, (2.0, 0.0), np.eye(2) * 0.01, "wheelchair", 0.7)], 0.1 * i)
        if i:
            p = (1 - a) * p + a * (1 - p)
            p = 0.7 * p / (0.7 * p + 0.3 * (1 - p))
        assert tr.report(include_tentative=True).existence[0] == pytest.approx(p, rel=1e-12)


def test_control_existence_public_update_on_arrays() -> None:
    """The documented array form: 0.5 * 0.8 / (0.5 * 0.8 + 0.5 * 0.2) = 0.8 for a detection,
    0.5 * 0.1 / (0.5 * 0.1 + 0.5 * 0.7) = 0.125 for a miss (P_D 0.9, P_R 0.3)."""
    m = ExistenceModel()
    out = m.update(np.array([0.5, 0.5]), np.array([True, False]), 0.8, None)
    np.testing.assert_allclose(out, [0.8, 0.125], rtol=1e-12)


# --- findings ------------------------------------------------------------------------------


def test_existence_update_refuses_a_nan_class_probability() -> None:
    """ExistenceModel.update with a NaN class probability returned a NaN existence (min/max
    clipping passes NaN through), a NaN p_yes likewise; DESIGN.md: never a silent NaN."""
    m = ExistenceModel()
    with pytest.raises(NonFiniteError, match="class_probability"):
        m.update(np.array([0.5]), np.array([True]), math.nan, None)
    with pytest.raises(NonFiniteError, match="class_probability"):
        m.update(np.array([0.5]), np.array([True]), np.array([math.nan]), None)
    with pytest.raises(NonFiniteError, match="p_yes"):
        m.update(np.array([math.nan]), np.array([True]), 0.8, None)
    with pytest.raises(NonFiniteError, match="class_probability"):
        m.birth(np.array([math.nan]))
    with pytest.raises(NonFiniteError, match="p_yes"):
        m.predict(np.array([math.nan]), 1.0)


def test_existence_refuses_probabilities_outside_zero_one() -> None:
    """p_yes = 1.5 was predicted to 1.45 (a 'probability' above one), p_yes = -0.2 updated by a
    detection of 0.8 to -0.16 / (-0.16 + 0.2 * 1.2) = -2.0, a class probability of 1.5 read as
    0.99 and a P_D of -1 as no evidence: each is refused, naming the field."""
    m = ExistenceModel()
    with pytest.raises(ValidationError, match="p_yes"):
        m.predict(np.array([1.5]), 1.0)
    with pytest.raises(ValidationError, match="p_yes"):
        m.update(np.array([-0.2]), np.array([True]), 0.8, None)
    with pytest.raises(ValidationError, match="class_probability"):
        m.update(np.array([0.5]), np.array([True]), 1.5, None)
    with pytest.raises(ValidationError, match="class_probability"):
        m.birth(np.array([-3.0]))
    with pytest.raises(ValidationError, match="detection_probability"):
        m.update(np.array([0.5]), np.array([False]), 0.8, np.array([True]), np.array([-1.0]))
    with pytest.raises(ValidationError, match="class_probability"):
        m.likelihoods(np.array([True]), np.array([2.0]), np.array([False]))
    with pytest.raises(NegativeProbabilityError):  # a ValidationError too
        m.update(np.array([0.5]), np.array([True]), -0.5, None)


def test_existence_class_probability_read_only_where_detected() -> None:
    """Control for the checks above: a class probability is read where a row is detected, so a
    NaN placeholder on a missed row is no error (0.5 * 0.1 / (0.05 + 0.35) = 0.125)."""
    m = ExistenceModel()
    out = m.update(np.array([0.5, 0.5]), np.array([True, False]), np.array([0.8, math.nan]), None)
    np.testing.assert_allclose(out, [0.8, 0.125], rtol=1e-12)


def test_existence_shapes_are_named() -> None:
    """A detected mask of another length than p_yes was numpy's bare broadcast ValueError."""
    m = ExistenceModel()
    with pytest.raises(ShapeError, match="detected"):
        m.update(np.array([0.5, 0.5, 0.5]), np.array([True, False]), 0.8, None)
    with pytest.raises(ShapeError, match="class_probability"):
        m.update(np.array([0.5, 0.5]), np.array([True, False]), np.array([0.8, 0.8, 0.8]), None)


def test_existence_public_methods_take_numbers_and_lists() -> None:
    """predict(0.9, 1.0) and update(0.5, True, 0.8, None) raised AttributeError ('float' object
    has no attribute 'size'), a list p_yes likewise. By hand: a = (1 - e^(-1/20)) / 2,
    0.9 (1 - a) + 0.1 a; one detection of 0.8 from 1/2 gives 0.8; a miss from 1/2 gives 0.125."""
    m = ExistenceModel()
    a = 0.5 * (1 - math.exp(-1.0 / 20.0))
    assert float(m.predict(0.9, 1.0)) == pytest.approx(0.9 * (1 - a) + 0.1 * a, rel=1e-12)
    assert float(m.update(0.5, True, 0.8, None)) == pytest.approx(0.8, rel=1e-12)
    np.testing.assert_allclose(m.update([0.5, 0.5], [True, False], 0.8, None), [0.8, 0.125], rtol=1e-12)
    np.testing.assert_allclose(m.predict([0.9], 1.0), [0.9 * (1 - a) + 0.1 * a], rtol=1e-12)


def test_existence_model_with_numpy_scalar_settings_tracks() -> None:
    """ExistenceModel(time_constant=np.array(20.0)) was accepted (real_scalar takes 0-d arrays)
    and stored as the array, so the tracker's first predict raised TypeError: unhashable type
    (its leak is cached per (dt, tau)). The settings are stored as floats: the existence after
    two detections of 0.8 is then the hand value of tau = 20 s."""
    em = ExistenceModel(time_constant=np.array(20.0), detection_probability=np.array(0.9))
    assert type(em.time_constant) is float and type(em.detection_probability) is float
    tr = Tracker([ObjectClass.wheelchair(HeadingModel(n_bins=36), existence=em)])
    for i in range(2):
        tr.step([Detection(0.1 * i, (2.0, 0.0), np.eye(2) * 0.01, "wheelchair", 0.8)], 0.1 * i)
    a = 0.5 * (1 - math.exp(-0.1 / 20.0))
    p = (1 - a) * 0.8 + a * 0.2
    p = 0.8 * p / (0.8 * p + 0.2 * (1 - p))
    assert tr.report(include_tentative=True).existence[0] == pytest.approx(p, rel=1e-12)


def test_class_probs_names_a_bad_bearing() -> None:
    """HeadingModel.class_probs with one bearing as a number raised a bare IndexError (too many
    indices for a 0-d array); a bearing per belief is expected, and a wrong count is named.
    Control: a belief on bin 0 (psi = 0) seen along bearing pi is alpha = -pi: 'back'."""
    hm = HeadingModel(n_bins=36)
    p = np.zeros((1, 36))
    p[0, 0] = 1.0
    assert SIX_CLASS.labels[int(np.argmax(hm.class_probs(p, np.array([math.pi]))[0]))] == "back"
    with pytest.raises(ShapeError, match="bearing"):
        hm.class_probs(p, 0.3)
    with pytest.raises(ShapeError, match="bearing"):
        hm.class_probs(p, np.array([0.3, 0.4]))
    with pytest.raises(ShapeError, match="probs"):
        hm.class_probs(np.zeros((1, 72)), np.array([0.3]))


def test_velocity_likelihood_refuses_a_covariance_that_is_no_covariance() -> None:
    """HeadingModel.velocity_likelihood took velocity_cov = -I: its variance across the motion,
    -1, was floored at 1e-12, so kappa = max_kappa, the most confident evidence, where a
    covariance must be symmetric PSD (as every other covariance of the library is checked).
    Control by hand: v = (1, 0), cov 100 I: kappa = |v|^2 / var_perp = 0.01, and bin pi of 8
    has exp(0.01 (cos pi - 1)) = exp(-0.02)."""
    hm = HeadingModel(n_bins=8)
    lik = hm.velocity_likelihood([[1.0, 0.0]], [np.eye(2) * 100.0])
    np.testing.assert_allclose(lik[0], np.exp(0.01 * (np.cos(2 * np.pi * np.arange(8) / 8) - 1)), rtol=1e-12)
    with pytest.raises(ValidationError, match="velocity_cov"):
        hm.velocity_likelihood([[1.0, 0.0]], [-np.eye(2)])
    with pytest.raises(ValidationError, match="velocity_cov"):
        hm.velocity_likelihood([[1.0, 0.0]], [[[1.0, 5.0], [-5.0, 1.0]]])


def test_sensor_frame_heading_stays_in_the_half_open_interval() -> None:
    """report(frame="sensor") wrapped psi - phi with np.mod alone: for a yaw one ulp beyond
    psi + pi it gave exactly +pi, outside the [-pi, pi) that HeadingModel.summary and
    wrap_angle keep (wrap_angle maps a rounded +pi to -pi). A chair driving +x (psi ~ 0) seen
    with yaws a few ulps around psi + pi: every sensor-frame heading is in [-pi, pi) and
    within 1e-12 of a half turn."""
    def run(yaw: float | None) -> Tracker:
        tr = Tracker([ObjectClass.wheelchair(HeadingModel(n_bins=72))])
        for i in range(30):
            t = 0.1 * i
            tr.step([Detection(t, (3.0 + t, 2.0), np.eye(2) * 4e-4, "wheelchair", 0.95, frame="world")], t,
                    None if yaw is None or i < 29 else (0.0, 0.0, yaw))
        return tr

    psi = float(run(None).report().headings[0])
    for k in range(-4, 5):
        yaw = psi + math.pi
        yaw += k * float(np.spacing(yaw))
        h = float(run(yaw).report(frame="sensor").headings[0])
        assert -math.pi <= h < math.pi
        assert abs(abs(h) - math.pi) < 1e-12
