r"""Track kinematics on the batched Kalman bank: constant velocity, or an IMM of two modes.

With one motion model the tracks are one :class:`~estimation.kalman.KalmanFilterBank`.
With two (moving: constant velocity; stopped: near-stationary, on the same state)
they are an :class:`~estimation.kalman.imm.IMMBank` (Blom and Bar-Shalom 1988)
whose mode chain switches at rate :math:`\lambda` per second, so over a step
:math:`\Delta t` the column-stochastic transition is

.. math:: T_{ij}(\Delta t) = \tfrac12\bigl(1 - e^{-2\lambda\Delta t}\bigr), \quad i \ne j,

(one IMM bank is kept per distinct step, rounded to a millisecond). The reported
estimate is the IMM's moment-matched mixture.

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
from estimation.kalman.imm import IMMBank, IMMBankState
from estimation.kalman.models import MotionModel
from estimation.tracking.gating import GatedPairs

if TYPE_CHECKING:
    from estimation.tracking.tracker import ObjectClass

__all__ = ["Kinematics"]

Array = NDArray[np.float64]
_MEASUREMENT = PositionMeasurement(0.05)  # H only; every update passes its own R
_MAX_CACHED_STEPS = 64


class Kinematics:
    r"""The kinematic states of one class's tracks (internal to the tracker).

    Parameters
    ----------
    models : list of MotionModel
        One model (a Kalman bank) or two (an IMM bank).
    switch_rate : float
        IMM mode switching rate :math:`\lambda` (1/s).
    """

    def __init__(self, models: list[MotionModel], switch_rate: float) -> None:
        self.models = models
        self.switch_rate = float(switch_rate)
        self._bank = KalmanFilterBank(models[0], _MEASUREMENT)
        self._imms: dict[float, IMMBank] = {}
        self._fixed_r: dict[tuple[float, ...], KalmanFilterBank] = {}
        r = len(models)
        self._state = IMMBankState(np.zeros((0, r, 4)), np.zeros((0, r, 4, 4)), np.zeros((0, r)))
        self._combined: tuple[Array, Array] | None = None

    @classmethod
    def empty(cls, c: ObjectClass) -> Kinematics:
        """No tracks yet, with the class's motion models."""
        models = [c.motion] if c.stationary is None else [c.motion, c.stationary]
        return cls(models, c.mode_switch_rate)

    def _imm(self, dt: float) -> IMMBank:
        key = round(dt, 3)
        bank = self._imms.get(key)
        if bank is None:
            if len(self._imms) >= _MAX_CACHED_STEPS:
                self._imms.clear()
            p = 0.5 * -np.expm1(-2.0 * self.switch_rate * key)
            bank = IMMBank(self.models, [[1.0 - p, p], [p, 1.0 - p]], _MEASUREMENT)
            self._imms[key] = bank
        return bank

    @property
    def n(self) -> int:
        return self._state.n

    @property
    def n_modes(self) -> int:
        return len(self.models)

    @property
    def mu(self) -> Array:
        """Mode probabilities (N, r)."""
        return self._state.probs

    def mode_probs(self) -> Array | None:
        """Mode probabilities (N, r), or None for a single mode."""
        return None if self.n_modes == 1 else self._state.probs.copy()

    def _set(self, means: Array, covs: Array, probs: Array) -> None:
        self._state = IMMBankState(means, covs, probs)
        self._combined = None

    def append(self, mean: Array, cov: Array) -> None:
        """Add tracks with states (n, 4) and covariances (n, 4, 4) (all modes alike)."""
        r = self.n_modes
        new = IMMBankState(
            np.repeat(mean[:, None], r, axis=1),
            np.repeat(cov[:, None], r, axis=1),
            np.full((mean.shape[0], r), 1.0 / r),
        )
        self._state = self._state.concatenate(new)
        self._combined = None

    def keep(self, mask: NDArray[np.bool_]) -> None:
        self._state = self._state.take(mask)
        self._combined = None

    def predict(self, dt: float) -> None:
        if self.n == 0:
            return
        if self.n_modes == 1:
            m, p = self._bank.predict(self._state.means[:, 0], self._state.covs[:, 0], dt)
            self._set(m[:, None], p[:, None], self._state.probs)
        else:
            self._state = self._imm(dt).predict(self._state, dt)
            self._combined = None

    def combined(self) -> tuple[Array, Array]:
        """Moment-matched state (N, 4) and covariance (N, 4, 4)."""
        if self._combined is None:
            if self.n_modes == 1:
                self._combined = (self._state.means[:, 0], self._state.covs[:, 0])
            else:
                self._combined = self._state.combined()
        return self._combined

    def _bank_for(self, r: Array, common: Array | None = None) -> tuple[KalmanFilterBank, bool]:
        """A bank whose model R is the common covariance of ``r`` (A, 2, 2), if there is one.

        Returns the bank and whether per-track R must still be passed. Detectors
        usually report one fixed covariance; a bank built on it skips the per-call
        check of N covariance matrices. ``common``, when the caller already knows
        the shared covariance (2, 2), saves the comparison.
        """
        if common is None:
            if not np.all(r == r[0]):
                return self._bank, True
            common = r[0]
        key = tuple(common.ravel().tolist())
        bank = self._fixed_r.get(key)
        if bank is None:
            if len(self._fixed_r) >= _MAX_CACHED_STEPS:
                self._fixed_r.clear()
            bank = KalmanFilterBank(self.models[0], PositionMeasurement(common))
            self._fixed_r[key] = bank
        return bank, False

    def update(
        self, tracks: NDArray[np.int64], z: Array, r: Array, common_r: Array | None = None
    ) -> None:
        """Kalman-update the listed tracks with measurements (A, 2) and covariances (A, 2, 2).

        ``common_r`` (2, 2): the covariance every row of ``r`` equals, if known.
        """
        if tracks.size == 0:
            return
        mask = np.zeros(self.n, dtype=bool)
        mask[tracks] = True
        zz = np.zeros((self.n, 2))
        zz[tracks] = z
        if self.n_modes == 1:
            bank, per_track = self._bank_for(r, common_r)
            rr = None
            if per_track:
                rr = np.broadcast_to(np.eye(2), (self.n, 2, 2)).copy()
                rr[tracks] = r
            m, p = bank.update(self._state.means[:, 0], self._state.covs[:, 0], zz, mask, rr)
            self._set(m[:, None], p[:, None], self._state.probs)
        else:
            rr = np.broadcast_to(np.eye(2), (self.n, 2, 2)).copy()
            rr[tracks] = r
            self._state = self._imm(0.0).update(self._state, zz, mask, rr)
            self._combined = None

    def update_jpda(
        self, pairs: GatedPairs, beta: Array, beta0: Array, z: Array, r: Array
    ) -> None:
        """JPDA update of a single-mode bank, see the module docstring."""
        if len(pairs) == 0:
            return
        x, p = self._state.means[:, 0], self._state.covs[:, 0]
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
        mean = x + (k @ nubar[:, :, None])[:, :, 0]
        cov = symmetrise(b0 * p + (1.0 - b0) * p_upd + k @ spread @ kt)
        self._set(mean[:, None], cov[:, None], self._state.probs)
