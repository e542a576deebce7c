"""The tracker's per-scan fast paths give what the plain paths give.

Each fast path (masked Kalman update in place, conflict-free GNN, one float class
probability, repeated-row adds, cached newborn existence) is checked against the
general path it replaces, bit for bit where the arithmetic is the same, and against
filterpy where an independent implementation exists.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.kalman import ConstantVelocity
from estimation.tracking import ManagementPolicy, ObjectClass, Tracker
from estimation.tracking.association import gnn
from estimation.tracking.existence import ExistenceModel
from estimation.tracking.gating import GatedPairs
from estimation.tracking.kinematics import Kinematics
from estimation.tracking.tracker import _Scan, _Tracks

R = 0.05**2 * np.eye(2)


def _gate_rows(cov: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(s00, s01, s11, |S|) of S = P_xy + r, as the tracker's gate packs them."""
    rows = np.column_stack([cov[:, 0, 0] + r[0, 0], cov[:, 0, 1] + r[0, 1], cov[:, 1, 1] + r[1, 1],
                            np.zeros(len(cov))])
    rows[:, 3] = rows[:, 0] * rows[:, 2] - rows[:, 1] * rows[:, 1]
    return rows


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["rows", "shared", "per_detection"]))
def test_masked_update_equals_the_listed_update(seed: int, path: str) -> None:
    # update_masked computes every row in place with the gain of the rows without a
    # detection zeroed; the rows with one must get update()'s bits, the others stay.
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    kins = [Kinematics.empty(ObjectClass("p", motion=ConstantVelocity(0.4))) for _ in range(2)]
    z0 = rng.uniform(-5, 5, (n, 2))
    for kin in kins:
        kin.birth(z0, R, 0.8**2)
        kin.predict(0.3)
    hit = rng.random(n) < 0.7
    tracks = np.flatnonzero(hit)
    z_rows = z0 + rng.normal(0, 0.05, (n, 2))  # a finite measurement row for every track
    r_rows = (0.03 + 0.04 * rng.random((n, 1, 1))) ** 2 * np.eye(2)
    before = [a.copy() for a in kins[1].combined()]
    if path == "rows":
        rows = _gate_rows(kins[0].combined()[1], R)
        kins[0].update(tracks, z_rows[tracks], R, R, rows)
        kins[1].update_masked(hit, z_rows, R, R, rows)
    elif path == "shared":
        kins[0].update(tracks, z_rows[tracks], R, R)
        kins[1].update_masked(hit, z_rows, R, R)
    else:
        kins[0].update(tracks, z_rows[tracks], r_rows[tracks])
        kins[1].update_masked(hit, z_rows, r_rows)
    for a, b, old in zip(kins[0].combined(), kins[1].combined(), before, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(b[~hit], old[~hit])


def test_masked_update_matches_filterpy() -> None:
    # One track among others without detections: its update is filterpy's (independent).
    from filterpy.kalman import KalmanFilter

    kin = Kinematics.empty(ObjectClass("p", motion=ConstantVelocity(0.4)))
    z0 = np.array([[0.0, 0.0], [3.0, 1.0], [-2.0, 4.0]])
    kin.birth(z0, R, 0.8**2)
    kin.predict(0.25)
    mean, cov = (a.copy() for a in kin.combined())
    z = np.array([[0.1, -0.05], [3.0, 1.0], [-2.0, 4.0]])
    kin.update_masked(np.array([True, False, False]), z, R, R)
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.x, kf.P, kf.H = mean[0].copy(), cov[0].copy(), np.eye(2, 4)
    kf.update(z[0], R=R)
    got_mean, got_cov = kin.combined()
    np.testing.assert_allclose(got_mean[0], kf.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_cov[0], kf.P, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got_mean[1:], mean[1:])
    np.testing.assert_array_equal(got_cov[0], got_cov[0].T)  # exactly symmetric


def test_masked_update_of_an_imm_class_is_its_listed_update() -> None:
    # The base class's update_masked hands the hit rows to update(): the same bits.
    cls = ObjectClass.wheelchair()
    a, b = Kinematics.empty(cls), Kinematics.empty(cls)
    x0 = np.array([[0.0, 0.0, 0.5, 0.0], [2.0, 1.0, 0.0, 0.0], [4.0, -1.0, 0.0, 0.3]])
    p0 = np.broadcast_to(np.diag([0.01, 0.01, 0.5, 0.5]), (3, 4, 4)).copy()
    hit = np.array([True, False, True])
    z = x0[:, :2] + 0.02
    for kin in (a, b):
        kin.append(x0, p0)
        kin.predict(0.1)
    a.update(np.flatnonzero(hit), z[hit], R, R)
    b.update_masked(hit, z, R, R)
    for u, v in zip(a.combined(), b.combined(), strict=True):
        np.testing.assert_array_equal(u, v)
    np.testing.assert_array_equal(a.mu, b.mu)


def _tracks(status: list[int]) -> _Tracks:
    c = ObjectClass("p", motion=ConstantVelocity(0.4))
    tr = _Tracks(Kinematics.empty(c), None)
    tr.kin.birth(np.zeros((len(status), 2)), R, 1.0)
    tr.add(np.arange(1, len(status) + 1), 0.0, 0.5)
    tr.status[:] = status
    return tr


def _scan(m: int) -> _Scan:
    return _Scan(np.zeros((m, 2)), None, np.ones(m), None, np.zeros(m, dtype=bool), R, R,
                 np.array([R[0, 0], R[0, 1], R[1, 1], 0.0]), True)


def _assign(tr: _Tracks, pairs: GatedPairs) -> dict[int, int]:
    n, m = tr.n, pairs.n_detections
    hit, det_of_track = np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
    det_used, d2 = np.zeros(m, dtype=bool), np.zeros(n)
    Tracker._assign_gnn(tr, ObjectClass("p"), _scan(m), pairs, m, hit, det_of_track, det_used, d2)
    np.testing.assert_array_equal(det_used, np.isin(np.arange(m), det_of_track[hit]))
    return {int(i): int(det_of_track[i]) for i in np.flatnonzero(hit)}


def test_conflict_free_pairs_are_taken_as_the_solver_takes_them() -> None:
    # No track and no detection in two pairs: every pair is taken at once; gnn (the
    # solver path) takes the same three.
    pairs = GatedPairs(np.array([0, 1, 2]), np.array([0, 2, 1]), np.array([1.0, 2.0, 3.0]), np.zeros(3), 3, 3)
    assert _assign(_tracks([1, 1, 0]), pairs) == {0: 0, 1: 2, 2: 1}
    a = gnn(pairs)
    assert dict(zip(a.tracks.tolist(), a.detections.tolist(), strict=True)) == {0: 0, 1: 2, 2: 1}


def test_conflicts_confirmed_tracks_first_by_hand() -> None:
    # Tracks 0, 1 confirmed, 2 tentative. Pairs (track, detection, d2): (0, 0, 1.0),
    # (0, 1, 4.0), (1, 1, 0.5), (2, 1, 0.1), (2, 2, 2.0), (3, 3, 0.7).
    # Confirmed first: {0-0, 1-1} (two pairs, cost 1.5) beats any single pair. Tentative
    # track 2 then finds detection 1 taken and takes 2 (2.0), though 2-1 is the cheapest
    # pair. Track 3 (tentative) and detection 3 are in no other pair: taken at once.
    pairs = GatedPairs(np.array([0, 0, 1, 2, 2, 3]), np.array([0, 1, 1, 1, 2, 3]),
                       np.array([1.0, 4.0, 0.5, 0.1, 2.0, 0.7]), np.zeros(4), 4, 4)
    tr = _tracks([1, 1, 0, 0])
    expected = {0: 0, 1: 1, 2: 2, 3: 3}
    assert _assign(tr, pairs) == expected
    # the vectorised two passes with gnn (used for many conflicts) agree
    n, m = 4, 4
    hit, det_of_track = np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
    Tracker._assign_gnn_passes(tr, pairs, pairs.d2, m, hit, det_of_track, np.zeros(m, dtype=bool), np.zeros(n))
    assert {int(i): int(det_of_track[i]) for i in np.flatnonzero(hit)} == expected


def test_gated_pairs_fast_constructor_equals_init() -> None:
    args = (np.array([0, 1]), np.array([1, 0]), np.array([0.5, 2.0]), np.array([-3.0, -2.5]), 2, 3)
    a, b = GatedPairs(*args), GatedPairs._make(*args)
    for name in ("rows", "cols", "d2", "log_det_s"):
        assert getattr(a, name) is getattr(b, name)
    assert (a.n_tracks, a.n_detections, len(a)) == (b.n_tracks, b.n_detections, len(b))


def test_existence_update_with_one_float_equals_the_array() -> None:
    # p = 0.8 for every detected row: clip(0.8) = 0.8, and missed=None is "every row
    # not detected": row 0 detected, 0.5*0.8 / (0.5*0.8 + 0.5*0.2) = 0.8; row 1 missed,
    # 0.5*0.1 / (0.5*0.1 + 0.5*0.7) = 0.125.
    m = ExistenceModel()
    p = np.array([0.5, 0.5, 0.3])
    det = np.array([True, False, True])
    arr = m.update(p, det, np.full(3, 0.8), ~det)
    np.testing.assert_array_equal(m.update(p, det, 0.8, None), arr)
    np.testing.assert_array_equal(m.update(p, det, np.full(3, 0.8), None), arr)
    np.testing.assert_allclose(arr[:2], [0.8, 0.125], rtol=1e-12)


def _scene(n: int, scans: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(0, 10, (n, 2)), rng.normal(0, 0.5, (n, 2))])
    out = []
    for _ in range(scans):
        seen = rng.random(n) < 0.9
        z = x[seen, :2] + rng.normal(0, 0.05, (int(seen.sum()), 2))
        out.append(np.vstack([z, rng.uniform(0, 10, (4, 2))]))
        x[:, :2] += 0.1 * x[:, 2:]
    return out


