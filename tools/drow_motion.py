"""Real wheelchair motion from the DROW v2 labels: does the tracker's motion model fit it?

Links the wheelchair labels of the DROW recordings whose robot stands still into
tracklets (``perception.simulation.drow.drow_tracklets``), splits them by recording
(the first recording of each staged scenario fits, every later one reports), fits each
candidate's free noise by maximum likelihood on the fitting recordings
(``estimation.kalman.fitting.fit_motion_noise``) and scores one-step predictions on the
reporting recordings (``one_step_scores``): log-likelihood per step, the share of real next
positions inside chi-square gates, and the prediction error. Writes
``docs/wheelchair_motion.md`` and ``docs/img/wheelchair_motion.png``.

Run: ``.venv/bin/python tools/drow_motion.py [--simulator]`` (about a minute; ``--simulator``
also tracks the tracker's simulated tuning scenes with the grid's choice, two more minutes).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import itertools
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from estimation.kalman import ConstantVelocity, NearlyStationary  # noqa: E402
from estimation.kalman.fitting import OneStepScores, Tracklet, fit_motion_noise, one_step_scores  # noqa: E402
from estimation.tracking import ObjectClass  # noqa: E402
from perception.simulation.drow import SCAN_RATE, drow_tracklets, split_by_scenario  # noqa: E402

DROW = ROOT.parent / "shared" / "data" / "drow_labels"
GATES = (0.95, 0.99, 0.999)

#: The grid of the IMM's four settings: (q of CV, tau and velocity_std of the near-stationary
#: mode, mode switch rate 1/s).
GRID = tuple(itertools.product((0.1, 0.3, 1.0), (0.2, 0.5, 1.0, 2.0), (0.05, 0.2), (0.5, 2.0)))

#: The tracker's gate probability (``ObjectClass.gate_probability``), which the chosen
#: setting must hold on the fitting recordings.
TRACKER_GATE = 0.999


def split_by_recording(tracklets: list[Tracklet]) -> tuple[list[Tracklet], list[Tracklet], list[str], list[str]]:
    """:func:`perception.simulation.drow.split_by_scenario` and the recordings of each side."""
    fit, report = split_by_scenario(tracklets)
    return fit, report, sorted({tk.source for tk in fit}), sorted({tk.source for tk in report})


def candidates(fit: list[Tracklet]) -> list[tuple[str, dict[str, object]]]:
    """Each candidate's ``one_step_scores`` keywords, its free noise fitted on ``fit``."""
    shipped = ObjectClass.wheelchair()
    q_shipped = float(shipped.motion.q)  # type: ignore[attr-defined]
    ns = shipped.stationary
    sv = float(shipped.initial_velocity_std)
    rate = float(shipped.mode_switch_rate)
    out: list[tuple[str, dict[str, object]]] = []
    specs = [
        (f"shipped IMM: CV q = {q_shipped:g} + near-stationary (sigma_r fitted)", q_shipped, ns, False),
        (f"CV q = {q_shipped:g} alone (sigma_r fitted)", q_shipped, None, False),
        ("CV, q and sigma_r fitted", q_shipped, None, True),
        ("IMM: CV q fitted + the shipped near-stationary", q_shipped, ns, True),
        (f"IMM: CV q fitted + CV q = {q_shipped:g} (manoeuvre mode)", 0.05, ConstantVelocity(q_shipped), True),
    ]
    for name, q0, second, fit_q in tqdm(specs, desc="fitting on the fitting recordings"):
        f = fit_motion_noise(fit, q0=q0, initial_velocity_std=sv, stationary=second, switch_rate=rate, fit_q=fit_q)
        out.append((name, {"motion": ConstantVelocity(f.q), "measurement_std": f.measurement_std,
                           "initial_velocity_std": sv, "stationary": second, "switch_rate": rate,
                           "fit": f}))
    best = choose_imm(fit, sv)
    q, tau, vs, rate_b = best[0]
    out.append((f"IMM: CV q = {q:g} + near-stationary tau = {tau:g} s, velocity_std = {vs:g} m/s, switch "
                f"{rate_b:g}/s (grid, chosen on the fitting recordings)",
                {"motion": ConstantVelocity(q), "measurement_std": best[1].measurement_std,
                 "initial_velocity_std": sv, "stationary": NearlyStationary(tau=tau, velocity_std=vs),
                 "switch_rate": rate_b, "fit": best[1], "grid": best[0]}))
    return out


