"""Gating with each detection's own covariance (review round six).

A scan whose detections have different covariances (people from leg pairs and single legs, a
detector whose covariance grows with range) used the scan's mean covariance in every track's gate,
score and JPDA gain, so a detection far from every track changed them all.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from estimation.kalman.models import ConstantVelocity
from estimation.tracking import Detection, ObjectClass, Tracker

R = 0.05**2 * np.eye(2)


def _run(assoc: str, extra: list[Detection], last: list[Detection], k_steps: int = 5) -> tuple:
    tr = Tracker([ObjectClass("thing", motion=ConstantVelocity(0.5), association=assoc)])
    for k in range(k_steps):
        tr.step([Detection(0.1 * k, [2.0, 1.0], R, label="thing")], 0.1 * k)
    t = 0.1 * k_steps
    rep = tr.step(last + extra, t)
    i = list(rep.ids).index(1)
    return rep.means[i].copy(), rep.covs[i].copy(), rep.scores[i], rep.misses[i]


@pytest.mark.parametrize("assoc", ["gnn", "jpda"])
def test_a_detection_in_no_gate_changes_no_track(assoc: str) -> None:
    # the same scan with a far detection of the tracks' covariance and of a large one: track 1
    # gates only the near detection, so its mean, covariance and score are the same floats
    near = [Detection(0.5, [2.03, 1.02], R, label="thing")]
    a = _run(assoc, [Detection(0.5, [50.0, 50.0], R, label="thing")], near)
    b = _run(assoc, [Detection(0.5, [50.0, 50.0], 1.0 * np.eye(2), label="thing")], near)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2]


def test_a_far_large_covariance_does_not_widen_the_gate() -> None:
    # By hand: after 8 scans the track's predicted position variance is below 0.02 m^2 per axis,
    # so a detection 0.6 m off has d^2 = 0.36 / (P + 0.0025) > 13.8 = chi2_2(0.999): a miss.
    # With the far detection's R = 4 I in the scan, the mean R (2.00125 I) made it d^2 ~ 0.18
    # and the track took it.
    assert chi2.ppf(0.999, 2) == pytest.approx(13.8155, abs=1e-4)
    near = [Detection(0.8, [2.6, 1.0], R, label="thing")]
    alone = _run("gnn", [], near, k_steps=8)
    mixed = _run("gnn", [Detection(0.8, [50.0, 50.0], 4.0 * np.eye(2), label="thing")], near, k_steps=8)
    assert alone[3] == 1 and mixed[3] == 1  # missed in both
    np.testing.assert_array_equal(alone[0], mixed[0])


def test_each_pair_is_gated_with_its_own_covariance() -> None:
    # Two detections 0.3 m from a track, one precise and one loose: d^2 = nu^T (P + R_j)^-1 nu.
    # Only the loose one is inside the gate with its own R; the tracker must take it (and give
    # the precise one its own track), which the mean R cannot tell apart.
    tr = Tracker([ObjectClass("thing", motion=ConstantVelocity(0.5))])
    for k in range(8):
        tr.step([Detection(0.1 * k, [2.0, 1.0], R, label="thing")], 0.1 * k)
    loose = 0.25**2 * np.eye(2)
    rep = tr.step([Detection(0.8, [2.3, 1.0], R, label="thing"),
                   Detection(0.8, [1.7, 1.0], loose, label="thing")], 0.8)
    i = list(rep.ids).index(1)
    assert rep.misses[i] == 0
    assert rep.means[i, 0] < 2.0  # moved towards the loose detection at x = 1.7


def test_imm_switch_probability_uses_the_step_itself() -> None:
    # With no detection only the mode chain moves mu: by hand, a symmetric two-state chain with
    # switch probability (1 - e^(-2 lambda dt)) / 2 per step takes mu_moving - 1/2 to
    # (mu0 - 1/2) e^(-2 lambda T) after steps summing to T. Steps of 0.4 ms did not switch at all
    # when the step was rounded to 1 ms (mu stayed at mu0).
    from estimation.tracking import ManagementPolicy

    c = ObjectClass.wheelchair(policy=ManagementPolicy(max_coast_time=100, max_position_std=100))
    tr = Tracker([c], include_tentative=True)
    for k in range(10):
        rep = tr.step([Detection(0.1 * k, [2.0 + 0.08 * k, 0.0], R, class_probability=0.9)], 0.1 * k)
    mu0 = float(rep.mode_probs[0][0])
    t = 0.9
    for _ in range(1000):
        t += 0.0004
        rep = tr.step([], t)
    expected = 0.5 + (mu0 - 0.5) * np.exp(-2 * c.mode_switch_rate * (t - 0.9))
    assert float(rep.mode_probs[0][0]) == pytest.approx(expected, abs=1e-6)


def test_gnn_weighs_each_pairs_likelihood_when_covariances_differ() -> None:
    # A track with P_xy ~ 7e-4 I and two gated detections: A 6 cm off with R = 1e-4 I (d2 4.37,
    # N = 21.8 by hand) and B 0.6 m off with R = 0.25 I (d2 1.44, N = 0.31). By d2 alone B won;
    # by the likelihood, d2 + ln|S_ij|, A does, 70 times as likely.
    tr = Tracker([ObjectClass.person()])
    rp = 0.01**2 * np.eye(2)
    for k in range(10):
        tr.step([Detection(0.1 * k, [2.0, 0.0], rp, label="person")], 0.1 * k)
    rep = tr.step([Detection(1.0, [2.0, 0.06], rp, label="person"),
                   Detection(1.0, [2.0, -0.6], 0.5**2 * np.eye(2), label="person")], 1.0)
    assert rep.means[0, 1] > 0.04  # moved to A (y = 0.06), not to B (y = -0.6)
