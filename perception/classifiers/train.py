"""Training of the shipped default models and the leg detector on the real leg_tracker bags.

``train_default_models(out_dir, seed)`` (called by ``wheelsense train``) builds:

* the wheelchair detector -- a compact random forest (100 trees of depth <= 16,
  leaves of at least 2 samples) on the geometric features plus a 20x20 bearing-normalised
  raster, isotonic-calibrated on 4-fold out-of-fold predictions;
* the six-class orientation net -- the paper's ANN^Orientation (200 ReLU, L2) on
  the geometric features plus a 16x16 bearing-normalised raster,
  temperature-calibrated; its confusion matrix on the validation (out-of-fold)
  predictions is stored in the model metadata for the tracker;
* both with the test split and the 4 CV folds grouped by trial, so calibration
  and validation confusion describe trials the model has not seen;
* the leg detector (``target="leg"``) from ``../shared/data/leg_tracker`` when
  the folder is there (:func:`perception.classifiers.legs.train_leg_detector`:
  geometric + scan-context features, splits grouped by time block, threshold at
  the best F1 on validation data).

The wheelchair segmenter is first chosen by :func:`tune_segmenter` on a TUNING
split (a ``room_b`` run with its own seed, not part of any reported dataset);
the same split gives the centre offset and spread of the detections
(:func:`centre_statistics`). Data: the simulated rooms dataset
(:class:`perception.datasets.DatasetConfig` with the tuned segmenter), generated
or read from ``data_cache/``.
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
    "default_orientation_model",
    "leg_forest",
    "detection_labels",
    "orientation_subset",
    "validation_confusion",
    "leg_dataset",
    "best_f1_threshold",
    "tuning_frames",
    "segmentation_score",
    "tune_segmenter",
    "centre_statistics",
    "train_default_models",
]

#: The shared real-data folder, ``../shared/data`` beside the repository.
DATA_DIR = Path(__file__).resolve().parents[3] / "shared" / "data"

#: Segmenter of the leg detector: no wall removal (a 12-point window of a leg arc at
#: 0.35 deg is nearly straight), DBSCAN at leg_tracker's 0.13 m cluster distance.
LEG_SEGMENTER = {"eps": 0.13, "min_samples": 3, "remove_walls": False, "max_range": 10.0}


def default_detector_extractor() -> FeatureExtractor:
    """Geometric features + 20x20 bearing-normalised raster (99 % extent quantile)."""
    return FeatureExtractor(Rasteriser(20, rotate_to_bearing=True, extent_quantile=0.99), True)


def default_orientation_extractor() -> FeatureExtractor:
    """Geometric features + 16x16 bearing-normalised raster of the chair clusters.

    On the rooms data 16x16 scored as well as 24x24 and 32x32 (91 % on one
    split) at a fraction of the training time.
    """
    return FeatureExtractor(Rasteriser(16, rotate_to_bearing=True, extent_quantile=1.0), True)


def default_orientation_model(seed: int) -> OrientationMLP:
    """The paper's ANN^Orientation (200 ReLU, L2 1e-3), 100 Adam epochs."""
    return OrientationMLP(max_iter=100, random_state=seed)


def default_forest(seed: int) -> RandomForestDetector:
    """The compact shipped forest: 100 trees of depth <= 16, leaves of >= 2 samples.

    Depth 16 keeps the evaluator to 16 numpy steps per scan; on the rooms data it
    scored within 0.1 % of unlimited depth (41 levels).
    """
    return RandomForestDetector(n_estimators=100, max_depth=16, min_samples_leaf=2,
                                random_state=seed, n_jobs=2)


def leg_forest(seed: int) -> RandomForestDetector:
    """The shipped leg forest: 100 trees, leaves of >= 5 samples, balanced class weights."""
    return RandomForestDetector(100, min_samples_leaf=5, class_weight="balanced",
                                random_state=seed, n_jobs=2)


def detection_labels(labels: NDArray[Any], target: str) -> NDArray[np.str_]:
    """``target`` where the label is ``target``, else ``"other"``."""
    return np.where(np.asarray(labels) == target, target, "other").astype(str)


def orientation_subset(ds: Any) -> tuple[list[NDArray[np.float64]], NDArray[np.str_]]:
    """Wheelchair clusters with a six-class orientation, and their class names."""
    idx = np.flatnonzero((np.asarray(ds.labels) == "wheelchair") & (np.asarray(ds.orient6) >= 0))
    names = np.asarray(SIX_CLASS.labels)[np.asarray(ds.orient6)[idx]]
    return [ds.points[i] for i in idx], names


