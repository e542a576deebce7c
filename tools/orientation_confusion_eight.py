"""Measure the shipped orientation model's confusion over eight-class truth and store it in its file.

The six-class scheme leaves out the back-45 views (as the paper did), so the shipped
``validation_confusion`` says nothing about what the classifier reports for them; a heading filter
that takes the nearest six-class row for those headings trusts a "right" there as much as at 90
deg. This classifies every chair of the three validation datasets (the shipped models' own,
``perception.classifiers.train.VALIDATION_SEEDS``; fresh trials, 8 % back-45 runs) exactly as
``train_default_models`` does, merged with the clusters the shipped detector accepts, and writes
``validation_confusion_eight`` (``eight_class_confusion``) into the orientation model's metadata.
A rebuild with ``wheelsense train`` computes the same table itself.

Run: ``.venv/bin/python tools/orientation_confusion_eight.py [--models DIR] [--check]`` (about 10 s;
``--check`` prints the table without writing).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from perception.classifiers.train import (  # noqa: E402
    NEIGHBOUR_RADIUS,
    VALIDATION_SEEDS,
    eight_class_confusion,
    segmenter_config,
    validation_data,
)
from perception.features import merge_neighbours  # noqa: E402
from perception.pipeline import MODELS_DIR, LaserDetector  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=Path, default=MODELS_DIR)
    ap.add_argument("--check", action="store_true", help="print the table, write nothing")
    args = ap.parse_args()
    det = LaserDetector.load(args.models)
    if det.orientation_model is None:
        raise SystemExit(f"{args.models}: the wheelchair detector has no orientation model")
    seed = int(det.orientation_model.metadata.get("seed", 0))
    val, vpts, vsc, vcx, vy = validation_data(segmenter_config(args.models), seed, ROOT / "data_cache", True)
    p = det.detector.predict_proba(vpts, None, vcx, vsc)[:, list(det.detector.classes_).index("wheelchair")]
    merged = merge_neighbours(vpts, p >= det.threshold, vsc, NEIGHBOUR_RADIUS)
    validated_on = {k: seed + s for k, s in VALIDATION_SEEDS.items()}
    table = eight_class_confusion(det.orientation_model, val, merged, vy,
                                  f"held-out validation datasets {validated_on} (fresh trials), eight-class truth")
    # The six-class block must be the shipped six-class confusion: the same clusters, classified
    # alike. A regenerated data cache may move a borderline cluster or two; more means other data.
    counts = np.asarray(table["counts_true_pred"])
    shipped = (det.orientation_model.metadata.get("validation_confusion") or {}).get("counts_true_pred")
    if shipped is None:
        raise SystemExit("the shipped orientation model has no six-class counts to check against")
    moved = int(np.abs(counts[:6] - np.asarray(shipped)).sum()) // 2
    total = int(np.asarray(shipped).sum())
    print("true \\ reported", table["labels"])
    for lab, row in zip(table["true_labels"], counts, strict=True):
        print(f"{lab:>13}", row.tolist())
    print(f"six-class block against the shipped validation_confusion: {moved} of {total} chairs moved")
    if moved > 0.001 * total:
        raise SystemExit("the six-class block differs from the shipped confusion: not the same validation data")
    if args.check:
        return
    det.orientation_model.metadata["validation_confusion_eight"] = table
    path = det.orientation_model.save(Path(args.models) / "wheelchair_orientation.safetensors")
    print("wrote", path)


if __name__ == "__main__":
    main()
