"""Is the heading filter the limit of tracked orientation with the shipped detector?

On the still rooms of ``bench_tracking --part wheelchairs-detector`` (seeds
``DETECTOR_STATIONARY_SEEDS``), for every chair that has a confirmed track at the end of its
scene: is the majority vote of its single-frame classes right, is the argmax of its summed
log-probabilities right, and is its track's class right at the end? If the filter were the
limit, the vote would beat it by a wide margin.

Run: ``PYTHONPATH=. .venv/bin/python tools/orientation_vote.py`` (about 10 s).
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from typing import Any

import numpy as np

from benchmarks import bench_tracking as bt
from estimation.orientation import SIX_CLASS, relative_orientation
from perception.simulation import Simulation


def _chairs_of_room(seed: int, det: Any) -> dict[int, dict[str, Any]]:
    """Per chair of one still room: true class, single-frame votes and log-probabilities,
    and whether its track (if any) holds the right class in the chair's last visible scan."""
    base = bt._wheelchair_with()
    cls = dataclasses.replace(base, policy=dataclasses.replace(base.policy, strong_probability=det.threshold))
    tracker = bt.Tracker([cls], report_frame="sensor")
    chairs: dict[int, dict[str, Any]] = {}
    for f in Simulation(bt._chair_room(seed, False), rng=seed).run():
        dets = det.detect(f.scan)
        rep = tracker.step(dets, f.stamp, f.odom_pose)
        ids, txy, _ = bt._corridor_truth(f)
        dxy = np.array([d.position for d in dets]).reshape(-1, 2)
        for i, oid in enumerate(ids):
            o = f.object(oid)
            alpha = relative_orientation(np.array([o.heading]), np.array([[o.x, o.y]]), f.sensor_pose[:2])
            truth = int(SIX_CLASS.classify(alpha)[0])
            if truth < 0:
                continue
            c = chairs.setdefault(oid, {"truth": truth, "votes": [], "logp": [], "tracked": None})
            if len(dets):
                j = int(np.argmin(np.hypot(*(dxy - txy[i]).T)))
                if np.hypot(*(dxy[j] - txy[i])) <= 0.75 and dets[j].orientation_probs is not None:
                    c["votes"].append(int(np.argmax(dets[j].orientation_probs)))
                    c["logp"].append(np.log(np.maximum(dets[j].orientation_probs, 1e-3)))
            c["tracked"] = None
            if len(rep):
                dist = np.hypot(*(rep.positions - txy[i]).T)
                j = int(np.argmin(dist))
                if dist[j] < 0.75:
                    c["tracked"] = rep.orientation_classes[j] == SIX_CLASS.labels[truth]
    return chairs


def main() -> None:
    det = dataclasses.replace(bt._shipped_detector(), weak_threshold=bt.WEAK_THRESHOLD)
    tot: Counter[str] = Counter()
    for seed in bt.DETECTOR_STATIONARY_SEEDS:
        for c in _chairs_of_room(seed, det).values():
            if c["tracked"] is None or not c["votes"]:
                continue
            tot["chairs"] += 1
            tot["single-frame share right (mean over chairs)"] += float(np.mean(np.array(c["votes"]) == c["truth"]))
            tot["majority vote right"] += Counter(c["votes"]).most_common(1)[0][0] == c["truth"]
            tot["summed log-probabilities right"] += int(np.argmax(np.sum(c["logp"], axis=0))) == c["truth"]
            tot["track's class right at the end"] += bool(c["tracked"])
    n = tot.pop("chairs")
    print(f"{n} chairs with a track at the end of their scene")
    for k, v in tot.items():
        print(f"  {k}: {v:.1f} ({v / n:.1%})" if isinstance(v, float) else f"  {k}: {v} ({v / n:.1%})")


if __name__ == "__main__":
    main()
