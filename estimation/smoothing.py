r"""Smoothing of track kinematics: a GTSAM fixed-lag smoother, and RTS for offline runs.

The fixed-lag smoother keeps the states of the last ``lag`` seconds in a factor
graph and marginalises older ones. For a linear-Gaussian model the graph is

.. math::
    \min_{x_{0:k}} \|x_0 - \mu_0\|^2_{P_0}
    + \sum_{i=1}^{k} \|x_i - F(\Delta t_i)\, x_{i-1}\|^2_{Q(\Delta t_i)}
    + \sum_{i} \|H x_i - z_i\|^2_{R_i},

whose solution at the newest state, and its marginal covariance, equal the
Kalman filter's :math:`(\hat x_{k|k}, P_{k|k})`; states inside the window are the
fixed-lag smoothed estimates :math:`\hat x_{i|k}`. GTSAM's keys, symbols,
``CustomFactor`` Jacobians and timestamp maps stay inside this module: a user
passes and gets numpy arrays.

:func:`rts_smooth` re-exports the Rauch-Tung-Striebel smoother of
:mod:`estimation.kalman` for whole-run (offline) smoothing.
"""

from __future__ import annotations

from typing import Literal

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import as_finite_array, check_symmetric_psd
from estimation.errors import TimeOrderError, ValidationError
from estimation.kalman.filter import rts_smooth
from estimation.kalman.models import LinearMeasurement, MotionModel

__all__ = ["FixedLagSmoother", "rts_smooth"]

Array = NDArray[np.float64]


def _linear_factor(
    noise: gtsam.noiseModel.Base, keys: list[int], jacobians: list[Array], rhs: Array
) -> gtsam.CustomFactor:
    """A factor with error :math:`\\sum_k A_k x_k - b` (the Jacobians are constant)."""

    def error(this: gtsam.CustomFactor, values: gtsam.Values, h: list[Array] | None) -> Array:
        e = -rhs.copy()
        for key, a in zip(this.keys(), jacobians, strict=True):
            e = e + a @ values.atVector(key)
        if h is not None:
            for k, a in enumerate(jacobians):
                h[k] = a
        return e

    return gtsam.CustomFactor(noise, keys, error)


