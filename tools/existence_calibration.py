"""How well the wheelchair tracks' existence probability says whether a track is a chair.

A planner scales a track's keep-out cost by its existence (``decision.planning``), so a real
chair whose existence has collapsed is nearly invisible to it. Review round six found one in the
demo: a chair detected in about one scan of three kept a confirmed track, but each miss multiplied
its odds by ``(1 - P_D) / (1 - P_R) = 0.1 / 0.7`` and its existence fell to 0.0005.

For every reported track-scan (tracks updated within the report window, as scored) the label is
1 when a visible chair (at least 3 returns) lies within 0.75 m of the track, else 0. Measured:
the Brier score of the existence against that label, the mean existence of real and of false
track-scans, and the share of real ones below 0.1 and 0.5. Variants differ only in the existence
filter's detection probability (the track score and JPDA keep the flat 0.9): the shipped 0.9
and flatter values; and the detector's measured detection probability by range
(``RangeDetectionProbability`` fitted on the tuning scenes as ``bench_tracking --part
detectability`` does), which the tracker takes in the score and JPDA too. The choice is made
on the tuning scenes by the Brier score and then run once on the ten fresh corridor seeds.

Run: ``.venv/bin/python tools/existence_calibration.py`` (about 10 minutes on 2 cores).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.bench_tracking import (  # noqa: E402
    CONFIRM_SCENES,
    DETECTABILITY_EDGES,
    FRESH_CORRIDOR_SEEDS,
    REPORT_COAST,
    WEAK_THRESHOLD,
    _corridor_truth,
    _detected_by_range,
    _detections,
    _frames,
    _shipped_detector,
    _wheelchair_with,
    _with_strong,
)
from estimation.tracking import ExistenceModel, ObjectClass, RangeDetectionProbability, Tracker  # noqa: E402


def _variant(base: ObjectClass, pd: float | RangeDetectionProbability | None) -> ObjectClass:
    if pd is None:
        return base
    if isinstance(pd, RangeDetectionProbability):
        return dataclasses.replace(base, detectability=pd)
    return dataclasses.replace(base, existence=dataclasses.replace(base.existence, detection_probability=pd))


def _score(scenes: list[tuple[str, int]], cls: ObjectClass) -> dict[str, float]:
    det = _shipped_detector()
    ex: list[float] = []
    real: list[bool] = []
    for scene, sd in scenes:
        frames = _frames(scene, sd)
        detected = _detections(scene, sd, WEAK_THRESHOLD)
        tr = Tracker([_with_strong(cls, det.threshold)], report_frame="sensor")
        for f, ds in zip(frames, detected, strict=True):
            _, txy, _ = _corridor_truth(f)
            rep = tr.step(ds, f.stamp, f.odom_pose)
            if REPORT_COAST is not None:
                rep = rep.seen_within(REPORT_COAST)
            for xy, e in zip(rep.positions.reshape(-1, 2), rep.existence, strict=True):
                d = np.hypot(*(txy - xy).T) if len(txy) else np.array([np.inf])
                real.append(bool(d.min() <= 0.75))
                ex.append(float(e))
    e, y = np.array(ex), np.array(real, dtype=bool)
    return {"n": float(e.size), "real": float(y.sum()), "brier": float(np.mean((e - y) ** 2)),
            "mean_real": float(e[y].mean()), "mean_false": float(e[~y].mean()) if (~y).any() else float("nan"),
            "real_below_0.1": float(np.mean(e[y] < 0.1)), "real_below_0.5": float(np.mean(e[y] < 0.5))}


def main() -> None:
    r, found = _detected_by_range(CONFIRM_SCENES)
    fitted = RangeDetectionProbability.fit(r, found, DETECTABILITY_EDGES)
    base = _wheelchair_with()
    assert isinstance(base.existence, ExistenceModel)
    variants: list[tuple[str, float | RangeDetectionProbability | None]] = [
        ("flat 0.9 (shipped)", None), ("flat 0.7", 0.7), ("flat 0.5", 0.5), ("P_D(r) everywhere", fitted)]
    head = ("| existence P_D | scenes | track-scans (real) | Brier | mean existence real / false | "
            "real below 0.1 / 0.5 |")
    rows = [head, "|---|---|---|---|---|---|"]
    tuning = {}
    for name, pd in tqdm(variants, desc="tuning variants"):
        s = _score(list(CONFIRM_SCENES), _variant(base, pd))
        tuning[name] = s
        rows.append(f"| {name} | tuning | {int(s['n'])} ({int(s['real'])}) | {s['brier']:.4f} | "
                    f"{s['mean_real']:.3f} / {s['mean_false']:.3f} | {s['real_below_0.1']:.1%} / "
                    f"{s['real_below_0.5']:.1%} |")
        print(rows[-1], flush=True)
    best = min(tuning, key=lambda k: tuning[k]["brier"])
    for name, pd in variants:
        if name not in (best, "flat 0.9 (shipped)"):
            continue
        s = _score([("hospital_corridor", sd) for sd in FRESH_CORRIDOR_SEEDS], _variant(base, pd))
        rows.append(f"| {name} | corridor seeds {FRESH_CORRIDOR_SEEDS[0]}-{FRESH_CORRIDOR_SEEDS[-1]} | "
                    f"{int(s['n'])} ({int(s['real'])}) | {s['brier']:.4f} | {s['mean_real']:.3f} / "
                    f"{s['mean_false']:.3f} | {s['real_below_0.1']:.1%} / {s['real_below_0.5']:.1%} |")
        print(rows[-1], flush=True)
    print(f"\nlowest Brier on the tuning scenes: {best}")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