def validation_confusion(ev: Evaluation, labels: Sequence[str],
                         source: str = "4-fold out-of-fold validation") -> dict[str, Any]:
    """Out-of-fold confusion as counts ``[true, pred]`` and as ``P(pred z | true i)`` ``[z, i]``."""
    from sklearn.metrics import confusion_matrix

    counts = confusion_matrix(ev.y_train, ev.oof_pred, labels=list(labels))
    tot = counts.sum(axis=1, keepdims=True)
    # Rows of classes never seen in validation get a uniform column, so the table stays stochastic.
    rowp = np.where(tot > 0, counts / np.maximum(tot, 1), 1.0 / len(labels))
    return {"labels": list(labels), "counts_true_pred": counts.tolist(),
            "P_pred_given_true": rowp.T.tolist(), "source": source}


def best_f1_threshold(proba: NDArray[np.float64], positive: NDArray[np.bool_], col: int) -> float:
    """Threshold on ``proba[:, col]`` with the highest F1 for ``positive`` (validation data)."""
    from sklearn.metrics import precision_recall_curve

    p, r, t = precision_recall_curve(positive, proba[:, col])
    f1 = 2 * p * r / np.maximum(p + r, 1e-12)
    return float(t[int(np.argmax(f1[:-1]))])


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


def tuning_frames(seed: int = 7, duration: float = 40.0) -> list[Any]:
    """The TUNING split: ``room_b`` simulated with its own route and a seed the datasets do not use.

    The reported numbers come from :mod:`perception.datasets` trials, so nothing
    tuned here is fitted on a reported set.
    """
    from perception.simulation import Simulation, load_scenario

    return list(Simulation(load_scenario("room_b"), rng=seed).run(duration=duration))


def segmentation_score(frames: Sequence[Any], segmenter: Segmenter, cls: str = "wheelchair",
                       min_beams: int = 5) -> float:
    r"""Mean best intersection-over-union of the objects of ``cls`` with one cluster.

    For each object seen by at least ``min_beams`` valid beams :math:`B` (the
    simulator's ``beam_owner``), the score is :math:`\max_S |S \cap B| / |S \cup B|`
    over the clusters :math:`S` (as beam sets), 0 when no cluster overlaps.
    """
    scores = []
    for fr in frames:
        segs = segmenter.segment(fr.scan)
        owner = np.asarray(fr.beam_owner)
        for o in fr.objects:
            if o.cls != cls:
                continue
            beams = np.flatnonzero((owner == o.id) & fr.scan.valid)
            if beams.size < min_beams:
                continue
            best = 0.0
            for s in segs:
                inter = int(np.isin(s.beam_indices, beams).sum())
                if inter:
                    best = max(best, inter / (beams.size + s.n_points - inter))
            scores.append(best)
    return float(np.mean(scores)) if scores else 0.0


def tune_segmenter(
    frames: Sequence[Any] | None = None, progress: bool = False
) -> tuple[dict[str, Any], list[tuple[dict[str, Any], float]]]:
    """Grid search of the segmenter on the tuning split, by :func:`segmentation_score`.

    Grid: eps in {0.2, 0.25, 0.3, 0.35, 0.4, 0.5} m, min_samples in {2, 3},
    line_residual in {0.01, 0.02} m with walls removed, and no wall removal.
    Ties go to the earlier grid point (smaller eps).

    Returns
    -------
    best : dict
        Keyword arguments of :class:`Segmenter` (with ``max_range`` 5 m).
    table : list of (params, score)
    """
    from tqdm.auto import tqdm

    fr = list(frames) if frames is not None else tuning_frames()
    grid = []
    for eps in (0.2, 0.25, 0.3, 0.35, 0.4, 0.5):
        for ms in (2, 3):
            for walls, res in ((True, 0.01), (True, 0.02), (False, 0.01)):
                grid.append({"eps": eps, "min_samples": ms, "remove_walls": walls,
                             "line_residual": res, "max_range": 5.0})
    table = [(g, segmentation_score(fr, Segmenter(**g))) for g in tqdm(grid, disable=not progress)]
    best = max(table, key=lambda t: t[1])[0]
    return best, table


