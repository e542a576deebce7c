"""Tracker tests on hand-made scenes: birth and confirmation, a miss, deletion, clutter,
crossing targets, moving sensor, legs, bad input; kinematics against filterpy."""

from __future__ import annotations

import time

import numpy as np
import pytest
from filterpy.kalman import IMMEstimator, KalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import NonFiniteError, ShapeError, TimeOrderError, ValidationError
from estimation.kalman import ConstantVelocity, KalmanFilterBank, NearlyStationary, PositionMeasurement
from estimation.tracking import (
    Detection,
    ManagementPolicy,
    ObjectClass,
    Tracker,
    TrackStatus,
    gate,
    jpda,
    sprt_reject_threshold,
    sprt_threshold,
)
from estimation.tracking.existence import ExistenceModel
from estimation.tracking.kinematics import Kinematics

R = 0.05**2 * np.eye(2)
DT = 1.0 / 9.0


def _det(xy: tuple[float, float] | np.ndarray, t: float = 0.0, label: str = "wheelchair") -> Detection:
    return Detection(t, np.asarray(xy, dtype=float), R, label=label)


def _cv(**kw: object) -> ObjectClass:
    return ObjectClass("wheelchair", motion=ConstantVelocity(0.5), **kw)  # type: ignore[arg-type]


def test_track_born_then_confirmed_after_3_of_4() -> None:
    tr = Tracker([_cv(policy=ManagementPolicy(confirm_m=3, confirm_n=4))])
    assert len(tr.step([_det((2.0, 0.0))], 0.0)) == 0  # one hit: tentative
    tent = tr.report(include_tentative=True)
    assert [t.status for t in tent] == [TrackStatus.TENTATIVE]
    assert len(tr.step([_det((2.0, 0.0))], DT)) == 0  # two hits
    rep = tr.step([_det((2.0, 0.0))], 2 * DT)  # three of three: confirmed
    assert len(rep) == 1
    t = rep[0]
    assert t.status == TrackStatus.CONFIRMED and t.hits == 3 and t.age == 3 and t.id == 1
    assert t.first_seen == 0.0 and t.last_seen == pytest.approx(2 * DT)


def test_score_confirmation_on_the_second_scan_needs_a_probable_class() -> None:
    # CV q = 0.5, dt = 0.1, P_D = 0.9, lambda = 0.01 / m^2, velocity std 1 at birth.
    # A track born at (2, 0) with zero velocity predicts (2, 0), so a second detection
    # there has d2 = 0. Predicted position variance: R + dt^2 sigma_v^2 + q dt^3 / 3
    # = 0.0025 + 0.01 + 1.6667e-4 = 0.0126667; S = (0.0126667 + 0.0025) I = 0.0151667 I,
    # ln|2 pi S| = 2 ln(2 pi 0.0151667) = -4.70153.
    # Score after the hit: ln(0.9 / 0.01) - (0 - 4.70153) / 2 = 4.49981 + 2.35077 = 6.85058,
    # above the SPRT threshold ln((1 - 0.1) / 0.1) = ln 9 = 2.19722.
    # Existence with class probability p on both scans (leak a = (1 - e^{-0.1/20}) / 2 = 0.0024969):
    # p = 0.95: 0.95 -> 0.95 - 0.9 a = 0.947753 -> 0.95 * 0.947753 / (0.900365 + 0.05 * 0.052247)
    #           = 0.997107 >= 0.9: confirmed on scan 2.
    # p = 0.6:  0.6 -> 0.6 - 0.2 a = 0.599501 -> 0.359700 / (0.359700 + 0.4 * 0.400499)
    #           = 0.691823 < 0.9: still tentative; 3 of 4 confirms it on scan 3.
    threshold = sprt_threshold(0.1, 0.1)
    assert threshold == pytest.approx(np.log(9.0))
    policy = ManagementPolicy(confirm_score=threshold, confirm_min_existence=0.9)
    for p, confirmed_at in ((0.95, 2), (0.6, 3)):
        tr = Tracker([_cv(policy=policy, initial_velocity_std=1.0, detection_probability=0.9,
                          clutter_density=0.01)])
        seen = []
        for k in range(3):
            rep = tr.step([Detection(0.1 * k, [2.0, 0.0], R, class_probability=p)], 0.1 * k)
            seen.append(len(rep))
        assert seen == [0] * (confirmed_at - 1) + [1] * (4 - confirmed_at)
    tr = Tracker([_cv(policy=policy, initial_velocity_std=1.0, detection_probability=0.9,
                      clutter_density=0.01)])
    tr.step([Detection(0.0, [2.0, 0.0], R, class_probability=0.95)], 0.0)
    rep = tr.step([Detection(0.1, [2.0, 0.0], R, class_probability=0.95)], 0.1)
    assert rep[0].score == pytest.approx(6.85058, abs=1e-4)
    assert rep[0].existence == pytest.approx(0.997107, abs=1e-5)
    assert rep[0].status == TrackStatus.CONFIRMED and rep[0].hits == 2
    with pytest.raises(ValidationError, match="confirm_min_existence"):
        ManagementPolicy(confirm_min_existence=1.5)
    with pytest.raises(ValidationError, match="confirm_score"):
        ManagementPolicy(confirm_score=float("nan"))
    with pytest.raises(ValidationError, match="false_confirm"):
        sprt_threshold(0.0, 0.1)


