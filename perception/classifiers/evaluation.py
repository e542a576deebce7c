r"""The paper's evaluation protocol: held-out test split, stratified K-fold CV, calibration.

:func:`fit_evaluate` does, for one model configuration (Sec. III-B/C):

1. put aside a stratified test split (10 % for detection, 15 % for orientation);
2. run stratified K = 4 fold cross-validation on the rest: four fits, each
   scored on its held-out fold -- the fold accuracies give the paper's
   "training accuracy" mean and standard deviation, and the out-of-fold
   probabilities are *validation* predictions for every training sample;
3. fit the calibrator on those out-of-fold probabilities and refit the model on
   the whole training part (scikit-learn's ``CalibratedClassifierCV(ensemble=False)``);
4. score the calibrated model once on the test split.

The feature extractor (e.g. the raster scale) is fitted on the training part only.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation.errors import ShapeError
from perception.classifiers.base import ClassifierBase
from perception.classifiers.calibration import Calibrator
from perception.classifiers.model import ClusterClassifier
from perception.features import FeatureExtractor

__all__ = ["Evaluation", "fit_evaluate", "confusion", "time_per_sample"]


@dataclass
class Evaluation:
    """Results of :func:`fit_evaluate` (arrays in the classifier's class order).

    Attributes
    ----------
    classes : ndarray, shape (C,)
    fold_accuracy : ndarray, shape (K,)
        Accuracy on each CV validation fold.
    test_accuracy : float
    oof_proba : ndarray, shape (N_train, C)
        Raw out-of-fold (validation) probabilities.
    y_train, y_test : ndarray
    test_proba : ndarray, shape (N_test, C)
        Calibrated test probabilities.
    test_proba_raw : ndarray, shape (N_test, C)
    train_index, test_index : ndarray of int
        Rows of the input used for each part.
    seconds_per_sample : float
        Calibrated prediction time per cluster on the test batch (features excluded).
    fit_seconds : float
    """

    classes: NDArray[Any]
    fold_accuracy: NDArray[np.float64]
    test_accuracy: float
    oof_proba: NDArray[np.float64]
    y_train: NDArray[Any]
    y_test: NDArray[Any]
    test_proba: NDArray[np.float64]
    test_proba_raw: NDArray[np.float64]
    train_index: NDArray[np.intp]
    test_index: NDArray[np.intp]
    seconds_per_sample: float
    fit_seconds: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def test_pred(self) -> NDArray[Any]:
        """Predicted test labels (argmax of the calibrated probabilities)."""
        return np.asarray(self.classes[np.argmax(self.test_proba, axis=1)])

    @property
    def oof_pred(self) -> NDArray[Any]:
        """Predicted validation labels."""
        return np.asarray(self.classes[np.argmax(self.oof_proba, axis=1)])


def confusion(y_true: ArrayLike, y_pred: ArrayLike, labels: Sequence[Any]) -> NDArray[np.int64]:
    """Counts ``C[i, j]`` of true ``labels[i]`` predicted as ``labels[j]`` (rows = truth)."""
    from sklearn.metrics import confusion_matrix

    return np.asarray(confusion_matrix(y_true, y_pred, labels=list(labels)), dtype=np.int64)


def time_per_sample(fn: Callable[[Any], Any], x: Any, repeats: int = 3) -> float:
    """Best-of-``repeats`` wall time of ``fn(x)`` divided by ``len(x)``, seconds."""
    n = x.shape[0] if hasattr(x, "shape") else len(x)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(x)
        best = min(best, time.perf_counter() - t0)
    return float(best / n)


def fit_evaluate(
    make_model: Callable[[], ClassifierBase],
    extractor: FeatureExtractor,
    clusters: Sequence[Any],
    y: ArrayLike,
    test_fraction: float,
    seed: int,
    calibration: str = "isotonic",
    n_splits: int = 4,
    sparse: bool = False,
    progress: bool = False,
    desc: str = "",
    groups: ArrayLike | None = None,
) -> tuple[ClusterClassifier, Evaluation]:
    """Test split, stratified K-fold CV, calibration and refit (see module docstring).

    Parameters
    ----------
    make_model : callable
        Returns a fresh unfitted classifier.
    extractor : FeatureExtractor
        Unfitted; fitted here on the training part.
    clusters : sequence of (n_i, 2) arrays or Segments, length N
    y : array_like, shape (N,)
    test_fraction : float
    seed : int
        Seeds the split and the folds.
    calibration : {"isotonic", "temperature", "none"}
    n_splits : int
    sparse : bool
        Build the training matrix sparse (raster features of many clusters).
    progress : bool
        Show a tqdm bar over the fits.
    groups : array_like, shape (N,), optional
        Group of each cluster (e.g. the trial). When given, no group is split
        between test and training or between CV folds (``StratifiedGroupKFold``;
        the test part is one of ``round(1 / test_fraction)`` folds), which the
        paper's random split does not guarantee.

    Returns
    -------
    ClusterClassifier, Evaluation
    """
    from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold, train_test_split
    from tqdm.auto import tqdm

    yy = np.asarray(y)
    if yy.shape != (len(clusters),):
        raise ShapeError(f"y: expected shape ({len(clusters)},), got {yy.shape}")
    idx = np.arange(yy.size)
    g = None if groups is None else np.asarray(groups)
    if g is None:
        tr, te = train_test_split(idx, test_size=test_fraction, stratify=yy, random_state=seed)
    else:
        if g.shape != yy.shape:
            raise ShapeError(f"groups: expected shape {yy.shape}, got {g.shape}")
        outer = StratifiedGroupKFold(n_splits=max(2, round(1 / test_fraction)), shuffle=True,
                                     random_state=seed)
        tr, te = next(outer.split(idx, yy, g))
    tr, te = np.sort(tr), np.sort(te)
    extractor.fit([clusters[i] for i in tr])
    featurise = extractor.transform_sparse if sparse else extractor.transform
    x_all = featurise(list(clusters))
    x_tr, x_te = x_all[tr], x_all[te]
    y_tr, y_te = yy[tr], yy[te]
    classes = np.unique(y_tr)
    y_tr_i = np.searchsorted(classes, y_tr)
    oof = np.zeros((tr.size, classes.size))
    accs = []
    folds: Any = (StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed)
                  if g is None else
                  StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed))
    bar = tqdm(total=n_splits + 1, desc=desc or "fit", disable=not progress, leave=False)
    t0 = time.perf_counter()
    for a, b in folds.split(np.zeros(tr.size), y_tr, None if g is None else g[tr]):
        m = make_model().fit(x_tr[a], y_tr[a])
        p = m.predict_proba(x_tr[b])
        cols = np.searchsorted(classes, m.classes_)
        oof[np.ix_(b, cols)] = p
        accs.append(float(np.mean(m.classes_[np.argmax(p, axis=1)] == y_tr[b])))
        bar.update(1)
    calib = Calibrator(calibration if classes.size == 2 or calibration != "isotonic"
                       else "temperature").fit(oof, y_tr_i)
    model = make_model().fit(x_tr, y_tr)
    fit_s = time.perf_counter() - t0
    bar.update(1)
    bar.close()
    clf = ClusterClassifier(extractor, model, calib)
    raw = model.predict_proba(x_te)
    cal = calib.transform(raw)
    x_te_dense = x_te.toarray() if hasattr(x_te, "toarray") else x_te
    sps = time_per_sample(lambda v: calib.transform(model.predict_proba(v)), x_te_dense)
    acc = float(np.mean(classes[np.argmax(cal, axis=1)] == y_te))
    ev = Evaluation(classes, np.asarray(accs), acc, oof, y_tr, y_te, cal, raw, tr, te, sps, fit_s)
    return clf, ev
