r"""Track kinematics on the batched Kalman bank: constant velocity, or an IMM of two modes.

With one motion model the tracks are one :class:`~estimation.kalman.KalmanFilterBank`.
With two (moving: constant velocity; stopped: near-stationary, on the same state)
it is an interacting multiple model filter (Blom and Bar-Shalom 1988), batched
over tracks. With mode probabilities :math:`\mu_i`, switching matrix
:math:`\pi_{ij}(\Delta t) = P(m_k = j \mid m_{k-1} = i)` (a symmetric two-state
chain with rate :math:`\lambda`: :math:`\pi_{ij} = \tfrac12(1 - e^{-2\lambda\Delta t})`
for :math:`i \ne j`):

.. math::
    c_j = \sum_i \pi_{ij}\mu_i, \quad \mu_{i|j} = \pi_{ij}\mu_i / c_j, \quad
    x^0_j = \sum_i \mu_{i|j} x_i, \quad
    P^0_j = \sum_i \mu_{i|j}\bigl(P_i + (x_i - x^0_j)(x_i - x^0_j)^\top\bigr),

then each mode is predicted and updated by its bank, the mode probabilities are
updated with the innovation likelihoods :math:`\mu_j \propto \mathcal N(\nu_j; 0, S_j)\, c_j`,
and the reported estimate is the moment-matched mixture
:math:`x = \sum_j \mu_j x_j`, :math:`P = \sum_j \mu_j (P_j + (x_j - x)(x_j - x)^\top)`.

JPDA updates (single-mode classes only) use the combined innovation
:math:`\bar\nu = \sum_j \beta_j \nu_j` and

.. math::
    P \leftarrow \beta_0 P + (1 - \beta_0)(P - K S K^\top)
      + K\Bigl(\sum_j \beta_j \nu_j\nu_j^\top - \bar\nu\bar\nu^\top\Bigr)K^\top .
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from estimation.kalman import KalmanFilterBank, PositionMeasurement
from estimation.kalman._common import symmetrise
from estimation.tracking.gating import GatedPairs

if TYPE_CHECKING:
    from estimation.tracking.tracker import ObjectClass

__all__ = ["Kinematics"]

Array = NDArray[np.float64]
_LOG_2PI = float(np.log(2.0 * np.pi))


class Kinematics:
    """The kinematic states of one class's tracks (internal to the tracker)."""

    def __init__(self, banks: list[KalmanFilterBank], switch_rate: float) -> None:
        self.banks = banks
        self.switch_rate = float(switch_rate)
        r = len(banks)
        self.means = np.zeros((r, 0, 4))
        self.covs = np.zeros((r, 0, 4, 4))
        self.mu = np.zeros((0, r))
        self._combined: tuple[Array, Array] | None = None

    @classmethod
    def empty(cls, c: ObjectClass) -> Kinematics:
        """No tracks yet, with the class's motion models."""
        meas = PositionMeasurement(0.05)
        models = [c.motion] if c.stationary is None else [c.motion, c.stationary]
        return cls([KalmanFilterBank(m, meas) for m in models], c.mode_switch_rate)

    @property
    def n(self) -> int:
        return int(self.mu.shape[0])

    @property
    def n_modes(self) -> int:
        return len(self.banks)

    def mode_probs(self) -> Array | None:
        """Mode probabilities (N, r), or None for a single mode."""
        return None if self.n_modes == 1 else self.mu.copy()

    def append(self, mean: Array, cov: Array) -> None:
        """Add tracks with states (n, 4) and covariances (n, 4, 4) (all modes alike)."""
        r = self.n_modes
        self.means = np.concatenate([self.means, np.broadcast_to(mean, (r, *mean.shape))], axis=1)
        self.covs = np.concatenate([self.covs, np.broadcast_to(cov, (r, *cov.shape))], axis=1)
        self.mu = np.concatenate([self.mu, np.full((mean.shape[0], r), 1.0 / r)])
        self._combined = None

    def keep(self, mask: NDArray[np.bool_]) -> None:
        self.means, self.covs, self.mu = self.means[:, mask], self.covs[:, mask], self.mu[mask]
        self._combined = None

    def predict(self, dt: float) -> None:
        if self.n == 0:
            return
        if self.n_modes == 2:
            self._mix(dt)
        for j, bank in enumerate(self.banks):
            self.means[j], self.covs[j] = bank.predict(self.means[j], self.covs[j], dt)
        self._combined = None

    def _mix(self, dt: float) -> None:
        p = 0.5 * -np.expm1(-2.0 * self.switch_rate * dt)
        pi = np.array([[1.0 - p, p], [p, 1.0 - p]])
        c = self.mu @ pi  # (N, r)
        w = self.mu[:, :, None] * pi[None, :, :] / np.maximum(c[:, None, :], 1e-300)  # (N, i, j)
        x0 = np.einsum("nij,ind->jnd", w, self.means)
        dx = self.means[:, None] - x0[None, :]  # (i, j, N, d)
        spread = self.covs[:, None] + dx[..., :, None] * dx[..., None, :]
        self.covs = symmetrise(np.einsum("nij,ijnde->jnde", w, spread))
        self.means = x0
        self.mu = c

    def combined(self) -> tuple[Array, Array]:
        """Moment-matched state (N, 4) and covariance (N, 4, 4)."""
        if self._combined is None:
            if self.n_modes == 1:
                self._combined = (self.means[0], self.covs[0])
            else:
                x = np.einsum("nj,jnd->nd", self.mu, self.means)
                dx = self.means - x[None]
                p = np.einsum("nj,jnde->nde", self.mu, self.covs + dx[..., :, None] * dx[..., None, :])
                self._combined = (x, symmetrise(p))
        return self._combined

    def update(self, tracks: NDArray[np.int64], z: Array, r: Array) -> None:
        """Kalman-update the listed tracks with measurements (A, 2) and covariances (A, 2, 2)."""
        if tracks.size == 0:
            return
        mask = np.zeros(self.n, dtype=bool)
        mask[tracks] = True
        zz = np.zeros((self.n, 2))
        rr = np.broadcast_to(np.eye(2), (self.n, 2, 2)).copy()
        zz[tracks], rr[tracks] = z, r
        loglik = np.zeros((self.n, self.n_modes))
        for j, bank in enumerate(self.banks):
            if self.n_modes > 1:
                loglik[:, j] = bank.log_likelihood(self.means[j], self.covs[j], zz, rr)
            self.means[j], self.covs[j] = bank.update(self.means[j], self.covs[j], zz, mask, rr)
        if self.n_modes > 1:
            post = np.log(np.maximum(self.mu, 1e-300)) + loglik
            post = np.exp(post - post.max(axis=1, keepdims=True))
            post /= post.sum(axis=1, keepdims=True)
            self.mu = np.where(mask[:, None], post, self.mu)
        self._combined = None

    def update_jpda(
        self, pairs: GatedPairs, beta: Array, beta0: Array, z: Array, r: Array
    ) -> None:
        """JPDA update of a single-mode bank, see the module docstring."""
        if len(pairs) == 0:
            return
        x, p = self.means[0], self.covs[0]
        rows, cols = pairs.rows, pairs.cols
        r_nom = r.mean(axis=0)
        s = p[:, :2, :2] + r_nom
        k = np.linalg.solve(s, p[:, :2, :]).transpose(0, 2, 1)  # P H^T S^-1, (N, 4, 2)
        nu = z[cols] - x[rows, :2]
        nubar = np.zeros((self.n, 2))
        np.add.at(nubar, rows, beta[:, None] * nu)
        outer = np.zeros((self.n, 2, 2))
        np.add.at(outer, rows, beta[:, None, None] * nu[:, :, None] * nu[:, None, :])
        spread = outer - nubar[:, :, None] * nubar[:, None, :]
        kt = k.transpose(0, 2, 1)
        p_upd = p - k @ s @ kt
        b0 = beta0[:, None, None]
        self.means[0] = x + (k @ nubar[:, :, None])[:, :, 0]
        self.covs[0] = symmetrise(b0 * p + (1.0 - b0) * p_upd + k @ spread @ kt)
        self._combined = None
