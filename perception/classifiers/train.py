"""Training of the shipped default models and the leg detector on the real leg_tracker bags.

``train_default_models(out_dir, seed)`` (called by ``wheelsense train``) builds:

* the wheelchair detector -- a compact random forest (100 trees, leaves of at
  least 2 samples) on the geometric features plus a 20x20 bearing-normalised
  raster, isotonic-calibrated on 4-fold out-of-fold predictions;
* the six-class orientation net -- the paper's ANN^Orientation (200 ReLU, L2) on
  the geometric features plus a 32x32 bearing-normalised raster,
  temperature-calibrated; its confusion matrix on the validation (out-of-fold)
  predictions is stored in the model metadata for the tracker;
* the leg detector (``target="leg"``) from ``../shared/data/leg_tracker`` when
  the folder is there.

Data: the default simulated rooms dataset (:class:`perception.datasets.DatasetConfig`),
generated or read from ``data_cache/``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation.orientation import SIX_CLASS
from perception.classifiers.evaluation import Evaluation, fit_evaluate
from perception.classifiers.forest import RandomForestDetector
from perception.classifiers.mlp import OrientationMLP
from perception.features import FeatureExtractor, Rasteriser
from perception.segmentation import Segment, Segmenter

__all__ = [
    "DATA_DIR",
    "default_detector_extractor",
    "default_orientation_extractor",
    "default_forest",
    "detection_labels",
    "orientation_subset",
    "validation_confusion",
    "leg_dataset",
    "train_default_models",
]

#: The shared real-data folder, ``../shared/data`` beside the repository.
DATA_DIR = Path(__file__).resolve().parents[3] / "shared" / "data"

#: Segmenter of the simulated wheelchair data (the dataset's own settings).
WHEELCHAIR_SEGMENTER = {"eps": 0.25, "max_range": 5.0}
#: Segmenter of the leg detector: no wall removal (a 12-point window of a leg arc at
#: 0.35 deg is nearly straight), DBSCAN at leg_tracker's 0.13 m cluster distance.
LEG_SEGMENTER = {"eps": 0.13, "min_samples": 3, "remove_walls": False, "max_range": 10.0}


def default_detector_extractor() -> FeatureExtractor:
    """Geometric features + 20x20 bearing-normalised raster (99 % extent quantile)."""
    return FeatureExtractor(Rasteriser(20, rotate_to_bearing=True, extent_quantile=0.99), True)


def default_orientation_extractor() -> FeatureExtractor:
    """Geometric features + 32x32 bearing-normalised raster of the chair clusters."""
    return FeatureExtractor(Rasteriser(32, rotate_to_bearing=True, extent_quantile=1.0), True)


def default_forest(seed: int) -> RandomForestDetector:
    """The compact shipped forest: 100 trees, leaves of >= 2 samples."""
    return RandomForestDetector(n_estimators=100, min_samples_leaf=2, random_state=seed, n_jobs=2)


def detection_labels(labels: NDArray[Any], target: str) -> NDArray[np.str_]:
    """``target`` where the label is ``target``, else ``"other"``."""
    return np.where(np.asarray(labels) == target, target, "other").astype(str)


def orientation_subset(ds: Any) -> tuple[list[NDArray[np.float64]], NDArray[np.str_]]:
    """Wheelchair clusters with a six-class orientation, and their class names."""
    idx = np.flatnonzero((np.asarray(ds.labels) == "wheelchair") & (np.asarray(ds.orient6) >= 0))
    names = np.asarray(SIX_CLASS.labels)[np.asarray(ds.orient6)[idx]]
    return [ds.points[i] for i in idx], names


def validation_confusion(ev: Evaluation, labels: Sequence[str]) -> dict[str, Any]:
    """Out-of-fold confusion as counts ``[true, pred]`` and as ``P(pred z | true i)`` ``[z, i]``."""
    from sklearn.metrics import confusion_matrix

    counts = confusion_matrix(ev.y_train, ev.oof_pred, labels=list(labels))
    tot = counts.sum(axis=1, keepdims=True)
    # Rows of classes never seen in validation get a uniform column, so the table stays stochastic.
    rowp = np.where(tot > 0, counts / np.maximum(tot, 1), 1.0 / len(labels))
    return {"labels": list(labels), "counts_true_pred": counts.tolist(),
            "P_pred_given_true": rowp.T.tolist(), "source": "4-fold out-of-fold validation"}


def _match_legs(segs: list[Segment], legs: NDArray[np.float64], radius: float) -> NDArray[np.bool_]:
    from scipy.spatial import cKDTree

    if legs.shape[0] == 0:
        return np.zeros(len(segs), dtype=bool)
    d, _ = cKDTree(legs[:, :2]).query(np.array([s.centroid for s in segs]))
    return np.asarray(d < radius)


def leg_dataset(
    root: str | Path | None = None, segmenter: Segmenter | None = None, match_radius: float = 0.1,
    progress: bool = False,
) -> tuple[list[Segment], NDArray[np.str_], NDArray[np.int64]]:
    """Leg clusters from the leg_tracker training bags.

    Positives: clusters of ``/training_scan`` whose centroid lies within
    ``match_radius`` of a ``/leg_cluster_positions`` pose of the same message
    index (the two topics are published in lock-step; their stamps differ).
    Other clusters of positive bags are unlabelled and left out. Negatives:
    every cluster of the three scanners of ``negative_2.bag``.

    Returns
    -------
    clusters, labels ("leg" / "other"), scan_id (a running scan number)
    """
    from tqdm.auto import tqdm

    from perception.io import read_pose_arrays, read_scans

    d = Path(root) if root is not None else DATA_DIR / "leg_tracker" / "training_scans"
    seg = segmenter or Segmenter(**LEG_SEGMENTER)  # type: ignore[arg-type]
    clusters: list[Segment] = []
    labels: list[str] = []
    scan_id: list[int] = []
    k = 0
    for f in tqdm(sorted(d.glob("positive_*.bag")), desc="positive bags", disable=not progress):
        scans = read_scans(f, "/training_scan")
        poses = read_pose_arrays(f, "/leg_cluster_positions")
        for scan, (_, legs) in zip(scans, poses, strict=False):
            segs = seg.segment(scan)
            if segs:
                hit = _match_legs(segs, legs, match_radius)
                for s in (s for s, h in zip(segs, hit, strict=True) if h):
                    clusters.append(s)
                    labels.append("leg")
                    scan_id.append(k)
            k += 1
    for topic in ("/left_scan", "/rear_scan", "/right_scan"):
        for scan in read_scans(d / "negative_2.bag", topic):
            for s in seg.segment(scan):
                clusters.append(s)
                labels.append("other")
                scan_id.append(k)
            k += 1
    return clusters, np.asarray(labels), np.asarray(scan_id, dtype=np.int64)


def train_default_models(
    out_dir: str | Path | None = None, seed: int = 0, progress: bool = True,
    data_cache: str | Path = "data_cache",
) -> dict[str, Any]:
    """Train and save the default wheelchair (and, with the real data present, leg) detectors.

    Parameters
    ----------
    out_dir : str or Path, optional
        Folder for the model files; ``perception/models`` by default.
    seed : int
        Seeds the dataset, the splits and the models.
    progress : bool
        tqdm bars.
    data_cache : str or Path
        Where the simulated dataset is cached.

    Returns
    -------
    dict
        Summary metrics (also stored in the model metadata).
    """
    from perception.datasets import DatasetConfig, load_or_generate
    from perception.pipeline import MODELS_DIR, LaserDetector

    out = Path(out_dir) if out_dir is not None else MODELS_DIR
    cfg = DatasetConfig()
    ds = load_or_generate(cfg, seed=seed, cache_dir=data_cache, progress=progress)
    y = detection_labels(ds.labels, "wheelchair")
    det, dev = fit_evaluate(lambda: default_forest(seed), default_detector_extractor(),
                            ds.points, y, 0.10, seed, "isotonic", progress=progress,
                            desc="wheelchair detector")
    oc, oy = orientation_subset(ds)
    ori, oev = fit_evaluate(lambda: OrientationMLP(random_state=seed),
                            default_orientation_extractor(), oc, oy, 0.15, seed, "temperature",
                            progress=progress, desc="orientation")
    summary: dict[str, Any] = {
        "detector_cv_accuracy": [float(a) for a in dev.fold_accuracy],
        "detector_test_accuracy": dev.test_accuracy,
        "orientation_cv_accuracy": [float(a) for a in oev.fold_accuracy],
        "orientation_test_accuracy": oev.test_accuracy,
    }
    det.metadata = {"trained_on": "simulated rooms, DatasetConfig()", "seed": seed,
                    "metrics": {k: v for k, v in summary.items() if k.startswith("detector")}}
    ori.metadata = {"trained_on": "simulated rooms, DatasetConfig()", "seed": seed,
                    "validation_confusion": validation_confusion(oev, SIX_CLASS.labels),
                    "metrics": {k: v for k, v in summary.items() if k.startswith("orient")}}
    LaserDetector(Segmenter(**WHEELCHAIR_SEGMENTER), det, ori,  # type: ignore[arg-type]
                  target="wheelchair").save(out, "wheelchair")
    if (DATA_DIR / "leg_tracker" / "training_scans").is_dir():
        legs, ly, _ = leg_dataset(progress=progress)
        leg, lev = fit_evaluate(
            lambda: RandomForestDetector(100, min_samples_leaf=2, class_weight="balanced",
                                         random_state=seed, n_jobs=2),
            FeatureExtractor(None, True), legs, ly, 0.10, seed, "isotonic", progress=progress,
            desc="leg detector")
        summary["leg_test_accuracy"] = lev.test_accuracy
        leg.metadata = {"trained_on": "leg_tracker training_scans", "seed": seed}
        LaserDetector(Segmenter(**LEG_SEGMENTER), leg, None, target="leg",  # type: ignore[arg-type]
                      threshold=0.5).save(out, "leg")
    return summary

