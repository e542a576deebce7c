r"""Probability calibration and reliability diagrams.

A detector's score is turned into a probability that the tracker can use as a
likelihood. Two calibrators, both fitted on **out-of-fold** (validation)
predictions:

* ``"isotonic"`` (two classes): the monotone step function :math:`g` minimising
  :math:`\sum_i (y_i - g(s_i))^2` over validation scores :math:`s_i` of the
  positive class (pool-adjacent-violators, :class:`sklearn.isotonic.IsotonicRegression`),
  applied by linear interpolation between its knots and clipped to
  ``[eps, 1 - eps]`` so no detection is ever certain;
* ``"temperature"`` (any number of classes): :math:`p_k \propto p_k^{1/T}` with
  :math:`T` minimising the validation negative log-likelihood.

The reliability curve bins predicted probabilities and compares each bin's mean
prediction with its observed frequency; the expected calibration error is
:math:`\mathrm{ECE} = \sum_b \frac{n_b}{n} |\bar p_b - \bar y_b|`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import as_finite_array, check_int, real_scalar
from estimation.errors import ShapeError, ValidationError

__all__ = ["Calibrator", "reliability_curve", "expected_calibration_error"]


@dataclass
class Calibrator:
    """Maps raw class probabilities (N, C) to calibrated ones.

    Parameters
    ----------
    method : {"isotonic", "temperature", "none"}
    eps : float
        Isotonic outputs are clipped to ``[eps, 1 - eps]``.
    """

    method: str = "isotonic"
    eps: float = 1e-3
    knots_x_: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), init=False)
    knots_y_: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), init=False)
    temperature_: float = field(default=1.0, init=False)

    def __post_init__(self) -> None:
        if self.method not in ("isotonic", "temperature", "none"):
            raise ValidationError(
                f"method: expected 'isotonic', 'temperature' or 'none', got {self.method!r}"
            )
        if not (np.isfinite(self.eps) and 0.0 <= self.eps < 0.5):  # eps >= 0.5 inverts the outputs
            raise ValidationError(f"eps: expected a value in [0, 0.5), got {self.eps}")

    def fit(self, proba: ArrayLike, y_index: ArrayLike) -> Calibrator:
        """Fit on validation probabilities ``proba`` (N, C) and true class indices (N,).

        Parameters
        ----------
        proba : array_like, shape (N, C)
            Out-of-fold predicted class probabilities; ``C = 2`` for ``"isotonic"``.
        y_index : array_like of int, shape (N,)
            True class of each row as a column index in ``[0, C)``.

        Returns
        -------
        Calibrator
            ``self``: ``"isotonic"`` sets the knots ``knots_x_``, ``knots_y_`` of the
            step function fitted to column 1; ``"temperature"`` sets ``temperature_``,
            searched in :math:`[e^{-3}, e^{3}]`; ``"none"`` only checks the inputs.

        Raises
        ------
        ShapeError, NonFiniteError
            ``proba`` not 2-D, ``y_index`` not of shape (N,), or either not finite.
        ValidationError
            ``y_index`` not integer class indices in ``[0, C)``, or ``"isotonic"`` with
            ``C != 2``.
        """
        p = as_finite_array(proba, "proba", (None, None))
        raw = as_finite_array(y_index, "y_index", (p.shape[0],))
        yi = raw.astype(np.int64)
        if np.any(yi != raw) or np.any((yi < 0) | (yi >= p.shape[1])):
            raise ValidationError(f"y_index: expected class indices in [0, {p.shape[1]}), got values in "
                                  f"[{raw.min() if raw.size else 0}, {raw.max() if raw.size else 0}]")
        if self.method == "isotonic":
            if p.shape[1] != 2:
                raise ValidationError(
                    f"proba: isotonic calibration expects two classes, got {p.shape[1]}"
                )
            from sklearn.isotonic import IsotonicRegression

            iso = IsotonicRegression(y_min=0.0, y_max=1.0, out_of_bounds="clip")
            iso.fit(p[:, 1], (yi == 1).astype(float))
            self.knots_x_ = np.asarray(iso.X_thresholds_, dtype=float)
            self.knots_y_ = np.asarray(iso.y_thresholds_, dtype=float)
        elif self.method == "temperature":
            from scipy.optimize import minimize_scalar

            logp = np.log(np.clip(p, 1e-12, 1.0))

            def nll(log_t: float) -> float:
                z = logp / np.exp(log_t)
                z = z - z.max(axis=1, keepdims=True)
                lse = np.log(np.exp(z).sum(axis=1))
                return float(np.mean(lse - z[np.arange(z.shape[0]), yi]))

            res = minimize_scalar(nll, bounds=(-3.0, 3.0), method="bounded")
            self.temperature_ = float(np.exp(res.x))
        return self

    def transform(self, proba: ArrayLike) -> NDArray[np.float64]:
        """Calibrated probabilities, shape (N, C), rows summing to one (``"none"``: as given).

        ``"temperature"`` before :meth:`fit` uses :math:`T = 1` (rows renormalised);
        ``"isotonic"`` before :meth:`fit` raises.

        Parameters
        ----------
        proba : array_like, shape (N, C)
            Raw class probabilities; ``C = 2`` for ``"isotonic"``.

        Returns
        -------
        ndarray of float64, shape (N, C)
            ``"isotonic"``: ``(1 - g(p_1), g(p_1))`` with ``g`` interpolated between the
            knots and clipped to ``[eps, 1 - eps]``; ``"temperature"``: the rows of
            :math:`p^{1/T}` normalised; ``"none"``: ``proba`` unchanged (as float64).

        Raises
        ------
        ShapeError, NonFiniteError
            For ``proba`` that is not (N, C) or holds NaN / inf (a NaN row came back NaN).
        ValidationError
            ``"isotonic"`` before :meth:`fit`.
        """
        p = as_finite_array(proba, "proba", (None, None))
        if self.method == "isotonic":
            if p.ndim != 2 or p.shape[1] != 2:
                raise ShapeError(f"proba: isotonic calibration expects shape (N, 2), got {p.shape}")
            if self.knots_x_.size == 0:
                raise ValidationError("knots_x_: the Calibrator is not fitted; call fit() first")
            p1 = np.interp(p[:, 1], self.knots_x_, self.knots_y_)
            p1 = np.clip(p1, self.eps, 1.0 - self.eps)
            return np.column_stack((1.0 - p1, p1))
        if self.method == "temperature":
            z = np.log(np.clip(p, 1e-12, 1.0)) / self.temperature_
            e = np.exp(z - z.max(axis=1, keepdims=True))
            return np.asarray(e / e.sum(axis=1, keepdims=True))
        return p

    def to_json(self) -> dict[str, Any]:
        """JSON-able state.

        Returns
        -------
        dict of str to object
            ``method``, ``eps``, ``knots_x`` and ``knots_y`` (lists of float) and
            ``temperature``.
        """
        return {"method": self.method, "eps": self.eps, "knots_x": self.knots_x_.tolist(),
                "knots_y": self.knots_y_.tolist(), "temperature": self.temperature_}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Calibrator:
        """Rebuild from :meth:`to_json`.

        Parameters
        ----------
        d : dict of str to object
            A dictionary as returned by :meth:`to_json`.

        Returns
        -------
        Calibrator
            The calibrator with its fitted knots and temperature.

        Raises
        ------
        ValidationError
            Named by field: ``method`` not one of the three names, ``eps`` not a number in
            ``[0, 0.5)``, ``temperature`` not a finite number > 0 (0 gave NaN probabilities, a
            negative one inverted them), ``knots_x`` / ``knots_y`` not lists of finite numbers of
            one length, ``knots_x`` not increasing or ``knots_y`` not non-decreasing in [0, 1]
            (what an isotonic fit gives; ``np.interp`` read others silently wrong, or failed at
            the first prediction).
        """
        if not isinstance(d, dict):
            raise ValidationError(f"calibrator: expected a JSON object, got {type(d).__name__}")
        method = d["method"]
        if not isinstance(method, str):
            raise ValidationError(f"method: expected 'isotonic', 'temperature' or 'none', got {method!r}")
        c = cls(method=method, eps=real_scalar(d["eps"], "eps"))
        knots = []
        for name in ("knots_x", "knots_y"):
            v = d[name]
            if not isinstance(v, list) or not all(isinstance(e, int | float) and not isinstance(e, bool)
                                                  for e in v):
                raise ValidationError(f"{name}: expected a list of numbers, got {v!r}")
            arr = np.asarray(v, dtype=float)
            if not np.isfinite(arr).all():
                raise ValidationError(f"{name}: expected finite numbers, got {v!r}")
            knots.append(arr)
        kx, ky = knots
        if kx.size != ky.size:
            raise ValidationError(f"knots_x, knots_y: expected one y per x, got {kx.size} and {ky.size} knots")
        if np.any(np.diff(kx) <= 0):
            raise ValidationError("knots_x: expected increasing positions")
        if np.any(np.diff(ky) < 0) or np.any((ky < 0) | (ky > 1)):
            raise ValidationError("knots_y: expected non-decreasing probabilities in [0, 1]")
        t = real_scalar(d["temperature"], "temperature")
        if not (np.isfinite(t) and t > 0):
            raise ValidationError(f"temperature: expected a finite number > 0, got {t}")
        c.knots_x_, c.knots_y_, c.temperature_ = kx, ky, t
        return c


def reliability_curve(
    y_true: ArrayLike, prob: ArrayLike, n_bins: int = 10
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    r"""Mean prediction, observed frequency and count per equal-width bin of ``prob``.

    Bin :math:`b = \min(\lfloor p B \rfloor, B - 1)`: :math:`[b/B, (b+1)/B)`, the last one
    closed, so a probability on an edge goes to the upper bin (scikit-learn's
    ``calibration_curve(strategy="uniform")`` puts it in the lower one; the two agree
    wherever no prediction lies exactly on an edge).

    Parameters
    ----------
    y_true : array_like of {0, 1}, shape (N,)
    prob : array_like, shape (N,)
        Predicted probability of class 1, in [0, 1].
    n_bins : int
        :math:`B \ge 1`.

    Returns
    -------
    mean_pred, frac_pos : ndarray, shape (B,)
        NaN in empty bins.
    counts : ndarray of int, shape (B,)

    Raises
    ------
    ValidationError
        No prediction, a probability outside [0, 1], a label other than 0 / 1, or ``n_bins < 1``.
    ShapeError, NonFiniteError
        ``prob`` not of ``y_true``'s shape (N,), or not finite.
    """
    n_bins = check_int(n_bins, "n_bins", 1)
    y = np.asarray(y_true, dtype=float)
    if y.ndim != 1:
        raise ShapeError(f"y_true: expected a 1-D array of 0/1 labels, got shape {y.shape}")
    p = as_finite_array(prob, "prob", (y.size,))
    if y.size == 0:
        raise ValidationError("prob: expected at least one prediction, got none")
    if not np.isin(y, (0.0, 1.0)).all():
        raise ValidationError("y_true: expected labels 0 or 1")
    if p.min() < -1e-9 or p.max() > 1.0 + 1e-9:  # rounding (a mean of fractions) is clipped
        raise ValidationError(f"prob: expected probabilities in [0, 1], got values in [{p.min():.6g}, {p.max():.6g}]")
    p = np.clip(p, 0.0, 1.0)
    b = np.minimum((p * n_bins).astype(int), n_bins - 1)
    counts = np.bincount(b, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_pred = np.bincount(b, weights=p, minlength=n_bins) / counts
        frac = np.bincount(b, weights=y, minlength=n_bins) / counts
    return mean_pred, frac, counts


def expected_calibration_error(y_true: ArrayLike, prob: ArrayLike, n_bins: int = 10) -> float:
    r""":math:`\sum_b \frac{n_b}{n} |\bar p_b - \bar y_b|` over the bins of :func:`reliability_curve`.

    Empty bins contribute nothing.

    Parameters
    ----------
    y_true : array_like of {0, 1}, shape (N,)
        True labels.
    prob : array_like, shape (N,)
        Predicted probability of class 1, in [0, 1].
    n_bins : int, optional
        Number of equal-width bins :math:`B \ge 1` (default 10).

    Returns
    -------
    float
        The expected calibration error, in [0, 1].

    Raises
    ------
    ValidationError, ShapeError, NonFiniteError
        As :func:`reliability_curve`.
    """
    mp, fr, n = reliability_curve(y_true, prob, n_bins)
    ok = n > 0
    return float(np.sum(n[ok] * np.abs(mp[ok] - fr[ok])) / n.sum())
