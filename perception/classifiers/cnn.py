r"""Convolutional detector (paper, Table I: 36 and 24 filters of 3x3, ReLU), in torch on the CPU.

Architecture on an ``S x S`` occupancy image:
``conv3x3(1->36) - ReLU - maxpool2 - conv3x3(36->24) - ReLU - maxpool2 - linear(24 (S/4)^2 -> C)``,
trained with Adam on the cross-entropy. Weights are saved as plain arrays.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import check_int
from estimation.errors import ModelFormatError, ValidationError
from perception.classifiers.base import ClassifierBase, check_X, check_y

__all__ = ["CNNDetector"]


def _net(size: int, channels: tuple[int, int], n_classes: int) -> Any:
    import torch.nn as nn

    c1, c2 = channels
    side = size // 4
    return nn.Sequential(
        nn.Conv2d(1, c1, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
        nn.Conv2d(c1, c2, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),
        nn.Flatten(), nn.Linear(c2 * side * side, n_classes),
    )


class CNNDetector(ClassifierBase):
    """Two-layer CNN on flattened ``image_size x image_size`` rasters.

    Parameters
    ----------
    image_size : int
        Side of the raster; ``X`` has ``image_size**2`` columns (the raster only).
    channels : tuple of int
        Filters of the two conv layers (paper: 36, 24).
    epochs, batch_size : int
    learning_rate : float
    random_state : int or None
    """

    kind = "cnn"

    def __init__(
        self,
        image_size: int = 100,
        channels: tuple[int, int] = (36, 24),
        epochs: int = 4,
        batch_size: int = 64,
        learning_rate: float = 1e-3,
        random_state: int | None = None,
    ) -> None:
        self.image_size = image_size
        self.channels = channels
        self.epochs = epochs
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.random_state = random_state

    def _images(self, X: Any) -> Any:
        import torch

        x = check_X(X, self.image_size**2, owner="CNNDetector")
        if hasattr(x, "toarray"):
            x = x.toarray()
        return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32)).reshape(
            -1, 1, self.image_size, self.image_size
        )

    def fit(self, X: Any, y: ArrayLike) -> CNNDetector:
        """Train on rasters ``X`` (N, S*S) and labels ``y`` (N,).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, S*S)
            Flattened ``S x S`` occupancy rasters, ``S = image_size``, one row per sample.
        y : array_like, shape (N,)
            Class labels, at least two classes.

        Returns
        -------
        CNNDetector
            ``self``, with the trained network in ``net_`` (in eval mode); the seed is
            ``random_state``, or 0 when it is ``None``.

        Raises
        ------
        ValidationError
            ``image_size`` not a multiple of 4, ``epochs`` or ``batch_size`` below 1, or
            invalid ``X`` / ``y`` (:func:`check_X`, :func:`check_y`).
        """
        import torch

        if self.image_size % 4:
            raise ValidationError(f"image_size: expected a multiple of 4, got {self.image_size}")
        # epochs 0 returned an untrained net; batch_size 0 failed in range()
        check_int(self.epochs, "epochs", 1)
        check_int(self.batch_size, "batch_size", 1)
        x = check_X(X, self.image_size**2, owner="CNNDetector")
        yy = check_y(y, x.shape[0])
        self.classes_, yi = np.unique(yy, return_inverse=True)
        self.n_features_in_ = int(x.shape[1])
        gen = torch.Generator().manual_seed(0 if self.random_state is None else self.random_state)
        # The layers' initial weights come from torch's global generator: seeded inside a fork, so
        # the caller's own torch random stream is left as it was (it was reset to the seed).
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(0 if self.random_state is None else self.random_state)
            net = _net(self.image_size, tuple(self.channels), self.classes_.size)  # type: ignore[arg-type]
        opt = torch.optim.Adam(net.parameters(), lr=self.learning_rate)
        target = torch.from_numpy(yi.astype(np.int64))
        loss_fn = torch.nn.CrossEntropyLoss()
        n = x.shape[0]
        net.train()
        for _ in range(self.epochs):
            perm = torch.randperm(n, generator=gen).numpy()
            for start in range(0, n, self.batch_size):
                idx = perm[start:start + self.batch_size]
                opt.zero_grad()
                loss = loss_fn(net(self._images(x[idx])), target[idx])
                loss.backward()
                opt.step()
        net.eval()
        self.net_ = net
        return self

    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Softmax outputs, shape (N, C).

        Parameters
        ----------
        X : array_like or scipy.sparse matrix, shape (N, S*S)
            Flattened rasters, ``S = image_size``; run through the network in batches of 512.

        Returns
        -------
        ndarray of float64, shape (N, C)
            Class probabilities, columns in ``classes_`` order.
        """
        import torch

        self._check_fitted()
        out = []
        x = check_X(X, self.image_size**2, owner="CNNDetector")
        with torch.no_grad():
            for start in range(0, x.shape[0], 512):
                z = self.net_(self._images(x[start:start + 512]))
                out.append(torch.softmax(z, dim=1).double().numpy())
        return np.vstack(out)

    def get_state(self) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
        """Parameters and the network's tensors as arrays.

        Returns
        -------
        params : dict of str to object
            Hyper-parameters, classes and feature count.
        arrays : dict of str to ndarray
            The network's ``state_dict`` (conv and linear weights and biases) as numpy
            arrays, keyed by the torch parameter names.
        """
        self._check_fitted()
        arrays = {k: v.detach().cpu().numpy() for k, v in self.net_.state_dict().items()}
        return self._base_state(), arrays

    @classmethod
    def from_state(cls, params: dict[str, Any], arrays: dict[str, NDArray[Any]]) -> CNNDetector:
        """Rebuild from :meth:`get_state`.

        Parameters
        ----------
        params : dict of str to object
            JSON-able parameters from :meth:`get_state`.
        arrays : dict of str to ndarray
            Network tensors from :meth:`get_state`.

        Returns
        -------
        CNNDetector
            A fitted detector, network in eval mode.

        Raises
        ------
        ModelFormatError
            Tensors missing, extra or of other shapes than the network of ``image_size``,
            ``channels`` and the classes has (torch's RuntimeError escaped
            :meth:`ClusterClassifier.load <perception.classifiers.model.ClusterClassifier.load>`).
        """
        import torch

        hyper = dict(params["hyper"])
        hyper["channels"] = tuple(hyper["channels"])
        m = cls(**hyper)
        m._restore_base(params)
        net = _net(m.image_size, m.channels, m.classes_.size)
        try:
            net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in arrays.items()})
        except RuntimeError as exc:  # missing, unexpected or mis-shaped tensors
            raise ModelFormatError(f"arrays: the tensors do not fit a CNN of image_size {m.image_size}, channels "
                                   f"{m.channels} and {m.classes_.size} classes: {exc}") from exc
        net.eval()
        m.net_ = net
        return m
