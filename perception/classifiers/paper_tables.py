"""Reproduce the paper's Tables II, III, V and Fig. 4 on the simulated data; write docs/detection.md.

Run: ``.venv/bin/python -m perception.classifiers.paper_tables [--quick]`` (tqdm bars;
about 15 min on 2 cores; ``--quick`` skips the CNN and AdaBoost). Rows:

* the paper's configuration -- the four detectors on the 100x100 raster with one
  scale set by the largest object, the orientation ANN on the same raster;
* ours -- the shipped compact forest (geometric + 20x20 bearing-normalised raster)
  and orientation ANN (geometric + 16x16 bearing-normalised raster).

Generalisation: the models trained on the rooms, scored on the corridor scenario
and on the 0.5 deg scanner preset (datasets generated with other seeds).
"""

from __future__ import annotations

import argparse
import json
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from estimation.orientation import SIX_CLASS
from perception.classifiers.boosting import AdaBoostDetector
from perception.classifiers.cnn import CNNDetector
from perception.classifiers.evaluation import Evaluation, fit_evaluate
from perception.classifiers.forest import RandomForestDetector
from perception.classifiers.mlp import MLPDetector, OrientationMLP
from perception.classifiers.model import ClusterClassifier
from perception.classifiers.train import (
    default_detector_extractor,
    default_forest,
    default_orientation_extractor,
    detection_labels,
    orientation_subset,
)
from perception.features import FeatureExtractor, Rasteriser
from perception.pipeline import MODELS_DIR

ROOT = Path(__file__).resolve().parents[2]


def _paper_raster() -> FeatureExtractor:
    return FeatureExtractor(Rasteriser(100, rotate_to_bearing=False, extent_quantile=1.0), False)


def _pct(v: float) -> str:
    return f"{100 * v:.2f}%"


def _row(name: str, ev: Evaluation) -> str:
    us = ev.seconds_per_sample * 1e6
    t = f"{us:.0f} us" if us < 1000 else f"{us / 1000:.2f} ms"
    return (f"| {name} | {t} | {_pct(ev.fold_accuracy.mean())} +- "
            f"{100 * ev.fold_accuracy.std():.2f}% | {_pct(ev.test_accuracy)} |")


def _binary_table(ev: Evaluation, target: str) -> tuple[str, dict[str, float]]:
    from sklearn.metrics import f1_score

    y = ev.y_test == target
    pred = ev.test_pred == target
    cm = np.array([[np.sum(~y & ~pred), np.sum(~y & pred)], [np.sum(y & ~pred), np.sum(y & pred)]])
    rates = cm / cm.sum(axis=1, keepdims=True)
    prec = cm / np.maximum(cm.sum(axis=0, keepdims=True), 1)
    f1w = f1_score(y, pred, average="weighted")
    txt = ("| true \\ pred | 0 (other) | 1 (" + target + ") | precision |\n|---|---|---|---|\n"
           f"| 0 | {_pct(rates[0, 0])} | {_pct(rates[0, 1])} | {prec[0, 0]:.3f} |\n"
           f"| 1 | {_pct(rates[1, 0])} | {_pct(rates[1, 1])} | {prec[1, 1]:.3f} |\n"
           f"| recall | {rates[0, 0]:.3f} | {rates[1, 1]:.3f} | F1_w: {f1w:.3f} |\n\n"
           f"Counts: {cm.tolist()} (rows truth, columns prediction).\n")
    return txt, {"tpr": float(rates[1, 1]), "precision": float(prec[1, 1]), "f1w": float(f1w)}


def _orient_table(y: np.ndarray, pred: np.ndarray) -> str:
    from sklearn.metrics import confusion_matrix, f1_score, precision_score, recall_score

    labs = list(SIX_CLASS.labels)
    cm = confusion_matrix(y, pred, labels=labs)
    r = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    prec = precision_score(y, pred, labels=labs, average=None, zero_division=0)
    rec = recall_score(y, pred, labels=labs, average=None, zero_division=0)
    lines = ["| true \\ pred | " + " | ".join(labs) + " | precision |",
             "|---" * (len(labs) + 2) + "|"]
    for i, lab in enumerate(labs):
        lines.append(f"| {lab} | " + " | ".join(f"{100 * v:.0f}%" for v in r[i])
                     + f" | {prec[i]:.2f} |")
    lines.append("| recall | " + " | ".join(f"{v:.2f}" for v in rec)
                 + f" | F1_w: {f1_score(y, pred, labels=labs, average='weighted'):.3f} |")
    return "\n".join(lines) + "\n"


