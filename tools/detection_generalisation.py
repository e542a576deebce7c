"""Before/after tables of two wheelchair model folders on the reported fresh data.

Run: ``PYTHONPATH=. .venv/bin/python tools/detection_generalisation.py BEFORE_DIR AFTER_DIR``
(e.g. BEFORE_DIR from ``git show <old commit>:perception/models/...``, AFTER_DIR
``perception/models``). Prints two Markdown tables:

1. cluster-level, on the datasets ``paper_tables`` reports and no training or tuning
   step uses -- rooms seed 100, corridor seed 200 (hospital-corridor walls, objects up
   to 8 m), rooms with the LMS200 at 0.5 deg seed 300 -- each segmented with the model
   folder's own segmenter (a 5 m segmenter never sees the far chairs, so its
   cluster-level TPR does not count them: the second table does; the "within 5 m"
   rows score the after models on the clusters within 5 m only, the before models' range);
2. scan-level, on the scripted scenes ``hospital_corridor`` (the report scene) and
   ``ward_corridor``, seeds 0 and 1: per-scan hit rate of the visible chairs by range
   band (:func:`perception.classifiers.evaluation.range_hit_rates`) and false
   detections per scan.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from perception.classifiers.evaluation import range_hit_rates, tpr_at_precision
from perception.classifiers.paper_tables import _transfer
from perception.classifiers.train import scan_ids, segmenter_config, training_config
from perception.datasets import DatasetConfig, load_or_generate
from perception.pipeline import LaserDetector

SETS = {"rooms (fresh seed 100)": ("rooms", {}, 100), "corridor (seed 200)": ("corridor", {}, 200),
        "rooms, LMS200 0.5 deg (seed 300)": ("rooms", {"scanner": "lms200_0.5deg"}, 300)}
SCENES = (("hospital_corridor", 0), ("hospital_corridor", 1), ("ward_corridor", 0), ("ward_corridor", 1))


def _config(kind: str, extra: dict[str, Any], seg: dict[str, Any]) -> DatasetConfig:
    cfg = training_config(kind, seg)
    return DatasetConfig(**{**cfg.__dict__, **extra}) if extra else cfg


def main(before: Path, after: Path, cache: str = "data_cache") -> None:
    """Print the cluster-level and the scan-level tables."""
    from perception.simulation import Simulation, load_scenario

    folders = (("before", before), ("after", after), ("after, clusters within 5 m", after))
    print("| models | test set | TPR @ 0.5 | precision @ 0.5 | TPR @ precision >= 0.97 | orientation | combined |")
    print("|---|---|---|---|---|---|---|")
    for name, folder in folders:
        seg = segmenter_config(folder)
        det = LaserDetector.load(folder, "wheelchair")
        # The 5 m rows score the after models on the range the before models' segmenter kept.
        within = 5.0 if "5 m" in name else None
        for label, (kind, extra, seed) in SETS.items():
            ds = load_or_generate(_config(kind, extra, seg), seed=seed, cache_dir=cache, progress=False)
            if det.orientation_model is None:
                raise SystemExit(f"{folder}: the wheelchair models have no orientation model")
            r = _transfer(det.detector, det.orientation_model, ds, within=within)
            col = list(det.detector.classes_).index("wheelchair")
            p = det.detector.predict_proba(ds.points, context=np.asarray(ds.scan_context),
                                           scans=scan_ids(ds))[:, col]
            near = np.asarray(ds.ranges) <= (within if within is not None else np.inf)
            t97 = tpr_at_precision(np.asarray(ds.labels)[near] == "wheelchair", p[near])
            print(f"| {name} | {label} | {r['tpr']:.1%} | {r['precision']:.3f} | {t97:.1%} | "
                  f"{r['orientation']:.1%} | {r['combined']:.1%} |", flush=True)
    print()
    frames = {sc: Simulation(load_scenario(sc[0]), rng=sc[1]).run() for sc in SCENES}
    head = None
    for name, folder in folders[:2]:
        det = LaserDetector.load(folder, "wheelchair")
        for (scene, seed), fr in frames.items():
            hits = range_hit_rates(det, fr)
            if head is None:
                bands = [f"{lo:g}-{hi:g} m" if np.isfinite(hi) else f">= {lo:g} m" for lo, hi in hits.bands]
                print("| models | scene (seed) | scans | " + " | ".join(f"hit rate {b}" for b in bands)
                      + " | detections / scan | false detections / scan |")
                print("|---" * (5 + len(bands)) + "|")
                head = True
            cells = [f"{h / v:.0%} ({h}/{v})" if v else "-" for h, v in zip(hits.hits, hits.visible, strict=True)]
            print(f"| {name} | {scene} ({seed}) | {hits.n_scans} | " + " | ".join(cells)
                  + f" | {hits.n_detections / hits.n_scans:.3f} | {hits.false_per_scan:.3f} |", flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
