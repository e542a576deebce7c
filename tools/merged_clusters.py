"""Who owns the points of the shipped detector's highest-scoring negatives (validation rooms set).

Regenerates the rooms VALIDATION dataset (``train.VALIDATION_SEEDS["rooms"]``) while recording,
for every cluster, the object that owns most of its beams (``SimFrame.beam_owner``), and
compares the paper's centroid labels with these majority labels. Prints the majority owners
of the 60 highest-scoring negatives, the clusters whose two labels disagree, and the TPR at
precision >= 0.97 with centroid labels, with majority labels, and with the clusters that no
object owns at least half of (``purity`` < 0.5) left out.

Run: ``.venv/bin/python tools/merged_clusters.py`` (about 20 s).
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import perception.datasets as datasets  # noqa: E402
from perception.classifiers.evaluation import tpr_at_precision  # noqa: E402
from perception.classifiers.train import VALIDATION_SEEDS, scan_ids, segmenter_config, training_config  # noqa: E402
from perception.pipeline import LaserDetector  # noqa: E402
from perception.segmentation import Segmenter  # noqa: E402
from perception.simulation import Simulation  # noqa: E402


def majority_owners(cfg: Any, seed: int) -> tuple[Any, list[tuple[str, float, str]]]:
    """The dataset and, per cluster, (majority owner's class, its share, every owner's count)."""
    state: dict[str, Any] = {}
    owners: list[tuple[str, float, str]] = []
    run, segment, label = Simulation.run, Segmenter.segment, datasets.label_segments

    def run_and_keep(self: Simulation, *a: Any, **k: Any) -> Any:
        for f in run(self, *a, **k):
            state["frame"] = f
            yield f

    def segment_and_keep(self: Segmenter, scan: Any) -> Any:
        state["segments"] = segment(self, scan)
        return state["segments"]

    def label_and_count(world: Any, objects: Any, margin: float) -> Any:
        out = label(world, objects, margin)
        f = state["frame"]
        for sg in state["segments"]:
            ids, counts = np.unique(f.beam_owner[sg.beam_indices], return_counts=True)
            name = [f.object(int(i)).cls if i >= 0 else "background" for i in ids]
            owners.append((name[int(np.argmax(counts))], float(counts.max() / counts.sum()),
                           ", ".join(f"{n} {c}" for n, c in zip(name, counts, strict=True))))
        return out

    Simulation.run, Segmenter.segment, datasets.label_segments = (  # type: ignore[method-assign]
        run_and_keep, segment_and_keep, label_and_count)
    try:
        ds = datasets.generate_dataset(cfg, seed, progress=True)
    finally:
        Simulation.run, Segmenter.segment, datasets.label_segments = run, segment, label  # type: ignore[method-assign]
    return ds, owners


def main() -> None:
    models = ROOT / "perception" / "models"
    seg = segmenter_config(models)
    ds, owners = majority_owners(training_config("rooms", seg), VALIDATION_SEEDS["rooms"])
    det = LaserDetector.load(models, "wheelchair")
    col = list(det.detector.classes_).index("wheelchair")
    p = det.detector.predict_proba(ds.points, context=np.asarray(ds.scan_context), scans=scan_ids(ds))[:, col]
    y = np.asarray(ds.labels) == "wheelchair"
    majority = np.array([o[0] for o in owners])
    order = np.argsort(-p)
    top = order[~y[order]][:60]
    print(f"validation rooms (seed {VALIDATION_SEEDS['rooms']}): {len(ds)} clusters, {int(y.sum())} wheelchairs")
    print("majority owners of the 60 highest-scoring negatives:", dict(Counter(majority[top].tolist())))
    for i in top[:5]:
        print(f"  p = {p[i]:.3f}, centroid label {ds.labels[i]}, points: {owners[i][2]}")
    print("negatives whose majority owner is a wheelchair:", int(((~y) & (majority == "wheelchair")).sum()))
    print("wheelchairs whose majority owner is not:", int((y & (majority != "wheelchair")).sum()))
    purity = np.asarray(ds.purity)
    clear = ~(np.isfinite(purity) & (purity < 0.5))
    print(f"TPR at precision >= 0.97: centroid labels {tpr_at_precision(y, p):.1%}, majority labels "
          f"{tpr_at_precision(majority == 'wheelchair', p):.1%}, without the {int((~clear).sum())} clusters "
          f"of purity < 0.5 {tpr_at_precision(y[clear], p[clear]):.1%}")


if __name__ == "__main__":
    main()