def _roc_png(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.metrics import roc_auc_score, roc_curve

    fig, ax = plt.subplots(figsize=(5, 4.5))
    for name, (y, s) in curves.items():
        fpr, tpr, _ = roc_curve(y, s)
        ax.plot(fpr, tpr, label=f"{name} (AUC {roc_auc_score(y, s):.4f})")
    ax.plot([0, 1], [0, 1], "k:", lw=0.8)
    ax.set_xlabel("false positive rate")
    ax.set_ylabel("true positive rate")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _reliability_png(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: Path,
                     title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from perception.classifiers.calibration import expected_calibration_error, reliability_curve

    fig, ax = plt.subplots(figsize=(5, 4.5))
    for name, (y, p) in curves.items():
        mp, fr, n = reliability_curve(y, p, 10)
        ok = n > 0
        ax.plot(mp[ok], fr[ok], "o-", label=f"{name} (ECE {expected_calibration_error(y, p):.3f})")
    ax.plot([0, 1], [0, 1], "k:", lw=0.8)
    ax.set_xlabel("predicted probability")
    ax.set_ylabel("observed frequency")
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _transfer(det: ClusterClassifier, ori: ClusterClassifier, ds: Any) -> dict[str, float]:
    """Detection TPR/precision, orientation accuracy and both, for models trained elsewhere."""
    y = np.asarray(ds.labels) == "wheelchair"
    p = det.predict_proba(ds.points)[:, list(det.classes_).index("wheelchair")]
    pred = p >= 0.5
    oc, oy = orientation_subset(ds)
    op = ori.classes_[np.argmax(ori.predict_proba(oc), axis=1)]
    idx = np.flatnonzero(y & (np.asarray(ds.orient6) >= 0))
    both = pred[idx] & (op == oy)
    return {"n": float(y.size), "n_wheelchairs": float(y.sum()),
            "tpr": float(np.mean(pred[y])), "precision": float(np.mean(y[pred])),
            "orientation": float(np.mean(op == oy)), "combined": float(np.mean(both))}


def leg_report(out: Path, seed: int) -> list[str]:
    """Leg detector on the real leg_tracker bags: held-out precision/recall/F1 and a demo picture."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.metrics import precision_recall_curve, precision_recall_fscore_support

    from perception.classifiers.train import DATA_DIR, leg_dataset, leg_forest
    from perception.io import iter_scans
    from perception.pipeline import LaserDetector

    legs, ly, _ = leg_dataset(progress=True)
    _, ev = fit_evaluate(
        lambda: leg_forest(seed), FeatureExtractor(None, True), legs, ly, 0.10, seed, "isotonic", progress=True,
        desc="leg detector")
    k = list(ev.classes).index("leg")
    rows = []
    p05 = ev.test_proba[:, k] >= 0.5
    # Threshold chosen on the validation (out-of-fold) predictions, never on the test split.
    pr, rc, th = precision_recall_curve(ev.y_train == "leg", ev.oof_proba[:, k])
    f1 = 2 * pr * rc / np.maximum(pr + rc, 1e-12)
    t_best = float(th[int(np.argmax(f1[:-1]))])
    pbest = ev.test_proba_raw[:, k] >= t_best
    for name, pred in (("calibrated p >= 0.5", p05),
                       (f"raw forest vote >= {t_best:.2f} (best validation F1)", pbest)):
        p, r, f, _ = precision_recall_fscore_support(ev.y_test == "leg", pred, average="binary")
        rows.append(f"| {name} | {p:.3f} | {r:.3f} | {f:.3f} |")
    det = LaserDetector.default("leg")
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    bag = DATA_DIR / "leg_tracker" / "demo_stationary_simple_environment.bag"
    picks = (300, 600, 900)
    for i, scan in enumerate(iter_scans(bag)):
        if i in picks:
            ax = axes[picks.index(i)]
            xy = scan.cartesian()
            ax.plot(xy[:, 0], xy[:, 1], ".", ms=2, color="0.5")
            for d in det.detect(scan):
                ax.plot(*d.position, "o", mfc="none", mec="r", ms=9)
            ax.set_aspect("equal")
            ax.set_xlim(-1, 6)
            ax.set_ylim(-4, 4)
            ax.set_title(f"demo bag, scan {i} (t = {scan.stamp:.1f} s)", fontsize=9)
        if i >= max(picks):
            break
    fig.suptitle("Shipped leg detector on leg_tracker's demo bag (red: detections)")
    fig.tight_layout()
    fig.savefig(out / "img" / "leg_detections.png", dpi=100)
    plt.close(fig)
    n_pos = int(np.sum(ly == "leg"))
    return [
        "## Real data: leg detector on leg_tracker's training bags", "",
        f"{n_pos} leg clusters (positives, matched within 0.1 m to `/leg_cluster_positions`) and "
        f"{int(np.sum(ly != 'leg'))} clusters of `negative_2.bag`; 10 % held out "
        "(stratified, scans shuffled), 4-fold CV on the rest.", "",
        "| decision rule | precision | recall | F1 |", "|---|---|---|---|", *rows,
        "| SPENCER laser RF (their LMS500 data) | 0.959 | 0.863 | 0.908 |", "",
    ]


def main(argv: list[str] | None = None) -> None:
    """Run every evaluation and write ``docs/detection.md`` and ``docs/img/*.png``."""
    from perception.datasets import DatasetConfig, load_or_generate

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", default="data_cache")
    ap.add_argument("--out", default=str(ROOT / "docs"))
    ap.add_argument("--legs-only", action="store_true")
    args = ap.parse_args(argv)
    seed = args.seed
    out = Path(args.out)
    (out / "img").mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    if args.legs_only:
        text = "\n".join(leg_report(out, seed))
        (out / "detection_legs.md").write_text(text)
        print(text)
        return
    # The segmenter tuned by train_default_models (on its tuning split) defines the datasets.
    shipped = json.loads((MODELS_DIR / "wheelchair_pipeline.json").read_text())["segmenter"]
    seg = {k: shipped[k] for k in ("eps", "line_residual", "max_range", "min_samples",
                                   "remove_walls")}

    def config(**kw: Any) -> DatasetConfig:
        return DatasetConfig(segmenter=seg, **kw)

    ds = load_or_generate(config(), seed=seed, cache_dir=args.cache)
    y = detection_labels(ds.labels, "wheelchair")
    oc, oy = orientation_subset(ds)
    det_rows: dict[str, Evaluation] = {}
    models: dict[str, Any] = {
        "RF (paper: 300 trees, raster 100x100)": (
            lambda: RandomForestDetector(300, random_state=seed, n_jobs=2), _paper_raster),
        "ANN^Detection (paper: 500, 50)": (
            lambda: MLPDetector((500, 50), max_iter=40, standardize=False, random_state=seed),
            _paper_raster),
    }
    if not args.quick:
        models["AB (paper: 300 stumps)"] = (
            lambda: AdaBoostDetector(300, random_state=seed), _paper_raster)
        models["CNN (paper: 36, 24 3x3)"] = (
            lambda: CNNDetector(100, (36, 24), epochs=1, random_state=seed), _paper_raster)
    models["RF ours (100 trees, geometric + 20x20 rotated raster)"] = (
        lambda: default_forest(seed), default_detector_extractor)
    fitted: dict[str, ClusterClassifier] = {}
    for name, (make, ext) in models.items():
        clf, ev = fit_evaluate(make, ext(), ds.points, y, 0.10, seed, "isotonic",
                               sparse=ext is _paper_raster, progress=True, desc=name[:24])
        det_rows[name] = ev
        fitted[name] = clf
    ori_rows: dict[str, Evaluation] = {}
    ori_fit: dict[str, ClusterClassifier] = {}
    for name, ext, std in (
        ("ANN^Orientation (paper: 200, L2, raster 100x100)", _paper_raster, False),
        ("ANN^Orientation ours (geometric + 16x16 rotated raster)",
         default_orientation_extractor, True),
    ):
        clf, ev = fit_evaluate(partial(OrientationMLP, max_iter=100, standardize=std,
                                       random_state=seed),
                               ext(), oc, oy, 0.15, seed, "temperature", progress=True,
                               desc=name[:24])
        ori_rows[name] = ev
        ori_fit[name] = clf
    rf_paper = det_rows["RF (paper: 300 trees, raster 100x100)"]
    ours_name = "RF ours (100 trees, geometric + 20x20 rotated raster)"
    rf_ours = det_rows[ours_name]
    t3p, m_paper = _binary_table(rf_paper, "wheelchair")
    t3o, m_ours = _binary_table(rf_ours, "wheelchair")
    op_name, oo_name = list(ori_rows)
    roc = {n: (e.y_test == "wheelchair", e.test_proba[:, list(e.classes).index("wheelchair")])
           for n, e in det_rows.items()}
    _roc_png(roc, out / "img" / "roc_detection.png", "Wheelchair detection ROC (test split)")
    oe = ori_rows[oo_name]
    oroc = {lab: (oe.y_test == lab, oe.test_proba[:, list(oe.classes).index(lab)])
            for lab in oe.classes}
    _roc_png(oroc, out / "img" / "roc_orientation.png", "Orientation ROC per class (ours, test)")
    _reliability_png({"RF ours calibrated": roc[ours_name],
                      "RF ours raw": (rf_ours.y_test == "wheelchair",
                                      rf_ours.test_proba_raw[:, list(rf_ours.classes).index(
                                          "wheelchair")]),
                      "RF paper calibrated": roc["RF (paper: 300 trees, raster 100x100)"]},
                     out / "img" / "reliability_detection.png", "Detector reliability (test)")
    # Generalisation sets.
    gen: dict[str, dict[str, float]] = {}
    base = _transfer(fitted[ours_name], ori_fit[oo_name],
                     load_or_generate(config(), seed=seed + 100, cache_dir=args.cache))
    gen["rooms (fresh seed, same distribution)"] = base
    gen["corridor"] = _transfer(fitted[ours_name], ori_fit[oo_name], load_or_generate(
        config(scenario="corridor"), seed=seed + 200, cache_dir=args.cache))
    gen["rooms, LMS200 0.5 deg"] = _transfer(fitted[ours_name], ori_fit[oo_name], load_or_generate(
        config(scanner="lms200_0.5deg"), seed=seed + 300, cache_dir=args.cache))
    lines = [
        "## Table II -- time per sample, CV (training) accuracy, test accuracy",
        "",
        "| classifier | time/sample | training accuracy (4-fold, mean +- std) | test accuracy |",
        "|---|---|---|---|",
        *[_row(n, e) for n, e in det_rows.items()],
        *[_row(n, e) for n, e in ori_rows.items()],
        "",
        "## Table III -- RF confusion matrix (test split), paper configuration",
        "",
        t3p,
        "## Table III -- RF confusion matrix (test split), ours",
        "",
        t3o,
        "## Table V -- orientation confusion (test split), paper configuration",
        "",
        _orient_table(ori_rows[op_name].y_test, ori_rows[op_name].test_pred),
        "## Table V -- orientation confusion (test split), ours",
        "",
        _orient_table(oe.y_test, oe.test_pred),
        "## Combined detection and orientation",
        "",
        f"Paper-style product (RF TPR x orientation test accuracy): paper configuration "
        f"{_pct(m_paper['tpr'] * ori_rows[op_name].test_accuracy)}, ours "
        f"{_pct(m_ours['tpr'] * oe.test_accuracy)} (paper: 85.9%).",
        "",
        "## Generalisation (models trained on the rooms; threshold 0.5)",
        "",
        "| test set | clusters | wheelchairs | TPR | precision | orientation acc. | combined |",
        "|---|---|---|---|---|---|---|",
        *[f"| {k} | {v['n']:.0f} | {v['n_wheelchairs']:.0f} | {_pct(v['tpr'])} | "
          f"{v['precision']:.3f} | {_pct(v['orientation'])} | {_pct(v['combined'])} |"
          for k, v in gen.items()],
        "",
        f"Generated by `.venv/bin/python -m perception.classifiers.paper_tables"
        f"{' --quick' if args.quick else ''}` in {time.time() - t0:.0f} s on 2 shared cores.",
        "",
    ]
    lines += leg_report(out, seed)
    (out / "detection_tables.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
