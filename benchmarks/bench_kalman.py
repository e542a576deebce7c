"""Kalman filter speed: wheelsense against filterpy, side by side in one run.

Cases (constant velocity, 2-D position measurement, dt = 0.1 s):

* single filter: one predict + update of :class:`estimation.kalman.KalmanFilter`
  against ``filterpy.kalman.KalmanFilter``;
* bank: one predict + update of ``N = 1000`` tracks in
  :class:`estimation.kalman.KalmanFilterBank` against a Python loop over 1000
  filterpy filters (the only way filterpy runs many targets);
* bank with per-track ``dt`` and a mask (80 % of tracks measured).

Each timing is the best over short chunks of calls, several chunks per round and
``--repeat`` rounds (the machine is shared, so the minimum is the least
disturbed); the peers alternate within every round.
Run as ``.venv/bin/python -m benchmarks.bench_kalman`` and pass ``--write`` to
write ``docs/benchmarks/kalman.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from filterpy.kalman import IMMEstimator
from filterpy.kalman import KalmanFilter as FilterpyKF
from tqdm import tqdm

from estimation.beliefs import Gaussian
from estimation.kalman import (
    ConstantVelocity,
    IMMBank,
    KalmanFilter,
    KalmanFilterBank,
    NearlyStationary,
    PositionMeasurement,
    rts_smooth,
)

DT = 0.1
Q_PSD = 0.5
R_STD = 0.1


def _best(fn: Callable[[], object], number: int) -> float:
    """Seconds per call of ``fn`` over ``number`` calls."""
    t0 = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - t0) / number


def _filterpy(
    cv: ConstantVelocity | NearlyStationary, meas: PositionMeasurement, x0: np.ndarray
) -> FilterpyKF:
    f = FilterpyKF(dim_x=4, dim_z=2)
    f.F = cv.F(DT)
    f.Q = cv.Q(DT)
    f.H = np.array(meas.H)
    f.R = np.array(meas.R)
    f.x = x0.reshape(4, 1).copy()
    f.P = np.eye(4)
    return f


def run(n_tracks: int = 1000, repeat: int = 7, seed: int = 0) -> dict[str, float]:
    """Time every case; returns seconds per predict+update for each."""
    rng = np.random.default_rng(seed)
    cv, meas = ConstantVelocity(Q_PSD), PositionMeasurement(R_STD)
    kf, bank = KalmanFilter(cv, meas), KalmanFilterBank(cv, meas)
    z1 = rng.normal(size=2)
    belief = [Gaussian(np.zeros(4), np.eye(4))]
    fp_single = _filterpy(cv, meas, np.zeros(4))

    def ours_single() -> None:
        belief[0] = kf.update(kf.predict(belief[0], DT), z1)

    def filterpy_single() -> None:
        fp_single.predict()
        fp_single.update(z1)

    x0 = rng.normal(size=(n_tracks, 4))
    Z = rng.normal(size=(n_tracks, 2))
    state = [x0.copy(), np.broadcast_to(np.eye(4), (n_tracks, 4, 4)).copy()]
    fps = [_filterpy(cv, meas, x0[i]) for i in range(n_tracks)]
    # a new per-track dt every scan, as in tracking (so no cached F, Q)
    dts = [rng.uniform(0.05, 0.15, n_tracks) for _ in range(16)]
    mask = rng.random(n_tracks) < 0.8
    calls = [0]

    def ours_bank() -> None:
        m, P = bank.predict(state[0], state[1], DT)
        state[0], state[1] = bank.update(m, P, Z)

    def ours_bank_masked() -> None:
        calls[0] += 1
        m, P = bank.predict(state[0], state[1], dts[calls[0] % len(dts)])
        state[0], state[1] = bank.update(m, P, Z, mask=mask)

    def filterpy_loop() -> None:
        for i, f in enumerate(fps):
            f.predict()
            f.update(Z[i])

    ns = NearlyStationary()
    transition = np.array([[0.95, 0.1], [0.05, 0.9]])  # column-stochastic
    imm_bank = IMMBank([cv, ns], transition, meas)
    imm_state = [imm_bank.initial(x0, np.broadcast_to(np.eye(4), (n_tracks, 4, 4)))]
    fp_imms = [
        IMMEstimator(
            [_filterpy(cv, meas, x0[i]), _filterpy(ns, meas, x0[i])], [0.5, 0.5], transition.T
        )
        for i in range(n_tracks)
    ]

    def ours_imm_bank() -> None:
        imm_state[0] = imm_bank.update(imm_bank.predict(imm_state[0], DT), Z)

    def filterpy_imm_loop() -> None:
        for i, imm in enumerate(fp_imms):
            imm.predict()
            imm.update(Z[i])

    cases = {
        # name: (function, calls per chunk, chunks per round); short chunks, many of
        # them, so that a quiet stretch of the shared machine is enough for each peer
        "single_ours": (ours_single, 1000, 10),
        "single_filterpy": (filterpy_single, 1000, 10),
        "bank_ours": (ours_bank, 20, 10),
        "bank_ours_dt_mask": (ours_bank_masked, 20, 10),
        "loop_filterpy": (filterpy_loop, 1, 5),
        "imm_bank_ours": (ours_imm_bank, 5, 5),
        "imm_loop_filterpy": (filterpy_imm_loop, 1, 2),
    }
    best = dict.fromkeys(cases, np.inf)
    for _ in tqdm(range(repeat), desc="bench_kalman rounds"):
        for name, (fn, number, chunks) in cases.items():
            for _ in range(chunks):
                best[name] = min(best[name], _best(fn, number))
    return best


def report(best: dict[str, float], n_tracks: int, command: str) -> str:
    """Markdown table of the timings and ratios."""
    us = {k: v * 1e6 for k, v in best.items()}
    rows = [
        ("single filter, predict+update", us["single_ours"], us["single_filterpy"]),
        (f"{n_tracks} CV tracks, predict+update", us["bank_ours"], us["loop_filterpy"]),
        (
            f"{n_tracks} CV tracks, per-track dt + 80 % mask",
            us["bank_ours_dt_mask"],
            us["loop_filterpy"],
        ),
        (
            f"{n_tracks} IMM(CV, NearlyStationary) tracks, predict+update",
            us["imm_bank_ours"],
            us["imm_loop_filterpy"],
        ),
    ]
    lines = [
        "| case | wheelsense (us) | filterpy (us) | speed-up |",
        "|---|---:|---:|---:|",
    ]
    for name, ours, peer in rows:
        lines.append(f"| {name} | {ours:.1f} | {peer:.1f} | {peer / ours:.1f}x |")
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    return "\n".join(
        [
            f"Command: `{command}`",
            "",
            f"Machine: {machine}, numpy {np.__version__}; load average after the run {load} "
            "(the cores are shared with other jobs)",
            "",
            *lines,
        ]
    )


def scenario(
    runs: int, seed: int, dt: float = 0.1, noise: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """Drive 4 s at (1, 0.3) m/s, stand 4 s, drive 4 s at (0, -0.8) m/s.

    Returns truth ``(runs, T, 4)`` and position measurements ``(runs, T, 2)`` with
    ``noise`` m std; each run starts at a random place.
    """
    rng = np.random.default_rng(seed)
    phases = [np.array([1.0, 0.3])] * 40 + [np.zeros(2)] * 40 + [np.array([0.0, -0.8])] * 40
    v = np.array(phases)
    start = rng.uniform(-5.0, 5.0, size=(runs, 1, 2))
    pos = start + np.cumsum(v * dt, axis=0)[None]
    truth = np.concatenate([pos, np.broadcast_to(v, pos.shape)], axis=2)
    return truth, pos + rng.normal(scale=noise, size=pos.shape)


def accuracy(runs: int = 200, seed: int = 1) -> dict[str, np.ndarray]:
    """Position errors ``(T,)`` averaged over runs, and one run's IMM stop probability.

    CV Kalman bank (q = 0.5), IMM bank of CV and NearlyStationary, and the RTS
    smoothing of the CV run; parameters set by hand, not fitted to this scenario.
    """
    dt, noise = 0.1, 0.1
    truth, zs = scenario(runs, seed, dt, noise)
    T = zs.shape[1]
    cv, ns, meas = ConstantVelocity(0.5), NearlyStationary(), PositionMeasurement(noise)
    bank = KalmanFilterBank(cv, meas)
    imm = IMMBank([cv, ns], np.array([[0.95, 0.05], [0.05, 0.95]]), meas)
    P0 = np.diag([noise**2, noise**2, 1.0, 1.0])
    x0 = np.concatenate([zs[:, 0], np.zeros((runs, 2))], axis=1)
    mean, cov = x0, np.tile(P0, (runs, 1, 1))
    state = imm.initial(x0, cov)
    kf_means, kf_covs = np.empty((runs, T, 4)), np.empty((runs, T, 4, 4))
    imm_means, stop_prob = np.empty((runs, T, 4)), np.empty((runs, T))
    kf_means[:, 0], kf_covs[:, 0], imm_means[:, 0], stop_prob[:, 0] = mean, cov, x0, 0.5
    for k in range(1, T):
        mean, cov = bank.update(*bank.predict(mean, cov, dt), zs[:, k])
        state = imm.update(imm.predict(state, dt), zs[:, k])
        kf_means[:, k], kf_covs[:, k] = mean, cov
        imm_means[:, k] = state.combined()[0]
        stop_prob[:, k] = state.probs[:, 1]
    rts = np.stack(
        [rts_smooth(kf_means[r], kf_covs[r], cv.F(dt), cv.Q(dt))[0] for r in range(runs)]
    )

    def rmse(est: np.ndarray, sl: slice) -> np.ndarray:
        return np.sqrt(np.mean(np.sum((est[..., sl] - truth[..., sl]) ** 2, axis=-1), axis=0))

    out = {"stop_prob": stop_prob[0], "t": np.arange(T) * dt}
    for name, est in (("kf", kf_means), ("imm", imm_means), ("rts", rts)):
        out[f"{name}_pos"] = rmse(est, slice(0, 2))
        out[f"{name}_vel"] = rmse(est, slice(2, 4))
    return out


def accuracy_table(acc: dict[str, np.ndarray]) -> str:
    """RMSE per phase (the first 10 steps of each phase are the transient after a switch)."""
    phases = {
        "driving (0-4 s)": slice(10, 40),
        "standing (4-8 s)": slice(50, 80),
        "driving again (8-12 s)": slice(90, 120),
    }
    lines = [
        "| estimator | " + " | ".join(f"pos / vel RMSE {p}" for p in phases) + " |",
        "|---|" + "---:|" * len(phases),
    ]
    names = {
        "kf": "CV Kalman (bank)",
        "imm": "IMM CV + NearlyStationary (bank)",
        "rts": "CV + RTS smoother",
    }
    for key, label in names.items():
        cells = [
            f"{acc[key + '_pos'][sl].mean():.3f} m / {acc[key + '_vel'][sl].mean():.3f} m/s"
            for sl in phases.values()
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(acc: dict[str, np.ndarray], path: Path) -> None:
    """Velocity error over time for the three estimators and the IMM stop probability."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    t = acc["t"]
    for key, label in (("kf", "CV Kalman"), ("imm", "IMM (CV + stopped)"), ("rts", "CV + RTS")):
        ax1.plot(t, acc[key + "_vel"], label=label)
    ax1.set_ylabel("velocity RMSE (m/s)")
    ax1.set_ylim(0, None)
    ax1.legend()
    ax1.set_title("drive 1 m/s, stand 4 s, drive again; 200 runs, 0.1 m position noise")
    ax2.plot(t, acc["stop_prob"], color="k")
    ax2.axvspan(4.0, 8.0, color="0.9", label="truly standing")
    ax2.set_ylabel("P(stopped mode), run 0")
    ax2.set_xlabel("time (s)")
    ax2.set_ylim(0, 1)
    ax2.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


