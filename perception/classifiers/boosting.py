r"""AdaBoost detector with decision stumps (paper, Table I: 300 trees of depth 1).

Trained by :class:`sklearn.ensemble.AdaBoostClassifier` (SAMME); prediction uses
the stored stumps directly. With stump votes :math:`h_m(x)` and weights
:math:`w_m`, scikit-learn's SAMME decision for K classes is

.. math:: f_k(x) = \frac{\sum_m w_m \left([h_m(x) = k] - \frac{[h_m(x) \ne k]}{K - 1}\right)}
                    {\sum_m w_m},

and the probabilities are :math:`\operatorname{softmax}(f / (K - 1))`; for two
classes the decision is :math:`d = f_1 - f_0` and
:math:`P = \operatorname{softmax}((-d/2, d/2))`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation.errors import ModelFormatError
from perception.classifiers.base import ClassifierBase, check_X, check_y
from perception.classifiers.forest import _f32_floor

__all__ = ["AdaBoostDetector"]


def _softmax(z: NDArray[np.float64]) -> NDArray[np.float64]:
    e = np.exp(z - z.max(axis=1, keepdims=True))
    return np.asarray(e / e.sum(axis=1, keepdims=True))


class AdaBoostDetector(ClassifierBase):
    """AdaBoost over decision stumps.

    Parameters
    ----------
    n_estimators : int
        Number of stumps (paper: 300).
    learning_rate : float
    random_state : int or None
    """

    kind = "adaboost"

    def __init__(
        self, n_estimators: int = 300, learning_rate: float = 1.0, random_state: int | None = None
    ) -> None:
        self.n_estimators = n_estimators
        self.learning_rate = learning_rate
        self.random_state = random_state

    def fit(self, X: Any, y: ArrayLike) -> AdaBoostDetector:
        """Boost stumps on ``X`` (N, F) and ``y`` (N,).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Training features, one row per sample.
        y : array_like, shape (N,)
            Class labels, at least two classes.

        Returns
        -------
        AdaBoostDetector
            ``self``, fitted: per stump the split feature ``feature_``, threshold
            ``threshold_`` (rounded down to float32), the classes voted left/right
            (``class_left_``, ``class_right_``) and the SAMME weights ``weights_``.
        """
        from sklearn.ensemble import AdaBoostClassifier
        from sklearn.tree import DecisionTreeClassifier

        x = check_X(X)
        yy = check_y(y, x.shape[0])
        ab = AdaBoostClassifier(
            DecisionTreeClassifier(max_depth=1), n_estimators=self.n_estimators,
            learning_rate=self.learning_rate, random_state=self.random_state,
        ).fit(x, yy)
        self.classes_ = ab.classes_
        self.n_features_in_ = int(x.shape[1])
        feat, thr, lo, hi = [], [], [], []
        for est in ab.estimators_:
            t = est.tree_
            vals = t.value[:, 0, :]
            if t.node_count == 1:
                # A stump that could not split votes for its majority class everywhere.
                feat.append(0)
                thr.append(np.inf)
                lo.append(int(np.argmax(vals[0])))
                hi.append(int(np.argmax(vals[0])))
            else:
                feat.append(int(t.feature[0]))
                thr.append(float(t.threshold[0]))
                lo.append(int(np.argmax(vals[t.children_left[0]])))
                hi.append(int(np.argmax(vals[t.children_right[0]])))
        self.feature_ = np.asarray(feat, dtype=np.int64)
        self.threshold_ = _f32_floor(np.asarray(thr, dtype=np.float64))
        self.class_left_ = np.asarray(lo, dtype=np.int64)
        self.class_right_ = np.asarray(hi, dtype=np.int64)
        self.weights_ = np.asarray(ab.estimator_weights_[: len(ab.estimators_)], dtype=np.float64)
        self.weight_total_ = float(np.sum(ab.estimator_weights_))
        return self

    def decision(self, X: Any) -> NDArray[np.float64]:
        r"""SAMME class scores :math:`f_k(x)`, shape (N, K).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N, K)
            :math:`f_k(x)` of the module docstring for each row and class, columns
            in ``classes_`` order.
        """
        x = self._dense_input(X)
        vote = np.where(x[:, self.feature_] <= self.threshold_, self.class_left_, self.class_right_)
        k = self.classes_.size
        f = np.zeros((x.shape[0], k))
        for c in range(k):
            f[:, c] = (vote == c).astype(float) @ self.weights_
        # Symmetric SAMME coding: +w for the voted class, -w/(K-1) for the others.
        f = f * (1.0 + 1.0 / (k - 1)) - self.weights_.sum() / (k - 1)
        return f / self.weight_total_

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        r"""SAMME probabilities, shape (N, K).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N, K)
            :math:`\operatorname{softmax}(f / (K - 1))`, or for two classes
            :math:`\operatorname{softmax}((-d/2, d/2))` with :math:`d = f_1 - f_0`;
            columns in ``classes_`` order.
        """
        f = self.decision(X)
        k = f.shape[1]
        if k == 2:
            d = f[:, 1] - f[:, 0]
            return _softmax(np.column_stack((-d, d)) / 2.0)
        return _softmax(f / (k - 1))

    def get_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """Parameters and stump arrays.

        Returns
        -------
        params : dict of str to object
            Hyper-parameters, classes, feature count and ``weight_total``.
        arrays : dict of str to ndarray, each shape (M,)
            ``feature``, ``threshold``, ``class_left``, ``class_right`` and ``weights``
            of the ``M`` stumps.
        """
        self._check_fitted()
        params = self._base_state()
        params["weight_total"] = self.weight_total_
        return params, {
            "feature": self.feature_, "threshold": self.threshold_,
            "class_left": self.class_left_, "class_right": self.class_right_,
            "weights": self.weights_,
        }

    @classmethod
    def from_state(cls, params: dict[str, Any], arrays: dict[str, NDArray[Any]]) -> AdaBoostDetector:
        """Rebuild from :meth:`get_state`.

        Parameters
        ----------
        params : dict of str to object
            JSON-able parameters from :meth:`get_state`.
        arrays : dict of str to ndarray
            Stump arrays from :meth:`get_state`.

        Returns
        -------
        AdaBoostDetector
            A fitted detector.

        Raises
        ------
        ModelFormatError
            Stump arrays of different lengths, a voted class outside ``classes``, a feature
            outside ``n_features_in``, or weights that are not finite (an out-of-range class
            never won a vote: the probabilities were silently wrong).
        """
        m = cls(**params["hyper"])
        m._restore_base(params)
        m.feature_ = arrays["feature"]
        m.threshold_ = arrays["threshold"]
        m.class_left_ = arrays["class_left"]
        m.class_right_ = arrays["class_right"]
        m.weights_ = arrays["weights"]
        m.weight_total_ = float(params["weight_total"])
        n = np.shape(m.weights_)
        for name in ("feature", "threshold", "class_left", "class_right", "weights"):
            if np.ndim(arrays[name]) != 1 or np.shape(arrays[name]) != n:
                raise ModelFormatError(f"{name}: expected one entry per stump, shape {n}, got {np.shape(arrays[name])}")
        k = m.classes_.size
        for name in ("class_left", "class_right"):
            if np.any((arrays[name] < 0) | (arrays[name] >= k)):
                raise ModelFormatError(f"{name}: expected class indices in [0, {k}) (classes {m.classes_.tolist()})")
        if np.any((m.feature_ < 0) | (m.feature_ >= m.n_features_in_)):
            raise ModelFormatError(f"feature: expected column indices in [0, {m.n_features_in_})")
        if not (np.all(np.isfinite(m.weights_)) and np.isfinite(m.weight_total_) and m.weight_total_ > 0):
            raise ModelFormatError("weights, weight_total: expected finite stump weights and a total > 0")
        return m