def test_reject_score_keeps_a_sparsely_seen_track_until_its_score_decides() -> None:
    # P_D = 0.5 (score and existence), lambda = 0.01 / m^2, CV q = 0.5, dt = 0.1, velocity std 1.
    # Seen at scans 0 and 3 only. Score: 0 at birth, ln(1 - 0.5) = -0.693147 per miss, so
    # -1.386294 after scans 1 and 2: above Wald's lower threshold ln(0.1 / 0.9) = -2.197225.
    # 3 of 4 is out of reach at scan 2 (1 hit + 1 scan left < 3): without reject_score the
    # track dies there and scan 3 starts another. With it, the track takes scan 3's detection:
    # predicted position variance R + (0.3)^2 + 0.5 * 0.3^3 / 3 = 0.0025 + 0.09 + 0.0045 = 0.097,
    # S = 0.0995 I, ln|2 pi S| = 2 ln(0.625177) = -0.939440, gain ln(0.5 / 0.01) + 0.469720
    # = 4.381743, score 2.995449 >= ln 9; existence odds 19 (p 0.95) x (0.5 / 0.7)^2 x 19
    # = 184 (leak aside) >= 9: confirmed at scan 3, id 1.
    assert sprt_reject_threshold(0.1, 0.1) == pytest.approx(np.log(0.1 / 0.9))
    base = ManagementPolicy(confirm_score=sprt_threshold(0.1, 0.1), confirm_min_existence=0.9)
    outcomes = {}
    for reject in (None, sprt_reject_threshold(0.1, 0.1)):
        policy = ManagementPolicy(confirm_score=base.confirm_score, confirm_min_existence=0.9, reject_score=reject)
        tr = Tracker([_cv(policy=policy, initial_velocity_std=1.0, detection_probability=0.5, clutter_density=0.01,
                          existence=ExistenceModel(detection_probability=0.5))])
        for k in range(4):
            dets = [Detection(0.1 * k, [2.0, 0.0], R, class_probability=0.95)] if k in (0, 3) else []
            rep = tr.step(dets, 0.1 * k)
        outcomes[reject is None] = (rep, tr.report(include_tentative=True))
    rep, every = outcomes[False]
    assert len(rep) == 1 and rep[0].id == 1 and rep[0].status == TrackStatus.CONFIRMED
    assert rep[0].score == pytest.approx(2.995449, abs=1e-5) and rep[0].hits == 2
    rep, every = outcomes[True]
    assert len(rep) == 0 and [(t.id, t.status) for t in every] == [(2, TrackStatus.TENTATIVE)]
    # With P_D = 0.9 each miss costs ln 0.1 = -2.302585: past the lower threshold at the first
    # miss, dead once 3 of 4 is out of reach (scan 2), as without reject_score.
    policy = ManagementPolicy(confirm_score=base.confirm_score, reject_score=sprt_reject_threshold(0.1, 0.1))
    tr = Tracker([_cv(policy=policy, initial_velocity_std=1.0, detection_probability=0.9, clutter_density=0.01)])
    tr.step([_det((2.0, 0.0))], 0.0)
    tr.step([], 0.1)
    assert len(tr.report(include_tentative=True)) == 1
    tr.step([], 0.2)
    assert len(tr.report(include_tentative=True)) == 0
    # A lingering tentative track still dies after max_coast_time unseen (here 0.35 s).
    policy = ManagementPolicy(confirm_score=10.0, reject_score=-10.0, max_coast_time=0.35)
    tr = Tracker([_cv(policy=policy, initial_velocity_std=0.1, detection_probability=0.5, clutter_density=0.01)])
    tr.step([_det((2.0, 0.0))], 0.0)
    alive = []
    for k in range(1, 6):
        tr.step([], 0.1 * k)
        alive.append(len(tr.report(include_tentative=True)))
    assert alive == [1, 1, 1, 0, 0]
    with pytest.raises(ValidationError, match="reject_score"):
        ManagementPolicy(reject_score=-2.0)  # no confirm_score
    with pytest.raises(ValidationError, match="reject_score"):
        ManagementPolicy(confirm_score=2.0, reject_score=3.0)
    with pytest.raises(ValidationError, match="reject_score"):
        ManagementPolicy(confirm_score=2.0, reject_score=float("-inf"))
    with pytest.raises(ValidationError, match="false_confirm"):
        sprt_reject_threshold(0.1, 1.0)


def test_tentative_track_from_a_single_clutter_point_dies() -> None:
    tr = Tracker([_cv(policy=ManagementPolicy(confirm_m=3, confirm_n=4))])
    tr.step([_det((2.0, 0.0))], 0.0)
    tr.step([], DT)  # 1 hit of 2: 3 of 4 still possible
    assert len(tr) == 1
    tr.step([], 2 * DT)  # 1 hit of 3: at most 2 of 4 -> deleted
    assert len(tr) == 0


def _confirmed(tr: Tracker, xy: tuple[float, float], n: int = 4) -> int:
    for k in range(n):
        rep = tr.step([_det(xy)], k * DT)
    return int(rep.ids[0])


def test_missed_detection_keeps_the_track_and_its_id() -> None:
    tr = Tracker([_cv()])
    tid = _confirmed(tr, (2.0, 0.0))
    rep = tr.step([], 4 * DT)  # missed
    assert rep.ids.tolist() == [tid] and rep[0].misses == 1
    # The prediction grew the covariance; the next detection re-associates.
    rep = tr.step([_det((2.0, 0.0))], 5 * DT)
    assert rep.ids.tolist() == [tid] and rep[0].misses == 0 and rep[0].hits == 5


