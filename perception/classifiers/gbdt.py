r"""Gradient-boosted trees (scikit-learn's histogram boosting) with the exact flat evaluator.

Not one of the paper's Table I models. On the same features it scored best on the
validation folds for both detection and orientation; it is shipped in the orientation
model (averaged with the ANN) and as the real-data leg detector, but not as the wheelchair
detector, which scored worse per scan (``docs/detection_generalisation.md``,
"Gradient-boosted trees").

Trained by :class:`sklearn.ensemble.HistGradientBoostingClassifier`; every tree is
then stored in one :class:`~perception.classifiers.forest.FlatForest` (leaf values
as one-column rows), which does all prediction. With :math:`K` trees per boosting
iteration (1 for two classes, else one per class), baseline :math:`b_k` and leaf
value :math:`v_{m,k}(x)` of iteration :math:`m`'s tree for class :math:`k`,

.. math:: f_k(x) = b_k + \sum_{m=1}^{M} v_{m,k}(x),

summed in that order, as scikit-learn does, so :meth:`decision_function` equals
scikit-learn's bit for bit. Probabilities are :math:`P(c_1 \mid x) = \sigma(f_1(x))`
for two classes and :math:`\operatorname{softmax}_k f_k(x)` for more.

Exactness of the walk: scikit-learn compares ``x <= threshold`` in float64. Our
inputs are float32 (:func:`~perception.classifiers.base.check_X`), exact in float64,
so storing each threshold as the largest float32 not above it changes no decision
(the argument of :mod:`perception.classifiers.forest`). Missing values never reach
a tree: ``check_X`` refuses NaN, so the trees' NaN branches are not stored.

The equality holds for float32 input, which the library's features are. A float64 matrix
is cast to float32 first (as scikit-learn's random forest does, but not its histogram
boosting): a value between a threshold and its float32 rounding can then take the other
branch than in a scikit-learn model fitted and evaluated on the float64 matrix (a review
found probabilities up to 0.026 apart at such values).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation.errors import ModelFormatError, ValidationError
from perception.classifiers.base import ClassifierBase, check_X, check_y
from perception.classifiers.forest import FlatForest, _check_restored_columns, _f32_floor

__all__ = ["GradientBoostingDetector", "flatten_hist_gradient_boosting"]


def flatten_hist_gradient_boosting(model: Any) -> tuple[FlatForest, NDArray[np.float64]]:
    """The trees of a fitted ``HistGradientBoostingClassifier`` as one :class:`FlatForest`.

    Trees are stored iteration-major (tree ``m * K + k`` is iteration ``m``'s tree
    for raw column ``k``), nodes renumbered breadth-first so that the right child
    follows the left one.

    Parameters
    ----------
    model : sklearn.ensemble.HistGradientBoostingClassifier
        Fitted on numerical features only.

    Returns
    -------
    forest : FlatForest
        ``values`` has shape (L, 1): the leaf values.
    baseline : ndarray of float64, shape (K,)
        The model's baseline raw prediction.

    Raises
    ------
    ValidationError
        A categorical split (not supported by the flat walk).
    """
    feats, thrs, lefts, rows, vals, roots = [], [], [], [], [], []
    offset = n_leaves = depth = 0
    for predictors in model._predictors:
        for pred in predictors:
            nodes = pred.nodes
            if np.any(nodes["is_categorical"]):
                raise ValidationError("model: categorical splits are not supported by the flat evaluator")
            leaf_of = nodes["is_leaf"].astype(bool)
            order = [0]
            for node in order:
                if not leaf_of[node]:
                    order.extend((int(nodes["left"][node]), int(nodes["right"][node])))
            old = np.asarray(order)
            k = old.size
            new_of = np.full(nodes.size, -1, dtype=np.int64)
            new_of[old] = np.arange(k)
            leaf = leaf_of[old]
            left = np.where(leaf, np.arange(k), new_of[np.where(leaf, 0, nodes["left"][old]).astype(np.int64)])
            feats.append(np.where(leaf, 0, nodes["feature_idx"][old]).astype(np.int32))
            thr = _f32_floor(np.asarray(nodes["num_threshold"][old], dtype=np.float64))
            thr[leaf] = np.inf
            thrs.append(thr)
            lefts.append((left + offset).astype(np.int32))
            row = np.full(k, -1, dtype=np.int32)
            row[leaf] = n_leaves + np.arange(int(leaf.sum()))
            rows.append(row)
            vals.append(np.asarray(nodes["value"][old[leaf]], dtype=np.float64)[:, None])
            roots.append(offset)
            offset += k
            n_leaves += int(leaf.sum())
            depth = max(depth, int(nodes["depth"].max()))
    forest = FlatForest(np.concatenate(feats), np.concatenate(thrs), np.concatenate(lefts),
                        np.concatenate(rows), np.concatenate(vals), np.asarray(roots, dtype=np.int32), depth)
    return forest, np.asarray(model._baseline_prediction, dtype=np.float64).ravel()


class GradientBoostingDetector(ClassifierBase):
    r"""Histogram gradient-boosted trees for detection or orientation (log loss).

    Trained by :class:`sklearn.ensemble.HistGradientBoostingClassifier` with a fixed
    number of iterations (no early stopping, so no part of the training data is held
    back), then flattened (:func:`flatten_hist_gradient_boosting`). Probabilities and
    decision values equal scikit-learn's (tested).

    Parameters
    ----------
    max_iter : int
        Boosting iterations :math:`M`.
    learning_rate : float
    max_leaf_nodes : int
        Leaves per tree.
    min_samples_leaf : int
    l2_regularization : float
    random_state : int or None
        Seeds scikit-learn's feature subsampling and ties.

    Attributes
    ----------
    trees_ : FlatForest
        All trees, iteration-major, leaf values as (L, 1) rows.
    baseline_ : ndarray of float64, shape (K,)
        Baseline raw scores :math:`b_k`.
    n_iter_ : int
        Boosting iterations :math:`M` (``max_iter``: no early stopping). Set by :meth:`fit`;
        a detector read from a file (:meth:`from_state`) has none.
    """

    kind = "gradient_boosting"

    def __init__(
        self,
        max_iter: int = 300,
        learning_rate: float = 0.1,
        max_leaf_nodes: int = 31,
        min_samples_leaf: int = 20,
        l2_regularization: float = 0.0,
        random_state: int | None = None,
    ) -> None:
        self.max_iter = max_iter
        self.learning_rate = learning_rate
        self.max_leaf_nodes = max_leaf_nodes
        self.min_samples_leaf = min_samples_leaf
        self.l2_regularization = l2_regularization
        self.random_state = random_state

    def fit(self, X: Any, y: ArrayLike) -> GradientBoostingDetector:
        """Boost on ``X`` (N, F) (dense or sparse, densified) and ``y`` (N,).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Training features, cast to float32.
        y : array_like, shape (N,)
            Class labels, at least two classes.

        Returns
        -------
        GradientBoostingDetector
            ``self``, with ``trees_``, ``baseline_`` and ``n_iter_`` set.

        Raises
        ------
        ValidationError
            Invalid ``X`` or ``y`` (:func:`~perception.classifiers.base.check_X`,
            :func:`~perception.classifiers.base.check_y`).
        """
        from sklearn.ensemble import HistGradientBoostingClassifier

        x = check_X(X)
        if hasattr(x, "toarray"):
            x = x.toarray()
        yy = check_y(y, x.shape[0])
        hgb = HistGradientBoostingClassifier(
            max_iter=self.max_iter, learning_rate=self.learning_rate, max_leaf_nodes=self.max_leaf_nodes,
            min_samples_leaf=self.min_samples_leaf, l2_regularization=self.l2_regularization,
            early_stopping=False, random_state=self.random_state,
        ).fit(x, yy)
        self.classes_ = hgb.classes_
        self.n_features_in_ = int(x.shape[1])
        self.trees_, self.baseline_ = flatten_hist_gradient_boosting(hgb)
        self.n_iter_ = int(hgb.n_iter_)
        return self

    def decision_function(self, X: Any) -> NDArray[np.float64]:
        r"""Raw scores :math:`f_k(x)`, shape (N,) for two classes, else (N, K).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N,) or (N, K)
            :math:`f_k(x) = b_k + \sum_m v_{m,k}(x)`; for two classes the single score
            :math:`f_1(x)` of class ``classes_[1]``.
        """
        x = self._dense_input(X)
        raw = self.trees_.by_row_chunks(self._raw, x)  # bounded memory on large batches
        return np.asarray(raw[:, 0] if self.baseline_.size == 1 else raw)

    def _raw(self, x: NDArray[np.float32]) -> NDArray[np.float64]:
        """:math:`f_k(x)` of checked rows ``x``, shape (N, K)."""
        k = self.baseline_.size
        v = self.trees_.leaf_values(x)[:, :, 0]
        n = v.shape[1]
        acc = np.empty((v.shape[0] // k + 1, k, n))
        acc[0] = self.baseline_[:, None]
        acc[1:] = v.reshape(-1, k, n)
        # A sum over the leading axis adds the iterations one after the other, from the
        # baseline on: scikit-learn's order, so the same floats.
        return np.asarray(np.add.reduce(acc, axis=0).T)

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        r"""Class probabilities, shape (N, C): the logistic of the score, or its softmax.

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N, C)
            :math:`(1 - \sigma(f_1), \sigma(f_1))` for two classes, else
            :math:`\operatorname{softmax}_k f_k`; columns in ``classes_`` order.
        """
        from scipy.special import expit

        raw = self.decision_function(X)
        if raw.ndim == 1:
            p1 = expit(raw)
            return np.column_stack((1.0 - p1, p1))
        e = np.exp(raw - raw.max(axis=1, keepdims=True))
        return np.asarray(e / e.sum(axis=1, keepdims=True))

    def get_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """Parameters and the flat tree arrays (plus the baseline).

        Returns
        -------
        params : dict of str to object
            Hyper-parameters, classes, feature count and the trees' ``depth``.
        arrays : dict of str to ndarray
            :meth:`FlatForest.arrays` of ``trees_`` and ``baseline``, shape (K,).
        """
        self._check_fitted()
        params = self._base_state()
        params["depth"] = self.trees_.depth
        return params, {**self.trees_.arrays(), "baseline": self.baseline_}

    @classmethod
    def from_state(cls, params: dict[str, Any], arrays: dict[str, NDArray[Any]]) -> GradientBoostingDetector:
        """Rebuild from :meth:`get_state`.

        Parameters
        ----------
        params : dict of str to object
            JSON-able parameters from :meth:`get_state`.
        arrays : dict of str to ndarray
            Flat tree arrays and ``baseline`` from :meth:`get_state`.

        Returns
        -------
        GradientBoostingDetector
            A fitted detector (``n_iter_`` is not restored).

        Raises
        ------
        ModelFormatError
            A baseline that is not 1-D, whose length does not divide the number of trees or does
            not fit the classes (1 for two, else one per class), leaf values that are not one
            column, or trees testing a column beyond ``n_features_in``.
        ValidationError
            Tree arrays that :class:`FlatForest` refuses (the file loader reports it as a
            ``ModelFormatError`` naming ``params``).
        """
        model = cls(**params["hyper"])
        model._restore_base(params)
        model.trees_ = FlatForest(
            arrays["feature"], arrays["threshold"], arrays["left"],
            arrays["leaf_row"], arrays["values"], arrays["roots"], int(params["depth"]),
        )
        model.baseline_ = np.asarray(arrays["baseline"], dtype=np.float64)
        if model.baseline_.ndim != 1 or model.baseline_.size == 0:
            raise ModelFormatError(f"baseline: expected shape (K,) with K >= 1, got {model.baseline_.shape}")
        if model.trees_.n_trees % model.baseline_.size:
            raise ModelFormatError(f"baseline: {model.baseline_.size} raw columns do not divide "
                             f"{model.trees_.n_trees} trees")
        # One raw column for two classes (the logistic), else one per class.
        raw = model.baseline_.size
        model._check_restored_outputs(2 if raw == 1 else raw, f"the baseline ({raw} raw columns)")
        if model.trees_.values.shape[1] != 1:
            raise ModelFormatError(f"values: expected one leaf value per leaf, shape (L, 1), got "
                                   f"{model.trees_.values.shape}")
        _check_restored_columns(model.trees_, model.n_features_in_)
        return model
