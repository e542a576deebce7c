"""Before/after table of two wheelchair model folders on the reported fresh datasets.

Run: ``PYTHONPATH=. .venv/bin/python tools/detection_generalisation.py BEFORE_DIR AFTER_DIR``
(e.g. BEFORE_DIR from ``git show <old commit>:perception/models/...``, AFTER_DIR
``perception/models``). The datasets are the ones ``paper_tables`` reports and no
training or tuning step uses: rooms seed 100, corridor seed 200, rooms with the
LMS200 at 0.5 deg seed 300, all with the shipped segmenter. Prints a Markdown table.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from perception.classifiers.paper_tables import _transfer
from perception.datasets import DatasetConfig, load_or_generate
from perception.pipeline import LaserDetector

SETS = {"rooms (fresh seed 100)": ({}, 100), "corridor (seed 200)": ({"scenario": "corridor"}, 200),
        "rooms, LMS200 0.5 deg (seed 300)": ({"scanner": "lms200_0.5deg"}, 300)}


def tpr_at_precision(y: np.ndarray, p: np.ndarray, min_precision: float = 0.97) -> float:
    """Largest TPR over thresholds whose precision is at least ``min_precision`` (0 if none)."""
    from sklearn.metrics import precision_recall_curve

    prec, rec, _ = precision_recall_curve(y, p)
    ok = prec[:-1] >= min_precision
    return float(rec[:-1][ok].max()) if ok.any() else 0.0


def main(before: Path, after: Path, cache: str = "data_cache") -> None:
    """Print one table row per (model folder, dataset)."""
    shipped = json.loads((after / "wheelchair_pipeline.json").read_text())["segmenter"]
    seg = {k: shipped[k] for k in ("eps", "line_residual", "max_range", "min_samples", "remove_walls")}
    print("| models | test set | TPR @ 0.5 | precision @ 0.5 | TPR @ precision >= 0.97 | orientation | combined |")
    print("|---|---|---|---|---|---|---|")
    for name, folder in (("before", before), ("after", after)):
        det = LaserDetector.load(folder, "wheelchair")
        for label, (kw, seed) in SETS.items():
            cfg: dict[str, Any] = dict(kw)
            ds = load_or_generate(DatasetConfig(segmenter=seg, **cfg), seed=seed, cache_dir=cache, progress=False)
            r = _transfer(det.detector, det.orientation_model, ds)
            col = list(det.detector.classes_).index("wheelchair")
            p = det.detector.predict_proba(ds.points)[:, col]
            t97 = tpr_at_precision(np.asarray(ds.labels) == "wheelchair", p)
            print(f"| {name} | {label} | {r['tpr']:.1%} | {r['precision']:.3f} | {t97:.1%} | "
                  f"{r['orientation']:.1%} | {r['combined']:.1%} |")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
