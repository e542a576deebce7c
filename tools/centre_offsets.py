"""Measure the wheelchair detector's centre offset per orientation class, and check it on fresh scenes.

The shipped detector moves every cluster centroid by one ``centre_offset`` along the ray, but
where the chair's centre lies behind its returns depends on the view: a chair facing the sensor
shows its footrests, about 0.2 m in front of its centre; one seen from behind its backrest.
This script runs ``LaserDetector.default()`` (without any per-class offsets) on the still
chairs of the paper rooms (``perception.simulation.scenario.chair_room``), matches detections to
the chairs within 0.75 m, and takes the mean detection-to-centre offset in the ray frame
(radial, tangential) of each true six-class relative orientation:

* on the **tuning** scenes (seeds 500-519) it measures the table;
* on the **evaluation** scenes (seeds 600-619, never used to choose anything) it reports the
  position error before and after moving each detection by the table's mean under its
  orientation probabilities (what ``LaserDetector.centre_offset_by_class`` does).

``--write`` stores the table in ``perception/models/wheelchair_pipeline.json`` (or in the
``--models`` folder's). ``wheelsense train`` measures the same table on the tuning scenes
itself (``perception.classifiers.train.centre_offset_rows``); this script adds the check on
the evaluation scenes.

Command: ``.venv/bin/python tools/centre_offsets.py [--write]`` (about 20 s on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

EVALUATION_SEEDS = range(600, 620)


def matched_offsets(models: Path, seeds: range, desc: str) -> np.ndarray:
    """Rows (true class, radial, tangential, orientation probabilities...) of every matched
    accepted detection of a still chair, offsets from the detection to the chair's centre
    (:func:`perception.classifiers.train.centre_offset_rows`)."""
    from perception.classifiers.train import centre_offset_rows
    from perception.pipeline import LaserDetector

    print(desc)
    return centre_offset_rows(LaserDetector.load(models, "wheelchair"), seeds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="store the table in the models' pipeline file")
    ap.add_argument("--models", type=Path, default=ROOT / "perception" / "models",
                    help="folder of wheelchair_pipeline.json (default: the shipped models)")
    args = ap.parse_args()
    from estimation.orientation import SIX_CLASS
    from perception.classifiers.train import CENTRE_OFFSET_SEEDS, centre_offset_table

    tune = matched_offsets(args.models, range(CENTRE_OFFSET_SEEDS[0], CENTRE_OFFSET_SEEDS[-1] + 1), "tuning scenes")
    table = centre_offset_table(tune)
    ev = matched_offsets(args.models, EVALUATION_SEEDS, "evaluation scenes")
    before = ev[:, 1:3]
    after = before - ev[:, 3:] @ table
    print(f"tuning: {len(tune)} matched detections; evaluation: {len(ev)}")
    print("| class | tuning n | table radial / tangential (m) | evaluation n | radial bias before -> after | "
          "median error before -> after (m) |")
    print("|---|---|---|---|---|---|")
    for k, lab in enumerate(SIX_CLASS.labels):
        m, mt = ev[:, 0] == k, tune[:, 0] == k
        print(f"| {lab} | {mt.sum()} | {table[k, 0]:+.3f} / {table[k, 1]:+.3f} | {m.sum()} | "
              f"{before[m, 0].mean():+.3f} -> {after[m, 0].mean():+.3f} | "
              f"{np.median(np.hypot(*before[m].T)):.3f} -> {np.median(np.hypot(*after[m].T)):.3f} |")
    print(f"| all | {len(tune)} | | {len(ev)} | radial sd {before[:, 0].std():.3f} -> {after[:, 0].std():.3f} | "
          f"{np.median(np.hypot(*before.T)):.3f} -> {np.median(np.hypot(*after.T)):.3f} "
          f"(mean {np.hypot(*before.T).mean():.3f} -> {np.hypot(*after.T).mean():.3f}) |")
    if args.write:
        path = args.models / "wheelchair_pipeline.json"
        cfg = json.loads(path.read_text())
        cfg["centre_offset_by_class"] = [[float(r), float(t)] for r, t in table]
        path.write_text(json.dumps(cfg, indent=2, sort_keys=True))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
