r"""Fully connected networks: the detection ANN (500, 50) and the orientation ANN (200, L2).

Trained by :class:`sklearn.neural_network.MLPClassifier` (Adam, ReLU, L2 penalty
``alpha``); prediction is a numpy forward pass over the stored weights,

.. math:: h_0 = (x - \mu)/\sigma,\quad h_{l} = \max(0, h_{l-1} W_l + b_l),\quad
          P = \operatorname{softmax}(h_{L-1} W_L + b_L)

(for two classes scikit-learn's single logistic output :math:`p_1 = \sigma(z)`).
The standardisation :math:`\mu, \sigma` is learned in ``fit`` when
``standardize`` is true (for geometric features; raster pixels are already 0/1).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation.errors import ModelFormatError
from perception.classifiers.base import ClassifierBase, check_X, check_y

__all__ = ["MLPDetector", "OrientationMLP"]


def _layer_sizes(sizes: Any) -> tuple[int, ...]:
    """``hidden_layer_sizes`` as a tuple: one int is one hidden layer, as in scikit-learn's MLP."""
    return (int(sizes),) if isinstance(sizes, int | np.integer) else tuple(sizes)


class MLPDetector(ClassifierBase):
    """Multi-layer perceptron classifier (paper's ANN^Detection: 500 and 50 ReLU units).

    Parameters
    ----------
    hidden_layer_sizes : tuple of int, or int
        Units of each hidden layer; one int is one layer (scikit-learn's meaning).
    alpha : float
        L2 penalty.
    max_iter : int
        Epochs of Adam.
    learning_rate_init : float
    early_stopping : bool
    standardize : bool
        Learn per-feature mean and scale.
    random_state : int or None
    """

    kind = "mlp"

    def __init__(
        self,
        hidden_layer_sizes: tuple[int, ...] | int = (500, 50),
        alpha: float = 1e-4,
        max_iter: int = 200,
        learning_rate_init: float = 1e-3,
        early_stopping: bool = False,
        standardize: bool = True,
        random_state: int | None = None,
    ) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.alpha = alpha
        self.max_iter = max_iter
        self.learning_rate_init = learning_rate_init
        self.early_stopping = early_stopping
        self.standardize = standardize
        self.random_state = random_state

    def fit(self, X: Any, y: ArrayLike) -> MLPDetector:
        r"""Train on ``X`` (N, F) and ``y`` (N,).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Training features; densified when ``standardize`` is true, else a sparse
            matrix stays sparse.
        y : array_like, shape (N,)
            Class labels, at least two classes.

        Returns
        -------
        MLPDetector
            ``self``, with ``mean_``, ``scale_`` (:math:`\mu`, :math:`\sigma`: the
            per-feature mean and standard deviation, 1 where it is 0; zeros and ones
            when ``standardize`` is false), ``coefs_``, ``intercepts_`` and ``n_iter_``.
            Convergence warnings are silenced.
        """
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.neural_network import MLPClassifier

        x = check_X(X)
        yy = check_y(y, x.shape[0])
        if self.standardize:
            if hasattr(x, "toarray"):
                x = x.toarray()
            x = np.asarray(x, dtype=np.float64)
            self.mean_ = x.mean(axis=0)
            sd = x.std(axis=0)
            self.scale_ = np.where(sd > 0, sd, 1.0)
            x = (x - self.mean_) / self.scale_
        else:
            # Sparse rasters stay sparse: scikit-learn's MLP takes them as they are.
            x = x.astype(np.float64)
            self.mean_ = np.zeros(x.shape[1])
            self.scale_ = np.ones(x.shape[1])
        net = MLPClassifier(
            hidden_layer_sizes=_layer_sizes(self.hidden_layer_sizes), activation="relu",
            alpha=self.alpha, max_iter=self.max_iter, learning_rate_init=self.learning_rate_init,
            early_stopping=self.early_stopping, random_state=self.random_state,
        )
        with warnings.catch_warnings():
            # A capped epoch budget is a deliberate choice here, not a failure.
            warnings.simplefilter("ignore", ConvergenceWarning)
            net.fit(x, yy)
        self.classes_ = net.classes_
        self.n_features_in_ = int(x.shape[1])
        self.n_iter_ = int(net.n_iter_)
        self.coefs_ = [np.asarray(w, dtype=np.float64) for w in net.coefs_]
        self.intercepts_ = [np.asarray(b, dtype=np.float64) for b in net.intercepts_]
        return self

    def logits(self, X: Any) -> NDArray[np.float64]:
        r"""Output-layer pre-activations, shape (N, C) (binary: (N, 1)).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N, C) or (N, 1)
            :math:`h_{L-1} W_L + b_L` of the module docstring's forward pass.
        """
        self._check_fitted()
        x = check_X(X, self.n_features_in_, owner=type(self).__name__)
        if hasattr(x, "toarray"):
            h = x.astype(np.float64) if not self.standardize else (x.toarray() - self.mean_) / self.scale_
        else:
            h = (np.asarray(x, dtype=np.float64) - self.mean_) / self.scale_
        for w, b in zip(self.coefs_[:-1], self.intercepts_[:-1], strict=True):
            h = np.maximum(h @ w + b, 0.0)
        return np.asarray(h @ self.coefs_[-1] + self.intercepts_[-1])

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        r"""Softmax (or logistic) outputs, shape (N, C).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, F)
            Features, with the ``F = n_features_in_`` columns seen in ``fit``.

        Returns
        -------
        ndarray of float64, shape (N, C)
            :math:`\operatorname{softmax}` of the :meth:`logits`, or for two classes
            :math:`(1 - \sigma(z), \sigma(z))` with the logit clipped to [-500, 500];
            columns in ``classes_`` order.
        """
        z = self.logits(X)
        if z.shape[1] == 1:
            p1 = 1.0 / (1.0 + np.exp(-np.clip(z[:, 0], -500, 500)))
            return np.column_stack((1.0 - p1, p1))
        # The reductions of ``z.max`` and ``e.sum`` (axis 1), without their wrappers.
        e = np.exp(z - np.maximum.reduce(z, axis=1, keepdims=True))
        return np.asarray(e / np.add.reduce(e, axis=1, keepdims=True))

    def get_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """Parameters and weight arrays ``W0..``, ``b0..``, ``mean``, ``scale``.

        Returns
        -------
        params : dict of str to object
            Hyper-parameters, classes, feature count and ``n_layers`` (weight matrices).
        arrays : dict of str to ndarray
            ``W<i>`` (weights of layer ``i``), ``b<i>`` (its biases), ``mean`` and
            ``scale`` (shape (F,)).
        """
        self._check_fitted()
        params = self._base_state()
        params["n_layers"] = len(self.coefs_)
        arrays: dict[str, NDArray[Any]] = {"mean": self.mean_, "scale": self.scale_}
        for i, (w, b) in enumerate(zip(self.coefs_, self.intercepts_, strict=True)):
            arrays[f"W{i}"], arrays[f"b{i}"] = w, b
        return params, arrays

    @classmethod
    def from_state(cls, params: dict[str, Any], arrays: dict[str, NDArray[Any]]) -> MLPDetector:
        """Rebuild from :meth:`get_state`.

        Parameters
        ----------
        params : dict of str to object
            JSON-able parameters from :meth:`get_state`.
        arrays : dict of str to ndarray
            Weight and standardisation arrays from :meth:`get_state`.

        Returns
        -------
        MLPDetector
            A fitted model of this class (``n_iter_`` is not restored).

        Raises
        ------
        ModelFormatError
            Weights that do not chain from ``n_features_in`` inputs to one output per class (one
            for two classes), or ``mean`` / ``scale`` not of shape (F,) with finite values and a
            scale > 0: such a network loaded and gave probabilities for other classes than
            ``classes`` names, or failed inside numpy at the first prediction.
        """
        hyper = dict(params["hyper"])
        if isinstance(hyper["hidden_layer_sizes"], list):  # JSON holds the tuple as a list
            hyper["hidden_layer_sizes"] = tuple(hyper["hidden_layer_sizes"])
        m = cls(**hyper)
        m._restore_base(params)
        m.mean_, m.scale_ = arrays["mean"], arrays["scale"]
        n = int(params["n_layers"])
        m.coefs_ = [arrays[f"W{i}"] for i in range(n)]
        m.intercepts_ = [arrays[f"b{i}"] for i in range(n)]
        m._check_restored_network()
        return m

    def _check_restored_network(self) -> None:
        """Raise ModelFormatError unless the arrays of a file form this model's network."""
        f = self.n_features_in_
        for name, v in (("mean", self.mean_), ("scale", self.scale_)):
            if np.shape(v) != (f,):
                raise ModelFormatError(f"n_features_in: {f} inputs, but {name} has shape {np.shape(v)}")
            if not np.all(np.isfinite(v)):
                raise ModelFormatError(f"{name}: expected finite values")
        if not np.all(self.scale_ > 0):
            raise ModelFormatError("scale: expected values > 0 (inputs are divided by them)")
        if not self.coefs_:
            raise ModelFormatError("n_layers: expected at least one weight matrix, got 0")
        width = f
        for i, (w, b) in enumerate(zip(self.coefs_, self.intercepts_, strict=True)):
            if np.ndim(w) != 2 or np.shape(w)[0] != width or np.shape(b) != (np.shape(w)[1],):
                raise ModelFormatError(f"W{i}, b{i}: expected a ({width}, n) matrix and (n,) biases, got shapes "
                                       f"{np.shape(w)} and {np.shape(b)}")
            width = int(np.shape(w)[1])
        self._check_restored_outputs(2 if width == 1 else width, f"the network's last layer ({width} outputs)")


class OrientationMLP(MLPDetector):
    """The paper's ANN^Orientation: one hidden layer of 200 ReLU units, L2 regularised, softmax.

    Same model as :class:`MLPDetector` with the paper's orientation defaults.

    Parameters
    ----------
    hidden_layer_sizes : tuple of int
        Default ``(200,)``.
    alpha : float
        L2 penalty (default 1e-3).
    max_iter : int
        Epochs of Adam (default 300).
    learning_rate_init : float
        Default 1e-3.
    early_stopping : bool
        Default ``False``.
    standardize : bool
        Learn per-feature mean and scale (default ``True``).
    random_state : int or None
    """

    kind = "orientation_mlp"

    def __init__(
        self,
        hidden_layer_sizes: tuple[int, ...] | int = (200,),
        alpha: float = 1e-3,
        max_iter: int = 300,
        learning_rate_init: float = 1e-3,
        early_stopping: bool = False,
        standardize: bool = True,
        random_state: int | None = None,
    ) -> None:
        super().__init__(hidden_layer_sizes, alpha, max_iter, learning_rate_init, early_stopping,
                         standardize, random_state)
