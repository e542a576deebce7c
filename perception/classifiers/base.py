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

from estimation.errors import ModelFormatError, NonFiniteError, ShapeError, ValidationError

__all__ = ["ClassifierBase", "NotFittedModelError", "check_X", "check_y"]


class NotFittedModelError(ValidationError, NotFittedError):
    """A model used before ``fit``: a wheelsense ValidationError and scikit-learn's NotFittedError."""


def check_X(x: ArrayLike | spmatrix, n_features: int | None = None, name: str = "X",
            owner: str = "the_model") -> Any:
    """A finite float32 (N, F) matrix (dense, or sparse CSR kept sparse).

    Parameters
    ----------
    x : array_like or scipy.sparse matrix, shape (N, F)
        Feature matrix, one row per sample; a sparse matrix is converted to CSR.
    n_features : int or None, optional
        Required number of columns ``F``; ``None`` (default) accepts any.
    name : str, optional
        Name of the input in error messages (default ``"X"``).
    owner : str, optional
        Name of the model in the wrong-column-count message (default ``"the_model"``).

    Returns
    -------
    ndarray of float32 or scipy.sparse.csr_matrix, shape (N, F)
        ``x`` as float32: a dense array (no copy when it already is float32) or, for
        sparse input, a float32 CSR matrix.

    Raises
    ------
    ShapeError
        Not 2-D, no rows, or the wrong number of columns.
    NonFiniteError
        NaN or infinity, or finite values too large for float32 (said so: the cast made them inf).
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
        with np.errstate(over="ignore"):  # a value beyond float32 is named below
            mat = raw.astype(np.float32, copy=False)
        data = mat
    if mat.ndim != 2 or mat.shape[0] == 0:
        raise ShapeError(f"{name}: expected a non-empty (N, F) matrix, got shape {mat.shape}. "
                         "Reshape your data to one row per sample")
    if n_features is not None and mat.shape[1] != n_features:
        raise ShapeError(f"{name}: expected shape (N, {n_features}), got {mat.shape}: X has "
                         f"{mat.shape[1]} features, but {owner} is expecting {n_features} features as input")
    if not np.all(np.isfinite(data)):
        src = np.asarray(x.tocsr().data if issparse(x) else raw)  # type: ignore[union-attr]
        if np.issubdtype(src.dtype, np.number) and np.all(np.isfinite(src)):
            # finite values beyond float32's range became inf in the cast: not the caller's NaN/inf
            big = float(np.max(np.abs(src)))
            raise NonFiniteError(f"{name}: expected values within float32's range (|x| <= 3.4e38, the models' "
                                 f"dtype), got a value of magnitude {big:.3g}")
        raise NonFiniteError(f"{name}: expected finite feature values, got NaN/inf")
    return mat


def check_y(y: ArrayLike, n: int) -> NDArray[Any]:
    """Labels as a (N,) array with at least two classes.

    Parameters
    ----------
    y : array_like, shape (N,)
        Class labels, one per sample.
    n : int
        Number of samples ``N`` (rows of ``X``).

    Returns
    -------
    ndarray, shape (N,)
        ``np.asarray(y)``.

    Raises
    ------
    ValidationError
        ``y`` is ``None`` or holds fewer than two distinct classes.
    ShapeError
        ``y`` does not have shape ``(n,)``.
    NonFiniteError
        Float labels that are NaN or infinite (scikit-learn's models refuse them; the CNN, which
        reads ``np.unique(y)`` itself, trained a class ``nan`` and could predict it).
    """
    if y is None:
        raise ValidationError("y: this model requires y to be passed, but the target y is None")
    arr = np.asarray(y)
    if arr.shape != (n,):
        raise ShapeError(f"y: expected shape ({n},), got {arr.shape}")
    if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"y: expected class labels, got {int(np.sum(~np.isfinite(arr)))} NaN or infinite "
                             "values (Input y contains NaN or infinity)")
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
        """Fit on features ``X`` (N, F) and labels ``y`` (N,); returns ``self``.

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Training features, one row per sample.
        y : array_like, shape (N,)
            Class labels.

        Returns
        -------
        ClassifierBase
            ``self``, fitted.
        """

    @abstractmethod
    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Class probabilities, shape (N, C), columns in ``classes_`` order.

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N, C)
            Probability of each of the ``C`` classes per row.
        """

    def predict(self, X: Any) -> NDArray[Any]:
        """Most probable class of each row, shape (N,).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray, shape (N,)
            ``classes_[argmax(predict_proba(X), axis=1)]``.

        Raises
        ------
        NotFittedModelError
            The model has not been fitted.
        """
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
        """Hyper-parameters (the ``__init__`` arguments).

        Parameters
        ----------
        deep : bool, optional
            Accepted for scikit-learn compatibility; ignored (nested estimators'
            parameters are not expanded).

        Returns
        -------
        dict of str to object
            Each ``__init__`` argument name mapped to the attribute of that name.
        """
        import inspect

        names = [p for p in inspect.signature(type(self).__init__).parameters if p != "self"]
        return {n: getattr(self, n) for n in names}

    def set_params(self, **params: Any) -> ClassifierBase:
        """Set hyper-parameters; returns ``self``.

        Parameters
        ----------
        **params : object
            New values, keyed by ``__init__`` argument name.

        Returns
        -------
        ClassifierBase
            ``self``.

        Raises
        ------
        ValidationError
            A key is not an ``__init__`` argument.
        """
        valid = self.get_params()
        for k, v in params.items():
            if k not in valid:
                raise ValidationError(f"{k}: not a parameter of {type(self).__name__}")
            setattr(self, k, v)
        return self

    @abstractmethod
    def get_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """Learned state as (JSON-able parameters, named arrays).

        Returns
        -------
        params : dict of str to object
            JSON-able parameters (hyper-parameters, classes, feature count, ...).
        arrays : dict of str to ndarray
            Named numpy arrays of the learned state.
        """

    @classmethod
    @abstractmethod
    def from_state(
        cls, params: dict[str, Any], arrays: dict[str, NDArray[Any]]
    ) -> ClassifierBase:
        """Rebuild a fitted model from :meth:`get_state`.

        Parameters
        ----------
        params : dict of str to object
            JSON-able parameters, as returned by :meth:`get_state`.
        arrays : dict of str to ndarray
            Named arrays, as returned by :meth:`get_state`.

        Returns
        -------
        ClassifierBase
            A fitted model of this class.
        """

    def _base_state(self) -> dict[str, Any]:
        return {
            "hyper": {k: _jsonable(v) for k, v in self.get_params().items()},
            "classes": [_jsonable(c) for c in self.classes_],
            "n_features_in": int(self.n_features_in_),
        }

    def _restore_base(self, params: dict[str, Any]) -> None:
        """``classes_`` and ``n_features_in_`` from saved parameters, checked (a file's header).

        Raises
        ------
        ModelFormatError
            ``classes`` is not a list of two or more distinct labels (str, int, float or bool), or
            ``n_features_in`` is not an int >= 1 (a string "15" or a label string loaded silently,
            the labels as a 0-d array).
        """
        classes, n_in = params["classes"], params["n_features_in"]
        if (not isinstance(classes, list) or len(classes) < 2
                or not all(isinstance(c, str | int | float) for c in classes)
                or np.unique(np.asarray(classes)).size != len(classes)):
            raise ModelFormatError(f"classes: expected a list of two or more distinct labels, got {classes!r}")
        if isinstance(n_in, bool) or not isinstance(n_in, int | np.integer) or n_in < 1:
            raise ModelFormatError(f"n_features_in: expected an int >= 1, got {n_in!r}")
        self.classes_ = np.asarray(classes)
        self.n_features_in_ = int(n_in)

    def _check_restored_outputs(self, n_columns: int, what: str) -> None:
        """Raise unless the rebuilt model's ``n_columns`` outputs fit its ``classes_`` (from a file).

        Raises
        ------
        ModelFormatError
            ``n_columns`` differs from the number of classes: ``predict_proba`` would have
            columns for other classes than ``classes_`` names.
        """
        if n_columns != self.classes_.size:
            raise ModelFormatError(f"classes: {self.classes_.size} classes {self.classes_.tolist()}, but {what} "
                                   f"has {n_columns} output columns")


def _jsonable(v: Any) -> Any:
    """``v`` with numpy scalars as Python ones and tuples as lists, inside lists and dicts too
    (a ``class_weight={0: np.float32(3)}`` made ``save`` fail with json's TypeError)."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, tuple | list):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    return v
