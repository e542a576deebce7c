r"""A saved ensemble: the weighted mean of its members' class probabilities.

The shipped wheelchair detector is the mean of the random forest and an MLP (200 ReLU):
on every validation view tried the mean ranked better than either member
(``docs/detection_generalisation.md``). The members keep their own fast paths (the
forest its :class:`~perception.classifiers.forest.FlatForest`, the MLP its numpy
forward pass); the ensemble adds one weighted sum.

Saved form (inside :class:`~perception.classifiers.model.ClusterClassifier`'s file,
format version 1): member ``k``'s arrays under the keys ``"m<k>.<name>"``, and in the
parameters ``"members"``, a list of ``{"kind", "params"}`` (each member's own
:meth:`~perception.classifiers.base.ClassifierBase.get_state` parameters) and
``"weights"``. Members are rebuilt through the same fixed kind table as top-level
models, so nothing in the file is executed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation.errors import ModelFormatError, ValidationError
from perception.classifiers.base import ClassifierBase, _jsonable, check_X, check_y

__all__ = ["MeanEnsembleDetector"]


def _check_weights(weights: Sequence[float] | None, n: int, error: type[Exception]) -> NDArray[np.float64]:
    """The (K,) weights (ones when None), each finite and > 0; ``error`` names the field."""
    if n == 0:
        raise error("members: expected at least one member model, got none")
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    if w.size != n:
        raise error(f"weights: expected {n} weights (one per member), got {w.size}")
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise error(f"weights: expected finite weights > 0, got {w.tolist()}")
    return w


class MeanEnsembleDetector(ClassifierBase):
    r"""Weighted mean of the class probabilities of fitted member models.

    .. math:: P(c \mid x) = \frac{\sum_{k=1}^{K} w_k\, P_k(c \mid x)}{\sum_{k=1}^{K} w_k}

    with :math:`P_k` member ``k``'s ``predict_proba`` (N, C) and :math:`w_k > 0`. Every
    member is fitted on the same ``X`` (N, F) and ``y`` (N,), so all share ``classes_``
    (checked again when a file is read); the mean of probability vectors is one.

    Parameters
    ----------
    members : sequence of ClassifierBase
        Unfitted models (hyper-parameters); :meth:`fit` fits a clone of each and keeps
        them in ``members_``.
    weights : sequence of float, optional
        :math:`w_k`, one per member, finite and > 0; None: equal weights.

    Attributes
    ----------
    members_ : list of ClassifierBase
        The fitted members.
    weights_ : ndarray, shape (K,)
    classes_ : ndarray, shape (C,)
    n_features_in_ : int
    """

    kind = "mean_ensemble"

    def __init__(self, members: Sequence[ClassifierBase] = (), weights: Sequence[float] | None = None) -> None:
        self.members = members
        self.weights = weights

    def fit(self, X: Any, y: ArrayLike) -> MeanEnsembleDetector:
        """Fit a clone of every member on ``X`` (N, F) and ``y`` (N,); returns ``self``.

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Training features, passed to every member as a float32 matrix.
        y : array_like, shape (N,)
            Class labels, at least two classes.

        Returns
        -------
        MeanEnsembleDetector
            ``self``, with the fitted clones in ``members_``, the weights in ``weights_``
            and ``classes_`` taken from the first member.

        Raises
        ------
        ValidationError
            No members, or weights of the wrong count, not finite or not > 0.
        """
        from sklearn.base import clone

        w = _check_weights(self.weights, len(self.members), ValidationError)
        x = check_X(X)
        yy = check_y(y, x.shape[0])
        self.members_ = [clone(m).fit(x, yy) for m in self.members]
        self.weights_ = w
        self.classes_ = self.members_[0].classes_
        self.n_features_in_ = int(x.shape[1])
        return self

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        r"""Weighted mean probabilities :math:`\sum_k w_k P_k / \sum_k w_k`, shape (N, C).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N, C)
            Class probabilities, columns in ``classes_`` order.
        """
        self._check_fitted()
        x = check_X(X, self.n_features_in_, owner=type(self).__name__)
        w = self.weights_
        # Accumulated member by member in order: (w_0 P_0 + w_1 P_1 + ...) / (w_0 + w_1 + ...).
        acc = w[0] * self.members_[0].predict_proba(x)
        for wk, m in zip(w[1:], self.members_[1:], strict=True):
            acc += wk * m.predict_proba(x)
        acc /= w.sum()
        return acc

    def get_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """Parameters (members' kinds and parameters, weights) and the members' arrays as ``m<k>.<name>``.

        Returns
        -------
        params : dict of str to object
            ``classes``, ``n_features_in``, ``weights`` (list of float) and ``members``,
            a list of ``{"kind", "params"}`` per member.
        arrays : dict of str to ndarray
            Every member's arrays, member ``k``'s array ``name`` under ``"m<k>.<name>"``.
        """
        self._check_fitted()
        members, arrays = [], {}
        for k, m in enumerate(self.members_):
            p, a = m.get_state()
            members.append({"kind": m.kind, "params": p})
            arrays.update({f"m{k}.{name}": v for name, v in a.items()})
        params = {
            "classes": [_jsonable(c) for c in self.classes_],
            "n_features_in": int(self.n_features_in_),
            "weights": [float(v) for v in self.weights_],
            "members": members,
        }
        return params, arrays

    @classmethod
    def from_state(cls, params: dict[str, Any], arrays: dict[str, NDArray[Any]]) -> MeanEnsembleDetector:
        """Rebuild from :meth:`get_state`.

        Parameters
        ----------
        params : dict of str to object
            JSON-able parameters from :meth:`get_state`.
        arrays : dict of str to ndarray
            The members' arrays, keyed ``"m<k>.<name>"``.

        Returns
        -------
        MeanEnsembleDetector
            A fitted ensemble; its ``members`` hyper-parameter holds unfitted clones of
            the rebuilt members.

        Raises
        ------
        ModelFormatError
            A member of an unknown kind, a member whose arrays are missing or
            incomplete, weights not finite and > 0 (or not one per member), or members
            whose ``classes_`` or input widths differ; the message names the field.
        """
        from perception.classifiers.model import MODEL_KINDS

        specs = params.get("members")
        if not isinstance(specs, list):
            raise ModelFormatError(f"members: expected a list of member models, got {type(specs).__name__}")
        raw_w = params.get("weights")
        if not isinstance(raw_w, list) or not all(isinstance(v, int | float) for v in raw_w):
            raise ModelFormatError(f"weights: expected a list of numbers, got {raw_w!r}")
        w = _check_weights(raw_w, len(specs), ModelFormatError)
        members: list[ClassifierBase] = []
        for k, spec in enumerate(specs):
            kind = spec.get("kind") if isinstance(spec, dict) else None
            if kind not in MODEL_KINDS:
                raise ModelFormatError(f"members[{k}].kind: {kind!r} is not one of {sorted(MODEL_KINDS)}")
            pre = f"m{k}."
            sub = {name[len(pre):]: v for name, v in arrays.items() if name.startswith(pre)}
            try:
                members.append(MODEL_KINDS[kind].from_state(spec["params"], sub))
            except KeyError as exc:
                raise ModelFormatError(
                    f"members[{k}] ({kind}): incomplete; missing {exc} (arrays are stored as '{pre}<name>')"
                ) from exc
            except (TypeError, ValueError) as exc:
                raise ModelFormatError(f"members[{k}] ({kind}): unreadable parameters: {exc}") from exc
            except ModelFormatError as exc:  # the member's own check, whose message starts with the field
                raise ModelFormatError(f"members[{k}].{exc}") from exc
        first = members[0]
        for k, m in enumerate(members[1:], start=1):
            if not np.array_equal(np.asarray(m.classes_), np.asarray(first.classes_)):
                raise ModelFormatError(f"members[{k}].classes: {list(m.classes_)} differ from members[0]'s "
                                       f"{list(first.classes_)}; the mean needs one class order")
            if m.n_features_in_ != first.n_features_in_:
                raise ModelFormatError(f"members[{k}].n_features_in: {m.n_features_in_} inputs, members[0] "
                                       f"{first.n_features_in_}")
        from sklearn.base import clone

        # The hyper-parameters are the fitted members' unfitted clones, as after ``fit``.
        model = cls(tuple(clone(m) for m in members), [float(v) for v in w])
        model.members_ = members
        model.weights_ = w
        model._restore_base(params)
        if not np.array_equal(np.asarray(model.classes_), np.asarray(first.classes_)):
            raise ModelFormatError(f"classes: {list(model.classes_)} differ from the members' "
                                   f"{list(first.classes_)}")
        if model.n_features_in_ != first.n_features_in_:
            raise ModelFormatError(f"n_features_in: {model.n_features_in_}, the members read "
                                   f"{first.n_features_in_}")
        return model