def centre_statistics(frames: Sequence[Any], segmenter: Segmenter,
                      cls: str = "wheelchair") -> tuple[float, tuple[float, float]]:
    r"""Mean offset of the true centre behind the cluster centroid, and the residual spread.

    For each object whose best cluster (as in :func:`segmentation_score`) has an
    IoU of at least 0.5, with true
    centre :math:`c` and cluster centroid :math:`\bar p` at bearing unit vector
    :math:`u`, the radial error is :math:`e_r = (c - \bar p)\cdot u` and the
    tangential one :math:`e_t = (c - \bar p)\cdot u^\perp`. Returns
    :math:`d = \operatorname{mean}(e_r)` and :math:`(\operatorname{sd}(e_r), \operatorname{rms}(e_t))`.
    """
    er, et = [], []
    for fr in frames:
        segs = segmenter.segment(fr.scan)
        owner = np.asarray(fr.beam_owner)
        for o in fr.objects:
            if o.cls != cls:
                continue
            beams = np.flatnonzero((owner == o.id) & fr.scan.valid)
            if beams.size < 5:
                continue
            best, seg = 0.0, None
            for s in segs:
                inter = int(np.isin(s.beam_indices, beams).sum())
                iou = inter / (beams.size + s.n_points - inter)
                if iou > best:
                    best, seg = iou, s
            if seg is not None and best >= 0.5:
                c = fr.to_sensor(np.array([o.x, o.y]))[0]
                p = seg.centroid
                u = p / np.linalg.norm(p)
                d = c - p
                er.append(float(d @ u))
                et.append(float(d @ np.array([-u[1], u[0]])))
    if not er:
        return 0.0, (0.1, 0.05)
    r = np.asarray(er)
    t = np.asarray(et)
    return float(r.mean()), (float(max(r.std(), 1e-3)), float(max(np.sqrt(np.mean(t**2)), 1e-3)))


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
    frames = tuning_frames(seed + 7)
    seg_params, _ = tune_segmenter(frames, progress=progress)
    segmenter = Segmenter(**seg_params)
    offset, sigma = centre_statistics(frames, segmenter)
    cfg = DatasetConfig(segmenter={k: seg_params[k] for k in sorted(seg_params)})
    ds = load_or_generate(cfg, seed=seed, cache_dir=data_cache, progress=progress)
    y = detection_labels(ds.labels, "wheelchair")
    # Splits grouped by trial: the calibration and the validation confusion then describe
    # unseen trials, not neighbouring frames of the training ones (docs/detection.md).
    det, dev = fit_evaluate(lambda: default_forest(seed), default_detector_extractor(),
                            ds.points, y, 0.10, seed, "isotonic", progress=progress,
                            desc="wheelchair detector", groups=ds.trial)
    oc, oy = orientation_subset(ds)
    otrial = np.asarray(ds.trial)[(np.asarray(ds.labels) == "wheelchair")
                                  & (np.asarray(ds.orient6) >= 0)]
    ori, oev = fit_evaluate(lambda: default_orientation_model(seed),
                            default_orientation_extractor(), oc, oy, 0.15, seed, "temperature",
                            progress=progress, desc="orientation", groups=otrial)
    summary: dict[str, Any] = {
        "segmenter": seg_params, "centre_offset": offset, "centre_sigma": list(sigma),
        "detector_cv_accuracy": [float(a) for a in dev.fold_accuracy],
        "detector_test_accuracy": dev.test_accuracy,
        "orientation_cv_accuracy": [float(a) for a in oev.fold_accuracy],
        "orientation_test_accuracy": oev.test_accuracy,
    }
    det.metadata = {"trained_on": "simulated rooms, DatasetConfig(segmenter=tuned)", "seed": seed,
                    "metrics": {k: v for k, v in summary.items() if k.startswith("detector")}}
    ori.metadata = {"trained_on": "simulated rooms, DatasetConfig(segmenter=tuned)", "seed": seed,
                    "validation_confusion": validation_confusion(
                        oev, SIX_CLASS.labels, "4-fold out-of-fold validation, grouped by trial"),
                    "metrics": {k: v for k, v in summary.items() if k.startswith("orient")}}
    LaserDetector(segmenter, det, ori, target="wheelchair", centre_offset=offset,
                  centre_sigma=sigma).save(out, "wheelchair")
    if (DATA_DIR / "leg_tracker" / "training_scans").is_dir():
        from perception.classifiers.legs import train_leg_detector

        lev = train_leg_detector(out, seed, progress=progress)
        summary["leg_test_f1"] = lev.f1_test
        summary["leg_threshold"] = lev.threshold
    return summary

