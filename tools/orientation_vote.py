"""Is the heading filter the limit of tracked orientation with the shipped detector?

On the still rooms of ``bench_tracking --part wheelchairs-detector`` (seeds
``DETECTOR_STATIONARY_SEEDS``, :func:`benchmarks.bench_tracking.evaluate_detected_chairs`),
for every chair with a confirmed track in its last visible, labelled scan: is the majority
vote of its single-frame classes right, is the argmax of its summed log-probabilities right,
and is its track's class right there? If the filter were the limit, the vote would beat it
by a wide margin.

Run: ``PYTHONPATH=. .venv/bin/python tools/orientation_vote.py`` (about 10 s).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from benchmarks import bench_tracking as bt


def main() -> None:
    tot: Counter[str] = Counter()
    for seed in bt.DETECTOR_STATIONARY_SEEDS:
        r = bt.evaluate_detected_chairs(seed, moving=False)
        for chair in np.unique(r["chair"]):
            rows = np.flatnonzero((r["chair"] == chair) & (r["truth"] >= 0))
            seen = rows[~np.isnan(r["probs"][rows]).any(axis=1)]
            if not rows.size or not seen.size or np.isnan(r["heading_error"][rows[-1]]):
                continue  # no detection, or no track at the end
            truth = int(r["truth"][rows[0]])
            votes = np.argmax(r["probs"][seen], axis=1)
            tot["chairs"] += 1
            tot["single-frame share right (mean over chairs)"] += float(np.mean(votes == truth))
            tot["majority vote right"] += Counter(votes.tolist()).most_common(1)[0][0] == truth
            logp = np.log(np.maximum(r["probs"][seen], 1e-3)).sum(axis=0)
            tot["summed log-probabilities right"] += int(np.argmax(logp)) == truth
            tot["track's class right at the end"] += bool(r["correct"][rows[-1]])
    n = tot.pop("chairs")
    print(f"{n} chairs with a track at the end of their scene")
    for k, v in tot.items():
        print(f"  {k}: {v:.1f} ({v / n:.1%})" if isinstance(v, float) else f"  {k}: {v} ({v / n:.1%})")


if __name__ == "__main__":
    main()