class FixedLagSmoother:
    r"""Fixed-lag smoother of one target's linear-Gaussian kinematics on GTSAM.

    Parameters
    ----------
    motion : MotionModel
        Gives :math:`F(\Delta t)` and :math:`Q(\Delta t)` (e.g. ``ConstantVelocity``).
    measurement : LinearMeasurement
        Gives :math:`H` and the default :math:`R`.
    lag : float
        Window length in seconds; states older than ``t_newest - lag`` are marginalised.
    method : {"incremental", "batch"}
        ``gtsam.IncrementalFixedLagSmoother`` (iSAM2) or ``gtsam.BatchFixedLagSmoother``.

    Examples
    --------
    >>> from estimation.kalman.models import ConstantVelocity, PositionMeasurement
    >>> s = FixedLagSmoother(ConstantVelocity(0.1), PositionMeasurement(0.05), lag=1.0)
    >>> s.initialize(0.0, [0, 0, 0, 0], np.eye(4))
    >>> s.update(0.1, [0.01, 0.0])
    >>> mean, cov = s.newest()
    """

    def __init__(
        self,
        motion: MotionModel,
        measurement: LinearMeasurement,
        lag: float,
        method: Literal["incremental", "batch"] = "incremental",
    ) -> None:
        if not lag > 0:
            raise ValidationError(f"lag: expected a window length > 0 seconds, got {lag}")
        self.motion = motion
        self.measurement = measurement
        self.lag = float(lag)
        if method == "incremental":
            self._smoother: gtsam.FixedLagSmoother = gtsam.IncrementalFixedLagSmoother(self.lag)
        elif method == "batch":
            self._smoother = gtsam.BatchFixedLagSmoother(self.lag)
        else:
            raise ValidationError(f"method: expected 'incremental' or 'batch', got {method!r}")
        self._times: list[float] = []
        self._keys: list[int] = []
        self._d = motion.dim

    def _key(self, k: int) -> int:
        return int(gtsam.symbol("x", k))

    def initialize(self, t: float, mean: ArrayLike, cov: ArrayLike) -> None:
        r"""Start the graph with the prior :math:`x(t) \sim \mathcal{N}(\mu_0, P_0)`.

        Parameters
        ----------
        t : float
            Time of the prior, seconds.
        mean : array_like, shape (d,)
        cov : array_like, shape (d, d)
        """
        if self._keys:
            raise ValidationError("initialize: the smoother already holds states")
        mu = as_finite_array(mean, "mean", (self._d,))
        p0 = as_finite_array(cov, "cov", (self._d, self._d))
        check_symmetric_psd(p0, "cov")
        key = self._key(0)
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.PriorFactorVector(key, mu, gtsam.noiseModel.Gaussian.Covariance(p0)))
        values = gtsam.Values()
        values.insert(key, mu)
        self._push(graph, values, key, float(t))

    def _push(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, key: int, t: float) -> None:
        self._smoother.update(graph, values, {key: t})
        self._times.append(t)
        self._keys.append(key)

    def update(self, t: float, z: ArrayLike | None, R: ArrayLike | None = None) -> None:
        r"""Add the state at time ``t``, linked to the previous by the motion model,
        and observed by ``z`` (or unobserved when ``z`` is None).

        Parameters
        ----------
        t : float
            Seconds, not earlier than the previous state.
        z : array_like, shape (m,) or None
        R : array_like, shape (m, m), optional
            Measurement covariance; defaults to the model's.

        Raises
        ------
        TimeOrderError
            If ``t`` is earlier than the previous state.
        """
        if not self._keys:
            raise ValidationError("update: call initialize() first")
        t = float(t)
        dt = t - self._times[-1]
        if dt < 0:
            raise TimeOrderError(f"t: expected a time >= {self._times[-1]}, got {t}")
        prev, key = self._keys[-1], self._key(len(self._keys))
        f, q = self.motion.F(dt), self.motion.Q(dt)
        graph = gtsam.NonlinearFactorGraph()
        # A zero-length step has Q = 0; a tiny floor keeps the factor well defined.
        q = q + 1e-12 * np.eye(self._d)
        graph.add(
            _linear_factor(
                gtsam.noiseModel.Gaussian.Covariance(q), [prev, key], [-f, np.eye(self._d)],
                np.zeros(self._d),
            )
        )
        est = self._smoother.calculateEstimate().atVector(prev)
        values = gtsam.Values()
        values.insert(key, f @ est)
        if z is not None:
            m = self.measurement.dim
            zz = as_finite_array(z, "z", (m,))
            r = self.measurement.R if R is None else as_finite_array(R, "R", (m, m))
            graph.add(
                _linear_factor(
                    gtsam.noiseModel.Gaussian.Covariance(np.asarray(r, dtype=float)), [key],
                    [np.asarray(self.measurement.H, dtype=float)], zz,
                )
            )
        self._push(graph, values, key, t)

    def newest(self) -> tuple[Array, Array]:
        r"""Mean (d,) and marginal covariance (d, d) of the newest state, :math:`(\hat x_{k|k}, P_{k|k})`."""
        if not self._keys:
            raise ValidationError("newest: the smoother holds no state yet")
        key = self._keys[-1]
        est = self._smoother.calculateEstimate()
        return np.asarray(est.atVector(key), dtype=float), self._marginal(est, key)

    def _marginal(self, est: gtsam.Values, key: int) -> Array:
        if isinstance(self._smoother, gtsam.IncrementalFixedLagSmoother):
            return np.asarray(self._smoother.marginalCovariance(key), dtype=float)
        # The batch smoother keeps the marginalised past as a linear container factor
        # in its graph, so the marginal of that graph is the right one.
        factors = self._smoother.getFactors()  # type: ignore[attr-defined]
        graph = gtsam.NonlinearFactorGraph()
        for i in range(factors.size()):
            f = factors.at(i)
            if f is not None:
                graph.add(f)
        return np.asarray(gtsam.Marginals(graph, est).marginalCovariance(key), dtype=float)

    def window(self) -> tuple[Array, Array, Array]:
        r"""Smoothed states still in the window.

        Returns
        -------
        times : ndarray, shape (K,)
        means : ndarray, shape (K, d)
            :math:`\hat x_{i|k}`.
        covs : ndarray, shape (K, d, d)
            Marginal covariances.
        """
        est = self._smoother.calculateEstimate()
        live = [(t, k) for t, k in zip(self._times, self._keys, strict=True) if est.exists(k)]
        times = np.array([t for t, _ in live])
        means = np.array([est.atVector(k) for _, k in live]).reshape(len(live), self._d)
        covs = np.array([self._marginal(est, k) for _, k in live]).reshape(
            len(live), self._d, self._d
        )
        return times, means, covs
