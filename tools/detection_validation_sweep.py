"""Validation-fold sweep of the paper tables' "ours" detector and orientation net (rooms seed 0).

Run: ``OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python tools/detection_validation_sweep.py
{detection,orientation} [--grouped] [NAME ...]`` prints one Markdown row per configuration
(all of :data:`DETECTION` / :data:`ORIENTATION` without names). ``--test NAME`` scores one
configuration, chosen beforehand on the folds, once on the held-out test split instead.
``detection-datasets [--epochs E]`` trains the shipped forest, an MLP (200) and their mean on
the shipped training data and scores them on the three validation datasets.

The data, test split and folds are those of ``paper_tables``: the default rooms dataset with
the shipped segmenter, ``train_test_split`` (10 % detection, 15 % orientation, stratified,
seed 0) and 4 stratified folds of the training part (seed 0); the test split is never read
by the sweep. The paper's folds are random over clusters, so neighbouring frames of one
trial fall into different folds; ``--grouped`` uses 4 trial-grouped folds of the same
training part (``StratifiedGroupKFold``), which shows what memorises trials. Detection
columns: out-of-fold raw probability >= 0.5 (TPR, precision), average precision, TPR at
precision >= 0.97 (curve summary) over all clusters and within 4 m, TPR of clusters with
fewer than 8 points. Orientation columns: out-of-fold accuracy, within 4 m, 2-4 m, < 8 points.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from perception.classifiers.base import ClassifierBase
from perception.classifiers.ensemble import MeanEnsembleDetector
from perception.classifiers.evaluation import fit_evaluate, tpr_at_precision
from perception.classifiers.forest import RandomForestDetector
from perception.classifiers.mlp import MLPDetector, OrientationMLP
from perception.classifiers.train import (
    default_detector_extractor,
    default_orientation_extractor,
    detection_labels,
    orientation_rows,
    orientation_subset,
    scan_ids,
)
from perception.features import FeatureExtractor, Rasteriser
from perception.pipeline import MODELS_DIR

Maker = Callable[[], ClassifierBase]


def _mean(makers: Sequence[Maker], weights: Sequence[float] | None = None) -> Maker:
    """A fresh :class:`MeanEnsembleDetector` of fresh members (weights: equal when None)."""
    return lambda: MeanEnsembleDetector(tuple(m() for m in makers), weights)


def _rf(**kw: Any) -> Maker:
    base = {"n_estimators": 100, "max_depth": 16, "min_samples_leaf": 2, "random_state": 0, "n_jobs": 1}
    return partial(RandomForestDetector, **{**base, **kw})


def _mlp_det() -> MLPDetector:
    return MLPDetector((200,), alpha=1e-3, max_iter=100, random_state=0)


#: Detector configurations: the paper tables' "ours" forest and variants (features unchanged).
DETECTION: dict[str, Maker] = {
    "ours: 100 trees, depth 16, leaves 2": _rf(),
    "leaves 1": _rf(min_samples_leaf=1),
    "leaves 4": _rf(min_samples_leaf=4),
    "class_weight balanced": _rf(class_weight="balanced"),
    "class_weight balanced_subsample": _rf(class_weight="balanced_subsample"),
    "150 trees": _rf(n_estimators=150),
    "300 trees": _rf(n_estimators=300),
    "unlimited depth": _rf(max_depth=None),
    "max_features 0.1": _rf(max_features=0.1),
    "max_features log2": _rf(max_features="log2"),
    "MLP (200), 100 epochs": _mlp_det,
    "forest + MLP (200), mean": _mean((_rf(), _mlp_det)),
}


def _mlp(**kw: Any) -> Maker:
    return partial(OrientationMLP, **{"max_iter": 100, "standardize": True, "random_state": 0, **kw})


def _raster(side: int, quantile: float) -> Callable[[], FeatureExtractor]:
    return lambda: FeatureExtractor(Rasteriser(side, rotate_to_bearing=True, extent_quantile=quantile), True,
                                    signed=True)


#: Orientation configurations: (extractor, model); "ours" is the paper tables' ANN^Orientation.
ORIENTATION: dict[str, tuple[Callable[[], FeatureExtractor], Maker]] = {
    "ours: MLP 200, L2 1e-3, 16x16": (default_orientation_extractor, _mlp()),
    "L2 1e-2": (default_orientation_extractor, _mlp(alpha=1e-2)),
    "L2 0.3": (default_orientation_extractor, _mlp(alpha=0.3)),
    "L2 1": (default_orientation_extractor, _mlp(alpha=1.0)),
    "L2 3": (default_orientation_extractor, _mlp(alpha=3.0)),
    "400 hidden units": (default_orientation_extractor, _mlp(hidden_layer_sizes=(400,))),
    "mean of 5 seeds": (default_orientation_extractor,
                        _mean(tuple(_mlp(random_state=s) for s in range(5)))),
    "20x20 raster": (_raster(20, 1.0), _mlp()),
    "24x24 raster": (_raster(24, 1.0), _mlp()),
    "ours, MLP seed 1": (default_orientation_extractor, _mlp(random_state=1)),
    "20x20 raster, MLP seed 1": (_raster(20, 1.0), _mlp(random_state=1)),
    "forest 100 trees, depth 16": (default_orientation_extractor, _rf(min_samples_leaf=1)),
    "forest 300 trees": (default_orientation_extractor, _rf(n_estimators=300, max_depth=None, min_samples_leaf=1)),
    "forest 300 trees, leaves 3": (default_orientation_extractor,
                                   _rf(n_estimators=300, max_depth=None, min_samples_leaf=3)),
    "forest 500 trees": (default_orientation_extractor, _rf(n_estimators=500, max_depth=None, min_samples_leaf=1)),
    "forest 300 + mean of 5 MLP seeds (5:1:1:1:1:1)": (
        default_orientation_extractor,
        _mean((_rf(n_estimators=300, max_depth=None, min_samples_leaf=1),
               *(_mlp(random_state=s) for s in range(5))), (5, 1, 1, 1, 1, 1))),
}


def _out_of_fold(make: Maker, x: Any, y: NDArray[Any], groups: NDArray[Any] | None,
                 seed: int = 0) -> tuple[NDArray[Any], NDArray[np.float64]]:
    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold

    classes = np.unique(y)
    out = np.zeros((y.size, classes.size))
    folds = (StratifiedKFold(4, shuffle=True, random_state=seed).split(np.zeros(y.size), y) if groups is None
             else StratifiedGroupKFold(4, shuffle=True, random_state=seed).split(np.zeros(y.size), y, groups))
    for a, b in folds:
        m = make().fit(x[a], y[a])
        out[np.ix_(b, np.searchsorted(classes, m.classes_))] = m.predict_proba(x[b])
    return classes, out


def _training_part(y: NDArray[Any], fraction: float, seed: int = 0) -> NDArray[np.intp]:
    from sklearn.model_selection import train_test_split

    tr, _ = train_test_split(np.arange(y.size), test_size=fraction, stratify=y, random_state=seed)
    return np.sort(tr)


def _validation_datasets(seg: dict[str, Any], epochs: int, cache: str) -> None:
    """The shipped forest, an MLP (200) and their mean, scored on the validation datasets.

    The forest and its fitted extractor are read from the shipped detector
    (``perception/models``, trained by ``train_default_models``); the MLP is trained on
    the same data, :func:`~perception.classifiers.train.wheelchair_training_data` (12
    datasets and their mirror images, about 283k clusters), with the shipped extractor's
    columns. Scored on the three VALIDATION datasets (rooms 40, hospital corridor 240,
    ward corridor 250) -- none of them a report set. Raw probabilities (no calibration).
    """
    from sklearn.metrics import average_precision_score

    from perception.classifiers.train import VALIDATION_SEEDS, training_config, wheelchair_training_data
    from perception.datasets import load_or_generate
    from perception.pipeline import LaserDetector

    shipped = LaserDetector.default().detector
    ext, rf = shipped.extractor, shipped.model
    pts, lab, _, sc, _, cx = wheelchair_training_data(seg, 0, True, cache)
    x = ext.transform(pts, context=cx, scans=sc)
    y = detection_labels(lab, "wheelchair")
    t1 = time.perf_counter()
    mlp = MLPDetector((200,), alpha=1e-3, max_iter=epochs, random_state=0).fit(x, y)
    print(f"{len(pts)} training clusters; MLP ({epochs} epochs) {time.perf_counter() - t1:.0f} s\n")
    print("| validation set | detector | TPR @ 0.5 | precision @ 0.5 | AP | TPR @ precision >= 0.97 | "
          "TPR, < 8 points |\n|---|---|---|---|---|---|---|")
    for kind, seed in VALIDATION_SEEDS.items():
        ds = load_or_generate(training_config(kind, seg), seed=seed, cache_dir=cache, progress=False)
        xv = ext.transform(list(ds.points), context=np.asarray(ds.scan_context), scans=scan_ids(ds))
        pos, small = np.asarray(ds.labels) == "wheelchair", ds.n_points < 8
        pr = rf.predict_proba(xv)[:, 1]
        pm = mlp.predict_proba(xv)[:, 1]
        for name, s in (("forest (shipped)", pr), (f"MLP (200), {epochs} epochs", pm), ("mean", (pr + pm) / 2)):
            acc = s >= 0.5
            print(f"| {kind} {seed} | {name} | {acc[pos].mean():.1%} | {pos[acc].mean():.3f} | "
                  f"{average_precision_score(pos, s):.4f} | {tpr_at_precision(pos, s):.1%} | "
                  f"{acc[pos & small].mean():.1%} |", flush=True)


def main(argv: list[str] | None = None) -> None:
    """Print the sweep rows (or the test-split scores of one configuration)."""
    from perception.classifiers.paper_tables import strata_tables
    from perception.datasets import DatasetConfig, load_or_generate

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("task", choices=("detection", "orientation", "detection-datasets"))
    ap.add_argument("--epochs", type=int, default=10, help="MLP epochs for detection-datasets")
    ap.add_argument("names", nargs="*")
    ap.add_argument("--grouped", action="store_true", help="trial-grouped folds")
    ap.add_argument("--test", help="score this configuration once on the test split")
    ap.add_argument("--cache", default="data_cache")
    a = ap.parse_intermixed_args(argv)
    shipped = json.loads((MODELS_DIR / "wheelchair_pipeline.json").read_text())["segmenter"]
    seg = {k: shipped[k] for k in ("eps", "line_residual", "max_range", "min_samples", "remove_walls")}
    if a.task == "detection-datasets":
        _validation_datasets(seg, a.epochs, a.cache)
        return
    ds = load_or_generate(DatasetConfig(segmenter=seg), seed=0, cache_dir=a.cache, progress=False)
    rng, npts, trial = np.asarray(ds.ranges), ds.n_points, np.asarray(ds.trial)
    y = detection_labels(ds.labels, "wheelchair")
    moc, moy = orientation_subset(ds, merged=True)
    orows = orientation_rows(ds)
    if a.test:
        det_make = DETECTION[a.test] if a.task == "detection" else DETECTION["ours: 100 trees, depth 16, leaves 2"]
        oext, omake = (ORIENTATION[a.test] if a.task == "orientation"
                       else ORIENTATION["ours: MLP 200, L2 1e-3, 16x16"])
        _, dev = fit_evaluate(det_make, default_detector_extractor(), ds.points, y, 0.10, 0, "isotonic",
                              scans=scan_ids(ds), context=ds.scan_context)
        _, oev = fit_evaluate(omake, oext(), moc, moy, 0.15, 0, "temperature")
        t = strata_tables(ds, dev, oev)
        print("\n".join(t["test"] + t["validation"]))
        return
    if a.task == "detection":
        tr = _training_part(y, 0.10)
        ext = default_detector_extractor()
        ext.fit([ds.points[i] for i in tr])
        x = ext.transform(list(ds.points), context=np.asarray(ds.scan_context), scans=scan_ids(ds))[tr]
        print("| detector | fit s | TPR | precision | AP | TPR @ precision >= 0.97 | same, within 4 m | "
              "TPR, < 8 points |\n|---|---|---|---|---|---|---|---|")
        for name in a.names or list(DETECTION):
            from sklearn.metrics import average_precision_score

            t0 = time.perf_counter()
            cls, p = _out_of_fold(DETECTION[name], x, y[tr], trial[tr] if a.grouped else None)
            s, pos = p[:, list(cls).index("wheelchair")], y[tr] == "wheelchair"
            acc, w4 = s >= 0.5, rng[tr] < 4
            print(f"| {name} | {time.perf_counter() - t0:.0f} | {acc[pos].mean():.1%} | {pos[acc].mean():.3f} | "
                  f"{average_precision_score(pos, s):.4f} | {tpr_at_precision(pos, s):.1%} | "
                  f"{tpr_at_precision(pos[w4], s[w4]):.1%} | {acc[pos & (npts[tr] < 8)].mean():.1%} |", flush=True)
        return
    tr = _training_part(moy, 0.15)
    rows = orows[tr]
    print("| orientation | fit s | accuracy | within 4 m | 2-4 m | < 8 points |\n|---|---|---|---|---|---|")
    for name in a.names or list(ORIENTATION):
        make_ext, make = ORIENTATION[name]
        ext = make_ext()
        ext.fit([moc[i] for i in tr])
        x = ext.transform([moc[i] for i in tr])
        t0 = time.perf_counter()
        cls, p = _out_of_fold(make, x, moy[tr], trial[rows] if a.grouped else None)
        ok = cls[np.argmax(p, axis=1)] == moy[tr]
        r = rng[rows]
        print(f"| {name} | {time.perf_counter() - t0:.0f} | {ok.mean():.1%} | {ok[r < 4].mean():.1%} | "
              f"{ok[(r >= 2) & (r < 4)].mean():.1%} | {ok[npts[rows] < 8].mean():.1%} |", flush=True)


if __name__ == "__main__":
    main()
