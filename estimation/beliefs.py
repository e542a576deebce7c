"""Belief value types: :class:`Gaussian` and :class:`Categorical`.

Both are frozen dataclasses: a filter returns a new belief, it never edits one
in place. Arrays are copied and made read-only on construction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import as_finite_array, check_symmetric_psd, real_array
from estimation.errors import (
    NegativeProbabilityError,
    NotStochasticError,
    ShapeError,
    UnknownLabelError,
    ValidationError,
)

__all__ = ["Gaussian", "Categorical"]

_SUM_TOL = 1e-9


def _frozen(arr: NDArray[Any]) -> NDArray[Any]:
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Gaussian:
    r"""A multivariate normal belief :math:`\mathcal{N}(\mu, \Sigma)`.

    .. math::
        p(x) = (2\pi)^{-d/2} |\Sigma|^{-1/2}
               \exp\!\left(-\tfrac12 (x-\mu)^\top \Sigma^{-1} (x-\mu)\right)

    Parameters
    ----------
    mean : array_like, shape (d,)
        Mean :math:`\mu`.
    cov : array_like, shape (d, d)
        Covariance :math:`\Sigma`, symmetric positive semi-definite.

    Raises
    ------
    ShapeError
        If ``mean`` is not 1-D or ``cov`` is not ``(d, d)``.
    NonFiniteError
        If either holds NaN or infinity.
    ValidationError
        If ``cov`` is not symmetric PSD.
    """

    mean: NDArray[np.float64]
    cov: NDArray[np.float64]

    def __post_init__(self) -> None:
        mean = as_finite_array(real_array(self.mean, "mean"), "mean", (None,))
        cov = as_finite_array(real_array(self.cov, "cov"), "cov", (mean.size, mean.size))
        check_symmetric_psd(cov, "cov")
        object.__setattr__(self, "mean", _frozen(mean))
        object.__setattr__(self, "cov", _frozen(cov))

    @property
    def ndim(self) -> int:
        """State dimension ``d``."""
        return int(self.mean.size)

    def mahalanobis2(self, x: ArrayLike) -> float:
        r"""Squared Mahalanobis distance :math:`(x-\mu)^\top\Sigma^{-1}(x-\mu)`, ``x`` shape (d,)."""
        v = as_finite_array(x, "x", (self.ndim,)) - self.mean
        return float(v @ np.linalg.solve(self.cov, v))

    def logpdf(self, x: ArrayLike) -> float:
        r"""Log density :math:`\log p(x)` for ``x`` of shape (d,)."""
        sign, logdet = np.linalg.slogdet(self.cov)
        if sign <= 0:
            raise ValidationError("cov: log density needs a positive-definite covariance")
        return float(-0.5 * (self.ndim * np.log(2 * np.pi) + logdet + self.mahalanobis2(x)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Gaussian):
            return NotImplemented
        return bool(np.array_equal(self.mean, other.mean) and np.array_equal(self.cov, other.cov))

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Categorical:
    r"""A belief over ``K`` named discrete states, :math:`p_i = P(x = i)`.

    .. math:: p_i \ge 0, \qquad \sum_{i=1}^{K} p_i = 1

    Probabilities may be floats or :class:`fractions.Fraction` (exact
    arithmetic, for beliefs checked against hand computation); Fractions must
    sum to exactly one.

    Parameters
    ----------
    probs : array_like, shape (K,)
        Probabilities.
    labels : sequence of str, optional
        State names, unique, length ``K``; defaults to ``"0" .. "K-1"``.

    Raises
    ------
    ShapeError, NegativeProbabilityError, NotStochasticError, ValidationError
    """

    probs: NDArray[Any]
    labels: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        raw = np.asarray(self.probs, dtype=object)
        if raw.ndim != 1 or raw.size == 0:
            raise ShapeError(f"probs: expected a non-empty 1-D vector (K,), got shape {raw.shape}")
        exact = all(isinstance(p, Fraction | int) and not isinstance(p, bool) for p in raw)
        if exact:
            arr = np.array([Fraction(p) for p in raw], dtype=object)
            if any(p < 0 for p in arr):
                raise NegativeProbabilityError(f"probs: expected probabilities >= 0, got {list(map(str, arr))}")
            total = sum(arr, Fraction(0))
            if total != 1:
                raise NotStochasticError(f"probs: expected exact Fractions summing to 1, got sum {total}")
        else:
            arr = as_finite_array(real_array(raw, "probs"), "probs", (None,))
            if np.any(arr < 0):
                raise NegativeProbabilityError(f"probs: expected probabilities >= 0, got min {arr.min():.3g}")
            if abs(float(arr.sum()) - 1.0) > _SUM_TOL * max(1, arr.size):
                raise NotStochasticError(f"probs: expected a sum of 1, got {float(arr.sum()):.12g}")
        labels = tuple(str(s) for s in self.labels) if self.labels else tuple(str(i) for i in range(arr.size))
        if len(labels) != arr.size:
            raise ShapeError(f"labels: expected {arr.size} labels, got {len(labels)}")
        if len(set(labels)) != len(labels):
            raise ValidationError(f"labels: expected unique names, got {labels}")
        object.__setattr__(self, "probs", _frozen(arr))
        object.__setattr__(self, "labels", labels)

    @classmethod
    def uniform(cls, labels: Sequence[str] | int, exact: bool = False) -> Categorical:
        """A uniform belief over ``labels`` (or over ``K`` unnamed states)."""
        names = [str(i) for i in range(labels)] if isinstance(labels, int) else list(labels)
        k = len(names)
        probs = [Fraction(1, k)] * k if exact else np.full(k, 1.0 / k)
        return cls(np.array(probs, dtype=object if exact else float), tuple(names))

    @property
    def exact(self) -> bool:
        """True when the probabilities are :class:`~fractions.Fraction`."""
        return self.probs.dtype == object

    @property
    def size(self) -> int:
        """Number of states ``K``."""
        return int(self.probs.size)

    def index(self, label: str) -> int:
        """Position of ``label`` among the states."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise UnknownLabelError(f"label: {label!r} is not one of {self.labels}") from None

    def __getitem__(self, label: str | int) -> Any:
        """Probability of a state by label or index."""
        return self.probs[label if isinstance(label, int) else self.index(label)]

    def as_float(self) -> NDArray[np.float64]:
        """Probabilities as a float array of shape (K,)."""
        return np.asarray(self.probs, dtype=float)

    def argmax(self) -> str:
        """Label of the most probable state."""
        return self.labels[int(np.argmax(self.as_float()))]

    def entropy(self) -> float:
        r"""Shannon entropy :math:`-\sum_i p_i \log p_i` in nats."""
        p = self.as_float()
        nz = p[p > 0]
        return float(-(nz * np.log(nz)).sum())

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Categorical):
            return NotImplemented
        return self.labels == other.labels and bool(np.all(self.probs == other.probs))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        body = ", ".join(f"{lab}={p}" for lab, p in zip(self.labels, self.probs, strict=True))
        return f"Categorical({body})"
