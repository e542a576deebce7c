"""Multi-target tracking: wheelsense's Tracker against Stone Soup and a filterpy loop, one run.

Scenario (the same detections for every tracker): ``N`` constant-velocity
targets alive for the whole run (N = 1, 10, 100, 1000), speeds 0.3-1.5 m/s in
random directions with a little process noise, scans every dt = 1/9 s,
detection probability 0.95, position noise 0.05 m, 5 clutter points per scan
uniform in a square of side ``L = 20 m * sqrt(max(1, N / 10))`` (the area grows
with N so that the target density stays at 10 per 400 m^2 instead of 1000
targets in a 20 m square, where they would overlap). Targets start uniformly in
the square.

Trackers, configured alike (CV model q = 0.1, chi-square gate at 99.9 %,
GNN, confirm after 3 hits (3 of 4 for ours and the filterpy loop; Stone Soup's
``MultiMeasurementInitiator(min_points=3)``), delete after 5 scans without a
detection):

* ``wheelsense``: :class:`estimation.tracking.Tracker` (batched bank, KD-tree
  gating, component-wise Hungarian) fed arrays with ``step_arrays``; and the
  same fed :class:`Detection` objects with ``step`` (objects built outside the
  timer);
* ``filterpy``: one ``filterpy.kalman.KalmanFilter`` per track in a Python loop,
  dense Mahalanobis cost matrix, ``scipy.optimize.linear_sum_assignment``;
* ``stonesoup``: ``KalmanPredictor`` / ``KalmanUpdater``, ``DistanceHypothesiser``
  with ``Mahalanobis``, ``GNNWith2DAssignment``, ``MultiMeasurementInitiator``,
  ``UpdateTimeStepsDeleter`` in a ``MultiTargetTracker``.

Reported: mean wall time per scan and mean GOSPA (c = 1 m, p = 2, alpha = 2,
over confirmed tracks, scans 10 onwards). Stone Soup takes ~14 s a scan at
N = 1000, so there it runs only the first ``--ss-scans-1000`` scans; a separate
row compares all three on those scans (before most tracks are confirmed).

Run: ``.venv/bin/python -m benchmarks.bench_tracking [--write]``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment
from tqdm import tqdm

from estimation.kalman import ConstantVelocity
from estimation.metrics import gospa
from estimation.tracking import Detection, ManagementPolicy, ObjectClass, Tracker
from estimation.tracking.gating import chi2_threshold

DT = 1.0 / 9.0
PD = 0.95
NOISE = 0.05
N_CLUTTER = 5
Q_TRUTH = 0.02
Q_MODEL = 0.1
V0_STD = 1.5
GATE = chi2_threshold(0.999, 2)
CONFIRM_M, CONFIRM_N = 3, 4
DELETE_AFTER = 5
GOSPA_C = 1.0
WARMUP = 10
R = NOISE**2 * np.eye(2)


@dataclass
class Scenario:
    """Truth positions (T, N, 2) and detections per scan (list of (M_k, 2))."""

    side: float
    truth: np.ndarray
    detections: list[np.ndarray]


def make_scenario(n: int, n_scans: int, seed: int) -> Scenario:
    rng = np.random.default_rng(seed)
    side = 20.0 * np.sqrt(max(1.0, n / 10.0))
    motion = ConstantVelocity(Q_TRUTH)
    f, q = motion.F(DT), motion.Q(DT)
    speed = rng.uniform(0.3, 1.5, n)
    ang = rng.uniform(0, 2 * np.pi, n)
    x = np.column_stack([rng.uniform(0, side, (n, 2)), speed * np.cos(ang), speed * np.sin(ang)])
    chol = np.linalg.cholesky(q + 1e-15 * np.eye(4))
    truth, dets = [], []
    for _ in range(n_scans):
        truth.append(x[:, :2].copy())
        seen = rng.random(n) < PD
        z = x[seen, :2] + rng.normal(0, NOISE, (int(seen.sum()), 2))
        clutter = rng.uniform(0, side, (N_CLUTTER, 2))
        allz = np.vstack([z, clutter])
        dets.append(allz[rng.permutation(len(allz))])
        x = x @ f.T + rng.standard_normal((n, 4)) @ chol.T
    return Scenario(side, np.array(truth), dets)


# -- wheelsense --------------------------------------------------------------------


def _our_tracker(sc: Scenario) -> Tracker:
    cls = ObjectClass(
        "target",
        motion=ConstantVelocity(Q_MODEL),
        initial_velocity_std=V0_STD,
        detection_probability=PD,
        clutter_density=N_CLUTTER / sc.side**2,
        gate_probability=0.999,
        policy=ManagementPolicy(
            confirm_m=CONFIRM_M, confirm_n=CONFIRM_N, max_coast_time=(DELETE_AFTER - 0.5) * DT,
            max_position_std=10.0,
        ),
    )
    return Tracker([cls])


def run_wheelsense(sc: Scenario, n_scans: int) -> tuple[list[np.ndarray], list[float]]:
    """``Tracker.step_arrays``: detections as arrays, like the peers get them."""
    tr = _our_tracker(sc)
    out, times = [], []
    for k in range(n_scans):
        t0 = time.perf_counter()
        rep = tr.step_arrays(sc.detections[k], k * DT, R)
        times.append(time.perf_counter() - t0)
        out.append(rep.positions.copy())
    return out, times


def run_wheelsense_objects(sc: Scenario, n_scans: int) -> tuple[list[np.ndarray], list[float]]:
    """``Tracker.step`` on :class:`Detection` objects (built outside the timer)."""
    tr = _our_tracker(sc)
    out, times = [], []
    for k in range(n_scans):
        dets = [Detection(k * DT, z, R, label="target") for z in sc.detections[k]]
        t0 = time.perf_counter()
        rep = tr.step(dets, k * DT)
        times.append(time.perf_counter() - t0)
        out.append(rep.positions.copy())
    return out, times


# -- filterpy loop ------------------------------------------------------------------


class FilterpyLoop:
    """One filterpy KalmanFilter per track, Hungarian association on a dense gated cost."""

    def __init__(self) -> None:
        from filterpy.kalman import KalmanFilter

        self._kf = KalmanFilter
        m = ConstantVelocity(Q_MODEL)
        self.F, self.Q = m.F(DT), m.Q(DT)
        self.H = np.eye(2, 4)
        self.tracks: list[dict] = []

    def step(self, z: np.ndarray) -> np.ndarray:
        for tr in self.tracks:
            tr["kf"].predict(F=self.F, Q=self.Q)
        n, m = len(self.tracks), len(z)
        hit = np.zeros(n, dtype=bool)
        used = np.zeros(m, dtype=bool)
        if n and m:
            big = 1e6
            cost = np.full((n, m), big)
            for i, tr in enumerate(self.tracks):
                kf = tr["kf"]
                s = self.H @ kf.P @ self.H.T + R
                nu = z - kf.x[:2]
                d2 = np.einsum("mi,ij,mj->m", nu, np.linalg.inv(s), nu)
                cost[i] = np.where(d2 <= GATE, d2, big)
            rows, cols = linear_sum_assignment(cost)
            for i, j in zip(rows, cols, strict=True):
                if cost[i, j] < big:
                    self.tracks[i]["kf"].update(z[j], R=R, H=self.H)
                    hit[i] = used[j] = True
        keep = []
        for i, tr in enumerate(self.tracks):
            tr["hist"] = ((tr["hist"] << 1) | int(hit[i])) & ((1 << CONFIRM_N) - 1)
            tr["age"] += 1
            tr["miss"] = 0 if hit[i] else tr["miss"] + 1
            hits = bin(tr["hist"]).count("1")
            if not tr["conf"] and hits >= CONFIRM_M:
                tr["conf"] = True
            if tr["conf"]:
                if tr["miss"] < DELETE_AFTER:
                    keep.append(tr)
            elif hits + max(CONFIRM_N - tr["age"], 0) >= CONFIRM_M:
                keep.append(tr)
        self.tracks = keep
        for j in np.flatnonzero(~used):
            kf = self._kf(dim_x=4, dim_z=2)
            kf.x = np.array([z[j, 0], z[j, 1], 0.0, 0.0])
            kf.P = np.diag([NOISE**2, NOISE**2, V0_STD**2, V0_STD**2])
            self.tracks.append({"kf": kf, "hist": 1, "age": 1, "miss": 0, "conf": False})
        conf = [tr["kf"].x[:2] for tr in self.tracks if tr["conf"]]
        return np.array(conf).reshape(-1, 2)


def run_filterpy(sc: Scenario, n_scans: int) -> tuple[list[np.ndarray], list[float]]:
    tr = FilterpyLoop()
    out, times = [], []
    for k in range(n_scans):
        t0 = time.perf_counter()
        out.append(tr.step(sc.detections[k]))
        times.append(time.perf_counter() - t0)
    return out, times


# -- Stone Soup ------------------------------------------------------------------------


def run_stonesoup(sc: Scenario, n_scans: int) -> tuple[list[np.ndarray], list[float]]:
    from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
    from stonesoup.deleter.time import UpdateTimeStepsDeleter
    from stonesoup.hypothesiser.distance import DistanceHypothesiser
    from stonesoup.initiator.simple import MultiMeasurementInitiator
    from stonesoup.measures import Mahalanobis
    from stonesoup.models.measurement.linear import LinearGaussian
    from stonesoup.models.transition.linear import CombinedLinearGaussianTransitionModel
    from stonesoup.models.transition.linear import ConstantVelocity as SsCV
    from stonesoup.predictor.kalman import KalmanPredictor
    from stonesoup.types.detection import Detection as SsDetection
    from stonesoup.types.state import GaussianState
    from stonesoup.updater.kalman import KalmanUpdater

    trans = CombinedLinearGaussianTransitionModel([SsCV(Q_MODEL), SsCV(Q_MODEL)])
    meas = LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=R)
    predictor, updater = KalmanPredictor(trans), KalmanUpdater(meas)
    hyp = DistanceHypothesiser(predictor, updater, measure=Mahalanobis(),
                               missed_distance=float(np.sqrt(GATE)))
    assoc = GNNWith2DAssignment(hyp)
    deleter = UpdateTimeStepsDeleter(DELETE_AFTER)
    init = MultiMeasurementInitiator(
        prior_state=GaussianState(np.zeros((4, 1)), np.diag([0.0, V0_STD**2, 0.0, V0_STD**2])),
        measurement_model=meas, deleter=UpdateTimeStepsDeleter(2), data_associator=assoc,
        updater=updater, min_points=CONFIRM_M,
    )
    t_ref = datetime.datetime(2026, 1, 1)
    tracks: set = set()
    out, times = [], []
    for k in range(n_scans):
        stamp = t_ref + datetime.timedelta(seconds=k * DT)
        dets = {SsDetection(z.reshape(2, 1), timestamp=stamp, measurement_model=meas)
                for z in sc.detections[k]}
        t0 = time.perf_counter()
        # The body of stonesoup.tracker.simple.MultiTargetTracker.__next__.
        assocs = assoc.associate(tracks, dets, stamp)
        used = set()
        for track, h in assocs.items():
            if h:
                track.append(updater.update(h))
                used.add(h.measurement)
            else:
                track.append(h.prediction)
        tracks -= deleter.delete_tracks(tracks)
        tracks |= init.initiate(dets - used, stamp)
        times.append(time.perf_counter() - t0)
        out.append(np.array([np.ravel(t.state_vector)[[0, 2]] for t in tracks]).reshape(-1, 2))
    return out, times


# -- driver -----------------------------------------------------------------------------


def mean_gospa(est: list[np.ndarray], truth: np.ndarray, first: int, last: int) -> float:
    return float(np.mean([gospa(est[k], truth[k], c=GOSPA_C, p=2).distance
                          for k in range(first, last)]))


RUNNERS: dict[str, Callable[[Scenario, int], tuple[list[np.ndarray], list[float]]]] = {
    "wheelsense": run_wheelsense,
    "wheelsense (Detection objects)": run_wheelsense_objects,
    "filterpy": run_filterpy,
    "stonesoup": run_stonesoup,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=60)
    ap.add_argument("--ss-scans-1000", type=int, default=4)
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 10, 100, 1000])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--write", action="store_true", help="write docs/benchmarks/tracking.md")
    args = ap.parse_args()
    rows = []
    extra = []
    jobs = [(n, name) for n in args.sizes for name in RUNNERS]
    for n, name in tqdm(jobs, desc="tracking benchmark"):
        sc = make_scenario(n, args.scans, args.seed + n)
        n_scans = args.ss_scans_1000 if (name == "stonesoup" and n >= 1000) else args.scans
        est, times = RUNNERS[name](sc, n_scans)
        g = mean_gospa(est, sc.truth, WARMUP, n_scans) if n_scans > WARMUP else float("nan")
        rows.append((n, name, n_scans, 1e3 * float(np.mean(times)), g))
        if n >= 1000:
            k = args.ss_scans_1000
            extra.append((n, name, k, 1e3 * float(np.mean(times[:k])), mean_gospa(est, sc.truth, 0, k)))
    lines = _table(rows, extra, args)
    print("\n".join(lines))
    if args.write:
        path = Path(__file__).resolve().parents[1] / "docs" / "benchmarks" / "tracking.md"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _table(rows: list[tuple], extra: list[tuple], args: argparse.Namespace) -> list[str]:
    by = {(n, name): (k, ms, g) for n, name, k, ms, g in rows}
    out = [
        "# Tracking benchmark",
        "",
        f"Command: `.venv/bin/python -m benchmarks.bench_tracking --write` "
        f"(scans={args.scans}, seed={args.seed}). Machine: {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores (shared with other jobs), Python {platform.python_version()}.",
        "",
        "Scenario and configuration: see the docstring of `benchmarks/bench_tracking.py` "
        "(N CV targets, dt = 1/9 s, P_D = 0.95, 0.05 m noise, 5 clutter per scan in a square of side "
        "20 m * sqrt(max(1, N/10))). GOSPA: c = 1 m, p = 2, mean over scans "
        f"{WARMUP}..end, confirmed tracks only (lower is better).",
        "",
        "| N | tracker | scans | ms / scan | GOSPA (m) | speed-up vs filterpy | vs Stone Soup |",
        "|---|---|---|---|---|---|---|",
    ]
    for n, name, k, ms, g in rows:
        fp = by.get((n, "filterpy"))
        ss = by.get((n, "stonesoup"))
        r_fp = f"{fp[1] / ms:.1f}x" if fp else ""
        r_ss = f"{ss[1] / ms:.1f}x" if ss else ""
        out.append(f"| {n} | {name} | {k} | {ms:.2f} | {g:.3f} | {r_fp} | {r_ss} |")
    if extra:
        out += [
            "",
            f"N = 1000, all three on the first {args.ss_scans_1000} scans only (Stone Soup's budget; "
            "GOSPA here is mostly unconfirmed targets, as tracks confirm on scan 3):",
            "",
            "| N | tracker | scans | ms / scan | GOSPA (m) |",
            "|---|---|---|---|---|",
        ]
        out += [f"| {n} | {name} | {k} | {ms:.2f} | {g:.3f} |" for n, name, k, ms, g in extra]
    return out


if __name__ == "__main__":
    main()
