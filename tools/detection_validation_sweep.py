"""Validation-fold sweep of the paper tables' "ours" detector and orientation net (rooms seed 0).

Run: ``OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python tools/detection_validation_sweep.py
{detection,orientation} [--grouped] [NAME ...]`` prints one Markdown row per configuration
(all of :data:`DETECTION` / :data:`ORIENTATION` without names). ``--test NAME`` scores one
configuration, chosen beforehand on the folds, once on the held-out test split instead.
``detection-datasets [--epochs E]`` trains the shipped forest, an MLP (200) and their mean on
the shipped training data and scores them on the three validation datasets.
``orientation --tta`` adds mirror test-time augmentation rows scored from the same fold fits
(:func:`mirror_tta`); ``--mirror-train`` fits each fold on its clusters and their mirror
images. ``orientation-datasets`` scores the shipped orientation model plain and with mirror
TTA on the validation datasets and times TTA's extra cost. ``compare-datasets --baseline DIR``
scores the shipped wheelchair pipeline and the one saved in ``DIR`` (e.g. older models
extracted with ``git show``) on the validation datasets.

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
import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation.errors import ValidationError
from estimation.orientation import SIX_CLASS, OrientationScheme
from perception.classifiers.base import ClassifierBase
from perception.classifiers.ensemble import MeanEnsembleDetector
from perception.classifiers.evaluation import fit_evaluate, tpr_at_precision
from perception.classifiers.forest import RandomForestDetector
from perception.classifiers.gbdt import GradientBoostingDetector
from perception.classifiers.mlp import MLPDetector, OrientationMLP
from perception.classifiers.train import (
    default_detector_extractor,
    default_orientation_extractor,
    detection_labels,
    mirror_alpha,
    mirror_clusters,
    orientation_rows,
    orientation_subset,
    scan_ids,
    segmenter_config,
)
from perception.features import FeatureExtractor, Rasteriser

Maker = Callable[[], ClassifierBase]


def _mean(makers: Sequence[Maker], weights: Sequence[float] | None = None) -> Maker:
    """A fresh :class:`MeanEnsembleDetector` of fresh members (weights: equal when None)."""
    return lambda: MeanEnsembleDetector(tuple(m() for m in makers), weights)


def _rf(**kw: Any) -> Maker:
    base = {"n_estimators": 100, "max_depth": 16, "min_samples_leaf": 2, "random_state": 0, "n_jobs": 1}
    return partial(RandomForestDetector, **{**base, **kw})


def _gb(**kw: Any) -> Maker:
    return partial(GradientBoostingDetector, **{"max_iter": 300, "random_state": 0, **kw})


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
    "gradient boosting 300": _gb(),
    "gradient boosting 600, rate 0.05": _gb(max_iter=600, learning_rate=0.05),
    "MLP (200) + gradient boosting 300, mean": _mean((_mlp_det, _gb())),
    "forest + MLP (200) + gradient boosting 300, mean": _mean((_rf(), _mlp_det, _gb())),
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
    "gradient boosting 300": (default_orientation_extractor, _gb()),
    "gradient boosting 300 + MLP, mean": (default_orientation_extractor, _mean((_gb(), _mlp()))),
    "gradient boosting 300 + forest 500 + MLP, mean": (
        default_orientation_extractor,
        _mean((_gb(), _rf(n_estimators=500, max_depth=None, min_samples_leaf=1), _mlp()))),
}


def _out_of_fold(make: Maker, x: Any, y: NDArray[Any], groups: NDArray[Any] | None,
                 seed: int = 0, x_mirror: NDArray[Any] | None = None, y_mirror: NDArray[Any] | None = None,
                 ) -> tuple[NDArray[Any], NDArray[np.float64], NDArray[np.float64] | None]:
    """Out-of-fold probabilities (N, C) over ``classes``, and those of ``x_mirror`` from the same fits.

    With ``y_mirror`` (the labels of ``x_mirror``) each fold is fitted on its rows and their
    mirror images, as the shipped models are trained.
    """
    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold

    classes = np.unique(y)
    out = np.zeros((y.size, classes.size))
    out_m = None if x_mirror is None else np.zeros_like(out)
    folds = (StratifiedKFold(4, shuffle=True, random_state=seed).split(np.zeros(y.size), y) if groups is None
             else StratifiedGroupKFold(4, shuffle=True, random_state=seed).split(np.zeros(y.size), y, groups))
    for a, b in folds:
        if x_mirror is None or y_mirror is None:
            m = make().fit(x[a], y[a])
        else:
            m = make().fit(np.vstack([x[a], x_mirror[a]]), np.concatenate([y[a], y_mirror[a]]))
        cols = np.ix_(b, np.searchsorted(classes, m.classes_))
        out[cols] = m.predict_proba(x[b])
        if x_mirror is not None and out_m is not None:
            out_m[cols] = m.predict_proba(x_mirror[b])
    return classes, out, out_m


def mirror_class_permutation(
    labels: Sequence[str] | NDArray[np.str_], scheme: OrientationScheme = SIX_CLASS,
) -> NDArray[np.intp]:
    r"""Column permutation :math:`m` that mirroring induces on the orientation classes ``labels``.

    ``perm[i]`` is the position in ``labels`` of the class of
    :func:`~perception.classifiers.train.mirror_alpha` applied to the centre of
    ``labels[i]``: :math:`m(i) = c(-\theta_i)` with :math:`c` the scheme's
    :meth:`~estimation.orientation.OrientationScheme.classify`.

    Parameters
    ----------
    labels : sequence of str, length C
        Class names in column order (e.g. a model's ``classes_``).
    scheme : OrientationScheme
        The scheme that gives the class centres.

    Returns
    -------
    ndarray of int, shape (C,)

    Raises
    ------
    ValidationError
        When a mirrored centre falls in no class of ``labels``.
    """
    names = [str(n) for n in labels]
    k = scheme.classify(mirror_alpha(scheme.centres[[scheme.index(n) for n in names]]))
    mirrored = [scheme.labels[i] if i >= 0 else None for i in k]
    missing = [n for n, m in zip(names, mirrored, strict=True) if m not in names]
    if missing:
        raise ValidationError(f"labels: the mirror images of {missing} are not among {names}")
    return np.array([names.index(str(m)) for m in mirrored], dtype=np.intp)


def mirror_tta(p: NDArray[np.float64], p_mirror: NDArray[np.float64], perm: NDArray[np.intp]) -> NDArray[np.float64]:
    r"""Mirror test-time average :math:`\tfrac12 [P(c \mid x) + P(m(c) \mid m(x))]`, shape (N, C).

    ``p`` and ``p_mirror`` (N, C) are the probabilities of the clusters and of their
    mirror images, ``perm`` (C,) is :func:`mirror_class_permutation` of their columns.
    """
    return 0.5 * (p + p_mirror[:, perm])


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


def _pipeline_chairs(pipe: Any, ds: Any, raw: NDArray[np.float64] | None = None,
                     ) -> tuple[list[NDArray[np.float64]], NDArray[np.str_], NDArray[np.intp]]:
    """The oriented wheelchair clusters of ``ds`` as the pipeline ``pipe`` hands them to its orientation model.

    Each cluster of :func:`~perception.classifiers.train.orientation_rows` merged with the
    clusters the pipeline's detector accepts (calibrated probability >= its threshold) within
    ``NEIGHBOUR_RADIUS``, as ``train_default_models`` builds its orientation validation set.
    ``raw`` (M, C) may pass the detector model's uncalibrated probabilities of every cluster,
    already computed. Returns the merged chairs (K,), their six-class labels (K,) and their
    rows in ``ds`` (K,).
    """
    from perception.classifiers.train import NEIGHBOUR_RADIUS
    from perception.features import merge_neighbours

    clf = pipe.detector
    pts, sc = list(ds.points), scan_ids(ds)
    prob = (clf.predict_proba(pts, context=np.asarray(ds.scan_context), scans=sc) if raw is None
            else clf.calibrator.transform(raw))
    accepted = prob[:, list(clf.classes_).index("wheelchair")] >= pipe.threshold
    merged = merge_neighbours(pts, accepted, sc, NEIGHBOUR_RADIUS)
    rows = orientation_rows(ds)
    return [merged[i] for i in rows], np.asarray(SIX_CLASS.labels)[np.asarray(ds.orient6)[rows]], rows


def _orientation_datasets(seg: dict[str, Any], cache: str, repeats: int = 2000) -> None:
    """The SHIPPED orientation model, plain and with mirror TTA, on the validation datasets; TTA's extra cost.

    Inputs are built as ``train_default_models`` builds its orientation validation set:
    the wheelchair clusters with a six-class orientation, each merged with the clusters
    the shipped detector accepts (calibrated probability >= the shipped threshold)
    within ``NEIGHBOUR_RADIUS``. Probabilities are the calibrated ones the pipeline
    uses (temperature scaling keeps the plain argmax). The latency rows time, per
    scan of ``k`` chairs, the shipped model's ``predict_proba`` (features and net) and
    the extra work of TTA (:func:`mirror_clusters`, features and net again) and both
    in one call, median of ``repeats`` calls on one core.
    """
    from perception.classifiers.train import VALIDATION_SEEDS, training_config
    from perception.datasets import load_or_generate
    from perception.pipeline import LaserDetector

    shipped = LaserDetector.default()
    ori = shipped.orientation_model
    assert ori is not None
    perm = mirror_class_permutation(ori.classes_)
    print("| validation set | orientation | accuracy | within 4 m | 2-4 m | < 8 points |\n|---|---|---|---|---|---|")
    chairs: list[NDArray[np.float64]] = []
    for kind, seed in VALIDATION_SEEDS.items():
        ds = load_or_generate(training_config(kind, seg), seed=seed, cache_dir=cache, progress=False)
        x, y, rows = _pipeline_chairs(shipped, ds)
        chairs += x
        p, pm = ori.predict_proba(x), ori.predict_proba(mirror_clusters(x))
        ok = ori.classes_[np.argmax(p, axis=1)] == y
        ok_t = ori.classes_[np.argmax(mirror_tta(p, pm, perm), axis=1)] == y
        r, small = np.asarray(ds.ranges)[rows], ds.n_points[rows] < 8
        for label, o, note in (
                ("shipped", ok, ""),
                ("shipped, mirror TTA", ok_t,
                 f" (TTA fixes {np.sum(ok_t & ~ok)}, breaks {np.sum(ok & ~ok_t)} of {ok.size})"),
                ("shipped, mirror image alone", ori.classes_[np.argmax(pm[:, perm], axis=1)] == y, "")):
            print(f"| {kind} {seed} | {label} | {o.mean():.1%}{note} | {o[r < 4].mean():.1%} | "
                  f"{o[(r >= 2) & (r < 4)].mean():.1%} | {o[small].mean():.1%} |", flush=True)
    print("\n| chairs per scan | predict_proba ms | TTA extra ms (mirror + features + net) | mirror alone ms | "
          "plain and mirrored in one call ms |\n|---|---|---|---|---|")
    gen = np.random.default_rng(0)
    for k in (1, 3):
        batch = [chairs[i] for i in gen.choice(len(chairs), k, replace=False)]
        t_plain, t_extra, t_mirror, t_one = [], [], [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            ori.predict_proba(batch)
            t1 = time.perf_counter()
            ori.predict_proba(mirror_clusters(batch))
            t2 = time.perf_counter()
            mirror_clusters(batch)
            t3 = time.perf_counter()
            ori.predict_proba(batch + mirror_clusters(batch))
            t4 = time.perf_counter()
            t_one.append(t4 - t3)
            t_plain.append(t1 - t0)
            t_extra.append(t2 - t1)
            t_mirror.append(t3 - t2)
        print(f"| {k} | {1e3 * np.median(t_plain):.3f} | {1e3 * np.median(t_extra):.3f} | "
              f"{1e3 * np.median(t_mirror):.3f} | {1e3 * np.median(t_one):.3f} |", flush=True)


def _compare_datasets(seg: dict[str, Any], cache: str, baseline: str) -> None:
    """The shipped wheelchair pipeline against another one (``baseline``, a models folder) on the validation datasets.

    Detection: each detector's raw (uncalibrated) wheelchair probability on every cluster
    (TPR and precision at 0.5, average precision, TPR at precision >= 0.97, TPR of clusters
    under 8 points). Orientation: each pipeline as it runs -- the chair clusters with a
    six-class orientation, merged with the clusters its own detector accepts (calibrated
    probability >= its threshold) within ``NEIGHBOUR_RADIUS``, then its orientation model's
    most probable class. The shipped calibrators were fitted on these datasets; none of the
    columns depends on them (raw scores; argmax, which temperature scaling keeps).
    """
    from sklearn.metrics import average_precision_score

    from perception.classifiers.train import VALIDATION_SEEDS, training_config
    from perception.datasets import load_or_generate
    from perception.pipeline import LaserDetector

    pipes = {"shipped": LaserDetector.default(), f"`{baseline}`": LaserDetector.load(baseline)}
    det_rows, ori_rows, pooled = [], [], {k: [] for k in pipes}
    for kind, seed in VALIDATION_SEEDS.items():
        ds = load_or_generate(training_config(kind, seg), seed=seed, cache_dir=cache, progress=False)
        pts, sc, ctx = list(ds.points), scan_ids(ds), np.asarray(ds.scan_context)
        pos, small = np.asarray(ds.labels) == "wheelchair", ds.n_points < 8
        for name, pipe in pipes.items():
            clf = pipe.detector
            raw_all = clf.model.predict_proba(clf.features(pts, context=ctx, scans=sc))
            raw = raw_all[:, list(clf.classes_).index("wheelchair")]
            a = raw >= 0.5
            det_rows.append(f"| {kind} {seed} | {name} | {a[pos].mean():.1%} | {pos[a].mean():.3f} | "
                            f"{average_precision_score(pos, raw):.4f} | {tpr_at_precision(pos, raw):.1%} | "
                            f"{a[pos & small].mean():.1%} |")
            chairs, y6, rows = _pipeline_chairs(pipe, ds, raw_all)
            r = np.asarray(ds.ranges)[rows]
            ori = pipe.orientation_model
            assert ori is not None
            ok = ori.classes_[np.argmax(ori.predict_proba(chairs), axis=1)] == y6
            pooled[name].append(ok)
            ori_rows.append(f"| {kind} {seed} | {name} | {ok.mean():.1%} | {ok[r < 4].mean():.1%} | "
                            f"{ok[ds.n_points[rows] < 8].mean():.1%} |")
            print(det_rows[-1], ori_rows[-1], flush=True)
    print("\n| validation set | pipeline | TPR @ 0.5 (raw) | precision @ 0.5 | AP | TPR @ precision >= 0.97 | "
          "TPR, < 8 points |\n|---|---|---|---|---|---|---|")
    print("\n".join(det_rows))
    print("\n| validation set | pipeline | orientation | within 4 m | < 8 points |\n|---|---|---|---|---|")
    print("\n".join(ori_rows))
    print("\n" + ", ".join(f"{k} pooled {np.concatenate(v).mean():.1%}" for k, v in pooled.items()))


def main(argv: list[str] | None = None) -> None:
    """Print the sweep rows (or the test-split scores of one configuration)."""
    from perception.classifiers.paper_tables import strata_tables
    from perception.datasets import DatasetConfig, load_or_generate

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("task", choices=("detection", "orientation", "detection-datasets", "orientation-datasets",
                                     "compare-datasets"))
    ap.add_argument("--baseline", help="compare-datasets: the models folder to compare the shipped pipeline with")
    ap.add_argument("--epochs", type=int, default=10, help="MLP epochs for detection-datasets")
    ap.add_argument("names", nargs="*")
    ap.add_argument("--grouped", action="store_true", help="trial-grouped folds")
    ap.add_argument("--tta", action="store_true",
                    help="orientation: also score mirror test-time augmentation from the same fold fits")
    ap.add_argument("--mirror-train", action="store_true",
                    help="orientation: fit each fold on its clusters and their mirror images (labels mirrored)")
    ap.add_argument("--test", help="score this configuration once on the test split")
    ap.add_argument("--cache", default="data_cache")
    a = ap.parse_intermixed_args(argv)
    seg = segmenter_config()
    if a.task == "detection-datasets":
        _validation_datasets(seg, a.epochs, a.cache)
        return
    if a.task == "orientation-datasets":
        _orientation_datasets(seg, a.cache)
        return
    if a.task == "compare-datasets":
        if not a.baseline:
            raise SystemExit("compare-datasets needs --baseline DIR (a folder with wheelchair_pipeline.json)")
        _compare_datasets(seg, a.cache, a.baseline)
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
            cls, p, _ = _out_of_fold(DETECTION[name], x, y[tr], trial[tr] if a.grouped else None)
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
        # The mirror images serve TTA and, with --mirror-train (which implies the TTA rows), training.
        xm = ext.transform(mirror_clusters([moc[i] for i in tr])) if a.tta or a.mirror_train else None
        t0 = time.perf_counter()
        if a.mirror_train:
            name = f"{name}, trained with mirror copies"
        ym = np.asarray(SIX_CLASS.labels)[mirror_class_permutation(SIX_CLASS.labels)[
            [SIX_CLASS.index(c) for c in moy[tr]]]] if a.mirror_train else None
        cls, p, pm = _out_of_fold(make, x, moy[tr], trial[rows] if a.grouped else None, x_mirror=xm, y_mirror=ym)
        fit_s = time.perf_counter() - t0
        r, small = rng[rows], npts[rows] < 8
        ok = cls[np.argmax(p, axis=1)] == moy[tr]
        scored = [(name, ok, "")]
        if pm is not None:
            perm = mirror_class_permutation(cls)
            ok_t = cls[np.argmax(mirror_tta(p, pm, perm), axis=1)] == moy[tr]
            scored += [(f"{name}, mirror TTA (same fits)", ok_t,
                        f" (TTA fixes {np.sum(ok_t & ~ok)}, breaks {np.sum(ok & ~ok_t)} of {ok.size})"),
                       (f"{name}, mirror image alone", cls[np.argmax(pm[:, perm], axis=1)] == moy[tr], "")]
        for label, o, note in scored:
            print(f"| {label} | {fit_s:.0f} | {o.mean():.1%}{note} | {o[r < 4].mean():.1%} | "
                  f"{o[(r >= 2) & (r < 4)].mean():.1%} | {o[small].mean():.1%} |", flush=True)


if __name__ == "__main__":
    main()
