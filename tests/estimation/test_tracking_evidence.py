"""Class evidence in association: hand-computed distances, JPDA weights and a GNN choice."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimation.tracking import ObjectClass, Tracker
from estimation.tracking.association import jpda
from estimation.tracking.gating import GatedPairs
from estimation.tracking.tracker import _association_d2, _Scan

R = 0.05**2 * np.eye(2)


def _scan(p: list[float]) -> _Scan:
    m = len(p)
    return _Scan(np.zeros((m, 2)), np.tile(R, (m, 1, 1)), np.asarray(p, dtype=float), None,
                 np.zeros(m, dtype=bool), R, R, np.array([R[0, 0], R[0, 1], R[1, 1], 0.0]))


def _pairs(d2: list[float]) -> GatedPairs:
    n = len(d2)
    return GatedPairs(np.zeros(n, dtype=np.int64), np.arange(n, dtype=np.int64), np.asarray(d2),
                      np.zeros(1), 1, n)


def test_association_distance_by_hand() -> None:
    # p = 0.5 is even odds (ln 1 = 0); p = 0.9: 2 ln(0.9 / 0.1) = 2 ln 9 = 4.394449;
    # p = 1.0 is clipped to 1 - 0.01: 2 ln(0.99 / 0.01) = 2 ln 99 = 9.190240.
    c = ObjectClass("wheelchair")
    got = _association_d2(_pairs([1.0, 2.0, 3.0]), c, _scan([0.5, 0.9, 1.0]))
    np.testing.assert_allclose(got, [1.0, 2.0 - 4.394449, 3.0 - 9.190240], atol=1e-6)


def test_constant_probability_or_opt_out_keeps_distances() -> None:
    # No class term: the cost is d2 + ln|S_i| of the pair's track (ln|S| = 0 here, then -1.5)
    pairs = _pairs([1.0, 2.0])
    np.testing.assert_array_equal(_association_d2(pairs, ObjectClass("wheelchair"), _scan([0.7, 0.7])),
                                  [1.0, 2.0])
    off = ObjectClass("wheelchair", class_evidence=False)
    np.testing.assert_array_equal(_association_d2(pairs, off, _scan([0.5, 0.9])), [1.0, 2.0])
    wide = dataclasses.replace(pairs, log_det_s=np.array([-1.5]))
    np.testing.assert_array_equal(_association_d2(wide, off, _scan([0.5, 0.9])), [-0.5, 0.5])


def test_jpda_on_shifted_distances_multiplies_by_the_likelihood_ratio() -> None:
    # One track, two detections with d2 = 1 and 2, |S| = 1 (log det 0), P_D = 0.9,
    # lambda = 0.01, P_G = 1; classes p = 0.5 (ratio 1) and 0.9 (ratio 9). By hand:
    # w_j = P_D exp(-d2_j / 2) / (2 pi) / lambda * ratio_j, w_0 = 1 - P_D,
    # beta_j = w_j / (w_0 + w_1 + w_2).
    pairs = _pairs([1.0, 2.0])
    shifted = _association_d2(pairs, ObjectClass("wheelchair"), _scan([0.5, 0.9]))
    w = jpda(dataclasses.replace(pairs, d2=shifted), 0.9, 0.01, 1.0)
    w1 = 0.9 * math.exp(-0.5) / (2 * math.pi) / 0.01 * 1.0
    w2 = 0.9 * math.exp(-1.0) / (2 * math.pi) / 0.01 * 9.0
    total = 0.1 + w1 + w2
    np.testing.assert_allclose(w.beta, [w1 / total, w2 / total], rtol=1e-12)
    np.testing.assert_allclose(w.beta0, [0.1 / total], rtol=1e-12)


@pytest.mark.parametrize(("evidence", "moves_to_b"), [(True, True), (False, False)])
def test_gnn_prefers_the_likely_object_in_the_gate(evidence: bool, moves_to_b: bool) -> None:
    # A track held at the origin, then two detections in its gate: A at the predicted
    # position (p = 0.5) and B 0.1 m away (p = 0.95). S >= R = 0.05^2 I, so
    # d2_B - d2_A <= 0.1^2 / 0.05^2 = 4 < 2 ln(0.95 / 0.05) = 2 ln 19 = 5.889: with class
    # evidence B is the cheaper pair, without it A (d2 about 0) is.
    c = ObjectClass("wheelchair", class_evidence=evidence)
    tr = Tracker([c])
    for k in range(6):
        tr.step_arrays([[0.0, 0.0]], k * 0.1, R, class_probability=[0.9])
    rep = tr.step_arrays([[0.0, 0.0], [0.1, 0.0]], 0.6, R, class_probability=[0.5, 0.95])
    old = rep.ids.min()  # the held track; the free detection starts a younger one
    x = rep.means[rep.ids == old][0, 0]
    assert bool(x > 0.03) == moves_to_b


def _imm_class(**kw: object) -> ObjectClass:
    from estimation.kalman import ConstantVelocity
    from estimation.kalman.models import NearlyStationary

    return ObjectClass("wheelchair", motion=ConstantVelocity(0.5), stationary=NearlyStationary(),
                       association="jpda", **kw)  # type: ignore[arg-type]


def _imm_pair() -> tuple[object, object]:
    from estimation.tracking.kinematics import Kinematics

    a, b = Kinematics.empty(_imm_class()), Kinematics.empty(_imm_class())
    for kin in (a, b):
        kin.append(np.array([[0.0, 0.0, 1.0, 0.0]]), np.diag([0.1, 0.1, 1.0, 1.0])[None])
        kin.predict(0.1)
    return a, b


def test_imm_jpda_with_one_certain_detection_is_the_imm_update() -> None:
    # P_D P_G = 1 and one detection: beta = 1, beta_0 = 0, Lambda_m = N(nu_m; 0, S_m) / lambda,
    # so every mode gets its Kalman update and the modes the IMM's likelihood weights;
    # the IMM bank's own update (tested against filterpy's IMMEstimator) is the oracle.
    from estimation.tracking.gating import gate

    a, b = _imm_pair()
    z = np.array([[0.25, -0.05]])
    mean, cov = a.combined()  # type: ignore[attr-defined]
    pairs = gate(mean[:, :2], cov[:, :2, :2] + R, z, 100.0)
    a.update_jpda(pairs, np.array([1.0]), np.array([0.0]), z, R[None], (1.0, 1.0 / 0.01, np.ones(1)))  # type: ignore[attr-defined]
    b.update(np.array([0]), z, R[None], R)  # type: ignore[attr-defined]
    for got, want in zip(a.mode_states(), b.mode_states(), strict=True):  # type: ignore[attr-defined]
        np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(a.mu, b.mu, atol=1e-12)  # type: ignore[attr-defined]


def test_imm_jpda_without_gated_detections_keeps_the_prediction() -> None:
    a, b = _imm_pair()
    empty = GatedPairs(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(1), 1, 0)
    a.update_jpda(empty, np.zeros(0), np.ones(1), np.zeros((0, 2)), np.zeros((0, 2, 2)))  # type: ignore[attr-defined]
    for got, want in zip(a.mode_states(), b.mode_states(), strict=True):  # type: ignore[attr-defined]
        np.testing.assert_array_equal(got, want)


def test_imm_jpda_tracker_follows_two_close_chairs() -> None:
    rng = np.random.default_rng(5)
    tr = Tracker([_imm_class()])
    for k in range(30):
        z = np.array([[2.0, 0.0], [2.0, 0.5]]) + rng.normal(0, 0.05, (2, 2))
        rep = tr.step_arrays(z, k / 9, R, class_probability=[0.9, 0.9])
    assert len(rep) == 2
    np.testing.assert_allclose(np.sort(rep.positions[:, 1]), [0.0, 0.5], atol=0.08)
    probs = np.array(rep.mode_probs)
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, atol=1e-12)
    assert (probs[:, 1] > 0.5).all()  # standing chairs: the near-stationary mode leads