def choose_imm(fit: list[Tracklet], sv: float) -> tuple[tuple[float, float, float, float], object]:
    """The :data:`GRID` setting with the highest log-likelihood on ``fit`` among those whose
    :data:`TRACKER_GATE` gate holds at least that share of the next labels there (sigma_r
    fitted per setting); none holding it: the highest coverage."""
    scored = []
    for q, tau, vs, rate in tqdm(GRID, desc="IMM grid on the fitting recordings"):
        ns = NearlyStationary(tau=tau, velocity_std=vs)
        f = fit_motion_noise(fit, q0=q, initial_velocity_std=sv, stationary=ns, switch_rate=rate, fit_q=False)
        s = one_step_scores(fit, ConstantVelocity(q), f.measurement_std, sv, ns, rate)
        scored.append(((q, tau, vs, rate), f, s.gate_coverage(TRACKER_GATE)))
    ok = [x for x in scored if x[2] >= TRACKER_GATE]
    best = max(ok, key=lambda x: x[1].mean_log_likelihood) if ok else max(scored, key=lambda x: x[2])
    return best[0], best[1]


def simulator_rows(grid: tuple[float, float, float, float]) -> list[str]:
    """MOTA of the shipped wheelchair class and of ``grid``'s IMM on the tracker's tuning scenes
    (``benchmarks.bench_tracking.CONFIRM_SCENES``, both detection sources)."""
    from benchmarks import bench_tracking as bt

    q, tau, vs, rate = grid

    def cls_of(k: str) -> object:
        base = bt._wheelchair_with()
        if k == "shipped":
            return base
        return dataclasses.replace(base, motion=ConstantVelocity(q), mode_switch_rate=rate,
                                   stationary=NearlyStationary(tau=tau, velocity_std=vs))

    lines: list[str] = []
    runs = bt._sweep(lines, ["shipped", "DROW grid choice"], str, cls_of, lambda k: bt.REPORT_COAST,  # type: ignore[arg-type]
                     weak=lambda k: bt.WEAK_THRESHOLD, families=True)
    mean = bt._mean_mota(runs)
    return [
        "| wheelchair class | detections | MOTA | misses | FP | ID switches | MOTA: ward_corridor / rooms / "
        "hospital_corridor |",
        "|---|---|---|---|---|---|---|",
        *lines,
        "",
        f"Mean MOTA over the two sources: shipped {mean['shipped']:.4f}, DROW grid choice "
        f"{mean['DROW grid choice']:.4f}.",
    ]


def row(name: str, kw: dict[str, object], s: OneStepScores) -> str:
    f = kw["fit"]
    rmse = float(np.sqrt((s.error**2).sum(axis=1).mean()))
    cover = " | ".join(f"{100 * s.gate_coverage(g):.2f} %" for g in GATES)
    return (f"| {name} | {f.q:.3f} | {f.measurement_std:.3f} | {s.mean_log_likelihood:.3f} | {cover} | "  # type: ignore[attr-defined]
            f"{rmse:.3f} |")


def label_speeds(tracklets: list[Tracklet]) -> np.ndarray:
    """Speeds (m/s) between consecutive labels of every tracklet, label noise included."""
    return np.concatenate([np.hypot(*np.diff(tk.positions, axis=0).T) / np.diff(tk.times) for tk in tracklets])


