"""The classifier contract shared by every model of :mod:`perception.classifiers` (internal).

Every model follows scikit-learn's estimator contract: hyper-parameters only in
``__init__``, ``fit(X, y)`` returning ``self``, learned state with a trailing
underscore, ``predict_proba`` with columns in ``classes_`` order. For saving
without pickle each also turns its learned state into JSON-able parameters and
named numpy arrays (:meth:`ClassifierBase.get_state`) and back
(:meth:`ClassifierBase.from_state`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import issparse, spmatrix
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import NotFittedError

from estimation.errors import NonFiniteError, ShapeError, ValidationError

__all__ = ["ClassifierBase", "NotFittedModelError", "check_X", "check_y"]


class NotFittedModelError(ValidationError, NotFittedError):
    """A model used before ``fit``: a wheelsense ValidationError and scikit-learn's NotFittedError."""


def check_X(x: ArrayLike | spmatrix, n_features: int | None = None, name: str = "X",
            owner: str = "the_model") -> Any:
    """A finite float32 (N, F) matrix (dense, or sparse CSR kept sparse).

    Raises
    ------
    ShapeError
        Not 2-D, no rows, or the wrong number of columns.
    NonFiniteError
        NaN or infinity.
    ValidationError
        Complex values.
    """
    raw: Any = x if issparse(x) else np.asarray(x)
    if np.issubdtype(raw.dtype, np.complexfloating):
        # A float cast would drop the imaginary part without a word.
        raise ValidationError(f"{name}: expected real feature values, got dtype {raw.dtype}. "
                              "Complex data not supported")
    if issparse(x):
        mat = x.tocsr().astype(np.float32)  # type: ignore[union-attr]
        data = mat.data
    else:
        mat = raw.astype(np.float32, copy=False)
        data = mat
    if mat.ndim != 2 or mat.shape[0] == 0:
        raise ShapeError(f"{name}: expected a non-empty (N, F) matrix, got shape {mat.shape}. "
                         "Reshape your data to one row per sample")
    if n_features is not None and mat.shape[1] != n_features:
        raise ShapeError(f"{name}: expected shape (N, {n_features}), got {mat.shape}: X has "
                         f"{mat.shape[1]} features, but {owner} is expecting {n_features} features as input")
    if not np.all(np.isfinite(data)):
        raise NonFiniteError(f"{name}: expected finite feature values, got NaN/inf")
    return mat


def check_y(y: ArrayLike, n: int) -> NDArray[Any]:
    """Labels as a (N,) array with at least two classes."""
    if y is None:
        raise ValidationError("y: this model requires y to be passed, but the target y is None")
    arr = np.asarray(y)
    if arr.shape != (n,):
        raise ShapeError(f"y: expected shape ({n},), got {arr.shape}")
    if np.unique(arr).size < 2:
        raise ValidationError(f"y: expected at least two classes, got one class ({arr.size} samples)")
    return arr


class ClassifierBase(ClassifierMixin, BaseEstimator, ABC):
    """Base of the wheelsense classifiers: ``predict`` and the persistence hooks.

    A scikit-learn estimator (``BaseEstimator``, ``ClassifierMixin``): ``clone``,
    ``score`` and the estimator checks work on every subclass
    (``tests/perception/test_estimator_checks.py``).
    """

    #: Name under which the model kind is saved.
    kind: ClassVar[str] = ""

    classes_: NDArray[Any]
    n_features_in_: int

    @abstractmethod
    def fit(self, X: Any, y: ArrayLike) -> ClassifierBase:
        """Fit on features ``X`` (N, F) and labels ``y`` (N,); returns ``self``."""

    @abstractmethod
    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Class probabilities, shape (N, C), columns in ``classes_`` order."""

    def predict(self, X: Any) -> NDArray[Any]:
        """Most probable class of each row, shape (N,)."""
        self._check_fitted()
        return np.asarray(self.classes_[np.argmax(self.predict_proba(X), axis=1)])

    def _check_fitted(self) -> None:
        if not hasattr(self, "classes_"):
            raise NotFittedModelError(f"{type(self).__name__}: not fitted; call fit() first")

    def _dense_input(self, X: Any) -> NDArray[np.float32]:
        """``X`` checked against the fitted model (:func:`check_X`) as a dense float32 (N, F) matrix."""
        self._check_fitted()
        x = check_X(X, self.n_features_in_, owner=type(self).__name__)
        return np.asarray(x.toarray() if hasattr(x, "toarray") else x)

    def __sklearn_tags__(self) -> Any:
        """scikit-learn tags: sparse input is accepted (raster features of many clusters)."""
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = True
        return tags

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Hyper-parameters (the ``__init__`` arguments)."""
        import inspect

        names = [p for p in inspect.signature(type(self).__init__).parameters if p != "self"]
        return {n: getattr(self, n) for n in names}

    def set_params(self, **params: Any) -> ClassifierBase:
        """Set hyper-parameters; returns ``self``."""
        valid = self.get_params()
        for k, v in params.items():
            if k not in valid:
                raise ValidationError(f"{k}: not a parameter of {type(self).__name__}")
            setattr(self, k, v)
        return self

    @abstractmethod
    def get_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """Learned state as (JSON-able parameters, named arrays)."""

    @classmethod
    @abstractmethod
    def from_state(
        cls, params: dict[str, Any], arrays: dict[str, NDArray[Any]]
    ) -> ClassifierBase:
        """Rebuild a fitted model from :meth:`get_state`."""

    def _base_state(self) -> dict[str, Any]:
        return {
            "hyper": {k: _jsonable(v) for k, v in self.get_params().items()},
            "classes": [_jsonable(c) for c in self.classes_],
            "n_features_in": int(self.n_features_in_),
        }

    def _restore_base(self, params: dict[str, Any]) -> None:
        self.classes_ = np.asarray(params["classes"])
        self.n_features_in_ = int(params["n_features_in"])


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    return v