NOTES = """\
Notes:

* Both sides run the same equations (Joseph-form update) on the same data; the
  tests check they agree to 1e-9 (`tests/estimation/test_kalman_filter.py`,
  `test_kalman_bank.py`, `test_kalman_imm.py`).
* filterpy has no batched form, so "many targets" in filterpy is a Python loop
  over filter objects, the comparison the targets ask for.
* The per-track-dt row draws new `dt` values for every call (as in tracking, so
  no cached `F`, `Q`): building `(N, d, d)` transition matrices and the batched
  `F P F^T` with per-track `F` cost about as much as the update. Its filterpy
  column is the same shared-`dt` loop (filterpy would also have to rebuild `F`
  and `Q` per filter for per-track steps), so that ratio understates the gap.
* The machine is shared with other jobs; each number is the best of several
  rounds, and peers alternate within a round, so ratios are fairer than the
  absolute times.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracks", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--write", action="store_true", help="write docs/benchmarks/kalman.md")
    args = parser.parse_args()
    best = run(args.tracks, args.repeat)
    command = ".venv/bin/python -m benchmarks.bench_kalman" + (" --write" if args.write else "")
    table = report(best, args.tracks, command)
    print(table)
    if args.write:
        out = Path(__file__).resolve().parents[1] / "docs" / "benchmarks" / "kalman.md"
        title = "# Kalman filter benchmark: wheelsense vs filterpy\n\n"
        targets = (
            "Targets (issue 2): the bank of 1000 constant-velocity filters at least 50x faster "
            "than looping 1000 filterpy `KalmanFilter`s; a single filter no slower than "
            "filterpy.\n\n"
        )
        acc = accuracy()
        img = out.parents[1] / "img" / "bench_kalman_imm.png"
        plot(acc, img)
        accuracy_md = (
            "## Accuracy on a drive-stop-drive chair (same command)\n\n"
            "200 simulated runs: 4 s at (1, 0.3) m/s, 4 s standing, 4 s at (0, -0.8) m/s, "
            "dt = 0.1 s, 0.1 m position noise. Model parameters were set by hand "
            "(CV q = 0.5, NearlyStationary defaults, mode switch 5 % per step), not fitted "
            "to this scenario. RMSE over each phase without its first second; the RTS "
            "smoother is offline (it uses later measurements), shown as the bound a "
            "fixed-lag smoother can approach.\n\n"
            + accuracy_table(acc)
            + "\n\n![velocity error and IMM mode probability](../img/bench_kalman_imm.png)\n"
        )
        out.write_text(title + targets + table + "\n\n" + NOTES + "\n" + accuracy_md)
        print(f"wrote {out} and {img}")


if __name__ == "__main__":
    main()
