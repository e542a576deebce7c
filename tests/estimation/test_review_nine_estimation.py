"""Review round nine: estimation, as a planner uses it. Each test fails on the reviewed commit;
expected values come from hand arithmetic or an independent library (filterpy, stonesoup, scipy)."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest

from estimation.tracking import Detection, ObjectClass, Tracker


def _hand_existence_after_misses(n_hits: int, n_misses: int, p: float, dt: float) -> tuple[float, int]:
    """The documented existence filter by hand (ExistenceModel defaults: tau 20 s, P_D 0.9, P_R 0.3)."""
    def predict(e: float) -> float:
        a = 0.5 * (1.0 - math.exp(-dt / 20.0))
        return (1 - a) * e + a * (1 - e)

    def update(e: float, ly: float, ln: float) -> float:
        return ly * e / (ly * e + ln * (1 - e))

    e = update(0.5, p, 1 - p)
    for _ in range(n_hits - 1):
        e = update(predict(e), p, 1 - p)
    for _ in range(n_misses):
        e = update(predict(e), 1 - 0.9, 1 - 0.3)
    return e, n_misses


@pytest.mark.parametrize("clone", [lambda tr: pickle.loads(pickle.dumps(tr)), copy.deepcopy],
                         ids=["pickle", "deepcopy"])
def test_a_copied_tracker_keeps_updating_existence_misses_and_score(clone) -> None:
    # A planner checkpoints the tracker mid-run (pickle, deepcopy) and goes on stepping it.
    # The copy's per-track column views (existence, misses, score, ...) no longer share memory
    # with the blocks the report reads, so every update after the copy is lost.
    c = ObjectClass("chair")
    tr = Tracker([c], include_tentative=True)
    for k in range(4):
        t = 0.1 * k
        tr.step([Detection(t, [2.0, 1.0], 0.01 * np.eye(2), label="chair", class_probability=0.8)], t)
    tr = clone(tr)
    for k in range(4, 7):
        rep = tr.step([], 0.1 * k)
    e, misses = _hand_existence_after_misses(4, 3, 0.8, 0.1)
    assert rep[0].misses == misses
    assert rep[0].existence == pytest.approx(e, rel=1e-9)


def _filterpy_cv_track(zs: list[list[float]], dt: float, r: float, q: float, v0: float) -> np.ndarray:
    """A CV track as filterpy filters it: born at rest at the first detection, P = diag(R, v0^2 I)."""
    from filterpy.kalman import KalmanFilter as FilterpyKF

    f = FilterpyKF(dim_x=4, dim_z=2)
    f.x = np.array([*zs[0], 0.0, 0.0])
    f.P = np.diag([r, r, v0**2, v0**2])
    f.F = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], float)
    blk = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    f.Q = np.zeros((4, 4))
    f.Q[np.ix_([0, 2], [0, 2])] = blk
    f.Q[np.ix_([1, 3], [1, 3])] = blk
    f.H = np.eye(2, 4)
    f.R = r * np.eye(2)
    for z in zs[1:]:
        f.predict()
        f.update(np.array(z))
    return np.asarray(f.x)


@pytest.mark.parametrize("clone", [lambda tr: pickle.loads(pickle.dumps(tr)), copy.deepcopy],
                         ids=["pickle", "deepcopy"])
def test_a_copied_constant_velocity_tracker_filters_like_filterpy(clone) -> None:
    # The constant-velocity kinematics keep views of their live rows too; a copy's views are
    # detached from its arrays and the copy's Kalman steps go wrong.
    c = ObjectClass("chair")  # ConstantVelocity(0.5), initial_velocity_std 1
    tr = Tracker([c])
    zs = [[2.0 + 0.05 * k, 1.0 + 0.02 * (k % 3)] for k in range(10)]
    for k, z in enumerate(zs[:5]):
        tr.step([Detection(0.1 * k, z, 0.01 * np.eye(2), label="chair")], 0.1 * k)
    tr = clone(tr)
    for k, z in enumerate(zs[5:], start=5):
        rep = tr.step([Detection(0.1 * k, z, 0.01 * np.eye(2), label="chair")], 0.1 * k)
    expected = _filterpy_cv_track(zs, 0.1, 0.01, 0.5, 1.0)
    np.testing.assert_allclose(rep[0].mean, expected, atol=1e-9)


@pytest.mark.parametrize("gap, jump", [(3.0, 2.5), (60.0, 18.0)])
def test_a_track_unseen_past_its_coasting_time_does_not_take_a_far_detection(gap: float, jump: float) -> None:
    # docs/tracking.md step 7: "Delete a confirmed track after max_coast_time seconds without a
    # detection (default 1.5 s) or when its position standard deviation exceeds max_position_std
    # (0.5 m for wheelchairs): a coasting track with a wide gate would otherwise live on
    # clutter". After a sensor dropout the prediction's gate spans metres to hundreds of metres,
    # and the deletion rule is applied only after the association: the dead track takes another
    # chair's detection far away, keeps its id and confirmed status, and reports the jump as
    # its velocity.
    tr = Tracker([ObjectClass.wheelchair()], include_tentative=True)
    for k in range(10):
        t = k / 9.0
        rep = tr.step([Detection(t, [2.0, 1.0], 0.03**2 * np.eye(2))], t)
    assert [x.id for x in rep] == [1]
    t += gap
    with pytest.warns(RuntimeWarning, match="max_coast_time"):  # a silence: the track seen before it goes
        rep = tr.step([Detection(t, [2.0 + jump, 1.0], 0.03**2 * np.eye(2))], t)
    assert 1 in tr.deleted_ids  # 1.5 s > max_coast_time before this scan's association
    assert 1 not in rep.ids.tolist()
    assert all(x.status.value == "tentative" for x in rep)  # the far chair starts a new track


def test_a_track_confirmed_after_unpickling_is_reported_confirmed_with_its_hits() -> None:
    # M-of-N (3 of 4 by default): one hit before the checkpoint, six after. The unpickled
    # tracker's report lists the track among the confirmed ones yet labels it tentative, hits 1.
    tr = Tracker([ObjectClass("chair")])
    tr.step([Detection(0.0, [2.0, 1.0], 0.01 * np.eye(2), label="chair")], 0.0)
    tr = pickle.loads(pickle.dumps(tr))
    for k in range(1, 7):
        tr.step([Detection(0.1 * k, [2.0, 1.0], 0.01 * np.eye(2), label="chair")], 0.1 * k)
    (track,) = tr.report(include_tentative=True)
    assert track.hits == 7
    assert track.status.value == "confirmed"


def test_a_large_finite_max_position_std_does_not_overflow_mid_scan() -> None:
    # ManagementPolicy accepts any finite max_position_std > 0 (and inf); "never delete by spread"
    # written as 1e200 passes the checks and then overflows in `max_position_std ** 2` inside
    # Tracker._manage, after the scan has already advanced the tracker (time, prediction,
    # update): the OverflowError leaves the tracker half-stepped.
    from estimation.tracking import ManagementPolicy

    tr = Tracker([ObjectClass("o", policy=ManagementPolicy(max_position_std=1e200))], include_tentative=True)
    tr.step([Detection(0.0, [1.0, 1.0], 0.01 * np.eye(2), label="o")], 0.0)
    rep = tr.step([Detection(0.1, [1.0, 1.0], 0.01 * np.eye(2), label="o")], 0.1)
    assert rep[0].hits == 2


def test_a_heading_model_with_a_large_min_speed_does_not_overflow_mid_scan() -> None:
    # HeadingModel accepts any finite min_speed >= 0 ("never use the velocity" as 1e200), and
    # _velocity_likelihood computes `self.min_speed ** 2` as a Python float: OverflowError at
    # the second scan, after the tracker advanced its time and kinematics.
    from estimation.tracking import HeadingModel

    tr = Tracker([ObjectClass.wheelchair(heading=HeadingModel(min_speed=1e200))], include_tentative=True)
    for k in range(3):
        rep = tr.step([Detection(0.1 * k, [1.0, 1.0], 0.01 * np.eye(2))], 0.1 * k)
    assert rep[0].hits == 3


def test_a_positive_definite_covariance_is_not_refused_as_indefinite() -> None:
    # check_covariances_2d compares det = a d - b c with 1e-12 a d; for variances above ~1e154 m^2
    # both overflow to inf and the check fails, with a message that contradicts itself:
    # "expected a positive-definite matrix (a variance > 0 in every direction), got eigenvalues
    # 1e+155, 1e+155". Either accept it or say what is wrong (too large for the float range).
    from estimation.errors import ValidationError

    try:
        Detection(0.0, [1.0, 1.0], 1e155 * np.eye(2))
    except ValidationError as exc:
        assert "positive-definite" not in str(exc), str(exc)


def test_float32_unix_stamps_are_refused_or_keep_their_time_steps() -> None:
    # Tracker.step takes numpy float32 stamps (converted by _seconds), but a float32 Unix time
    # (1.7e9 s) has a resolution of 128 s: 2 s of 9 Hz scans all read as one stamp, each scan is
    # taken as a repeated stamp (dt = 0) and a chair rolling at 0.5 m/s is reported at rest,
    # silently. Refusing a float32 stamp whose spacing exceeds, say, 1 ms would name the problem.
    from estimation.errors import ValidationError

    tr = Tracker()
    try:
        for k in range(18):
            t = np.float32(1.7e9 + k / 9.0)
            rep = tr.step([Detection(0.0, [2.0 + 0.5 * k / 9.0, 1.0], 0.03**2 * np.eye(2))], t)
    except ValidationError:
        return
    assert rep[0].velocity[0] == pytest.approx(0.5, abs=0.2)


@pytest.mark.parametrize("lam", [1e-9, 1e-160])
def test_jpda_weights_of_two_crossing_tracks_for_a_small_clutter_density(lam: float) -> None:
    # Two tracks, two detections, every pair gated. As lambda -> 0 the events with both tracks
    # detected dominate and, by hand (Bar-Shalom's JPDA),
    #   beta_11 = g11 g22 / (g11 g22 + g12 g21),  beta_12 = g12 g21 / (...),  beta_i0 -> 0,
    # independent of lambda. jpda multiplies the pair weights P_D g / lambda in linear space, so
    # for a small but valid clutter_density (> 0 is all ObjectClass asks) two-hit events overflow
    # to inf and the weights come out NaN; in a Tracker the next scan then raises
    # "S: expected positive-definite innovation covariances" from a NaN covariance.
    from scipy.stats import multivariate_normal

    from estimation.tracking import gate, jpda

    z_pred = np.array([[0.0, 0.0], [0.0, 0.5]])
    s = np.array([0.05 * np.eye(2), 0.05 * np.eye(2)])
    z = np.array([[0.0, 0.2], [0.05, 0.35]])
    pairs = gate(z_pred, s, z, 13.8)
    assert len(pairs) == 4
    w = jpda(pairs, 0.9, lam, 0.999)
    g = np.array([[multivariate_normal.pdf(z[j], z_pred[i], s[i]) for j in range(2)] for i in range(2)])
    b11 = g[0, 0] * g[1, 1] / (g[0, 0] * g[1, 1] + g[0, 1] * g[1, 0])
    beta = {(int(r), int(c)): float(b) for r, c, b in zip(pairs.rows, pairs.cols, w.beta, strict=True)}
    assert beta[(0, 0)] == pytest.approx(b11, abs=1e-6)
    assert beta[(1, 1)] == pytest.approx(b11, abs=1e-6)
    assert beta[(0, 1)] == pytest.approx(1 - b11, abs=1e-6)
    np.testing.assert_allclose(w.beta0, 0.0, atol=1e-6)


def test_a_keep_out_shape_of_a_huge_finite_reach_does_not_overflow() -> None:
    # KeepOutShape accepts any finite reach; front=1e200 squared as a Python float raised
    # OverflowError inside KeepOutCostmap. By hand: sigma_u^2 = inf, so the cost along the
    # heading (v = 0) is exp(-0) = 1 times the existence, at any distance ahead.
    from decision.planning import KeepOutCostmap, KeepOutShape, TrackView

    cm = KeepOutCostmap({"wheelchair": KeepOutShape(front=1e200, rear=0.45, side=0.5)})
    tv = TrackView(1, "wheelchair", [0.0, 0.0], [1.0, 0.0], np.zeros((4, 4)), existence=0.8)
    cost = cm.cost_at([tv], np.array([[50.0, 0.0]]))
    assert cost[0] == pytest.approx(0.8)


def test_the_trackers_in_place_fast_paths_give_the_public_functions_floats() -> None:
    # The scan loop writes existence and score in place (_predict_into, _update_into,
    # _score_into); the public predict / update / score_increment are the ones tested by hand.
    # Same inputs, bit for bit the same floats.
    from estimation.tracking.existence import ExistenceModel
    from estimation.tracking.management import _score_into, score_increment

    rng = np.random.default_rng(9)
    model = ExistenceModel()
    p = rng.uniform(0.01, 0.99, 50)
    hit = rng.random(50) < 0.6
    got = p.copy()
    model._predict_into(got, 0.11)
    np.testing.assert_array_equal(got, model.predict(p, 0.11))
    for c in (0.0, 0.3, 0.97):
        got = p.copy()
        model._update_into(got, hit, c)
        np.testing.assert_array_equal(got, model.update(p, hit, c, None))
    d2, log_det = rng.uniform(0, 9, 50), rng.uniform(-8, -2, 50)
    score = rng.normal(size=50)
    want = score + score_increment(hit, d2, log_det, 0.9, 0.05)
    _score_into(score, hit, ~hit, d2.copy(), log_det, 0.9, 0.05)
    np.testing.assert_array_equal(score, want)