def test_coasting_heading_is_predicted_only_and_its_spread_widens() -> None:
    # A chair driving along +x at 1 m/s (velocity evidence on every hit), then unseen for
    # 0.5 s: each coasting scan is the turning kernel alone, p_k = T(dt) p_{k-1}, so the
    # belief is the last one predicted k times, and its first trigonometric moment shrinks by
    # the kernel's, R_k = R_0 rho^k: spread^2 = s_0^2 + k sigma^2 dt for a wrapped normal
    # kernel (sigma = turn_std), within the 5-degree bins' discretisation.
    from estimation.tracking import HeadingModel

    hm = HeadingModel(n_bins=72, turn_std=0.3)
    tr = Tracker([ObjectClass("wheelchair", motion=ConstantVelocity(0.5), heading=hm)])
    for k in range(12):
        rep = tr.step([_det((2.0 + k * DT, 0.0), k * DT)], k * DT)
    assert len(rep) == 1 and abs(rep[0].heading) < 0.2  # facing +x
    last = np.array(rep[0].heading_probs)
    t0 = 11 * DT
    spreads = [rep[0].heading_spread]
    for k in range(1, 5):
        rep = tr.step([], t0 + k * DT)
        spreads.append(rep[0].heading_spread)
        last = hm.predict(last[None, :], DT)[0]
        np.testing.assert_allclose(rep[0].heading_probs, last, atol=1e-12)
    assert np.all(np.diff(spreads) > 0)
    expect = np.sqrt(spreads[0] ** 2 + 4 * 0.3**2 * DT)
    assert spreads[-1] == pytest.approx(expect, rel=0.05)


def test_confirmed_track_deleted_after_coasting() -> None:
    tr = Tracker([_cv(policy=ManagementPolicy(max_coast_time=1.0))])
    tid = _confirmed(tr, (2.0, 0.0))
    last = 3 * DT
    assert tr.step([], last + 0.9).ids.tolist() == [tid]  # 0.9 s unseen: kept
    assert tr.deleted_ids == ()
    assert len(tr.step([], last + 1.1)) == 0  # 1.1 s > 1.0 s: deleted
    assert len(tr) == 0 and tr.deleted_ids == (tid,)
    tr.step([], last + 1.2)
    assert tr.deleted_ids == ()


def test_track_deleted_when_too_uncertain() -> None:
    # A 0.2 m position-std limit is reached by coasting well before 10 s.
    tr = Tracker([_cv(policy=ManagementPolicy(max_coast_time=10.0, max_position_std=0.2))])
    _confirmed(tr, (2.0, 0.0))
    t = 3 * DT
    alive = []
    for _ in range(40):
        t += DT
        alive.append(len(tr.step([], t)))
    assert alive[0] == 1 and alive[-1] == 0


def test_clutter_next_to_a_track_does_not_steal_it() -> None:
    # Target fixed at (2, 0); each scan a clutter point 0.6 m away at a random
    # bearing. With 0.05 m noise the clutter is far outside the target's gate, so
    # track 1 keeps every target detection. (The clutter may start tracks of its
    # own: points on a 0.6 m ring can look like a slow object.)
    rng = np.random.default_rng(1)
    tr = Tracker([_cv()])
    for k in range(40):
        a = rng.uniform(0, 2 * np.pi)
        target = np.array([2.0, 0.0]) + rng.normal(0, 0.05, 2)
        clutter = np.array([2.0, 0.0]) + 0.6 * np.array([np.cos(a), np.sin(a)])
        rep = tr.step([_det(target), _det(clutter)], k * DT)
    t1 = rep.by_id(1)
    assert np.linalg.norm(t1.position - [2.0, 0.0]) < 0.05
    assert t1.hits == 40 and t1.misses == 0


def test_two_crossing_targets_keep_their_ids() -> None:
    # A moves +x and B moves +y at 1 m/s; they cross the origin at t = 2 s.
    rng = np.random.default_rng(0)
    tr = Tracker([_cv()])
    ids_a, ids_b = set(), set()
    for k in range(int(4.0 / DT)):
        t = k * DT
        a = np.array([t - 2.0, 0.0])
        b = np.array([0.0, t - 2.0])
        dets = [_det(a + rng.normal(0, 0.05, 2)), _det(b + rng.normal(0, 0.05, 2))]
        rep = tr.step(dets[:: 1 if k % 2 else -1], t)  # order must not matter
        # Which track is "near A" is undefined while the two overlap.
        if len(rep) == 2 and k > 5 and np.linalg.norm(a - b) > 0.3:
            near_a = int(np.argmin(np.linalg.norm(rep.positions - a, axis=1)))
            ids_a.add(int(rep.ids[near_a]))
            ids_b.add(int(rep.ids[1 - near_a]))
    assert len(ids_a) == 1 and len(ids_b) == 1 and ids_a != ids_b
    vel = {int(i): v for i, v in zip(rep.ids, rep.velocities, strict=True)}
    np.testing.assert_allclose(vel[ids_a.pop()], [1.0, 0.0], atol=0.15)
    np.testing.assert_allclose(vel[ids_b.pop()], [0.0, 1.0], atol=0.15)