def _tracker() -> Tracker:
    return Tracker([ObjectClass("t", motion=ConstantVelocity(0.2), detection_probability=0.9,
                                policy=ManagementPolicy(max_position_std=3.0))], include_tentative=True)


def _run(tr: Tracker, scans: list[np.ndarray], **kw: object) -> list[tuple[np.ndarray, ...]]:
    out = []
    for k, z in enumerate(scans):
        extra = {key: (v(len(z)) if callable(v) else v) for key, v in kw.items()}
        rep = tr.step_arrays(z, 0.1 * k, extra.pop("covariance", R), **extra)  # type: ignore[arg-type]
        out.append((rep.ids, np.array([s.value for s in rep.status]), rep.means, rep.covs, rep.scores,
                    rep.existence))
    return out


def test_default_probabilities_equal_explicit_ones() -> None:
    # Without class probabilities the tracker knows they are all 1 (one float for the
    # existence update, cached newborn existence); with explicit ones it takes the
    # general path. Same bits.
    scans = _scene(25, 40, 4)
    a = _run(_tracker(), scans)
    b = _run(_tracker(), scans, class_probability=lambda m: np.ones(m))
    for ra, rb in zip(a, b, strict=True):
        for u, v in zip(ra, rb, strict=True):
            np.testing.assert_array_equal(u, v)


