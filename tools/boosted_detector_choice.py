"""Per-scan threshold table of a boosted-tree wheelchair detector on the CHOICE scenes.

Run: ``OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python tools/boosted_detector_choice.py {gb,gb+mlp,forest+mlp+gb}
[--cache DIR]``.

Trains the candidate as ``train_default_models`` trains the shipped detector (same segmenter,
training data, features, isotonic calibration on the validation datasets; ``gb``:
``GradientBoostingDetector(300)``, ``gb+mlp``: its mean with the shipped detector's MLP member
recipe, ``forest+mlp+gb``: the shipped forest + MLP mean with the boosted trees as a third
equal member), keeps the fitted classifier in ``CACHE/boosted_<name>.safetensors`` so a rerun only
scores, and prints :func:`~perception.classifiers.train.threshold_table` on the CHOICE scenes
over 0.2-0.95 -- the table :func:`~perception.classifiers.train.choose_threshold` reads. This is
how the boosted trees were judged for the detector (``docs/detection_generalisation.md``,
"Gradient-boosted trees"); the shipped mean's own table is stored in its model metadata.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from perception.classifiers.ensemble import MeanEnsembleDetector
from perception.classifiers.gbdt import GradientBoostingDetector
from perception.classifiers.model import ClusterClassifier
from perception.classifiers.train import (
    NEIGHBOUR_RADIUS,
    _fit_held_out,
    choice_frames,
    default_detector,
    default_detector_extractor,
    default_detector_mlp,
    detection_labels,
    threshold_table,
    tuned_segmenter,
    validation_data,
    wheelchair_training_data,
)
from perception.pipeline import LaserDetector

GRID = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95)


def main(argv: list[str] | None = None) -> None:
    """Train (or read) the candidate and print its CHOICE-scene table as Markdown."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("candidate", choices=("gb", "gb+mlp", "forest+mlp+gb"))
    ap.add_argument("--cache", default="data_cache")
    a = ap.parse_args(argv)
    seed = 0
    _, seg_cfg, segmenter, offset, sigma = tuned_segmenter(seed)
    saved = Path(a.cache) / f"boosted_{a.candidate.replace('+', '_')}.safetensors"
    if saved.exists():
        det = ClusterClassifier.load(saved)
    else:
        pts, lab, _, sc, _, cx = wheelchair_training_data(seg_cfg, seed, True, a.cache, True)
        _, vpts, vsc, vcx, vy = validation_data(seg_cfg, seed, a.cache)
        gb = GradientBoostingDetector(max_iter=300, random_state=seed)
        members = {"gb": (gb,), "gb+mlp": (gb, default_detector_mlp(seed)),
                   "forest+mlp+gb": (*default_detector(seed).members, gb)}[a.candidate]
        model = members[0] if len(members) == 1 else MeanEnsembleDetector(members)
        det, _, _ = _fit_held_out(model, default_detector_extractor(), pts, detection_labels(lab, "wheelchair"),
                                  vpts, vy, "isotonic", sc, vsc, cx, vcx)
        det.save(saved)
    bare = LaserDetector(segmenter, det, None, target="wheelchair", centre_offset=offset, centre_sigma=sigma,
                         merge_radius=NEIGHBOUR_RADIUS)
    print("| threshold | F1 | hits | false |\n|---|---|---|---|")
    for r in threshold_table(bare, choice_frames(), thresholds=GRID):
        print(f"| {r['threshold']:g} | {r['f1']:.3f} | {r['hit_rate']:.1%} | {r['false']} |", flush=True)


if __name__ == "__main__":
    main()