def test_moving_sensor_tracks_in_the_world_frame() -> None:
    # A chair fixed at world (3, 1); the sensor drives along +x and turns.
    # Each detection is the chair in the sensor frame: R(-yaw) (p - t).
    tr = Tracker([_cv()])
    for k in range(20):
        pose = np.array([0.1 * k, 0.0, 0.05 * k])
        c, s = np.cos(pose[2]), np.sin(pose[2])
        rel = np.array([[c, s], [-s, c]]) @ (np.array([3.0, 1.0]) - pose[:2])
        rep = tr.step([_det(rel)], k * DT, sensor_pose=pose)
    np.testing.assert_allclose(rep[0].position, [3.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(rep[0].velocity, [0.0, 0.0], atol=1e-6)
    sensor = tr.report(frame="sensor")
    np.testing.assert_allclose(sensor[0].position, rel, atol=1e-6)
    assert sensor.frame == "sensor"


def test_people_from_legs() -> None:
    tr = Tracker([ObjectClass.person(from_legs=True)])
    for k in range(5):
        y = 0.1 * k
        legs = [_det((2.0, y), label="leg"), _det((2.0, y + 0.3), label="leg")]
        rep = tr.step(legs, k * DT)
    assert len(rep) == 1 and rep[0].label == "person"
    assert rep[0].position[0] == pytest.approx(2.0, abs=0.05)


def test_classes_do_not_mix_and_unknown_labels_are_counted() -> None:
    tr = Tracker([_cv(), ObjectClass.person()])
    for k in range(4):
        rep = tr.step(
            [_det((2.0, 0.0)), _det((2.02, 0.0), label="person"), _det((5, 5), label="cat")], k * DT
        )
    assert sorted(rep.labels) == ["person", "wheelchair"]
    assert tr.n_ignored == 4


def test_stream_gives_the_same_reports_as_stepping() -> None:
    items = [(k * DT, [_det((2.0, 0.01 * k))], (0.0, 0.0, 0.0)) for k in range(6)]
    a = [r.ids.tolist() for r in Tracker([_cv()]).run(items)]
    tr = Tracker([_cv()])
    b = [tr.step(d, t, p).ids.tolist() for t, d, p in items]
    assert a == b and a[-1] == [1]
    with pytest.raises(ValidationError, match="stream"):
        list(Tracker().run([(0.0,)]))  # type: ignore[list-item]


def test_time_going_backwards_raises_and_changes_nothing() -> None:
    tr = Tracker([_cv()])
    _confirmed(tr, (2.0, 0.0))
    before = tr.report()
    with pytest.raises(TimeOrderError, match="t:"):
        tr.step([_det((2.0, 0.0))], 0.0)
    after = tr.report()
    np.testing.assert_array_equal(before.means, after.means)
    assert tr.time == pytest.approx(3 * DT)


def test_duplicate_stamp_is_a_second_scan_at_the_same_time() -> None:
    tr = Tracker([_cv()])
    tid = _confirmed(tr, (2.0, 0.0))
    p_before = tr.report()[0].cov[0, 0]
    rep = tr.step([_det((2.0, 0.0))], 3 * DT)  # same stamp as the last scan
    assert rep.ids.tolist() == [tid] and rep[0].cov[0, 0] < p_before


def test_empty_frames_are_fine() -> None:
    tr = Tracker()
    for k in range(5):
        assert len(tr.step([], k * DT)) == 0


def test_bad_detections_and_poses() -> None:
    with pytest.raises(NonFiniteError, match="position"):
        Detection(0.0, [np.nan, 0.0], R)
    tr = Tracker()
    with pytest.raises(ValidationError, match="detections"):
        tr.step([(1.0, 2.0)], 0.0)  # type: ignore[list-item]
    with pytest.raises(NonFiniteError, match="sensor_pose"):
        tr.step([], 0.0, sensor_pose=(0.0, np.inf, 0.0))
    with pytest.raises(ShapeError, match="sensor_pose"):
        tr.step([], 0.0, sensor_pose=(0.0, 0.0))
    with pytest.raises(NonFiniteError, match="t"):
        tr.step([], float("nan"))
    bad = Detection(0.0, [1.0, 0.0], R, orientation_probs=np.ones(8) / 8, orientation_scheme="eight")
    with pytest.raises(ValidationError, match="orientation_scheme"):
        tr.step([bad], 0.0)
    with pytest.raises(ValidationError, match="classes"):
        Tracker([_cv(), _cv()])
    with pytest.raises(ValidationError, match="association"):
        ObjectClass("x", association="pda")  # type: ignore[arg-type]


def test_ten_thousand_clutter_points_in_bounded_time() -> None:
    rng = np.random.default_rng(0)
    tr = Tracker([_cv(policy=ManagementPolicy(max_births_per_scan=500))])
    tid = _confirmed(tr, (2.0, 0.0))
    clutter = [_det(xy) for xy in rng.uniform(-50, 50, (10_000, 2))]
    start = time.perf_counter()
    rep = tr.step([*clutter, _det((2.0, 0.0))], 4 * DT)
    rep = tr.step([_det((2.0, 0.0))], 5 * DT)
    elapsed = time.perf_counter() - start
    assert elapsed < 5.0
    assert tid in rep.ids.tolist() and len(tr) <= 1 + 500  # births capped


def test_long_run_keeps_covariances_finite_and_psd() -> None:
    # 3 000 scans of three IMM wheelchair tracks with gaps, tiny and large steps;
    # the 10^6-scan version is test_million_step_soak (slow).
    assert _soak(3_000) > 0


def test_long_run_single_model_keeps_covariances_finite_and_psd() -> None:
    # The same for the single-model closed-form update on flattened covariances.
    assert _soak(3_000, single_model=True) > 0


@pytest.mark.slow
def test_million_step_soak(request: pytest.FixtureRequest) -> None:
    # About 5 min on one core (measured run in docs/tracking.md); opt in with -m slow.
    if "slow" not in (request.config.getoption("markexpr") or ""):
        pytest.skip("slow soak: opt in with -m slow")
    assert _soak(1_000_000) > 0
    assert _soak(1_000_000, single_model=True) > 0


def _soak(n_steps: int, single_model: bool = False) -> float:
    """Step three IMM wheelchair tracks (or, with ``single_model``, three constant-velocity
    tracks) ``n_steps`` times (80% of them with a detection,
    steps of 1e-9, 0.1, 0.11 and 2 s) and check, after every step, that every mode's
    covariance and the combined one are finite, exactly symmetric and positive definite
    and the mode probabilities a distribution. Returns the smallest eigenvalue seen."""
    rng = np.random.default_rng(3)
    kin = Kinematics.empty(ObjectClass("p", motion=ConstantVelocity(0.3)) if single_model
                           else ObjectClass.wheelchair())
    kin.append(np.zeros((3, 4)), np.broadcast_to(np.eye(4), (3, 4, 4)).copy())
    dts = rng.choice([1e-9, 0.1, 0.11, 2.0], size=n_steps, p=[0.05, 0.45, 0.45, 0.05])
    seen = rng.random(n_steps) < 0.8
    noise = rng.normal(0, 0.05, (n_steps, 3, 2))
    r3 = np.broadcast_to(R, (3, 2, 2))
    tracks = np.arange(3)
    lowest = np.inf
    for k in range(n_steps):
        kin.predict(float(dts[k]))
        if seen[k]:
            kin.update(tracks, noise[k], r3, R if single_model else None)
        _, mode_covs = kin.mode_states()
        mean, cov = kin.combined()
        covs = np.concatenate([mode_covs.reshape(-1, 4, 4), cov])
        assert np.isfinite(mean).all() and np.isfinite(covs).all(), f"step {k}"
        assert np.array_equal(covs, covs.transpose(0, 2, 1)), f"step {k}"
        low = float(np.linalg.eigvalsh(covs).min())
        assert low > 0, f"step {k}: smallest eigenvalue {low}"
        lowest = min(lowest, low)
        mu = kin.mu
        assert np.isfinite(mu).all() and abs(mu.sum(axis=1) - 1.0).max() < 1e-12, f"step {k}"
    return lowest


# -- kinematics against filterpy -----------------------------------------------------


def test_imm_matches_filterpy_imm_estimator() -> None:
    cv, st = ConstantVelocity(0.3), NearlyStationary(tau=0.5, velocity_std=0.05)
    rate, dt = 0.5, 0.1
    kin = Kinematics.empty(ObjectClass("w", motion=cv, stationary=st, mode_switch_rate=rate))
    x0, p0 = np.array([1.0, 2.0, 0.5, 0.0]), np.diag([0.01, 0.01, 0.5, 0.5])
    kin.append(x0[None], p0[None])
    filters = []
    for model in (cv, st):
        kf = KalmanFilter(4, 2)
        kf.x, kf.P = x0.copy(), p0.copy()
        kf.F, kf.Q = model.F(dt), model.Q(dt)
        kf.H, kf.R = np.eye(2, 4), R.copy()
        filters.append(kf)
    p = 0.5 * (1 - np.exp(-2 * rate * dt))  # switching probability over dt
    imm = IMMEstimator(filters, np.array([0.5, 0.5]), np.array([[1 - p, p], [p, 1 - p]]))
    rng = np.random.default_rng(0)
    for k in range(30):
        z = np.array([1.0 + 0.05 * k * (k < 15), 2.0]) + rng.normal(0, 0.05, 2)
        imm.predict()
        imm.update(z)
        kin.predict(dt)
        kin.update(np.array([0]), z[None], R[None])
        mean, cov = kin.combined()
        np.testing.assert_allclose(mean[0], imm.x, atol=1e-9)
        np.testing.assert_allclose(cov[0], imm.P, atol=1e-9)
        np.testing.assert_allclose(kin.mu[0], imm.mu, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_single_model_kinematics_equals_the_kalman_bank(seed: int) -> None:
    # Births (past the initial capacity), predictions, updates of a random subset with
    # shared or per-track R, and deletions: the growable arrays must hold what
    # KalmanFilterBank computes on plain arrays (Joseph form, same factorisation; the
    # prediction is one Kronecker-product GEMM instead of F P F^T, so up to rounding).
    rng = np.random.default_rng(seed)
    cv = ConstantVelocity(0.4)
    kin = Kinematics.empty(ObjectClass("p", motion=cv))
    mean, cov = np.zeros((0, 4)), np.zeros((0, 4, 4))
    for _ in range(12):
        k = int(rng.integers(0, 9))
        z0 = rng.uniform(-5, 5, (k, 2))
        r0 = (0.02 + 0.1 * rng.random((k, 1, 1))) * np.eye(2)
        kin.birth(z0, r0, 0.8**2)
        born = np.zeros((k, 4, 4))
        born[:, :2, :2], born[:, 2, 2], born[:, 3, 3] = r0, 0.64, 0.64
        mean = np.vstack([mean, np.column_stack([z0, np.zeros((k, 2))])])
        cov = np.concatenate([cov, born])
        n = mean.shape[0]
        if n == 0:
            continue
        dt = float(rng.choice([0.0, 0.1, 1 / 9, 0.5]))
        kin.predict(dt)
        bank = KalmanFilterBank(cv, PositionMeasurement(0.05))
        mean, cov = bank.predict(mean, cov, dt)
        tracks = np.flatnonzero(rng.random(n) < 0.7)
        z = mean[tracks, :2] + rng.normal(0, 0.05, (tracks.size, 2))
        shared = bool(rng.random() < 0.5)
        r = np.broadcast_to(R, (tracks.size, 2, 2)) if shared else (
            (0.01 + 0.05 * rng.random((tracks.size, 1, 1))) * np.eye(2)
        )
        kin.update(tracks, z, np.array(r), R if shared else None)
        mask = np.zeros(n, dtype=bool)
        mask[tracks] = True
        zz = np.zeros((n, 2))
        zz[tracks] = z
        rr = np.broadcast_to(R, (n, 2, 2)).copy()
        rr[tracks] = r
        mean, cov = bank.update(mean, cov, zz, mask, rr)
        keep = rng.random(n) < 0.8
        kin.keep(keep)
        mean, cov = mean[keep], cov[keep]
        m_k, c_k = kin.combined()
        np.testing.assert_allclose(m_k, mean, rtol=0, atol=1e-12)
        np.testing.assert_allclose(c_k, cov, rtol=0, atol=1e-12)
        assert np.array_equal(c_k, c_k.transpose(0, 2, 1))  # predicted rows too: exactly symmetric
    assert kin.mode_probs() is None and kin.mu.shape == (kin.n, 1)


def test_imm_update_with_a_shared_covariance_equals_per_track_covariances() -> None:
    # The IMM update builds a bank on a covariance shared by every detection; it must
    # give the numbers of the per-track path (one differing R forces that path).
    cls = ObjectClass.wheelchair()
    a, b = Kinematics.empty(cls), Kinematics.empty(cls)
    rng = np.random.default_rng(8)
    x0 = np.column_stack([rng.uniform(0, 5, (4, 2)), np.zeros((4, 2))])
    p0 = np.broadcast_to(np.diag([0.01, 0.01, 0.5, 0.5]), (4, 4, 4)).copy()
    for kin in (a, b):
        kin.append(x0, p0)
    for _ in range(20):
        z = x0[:3, :2] + rng.normal(0, 0.05, (3, 2))
        a.predict(0.1)
        b.predict(0.1)
        a.update(np.arange(3), z, np.broadcast_to(R, (3, 2, 2)))
        b.update(np.arange(3), z, np.broadcast_to(R, (3, 2, 2)), R)
        ma, ca = a.combined()
        mb, cb = b.combined()
        np.testing.assert_allclose(ma, mb, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ca, cb, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.mu, b.mu, rtol=0, atol=1e-12)
    # per-track covariances that differ go through the general path
    r3 = np.stack([R, 2 * R, R])
    c = Kinematics.empty(cls)
    c.append(x0, p0)
    c.predict(0.1)
    c.update(np.arange(3), x0[:3, :2], r3)
    assert np.isfinite(c.combined()[1]).all()


def test_tracks_do_not_depend_on_the_storage_capacity(monkeypatch: pytest.MonkeyPatch) -> None:
    # Per-track arrays start small and double; a scene with many births and deletions
    # must report the same tracks whatever the initial capacity.
    import estimation.tracking.kinematics as kinematics_module
    import estimation.tracking.tracker as tracker_module

    rng = np.random.default_rng(21)
    x = np.column_stack([rng.uniform(0, 15, (30, 2)), rng.normal(0, 0.6, (30, 2))])
    scans = []
    for _ in range(30):
        seen = rng.random(30) < 0.9
        scans.append(np.vstack([x[seen, :2] + rng.normal(0, 0.05, (int(seen.sum()), 2)),
                                rng.uniform(0, 15, (8, 2))]))
        x[:, :2] += DT * x[:, 2:]

    def run() -> list[tuple[list[int], list[str], np.ndarray, np.ndarray]]:
        tr = Tracker([_cv()], include_tentative=True)
        return [
            (r.ids.tolist(), [s.value for s in r.status], r.means.copy(), r.existence.copy())
            for r in (tr.step_arrays(z, k * DT, R) for k, z in enumerate(scans))
        ]

    big = run()
    for module in (tracker_module, kinematics_module):
        monkeypatch.setattr(module, "_MIN_CAPACITY", 1)
    small = run()
    assert max(len(ids) for ids, _, _, _ in big) > 40  # grew past the first capacities
    for (ia, sa, ma, ea), (ib, sb, mb, eb) in zip(big, small, strict=True):
        assert ia == ib and sa == sb
        np.testing.assert_array_equal(ma, mb)
        np.testing.assert_array_equal(ea, eb)


def test_jpda_update_with_one_certain_detection_is_the_kalman_update() -> None:
    kin = Kinematics.empty(ObjectClass("p", motion=ConstantVelocity(1.0)))
    x0, p0 = np.array([0.0, 0.0, 1.0, 0.0]), np.diag([0.1, 0.1, 1.0, 1.0])
    kin.append(x0[None], p0[None])
    z = np.array([[0.2, -0.1]])
    pairs = gate(x0[None, :2], p0[None, :2, :2] + R, z, 100.0)
    kin.update_jpda(pairs, np.array([1.0]), np.array([0.0]), z, R[None])
    kf = KalmanFilter(4, 2)
    kf.x, kf.P, kf.H, kf.R = x0.copy(), p0.copy(), np.eye(2, 4), R
    kf.update(z[0])
    mean, cov = kin.combined()
    np.testing.assert_allclose(mean[0], kf.x, atol=1e-12)
    np.testing.assert_allclose(cov[0], kf.P, atol=1e-12)


def test_jpda_tracker_follows_two_close_targets() -> None:
    rng = np.random.default_rng(5)
    cls = ObjectClass("wheelchair", motion=ConstantVelocity(0.5), association="jpda")
    tr = Tracker([cls])
    for k in range(30):
        dets = [_det(np.array([2.0, y]) + rng.normal(0, 0.05, 2)) for y in (0.0, 0.5)]
        rep = tr.step(dets, k * DT)
    assert len(rep) == 2
    np.testing.assert_allclose(np.sort(rep.positions[:, 1]), [0.0, 0.5], atol=0.08)
    w = jpda(gate([[0.0, 0.0]], [np.eye(2)], [[0.0, 0.0]], 9.21), 0.9, 0.1)
    assert w.beta[0] + w.beta0[0] == pytest.approx(1.0)


def test_step_arrays_equals_step_on_detection_objects() -> None:
    rng = np.random.default_rng(2)
    a, b = Tracker([_cv()]), Tracker([_cv()])
    for k in range(12):
        z = np.vstack([[2.0, 0.1 * k], rng.uniform(-5, 5, (3, 2))])
        pose = (0.05 * k, 0.0, 0.01 * k)
        ra = a.step_arrays(z, k * DT, R, sensor_pose=pose)
        rb = b.step([_det(p) for p in z], k * DT, sensor_pose=pose)
        assert ra.ids.tolist() == rb.ids.tolist()
        np.testing.assert_allclose(ra.means, rb.means)
    with pytest.raises(ShapeError, match="covariance"):
        a.step_arrays(np.zeros((2, 2)), 2.0, np.eye(3))
    with pytest.raises(NonFiniteError, match="positions"):
        a.step_arrays([[np.nan, 0.0]], 2.0, R)
    # The common covariance is checked once, but a different one is checked again.
    with pytest.raises(ValidationError, match="covariance"):
        a.step_arrays(np.zeros((1, 2)), 2.0, [[1.0, 0.5], [0.0, 1.0]])
    with pytest.raises(ValidationError, match="covariance"):
        a.step_arrays(np.zeros((1, 2)), 2.0, -R)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_update_with_the_gates_rows_equals_the_update_without(seed: int) -> None:
    # The tracker hands the single-model update the gate's rows (s00, s01, s11, |S|) of
    # S = P_xy + R; with a shared symmetric R they are the numbers the update would form
    # itself, so both must give the same bits.
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    kins = [Kinematics.empty(ObjectClass("p", motion=ConstantVelocity(0.4))) for _ in range(2)]
    z0 = rng.uniform(-5, 5, (n, 2))
    for kin in kins:
        kin.birth(z0, R, 0.8**2)
        kin.predict(0.3)
    _, cov = kins[0].combined()
    rows = np.column_stack([cov[:, 0, 0] + R[0, 0], cov[:, 0, 1] + R[0, 1], cov[:, 1, 1] + R[1, 1], np.zeros(n)])
    rows[:, 3] = rows[:, 0] * rows[:, 2] - rows[:, 1] * rows[:, 1]
    tracks = np.flatnonzero(rng.random(n) < 0.7)
    z = z0[tracks] + rng.normal(0, 0.05, (tracks.size, 2))
    kins[0].update(tracks, z, R, R)
    kins[1].update(tracks, z, R, R, rows)
    for a, b in zip(kins[0].combined(), kins[1].combined(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_tracks_do_not_depend_on_the_gating_search(monkeypatch: pytest.MonkeyPatch) -> None:
    # A seeded scene of 40 CV targets and 6 clutter points a scan (births, confirmations,
    # deletions, conflicts): the tracker with its default x-sweep gating must report
    # exactly what it reports with the dense all-pairs gate (the definition).
    import estimation.tracking.tracker as tracker_module
    from estimation.tracking.gating import gate_2d_packed

    rng = np.random.default_rng(11)
    x = np.column_stack([rng.uniform(0, 12, (40, 2)), rng.normal(0, 0.8, (40, 2))])
    scans = []
    for _ in range(45):
        seen = rng.random(40) < 0.9
        z = x[seen, :2] + rng.normal(0, 0.05, (int(seen.sum()), 2))
        scans.append(np.vstack([z, rng.uniform(0, 12, (6, 2))]))
        x[:, :2] += DT * x[:, 2:]

    def run() -> list[tuple[list[int], np.ndarray, np.ndarray]]:
        tr = Tracker([_cv()], include_tentative=True)
        return [
            (r.ids.tolist(), r.means.copy(), r.scores.copy())
            for r in (tr.step_arrays(z, k * DT, R) for k, z in enumerate(scans))
        ]

    default = run()
    monkeypatch.setattr(
        tracker_module, "gate_2d_packed", lambda *a: gate_2d_packed(*a[:4], "dense", *a[5:])  # type: ignore[misc]
    )
    dense = run()
    assert any(len(ids) > 40 for ids, _, _ in default)  # tentative tracks from clutter exist
    for (ia, ma, sa), (ib, mb, sb) in zip(default, dense, strict=True):
        assert ia == ib
        np.testing.assert_array_equal(ma, mb)
        np.testing.assert_array_equal(sa, sb)


def test_conflicts_on_lists_equal_the_two_gnn_passes(monkeypatch: pytest.MonkeyPatch) -> None:
    # Dense scene (60 targets in 8 m, 10 clutter a scan: many shared gates). The tracker
    # resolves a scan's few conflicting pairs on Python lists; with the list limit at 0
    # every conflict goes through the two gnn() passes over all pairs (the definition).
    # Every report must be the same, and conflicts must have happened.
    import estimation.tracking.tracker as tracker_module

    rng = np.random.default_rng(5)
    x = np.column_stack([rng.uniform(0, 8, (60, 2)), rng.normal(0, 0.8, (60, 2))])
    scans = []
    for _ in range(30):
        seen = rng.random(60) < 0.9
        z = x[seen, :2] + rng.normal(0, 0.05, (int(seen.sum()), 2))
        scans.append(np.vstack([z, rng.uniform(0, 8, (10, 2))]))
        x[:, :2] += DT * x[:, 2:]
    passes = []
    original = tracker_module.Tracker._assign_gnn_passes

    def counting(*a: object) -> None:
        passes.append(1)
        original(*a)  # type: ignore[arg-type]

    def run() -> list[tuple[list[int], np.ndarray, np.ndarray]]:
        tr = Tracker([_cv()], include_tentative=True)
        return [
            (r.ids.tolist(), r.means.copy(), r.scores.copy())
            for r in (tr.step_arrays(z, k * DT, R) for k, z in enumerate(scans))
        ]

    listed = run()
    monkeypatch.setattr(tracker_module, "_LISTED_CONFLICTS", 0)
    monkeypatch.setattr(tracker_module.Tracker, "_assign_gnn_passes", staticmethod(counting))
    general = run()
    assert len(passes) > 10
    for (ia, ma, sa), (ib, mb, sb) in zip(listed, general, strict=True):
        assert ia == ib
        np.testing.assert_array_equal(ma, mb)
        np.testing.assert_array_equal(sa, sb)


def test_tracks_out_of_view_are_not_counted_as_missed() -> None:
    # in_view says nothing with x > 1 m is visible: the track coasts without misses
    # (and is still deleted by max_coast_time).
    tr = Tracker([_cv()], in_view=lambda xy: xy[:, 0] < 1.0)
    _confirmed(tr, (2.0, 0.0))
    rep = tr.step([], 4 * DT)
    assert rep[0].misses == 0
    tr2 = Tracker([_cv()])
    _confirmed(tr2, (2.0, 0.0))
    assert tr2.step([], 4 * DT)[0].misses == 1


def test_step_arrays_neither_keeps_nor_freezes_the_callers_covariance() -> None:
    # The IMM class cached its measurement model on the caller's array and froze it; a view of
    # a buffer the caller reused then changed the tracker's R behind its back.
    buf = np.zeros((4, 2))
    buf[:2] = 0.01 * np.eye(2)
    a, b = Tracker(), Tracker()
    for k in range(8):
        z = [[2.0 + 0.05 * np.sin(k), 0.1 * k]]
        ra = a.step_arrays(z, 0.1 * k, buf[:2] if k == 1 else 0.01 * np.eye(2))
        rb = b.step_arrays(z, 0.1 * k, 0.01 * np.eye(2))
        if k == 1:
            assert buf.flags.writeable
            buf[:2] = 4.0 * np.eye(2)
        np.testing.assert_array_equal(ra.means, rb.means)
        np.testing.assert_array_equal(ra.covs, rb.covs)


def test_seen_within_zero_is_the_tracks_this_scan_updated() -> None:
    # A second scan at the same stamp that misses the track: last_seen is still "now", but the
    # track was not updated by this scan.
    tr = Tracker([_cv()])
    tid = _confirmed(tr, (2.0, 0.0))
    assert tr.report().seen_within(0.0).ids.tolist() == [tid]
    rep = tr.step([], 3 * DT)  # same stamp as the last hit
    assert rep[0].misses == 1 and rep.seen_within(0.0).ids.tolist() == []
    assert rep.seen_within(0.1).ids.tolist() == [tid]  # updated within 0.1 s: yes


def test_report_probability_rows_are_read_only_and_covariances_exactly_symmetric() -> None:
    tr = Tracker([ObjectClass.wheelchair()], report_frame="sensor")
    pose = np.array([1.0, -2.0, 0.7])
    for k in range(6):
        rep = tr.step([Detection(k * DT, [2.0, 0.3], np.array([[0.01, 0.004], [0.004, 0.02]]))], k * DT, pose)
    for row in (rep.heading_probs[0], rep.orientation_probs[0], rep.mode_probs[0]):
        with pytest.raises(ValueError, match="read-only"):
            row[0] = 0.0
    np.testing.assert_array_equal(rep.covs, np.swapaxes(rep.covs, 1, 2))
