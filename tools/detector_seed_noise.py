"""The wheelchair detector refitted with another model seed on the same data: the seed noise.

Builds the shipped training data (optionally with the real negatives of
``perception.classifiers.train.real_negative_clusters``), fits the shipped detector
(``default_detector(model_seed)``: forest + MLP, isotonic on the validation datasets) and prints
its validation-dataset scores as JSON. The datasets stay those of seed 0; only the models' own
random draws change. Nothing is saved.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python tools/detector_seed_noise.py --model-seed 1 [--real-negatives]``
(about six minutes on one core; datasets from ``data_cache/``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from perception.classifiers import train as T  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model-seed", type=int, default=1)
    ap.add_argument("--real-negatives", action="store_true")
    ap.add_argument("--cache", default=str(ROOT / "data_cache"))
    args = ap.parse_args()
    _, seg_cfg, _, _, _ = T.tuned_segmenter(0, False)
    pts, lab, _, sc, _, cx = T.wheelchair_training_data(seg_cfg, 0, True, args.cache, True, T.TRAIN_SCANNERS,
                                                        args.real_negatives)
    val, vpts, vsc, vcx, vy = T.validation_data(seg_cfg, 0, args.cache, False)
    det, prob, raw = T._fit_held_out(T.default_detector(args.model_seed), T.default_detector_extractor(), pts,
                                     T.detection_labels(lab, "wheelchair"), vpts, vy, "isotonic", sc, vsc, cx, vcx)
    scores = T._validation_scores(det, val, prob, raw, vy, 0.6)
    print(json.dumps({"model_seed": args.model_seed, "real_negatives": args.real_negatives,
                      "n_training_clusters": len(pts), "validation": scores}, indent=1))


if __name__ == "__main__":
    main()