def figure(results: list[tuple[str, OneStepScores]], v: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import chi2

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for name, s in results:
        x = np.sort(s.nis)
        tail = 1.0 - np.arange(1, x.size + 1) / (x.size + 1)
        ax[0].semilogy(x, tail, label=name.split(" (")[0].replace(" (grid", ""), lw=1.2)
    grid = np.linspace(0, 40, 200)
    ax[0].semilogy(grid, chi2.sf(grid, 2), "k--", lw=1, label="chi-square, 2 dof (consistent)")
    ax[0].set(xlim=(0, 40), ylim=(1e-4, 1), xlabel="normalised innovation squared of the next label",
              ylabel="share of steps above", title="Tails: real next positions against the gate")
    ax[0].legend(fontsize=6.5, loc="upper right")
    ax[1].hist(v, bins=np.linspace(0, 2, 41), color="tab:blue", alpha=0.8)
    ax[1].set(xlabel="speed between consecutive labels (m/s; includes label noise)", ylabel="steps",
              title="Real wheelchair speeds (reporting recordings)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--simulator", action="store_true",
                    help="also track the simulator's tuning scenes with the grid's choice (about 2 min)")
    args = ap.parse_args()
    tracklets = drow_tracklets(DROW)
    fit, report, fit_names, report_names = split_by_recording(tracklets)
    cands = candidates(fit)
    results: list[tuple[str, OneStepScores]] = []
    lines = []
    for name, kw in tqdm(cands, desc="scoring the reporting recordings"):
        s = one_step_scores(report, kw["motion"], kw["measurement_std"], kw["initial_velocity_std"],  # type: ignore[arg-type]
                            kw["stationary"], kw["switch_rate"])  # type: ignore[arg-type]
        results.append((name, s))
        lines.append(row(name, kw, s))
    v = label_speeds(report)
    figure(results, v, ROOT / "docs" / "img" / "wheelchair_motion.png")
    n_steps = results[0][1].log_likelihood.size
    sim = simulator_rows(cands[-1][1]["grid"]) if args.simulator else []  # type: ignore[arg-type]
    page = [
        "# Real wheelchair motion: the DROW labels against the tracker's motion model",
        "",
        "<!-- generated by tools/drow_motion.py; do not edit by hand -->",
        "",
        f"Command: `.venv/bin/python tools/drow_motion.py{' --simulator' if args.simulator else ''}` "
        f"({datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC).",
        "",
        "The DROW v2 labels (Beyer et al., MIT licence; `../shared/data/drow_labels`) give hand-labelled",
        "wheelchair positions every 5th scan of a SICK S300 in a hospital. Where the robot never moves",
        "(45 recordings, all in DROW's train split: the staged scenes), the sensor frame is a fixed frame",
        "and the labels of consecutive frames can be linked into real trajectories",
        "(`perception.simulation.drow.drow_tracklets`: unambiguous links within 0.8 m, at least 4 labels;",
        f"times are scan number / {SCAN_RATE:g} Hz, an assumption: the label files carry no times, see",
        "`SCAN_RATE`). The moving-robot recordings (DROW's val and test splits among them) cannot be used:",
        "their odometry has times but the labels only scan numbers, and nothing here ties the two.",
        "",
        f"Tracklets: {len(tracklets)} from {len(fit_names) + len(report_names)} recordings. Split by recording, "
        "chosen before any fit: for each staged scenario (the file-name prefix, e.g. `s-1w`) the earliest",
        f"recording **fits** ({len(fit_names)} recordings, {len(fit)} tracklets), every later one **reports** "
        f"({len(report_names)} recordings, {len(report)} tracklets, {n_steps} scored steps).",
        "",
        "Each candidate's free noise is fitted by maximum likelihood on the fitting recordings "
        "(`estimation.kalman.fitting.fit_motion_noise`, the prediction error decomposition); the",
        "label noise sigma_r is always fitted (the tracker's own measurement noise comes from the",
        "detector, not from hand labels). Scores on the reporting recordings "
        "(`estimation.kalman.fitting.one_step_scores`): every tracklet filtered from rest at its first",
        "label, as the tracker starts a track; each next label scored before the filter takes it.",
        "Gate columns: the share of real next labels inside the chi-square gate of that probability",
        "around the moment-matched prediction (the tracker gates at 0.999); a consistent model holds",
        "the gate's own share.",
        "",
        "The labels are 0.4 s apart, so each scored step is the prediction a tracker makes across",
        "four missed scans at the S300's rate (or one scan at 2.5 Hz). Scan to scan (0.08 s) the",
        "detections' own noise dominates the gate and the motion model matters less; this check",
        "speaks for coasting tracks and for slow scanners.",
        "",
        "| model | q (m^2/s^3) | sigma_r (m) | log-likelihood per step | in 0.95 gate | in 0.99 gate | "
        "in 0.999 gate | one-step error RMS (m) |",
        "|---|---|---|---|---|---|---|---|",
        *lines,
        "",
        f"Real speeds between consecutive labels (reporting recordings): median {np.median(v):.2f} m/s, "
        f"90th percentile {np.percentile(v, 90):.2f} m/s, largest {v.max():.2f} m/s.",
        "",
        "![tails of the normalised innovations and real speeds](img/wheelchair_motion.png)",
        "",
    ]
    if sim:
        page += [
            "## The grid's choice in the tracker, on the simulator's tuning scenes",
            "",
            "Command: `.venv/bin/python tools/drow_motion.py --simulator`. The tracker's tuning scenes and",
            "scoring of `benchmarks/bench_tracking.py --part confirm` (never the reported corridor seeds),",
            "with the shipped `ObjectClass.wheelchair()` and with its IMM replaced by the grid's choice:",
            "",
            *sim,
            "",
        ]
    (ROOT / "docs" / "wheelchair_motion.md").write_text("\n".join(page))
    print("\n".join(page))


if __name__ == "__main__":
    main()