def test_shared_covariance_equals_per_detection_covariances() -> None:
    # One shared R (the gate adds it as repeated rows, the update takes the gate's rows)
    # against the same R given per detection (broadcast add, S formed in the update):
    # the same tracks, floats equal to rounding.
    scans = _scene(25, 40, 5)
    a = _run(_tracker(), scans)
    b = _run(_tracker(), scans, covariance=lambda m: np.broadcast_to(R, (m, 2, 2)).copy())
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra[0], rb[0])
        np.testing.assert_array_equal(ra[1], rb[1])
        for u, v in zip(ra[2:], rb[2:], strict=True):
            np.testing.assert_allclose(u, v, rtol=0, atol=1e-12)


@pytest.mark.parametrize("dts", [[0.1, 0.1, 0.1], [0.1, 0.2, 0.1, 0.05, 0.2]])
def test_prediction_after_growth_matches_filterpy(dts: list[float]) -> None:
    # The prediction adds Q from rows kept per step, dropped when the capacity grows:
    # a track predicted over steps that repeat, with births that grow the arrays in
    # between, stays filterpy's prediction.
    from filterpy.kalman import KalmanFilter

    motion = ConstantVelocity(0.3)
    kin = Kinematics.empty(ObjectClass("p", motion=motion))
    kin.birth(np.array([[1.0, 2.0]]), R, 0.5)
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.x, kf.P = kin.combined()[0][0].copy(), kin.combined()[1][0].copy()
    for k, dt in enumerate(dts * 4):
        kin.predict(dt)
        kf.predict(F=motion.F(dt), Q=motion.Q(dt))
        kin.birth(np.full((7 * k + 1, 2), 3.0), R, 0.5)  # 1, 8, 15, ... rows: the capacity doubles
        mean, cov = kin.combined()
        np.testing.assert_allclose(mean[0], kf.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cov[0], kf.P, rtol=0, atol=1e-12)
