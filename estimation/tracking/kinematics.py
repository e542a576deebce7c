r"""Track kinematics: one motion model in growable arrays, or an IMM of two modes.

With one motion model (:class:`SingleModelKinematics`) the tracks are ``N`` Kalman
filters on :math:`[x, y, v_x, v_y]` stored in arrays that grow by doubling, so a
birth writes rows instead of copying the whole state. They run the equations of
:class:`~estimation.kalman.KalmanFilterBank` with the position measurement
:math:`H = [I_2\;0]` written out: prediction

.. math:: x \leftarrow F x, \qquad P \leftarrow \operatorname{sym}(F P F^\top) + Q,

computed for all tracks as one product of the flattened covariances with the
symmetrised Kronecker product :math:`\tfrac12 (I + T)(F \otimes F)` (equal to the
bank's two products up to rounding), and, for the tracks with a detection only, the
update with the 2x2 closed-form inverse of :math:`S = P_{xy} + R`,

.. math::
    K = P H^\top S^{-1}, \quad x \leftarrow x + K (z - H x), \quad
    P \leftarrow P - K H P,

which for this gain is the value of the bank's Joseph form
:math:`(I - KH) P (I - KH)^\top + K R K^\top`, factorised there as
:math:`L - (L H^\top - K R) K^\top` with :math:`L = P - K H P`: the correction
:math:`(L H^\top - K R) = P H^\top - K S` is zero up to rounding, so the two agree
to rounding. That rounding is not PSD-safe at extreme conditioning: a track born from a
detection of correlation 0.999999 and updated again at the same stamp with
:math:`R = \mathrm{diag}(10^{-12}, 10^{-6})` gets a variance of :math:`-7 \cdot 10^{-11}` m²,
where the Joseph form keeps :math:`+10^{-12}` (found by a hypothesis search; no such case
with ``dt > 0``). The update is computed on the upper triangle and mirrored, so
:math:`P` stays exactly symmetric. The bank's input checks are skipped because the
tracker validates detections at its edge and feeds back its own states.

With two motion models (moving: constant velocity; stopped: near-stationary, on the
same state) the tracks are an :class:`~estimation.kalman.imm.IMMBank` (Blom and
Bar-Shalom 1988), :class:`IMMKinematics`, whose mode chain switches at rate
:math:`\lambda` per second, so over a step :math:`\Delta t` the column-stochastic
transition is

.. math:: T_{ij}(\Delta t) = \tfrac12\bigl(1 - e^{-2\lambda\Delta t}\bigr), \quad i \ne j,

(one IMM bank, its mode transition set from each step itself). The reported
estimate is the IMM's moment-matched mixture.

JPDA updates use the combined innovation :math:`\bar\nu = \sum_j \beta_j \nu_j` and

.. math::
    P \leftarrow \beta_0 P + (1 - \beta_0)(P - K S K^\top)
      + K\Bigl(\sum_j \beta_j \nu_j\nu_j^\top - \bar\nu\bar\nu^\top\Bigr)K^\top .

An IMM class applies this PDA update to each mode :math:`m` with its own :math:`K_m,
S_m, \nu_{mj}` and the association weights :math:`\beta` of the combined estimate, and
weighs the modes by their PDA likelihoods (the IMM-PDAF of Bar-Shalom and Li, with the
JPDA marginals shared by the modes),

.. math::
    \mu_m \leftarrow \frac{\mu_m \Lambda_m}{\sum_k \mu_k \Lambda_k}, \qquad
    \Lambda_m = 1 - P_D P_G + \frac{P_D}{\lambda} \sum_j \rho_j\,
      \mathcal N(\nu_{mj}; 0, S_m),

over the track's gated detections, with :math:`\rho_j` the detection's class likelihood
ratio (1 without class evidence). With :math:`P_D P_G = 1` and one detection
(:math:`\beta = 1`) this is the IMM's own update.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import NDArray

from estimation.errors import ValidationError
from estimation.kalman import PositionMeasurement
from estimation.kalman._common import symmetrise
from estimation.kalman.filter import _fq_from
from estimation.kalman.imm import IMMBank, IMMBankState
from estimation.kalman.models import MotionModel, check_dt
from estimation.tracking.gating import GatedPairs

if TYPE_CHECKING:
    from estimation.tracking.tracker import ObjectClass

__all__ = ["IMMKinematics", "Kinematics", "SingleModelKinematics"]

Array = NDArray[np.float64]
_MEASUREMENT = PositionMeasurement(0.05)  # H only; every update passes its own R
_MAX_CACHED_STEPS = 64
_MAX_CACHED_Q_ROWS = 8
_MIN_CAPACITY = 16
_UPPER = [(i, j) for i in range(4) for j in range(i, 4)]
# Index arrays of the update on row-major flattened 4x4 covariances (entry (i, j) at 4 i + j):
_S_ENTRIES = np.array([0, 1, 4, 5])
"""The position block :math:`P_{xy}` as [00, 01, 10, 11]."""
_REVERSED = np.array([3, 2, 1, 0])
_ADJUGATE = np.array([3, 1, 2, 0])
_ADJUGATE_SIGNS = np.array([1.0, -1.0, -1.0, 1.0])
"""adj [[a, b], [c, d]] = [[d, -b], [-c, a]]."""
_PACKED_ADJUGATE = np.array([2, 1, 1, 0])
"""The adjugate's entries from the gate's rows (S00, S01, S11, |S|)."""
_GAIN_P = np.array([4 * i + k for k in range(2) for i in range(4) for _ in range(2)])
_GAIN_S = np.array([2 * k + j for k in range(2) for _ in range(4) for j in range(2)])
"""Factors :math:`P_{ik}` and :math:`S^{-1}_{kj}` of :math:`K_{ij}` for k = 0, then k = 1."""
_GAIN_SIGNS = _ADJUGATE_SIGNS[_GAIN_S]
_PACKED_GAIN_S = _PACKED_ADJUGATE[_GAIN_S]
_FULL_GAIN_S = _ADJUGATE[_GAIN_S]
""":math:`S^{-1}` factors of the gain gathered from the gate's rows, or from (S00, S01, S10, S11)."""
_INNOVATION = np.array([0, 1] * 4)
_UPPER_K = np.array([2 * i + k for k in range(2) for i, _ in _UPPER])
_UPPER_P = np.array([4 * j + k for k in range(2) for _, j in _UPPER])
"""Factors :math:`K_{ik}` and :math:`P_{jk}` of :math:`(K P_c^\\top)_{ij}`, i <= j, k = 0, then 1."""
_FROM_UPPER = np.array([_UPPER.index((min(i, j), max(i, j))) for i in range(4) for j in range(4)])
_FULL_K = np.array([2 * min(i, j) + k for k in range(2) for i in range(4) for j in range(4)])
_FULL_P = np.array([4 * max(i, j) + k for k in range(2) for i in range(4) for j in range(4)])
"""Factors of :math:`(K P_c^\\top)_{ij}` as computed for :math:`(\\min(i, j), \\max(i, j))`, k = 0, then 1."""
_PACKED_SIGNED_S = _PACKED_GAIN_S + 4 * (_GAIN_SIGNS < 0)
_FULL_SIGNED_S = _FULL_GAIN_S + 4 * (_GAIN_SIGNS < 0)
"""The gain's :math:`S^{-1}` factors as rows of (4 scaled entries, the same negated)."""
_GAIN_FULL_P = np.concatenate([_GAIN_P, _FULL_P])
"""Rows of P^T gathered at once: the gain's factors (16), then the correction's (32)."""
_UPDATE_ROWS = 128
"""Rows of :meth:`SingleModelKinematics.update_masked`'s work buffer: P^T (16), S^-1 factors
(16), K (8), K * innovation (8), the correction's K factors (32), the gain's P factors and
products (16) and the correction's P factors (32), the last two adjacent (one gather)."""
_TRANSPOSED = np.arange(16).reshape(4, 4).T.ravel()
"""Row-major flat index of entry (j, i) at the position of entry (i, j) of a 4x4 matrix."""


class Kinematics(ABC):
    r"""The kinematic states of one class's tracks (internal to the tracker).

    :meth:`empty` returns a :class:`SingleModelKinematics` for one motion model and an
    :class:`IMMKinematics` for two. Both keep ``N`` tracks with states
    :math:`[x, y, v_x, v_y]`; :meth:`combined` gives the (moment-matched) mean
    ``(N, 4)`` and covariance ``(N, 4, 4)``.
    """

    models: list[MotionModel]

    @classmethod
    def empty(cls, c: ObjectClass) -> Kinematics:
        """No tracks yet, with the class's motion models.

        Parameters
        ----------
        c : ObjectClass
            The class; its ``motion`` model, and ``stationary`` model and ``mode_switch_rate``
            when it has a stationary mode.

        Returns
        -------
        Kinematics
            A :class:`SingleModelKinematics` of ``c.motion`` when ``c.stationary`` is None, else an
            :class:`IMMKinematics` of ``[c.motion, c.stationary]``; ``N = 0``.
        """
        if c.stationary is None:
            return SingleModelKinematics(c.motion)
        return IMMKinematics([c.motion, c.stationary], c.mode_switch_rate)

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of tracks ``N``."""

    @property
    def n_modes(self) -> int:
        """Number of motion models ``r``."""
        return len(self.models)

    @property
    @abstractmethod
    def mu(self) -> Array:
        """Mode probabilities (N, r)."""

    @abstractmethod
    def mode_probs(self) -> Array | None:
        """Mode probabilities (N, r), or None for a single mode.

        Returns
        -------
        ndarray, shape (N, r), or None
            The mode probabilities (a copy), or None for a single motion model.
        """

    @abstractmethod
    def mode_states(self) -> tuple[Array, Array]:
        """Mode-conditioned means (N, r, 4) and covariances (N, r, 4, 4) (views for one mode).

        Returns
        -------
        means : ndarray, shape (N, r, 4)
            Per-mode states :math:`[x, y, v_x, v_y]` (m, m/s).
        covs : ndarray, shape (N, r, 4, 4)
            Per-mode covariances.
        """

    @abstractmethod
    def append(self, mean: Array, cov: Array) -> None:
        """Add tracks with states (n, 4) and covariances (n, 4, 4) (all modes alike).

        Parameters
        ----------
        mean : ndarray, shape (n, 4)
            States :math:`[x, y, v_x, v_y]` of the new tracks (m, m/s), appended after the
            existing ``N``.
        cov : ndarray, shape (n, 4, 4)
            Their covariances.
        """

    def birth(self, z: Array, r: Array, velocity_var: float) -> None:
        r"""Add tracks at positions ``z`` (n, 2) with covariances ``r`` (n, 2, 2) (or one shared
        (2, 2)), at rest: :math:`x = [z, 0, 0]`, :math:`P = \operatorname{diag}(r, \sigma_v^2 I_2)`.

        Parameters
        ----------
        z : ndarray, shape (n, 2)
            Positions in metres.
        r : ndarray, shape (n, 2, 2) or (2, 2)
            Position covariances, m^2.
        velocity_var : float
            :math:`\sigma_v^2`, the variance of each velocity component, (m/s)^2.
        """
        n = z.shape[0]
        mean = np.zeros((n, 4))
        mean[:, :2] = z
        cov = np.zeros((n, 4, 4))
        cov[:, :2, :2] = r
        cov[:, 2, 2] = cov[:, 3, 3] = velocity_var
        self.append(mean, cov)

    @abstractmethod
    def keep(self, mask: NDArray[np.bool_], count: int | None = None) -> None:
        """Keep the tracks where ``mask`` (N,) is True, in their order (``count``: how many
        are True, if the caller knows).

        Parameters
        ----------
        mask : ndarray of bool, shape (N,)
            Tracks to keep.
        count : int, optional
            The number of True entries of ``mask``, if known (it is trusted, not checked).
        """

    def keep_rows(self, mask: NDArray[np.bool_], rows: NDArray[np.intp], views: bool = True) -> None:
        """:meth:`keep` given also ``rows`` (k,), the indices where ``mask`` is True in
        increasing order (trusted, not checked), for a caller that has them.

        Parameters
        ----------
        mask : ndarray of bool, shape (N,)
            Tracks to keep.
        rows : ndarray of int, shape (k,)
            ``mask.nonzero()[0]``.
        views : bool
            False: the caller calls :meth:`renew` (or :meth:`birth`) before anything else reads
            the tracks (a bank that keeps views of its rows then skips renewing them twice).
        """
        self.keep(mask, rows.size)

    def renew(self) -> None:  # noqa: B027 (a no-op default; banks with views override it)
        """Renew what :meth:`keep_rows` with ``views=False`` left stale (nothing here)."""

    @abstractmethod
    def predict(self, dt: float) -> None:
        """Predict every track by ``dt`` seconds (``>= 0``).

        Parameters
        ----------
        dt : float
            Time step in s, ``>= 0``.
        """

    @abstractmethod
    def snapshot(self) -> object:
        """The tracks' states now, for :meth:`restore` (copies where later steps write in place).

        Returns
        -------
        object
            An opaque snapshot to pass to :meth:`restore` of the same object.
        """

    @abstractmethod
    def restore(self, snap: object) -> None:
        """Go back to the states of :meth:`snapshot` (taken on this object).

        Parameters
        ----------
        snap : object
            A value returned by :meth:`snapshot` of this object.
        """

    @abstractmethod
    def combined(self) -> tuple[Array, Array]:
        """Moment-matched state (N, 4) and covariance (N, 4, 4), valid until the next change.

        Returns
        -------
        mean : ndarray, shape (N, 4)
            :math:`[x, y, v_x, v_y]` of each track (m, m/s).
        cov : ndarray, shape (N, 4, 4)
            Its covariance.
        """

    @abstractmethod
    def update(
        self,
        tracks: NDArray[np.int64],
        z: Array,
        r: Array,
        common_r: Array | None = None,
        innovation: Array | None = None,
    ) -> None:
        """Kalman-update the listed tracks (A,) with measurements (A, 2) and covariances (A, 2, 2).

        ``common_r`` (2, 2): the covariance every row of ``r`` equals, if known.
        ``innovation`` (N, 4): with ``common_r``, every track's :math:`S = P_{xy} + R` as the
        rows :math:`(s_{00}, s_{01}, s_{11}, |S|)` the gate used, if at hand (a
        single-model class then does not recompute them).

        Parameters
        ----------
        tracks : ndarray of int, shape (A,)
            Indices of the tracks to update.
        z : ndarray, shape (A, 2)
            Their measured positions, m.
        r : ndarray, shape (A, 2, 2)
            The measurements' covariances, m^2.
        common_r : ndarray, shape (2, 2), optional
            The covariance every row of ``r`` equals, if known.
        innovation : ndarray, shape (N, 4), optional
            Every track's :math:`(s_{00}, s_{01}, s_{11}, |S|)`, used with ``common_r``.
        """

    def update_masked(
        self,
        hit: NDArray[np.bool_],
        z: Array,
        r: Array,
        common_r: Array | None = None,
        innovation: Array | None = None,
    ) -> None:
        """:meth:`update` of the tracks where ``hit`` (N,) is True, given a measurement row
        for every track: ``z`` (N, 2) and ``r`` (N, 2, 2), or the shared ``common_r`` (2, 2),
        read only where ``hit``; ``innovation`` (N, 4) as in :meth:`update`.

        Parameters
        ----------
        hit : ndarray of bool, shape (N,)
            Tracks to update.
        z : ndarray, shape (N, 2)
            A measured position per track, m (rows outside ``hit`` are not read).
        r : ndarray, shape (N, 2, 2) or (2, 2)
            Measurement covariances, m^2; a (2, 2) ``r`` is used as it is when ``common_r``
            is given.
        common_r : ndarray, shape (2, 2), optional
            The covariance shared by every measurement, if known.
        innovation : ndarray, shape (N, 4), optional
            As in :meth:`update`.
        """
        tracks = hit.nonzero()[0]
        if tracks.size:
            rows = r if common_r is not None and r.ndim == 2 else r.take(tracks, axis=0)
            self.update(tracks, z.take(tracks, axis=0), rows, common_r, innovation)

    @abstractmethod
    def update_jpda(
        self, pairs: GatedPairs, beta: Array, beta0: Array, z: Array, r: Array,
        mode_weights: tuple[float | Array, float | Array, Array] | None = None,
    ) -> None:
        r"""JPDA update with pair weights ``beta`` (P,) and miss weights ``beta0`` (N,), see the
        module docstring; ``z`` (M, 2), ``r`` (M, 2, 2) (the update's :math:`R` is their mean when they are all
        the same, else each track's association-weighted mean, :func:`_nominal_r`).

        ``mode_weights``: :math:`(P_D P_G, P_D / \lambda, \rho)` with :math:`\rho` (P,) for the
        mode likelihoods of an IMM class (ignored with one mode; default :math:`P_D P_G = 1`,
        :math:`P_D / \lambda = 1`, :math:`\rho = 1`); the first two are one value or one per
        track (N,).

        Parameters
        ----------
        pairs : GatedPairs
            The ``P`` gated (track, detection) pairs.
        beta : ndarray, shape (P,)
            :math:`\beta_{ij}` of each pair.
        beta0 : ndarray, shape (N,)
            :math:`\beta_{i0}`, each track's probability of no detection.
        z : ndarray, shape (M, 2)
            Detections, m.
        r : ndarray, shape (M, 2, 2)
            Their covariances, m^2.
        mode_weights : tuple (float or ndarray (N,), float or ndarray (N,), ndarray (P,)), optional
            :math:`(P_D P_G, P_D / \lambda, \rho)` for the mode likelihoods.
        """


def _nominal_r(pairs: GatedPairs, beta: Array, r: Array) -> Array:
    r"""The PDA update's measurement covariance: the scan's mean (2, 2) when every detection has
    the same one, else per track (N, 2, 2) the association-weighted mean of its gated detections',
    :math:`\bar R_i = \sum_j \beta_{ij} R_j / \sum_j \beta_{ij}` (the scan's mean where a track's
    weights are all 0), so a far detection with a large covariance does not change the gain of
    tracks it is not gated with."""
    if r.ndim == 2 or bool(np.all(r == r[0])):
        return r if r.ndim == 2 else r.mean(axis=0)
    n = pairs.n_tracks
    total = np.bincount(pairs.rows, beta, minlength=n)
    acc = np.zeros((n, 2, 2))
    np.add.at(acc, pairs.rows, beta[:, None, None] * r[pairs.cols])
    has = total > 0
    out = np.broadcast_to(r.mean(axis=0), (n, 2, 2)).copy()
    out[has] = acc[has] / total[has, None, None]
    return out


def _pda(
    x: Array, p: Array, pairs: GatedPairs, beta: Array, beta0: Array, z: Array, r_nom: Array
) -> tuple[Array, Array, Array, Array]:
    """The PDA update of states ``x`` (N, 4), ``p`` (N, 4, 4) (module docstring); also returns
    every pair's innovation (P, 2) and the innovation covariances (N, 2, 2)."""
    n = x.shape[0]
    rows, cols = pairs.rows, pairs.cols
    s = p[:, :2, :2] + r_nom
    k = np.linalg.solve(s, p[:, :2, :]).transpose(0, 2, 1)  # P H^T S^-1, (N, 4, 2)
    nu = z[cols] - x[rows, :2]
    nubar = np.zeros((n, 2))
    np.add.at(nubar, rows, beta[:, None] * nu)
    outer = np.zeros((n, 2, 2))
    np.add.at(outer, rows, beta[:, None, None] * nu[:, :, None] * nu[:, None, :])
    spread = outer - nubar[:, :, None] * nubar[:, None, :]
    kt = k.transpose(0, 2, 1)
    p_upd = p - k @ s @ kt
    b0 = beta0[:, None, None]
    mean = x + (k @ nubar[:, :, None])[:, :, 0]
    cov = symmetrise(b0 * p + (1.0 - b0) * p_upd + k @ spread @ kt)
    return mean, cov, nu, s


class SingleModelKinematics(Kinematics):
    r"""``N`` Kalman filters of one motion model with a position measurement, in growable arrays.

    Parameters
    ----------
    motion : MotionModel
        The model on :math:`[x, y, v_x, v_y]`; its ``F(dt)``, ``Q(dt)`` are cached per step.

    Notes
    -----
    Rows ``0 .. N-1`` of ``_x (C, 4)`` and ``_P (C, 4, 4)`` hold the tracks; the capacity
    ``C`` doubles when a birth needs room and deletions compact the rows in order.
    """

    _update_views: dict[int, tuple[Array, ...]]
    """:meth:`update_masked`'s views of its work buffer per N (checked against the buffer)."""
    _birth_full: tuple[tuple[float, bytes] | None, Array] = (None, np.zeros((4, 4)))
    """A newborn's whole covariance for the last (velocity variance, shared R bytes); a class
    default, so that a bank pickled before it existed still loads."""

    def __init__(self, motion: MotionModel) -> None:
        self.models = [motion]
        self._n = 0
        self._x = np.zeros((_MIN_CAPACITY, 4))
        self._P = np.zeros((_MIN_CAPACITY, 4, 4))
        self._steps: dict[float, tuple[Array, Array, Array]] = {}
        self._q_rows: dict[float, Array] = {}
        """``vec(Q)`` repeated on ``C`` rows per step: adding (16,) to every row broadcasts one
        16-long inner loop per track, a same-shape add runs one loop (half the cost)."""
        self._work = np.empty((_MIN_CAPACITY, 16))  # the prediction's product
        self._update_work = np.empty(_UPDATE_ROWS * _MIN_CAPACITY)
        self._update_views = {}
        """:meth:`update_masked`'s intermediates, (_UPDATE_ROWS, N) carved from one buffer."""
        self._birth_cov: tuple[float, Array] = (0.0, np.zeros((4, 4)))

        """A newborn's covariance without its position block, for the last velocity variance."""
        self._live_views()

    def __getstate__(self) -> dict[str, Any]:
        """The state to pickle, without the views of the live rows (pickled or deep-copied, they
        would be arrays of their own, which the in-place updates would write instead of the
        blocks) and :meth:`update_masked`'s cached views (rebuilt on use)."""
        return {k: v for k, v in self.__dict__.items() if k not in ("_live", "_update_views")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._live_views()

    def _live_views(self) -> None:
        """Views of the live rows, ``x`` (N, 4), ``P`` (N, 4, 4) and ``P`` flattened (N, 16),
        renewed when N or the arrays change (several steps a scan read them)."""
        n = self._n
        P = self._P[:n]
        self._live = (self._x[:n], P, P.reshape(n, 16))

    @property
    def n(self) -> int:
        return self._n

    @property
    def mu(self) -> Array:
        return np.ones((self._n, 1))

    def mode_probs(self) -> Array | None:
        """No mode probabilities: one motion model.

        Returns
        -------
        None
        """
        return None

    def mode_states(self) -> tuple[Array, Array]:
        """The states as one mode: views of the live rows.

        Returns
        -------
        means : ndarray, shape (N, 1, 4)
            View of the track states (m, m/s).
        covs : ndarray, shape (N, 1, 4, 4)
            View of their covariances.
        """
        n = self._n
        return self._x[:n, None], self._P[:n, None]

    def _grow(self, k: int) -> slice:
        """Room for ``k`` more tracks (doubling the capacity if needed); their rows."""
        n = self._n
        if n + k > self._x.shape[0]:
            cap = max(2 * self._x.shape[0], n + k)
            x, P = np.zeros((cap, 4)), np.zeros((cap, 4, 4))
            x[:n], P[:n] = self._x[:n], self._P[:n]
            self._x, self._P, self._work = x, P, np.empty((cap, 16))
            self._update_work = np.empty(_UPDATE_ROWS * cap)
            self._q_rows.clear()
        self._n = n + k
        self._live_views()
        return slice(n, n + k)

    def append(self, mean: Array, cov: Array) -> None:
        """Add tracks, growing the capacity if needed.

        Parameters
        ----------
        mean : ndarray, shape (n, 4)
            States :math:`[x, y, v_x, v_y]` of the new tracks (m, m/s).
        cov : ndarray, shape (n, 4, 4)
            Their covariances.
        """
        rows = self._grow(mean.shape[0])
        self._x[rows] = mean
        self._P[rows] = cov

    def snapshot(self) -> tuple[int, Array, Array]:
        """The tracks' states now, for :meth:`restore`.

        Returns
        -------
        n : int
            Number of tracks ``N``.
        x : ndarray, shape (N, 4)
            Copy of the states.
        P : ndarray, shape (N, 4, 4)
            Copy of the covariances.
        """
        n = self._n
        return n, self._x[:n].copy(), self._P[:n].copy()

    def restore(self, snap: object) -> None:
        """Go back to the states of :meth:`snapshot` (taken on this object).

        Parameters
        ----------
        snap : tuple (int, ndarray (N, 4), ndarray (N, 4, 4))
            A value returned by :meth:`snapshot`; its rows are copied back.
        """
        n, x, P = cast(tuple[int, Array, Array], snap)
        # the capacity only grows, so the rows fit whichever arrays hold them now
        self._x[:n] = x
        self._P[:n] = P
        self._n = n
        self._live_views()

    def birth(self, z: Array, r: Array, velocity_var: float) -> None:
        r"""Add tracks at rest at ``z``, written into the grown rows.

        :math:`x = [z, 0, 0]`, :math:`P = \operatorname{diag}(r, \sigma_v^2 I_2)`.

        Parameters
        ----------
        z : ndarray, shape (n, 2)
            Positions in metres.
        r : ndarray, shape (n, 2, 2) or (2, 2)
            Position covariances, m^2.
        velocity_var : float
            :math:`\sigma_v^2`, the variance of each velocity component, (m/s)^2.
        """
        rows = self._grow(z.shape[0])
        self._x[rows, :2] = z
        self._x[rows, 2:] = 0.0
        if r.ndim == 2:
            # one covariance for all (a detector's, scan after scan): the whole newborn
            # covariance, kept, is written in one assignment
            key = (velocity_var, r.tobytes())
            if self._birth_full[0] != key:
                full = np.diag([0.0, 0.0, velocity_var, velocity_var])
                full[:2, :2] = r
                self._birth_full = (key, full)
            self._P[rows] = self._birth_full[1]
            return
        if self._birth_cov[0] != velocity_var:
            self._birth_cov = (velocity_var, np.diag([0.0, 0.0, velocity_var, velocity_var]))
        self._P[rows] = self._birth_cov[1]
        self._P[rows, :2, :2] = r

    def keep(self, mask: NDArray[np.bool_], count: int | None = None) -> None:
        """Keep the tracks where ``mask`` is True, compacting the rows in order.

        Parameters
        ----------
        mask : ndarray of bool, shape (N,)
            Tracks to keep.
        count : int, optional
            The number of True entries of ``mask``, if known (trusted, not checked).
        """
        self.keep_rows(mask, mask.nonzero()[0])

    def keep_rows(self, mask: NDArray[np.bool_], rows: NDArray[np.intp], views: bool = True) -> None:
        """:meth:`keep` with the kept indices ``rows`` (k,) known (increasing, trusted).

        Parameters
        ----------
        mask : ndarray of bool, shape (N,)
            Tracks to keep (unused: ``rows`` says it).
        rows : ndarray of int, shape (k,)
            ``mask.nonzero()[0]``.
        views : bool
            False: the live-row views are left stale until :meth:`renew` or :meth:`birth`.
        """
        n, k = self._n, rows.size
        # gathered straight into the first k rows (take copies an output that overlaps its
        # input first): one call per array instead of a compress and an assignment
        self._x[:n].take(rows, axis=0, out=self._x[:k], mode="clip")
        self._P[:n].take(rows, axis=0, out=self._P[:k], mode="clip")
        self._n = k
        if views:
            self._live_views()

    def renew(self) -> None:
        """Renew the live-row views after :meth:`keep_rows` with ``views=False``."""
        self._live_views()

    def _transition(self, dt: float) -> tuple[Array, Array, Array]:
        """``F^T`` (4, 4), the symmetrised Kronecker product ``M^T`` (16, 16) and ``vec(Q)`` (16,).

        Keyed by the exact step: k dt - (k - 1) dt takes only a few float values, and
        F(dt), Q(dt) cost more than the prediction itself.
        """
        step = self._steps.get(dt)
        if step is None:
            if len(self._steps) >= _MAX_CACHED_STEPS:
                self._steps.clear()
            F, Q = _fq_from(self.models[0], check_dt(dt))
            # np.kron(F, F) (row 4i + j, column 4k + l: F_ik F_jl) without its Python overhead
            kron = (F[:, None, :, None] * F[None, :, None, :]).reshape(16, 16)
            M = 0.5 * (kron + kron[_TRANSPOSED])
            step = (np.ascontiguousarray(F.T), np.ascontiguousarray(M.T), 0.5 * (Q + Q.T).ravel())
            self._steps[dt] = step
        return step

    def predict(self, dt: float) -> None:
        r"""Predict every track: :math:`x \leftarrow F x` and, on row-major flattened covariances,

        .. math::
            \operatorname{vec}(P) \leftarrow M \operatorname{vec}(P) + \operatorname{vec}(Q),
            \qquad M = \tfrac12 (I + T)(F \otimes F),

        i.e. :math:`\operatorname{sym}(F P F^\top) + Q` with :math:`T` the transposition
        permutation: one (N, 16) x (16, 16) product for all tracks, and the rows of
        :math:`M` for entries (i, j) and (j, i) are equal, so :math:`P` stays symmetric.

        Parameters
        ----------
        dt : float
            Time step in s, ``>= 0`` (validated when its matrices are first computed; not at
            all when there are no tracks).
        """
        n = self._n
        if n == 0:
            return
        FT, MT, q = self._transition(dt)
        x, _, flat = self._live
        np.matmul(x, FT, out=x)  # NumPy buffers the overlapping operands
        work = self._work[:n]
        np.matmul(flat, MT, out=work)
        q_rows = self._q_rows.get(dt)
        if q_rows is None:
            if len(self._q_rows) >= _MAX_CACHED_Q_ROWS:
                self._q_rows.clear()
            q_rows = self._q_rows[dt] = np.tile(q, (self._x.shape[0], 1))
        np.add(work, q_rows[:n], out=flat)

    def combined(self) -> tuple[Array, Array]:
        """The tracks' states and covariances (one mode: no mixing).

        Returns
        -------
        mean : ndarray, shape (N, 4)
            View of the live states (m, m/s), valid until the next change.
        cov : ndarray, shape (N, 4, 4)
            View of the live covariances.
        """
        x, P, _ = self._live
        return x, P

    def update(
        self,
        tracks: NDArray[np.int64],
        z: Array,
        r: Array,
        common_r: Array | None = None,
        innovation: Array | None = None,
    ) -> None:
        r"""Kalman-update the listed tracks, on row-major flattened covariances (A, 16).

        With :math:`H = [I_2\;0]`, :math:`P_c = P H^\top` (the first two columns) and
        :math:`S^{-1} = \operatorname{adj}(S) / |S|`,

        .. math::
            K = P_c S^{-1}, \quad x \leftarrow x + K (z - H x), \quad
            P \leftarrow P - K P_c^\top,

        the value of the Joseph form for this (optimal) gain: its correction
        :math:`(L H^\top - K R) K^\top = (P_c - K S) K^\top` vanishes up to rounding.
        Each entry is a sum of two products gathered by fixed index arrays, and only
        the upper triangle of :math:`K P_c^\top` is computed and mirrored, so :math:`P`
        stays exactly symmetric: a dozen whole-array operations instead of batched
        2x2 and 4x2 matrix products, which NumPy hands to BLAS one small matrix at a
        time (about 300 BLAS calls a scan at N = 100). With ``innovation`` and a shared
        ``R``, :math:`S` and :math:`|S|` are the gate's rows, not recomputed.

        Parameters
        ----------
        tracks : ndarray of int, shape (A,)
            Indices of the tracks to update.
        z : ndarray, shape (A, 2)
            Their measured positions, m.
        r : ndarray, shape (A, 2, 2)
            The measurements' covariances, m^2 (not read when ``common_r`` is given).
        common_r : ndarray, shape (2, 2), optional
            The covariance shared by every measurement.
        innovation : ndarray, shape (N, 4), optional
            Every track's :math:`(s_{00}, s_{01}, s_{11}, |S|)`, used with ``common_r``.

        Raises
        ------
        ValidationError
            If some :math:`S` is not positive definite (:math:`|S| \le 0` or
            :math:`s_{00} \le 0`, or NaN).
        """
        if tracks.size == 0:
            return
        x = self._x.take(tracks, axis=0)
        P = self._P.reshape(-1, 16).take(tracks, axis=0)
        if innovation is not None and common_r is not None:
            S = innovation.take(tracks, axis=0)  # [S00, S01, S11, |S|]
            det = S[:, 3]
            adjugate = _PACKED_ADJUGATE
        else:
            R = r if common_r is None else common_r
            S = P.take(_S_ENTRIES, axis=1)  # [S00, S01, S10, S11] - R
            S += R.reshape(-1, 4)
            ad = S * S.take(_REVERSED, axis=1)  # [S00 S11, S01 S10, ...]
            det = ad[:, 0] - ad[:, 1]
            adjugate = _ADJUGATE
        if not (np.minimum.reduce(det) > 0.0 and np.minimum.reduce(S[:, 0]) > 0.0):  # also catches NaN
            raise ValidationError("S: expected positive-definite matrices")
        s_inv = S.take(adjugate, axis=1) * _ADJUGATE_SIGNS
        s_inv *= (1.0 / det)[:, None]
        g = P.take(_GAIN_P, axis=1) * s_inv.take(_GAIN_S, axis=1)
        K = g[:, :8] + g[:, 8:]  # K_ij = P_i0 Sinv_0j + P_i1 Sinv_1j at 2 i + j
        kn = K * (z - x[:, :2]).take(_INNOVATION, axis=1)
        x += kn[:, 0::2] + kn[:, 1::2]
        g = K.take(_UPPER_K, axis=1) * P.take(_UPPER_P, axis=1)
        P -= (g[:, :10] + g[:, 10:]).take(_FROM_UPPER, axis=1)
        self._x[tracks] = x
        self._P[tracks] = P.reshape(-1, 4, 4)

    def update_masked(
        self,
        hit: NDArray[np.bool_],
        z: Array,
        r: Array,
        common_r: Array | None = None,
        innovation: Array | None = None,
    ) -> None:
        r""":meth:`update` computed in place on every track's row, with the gain of the tracks
        without a detection zero: :math:`S^{-1}` is scaled by :math:`h_i / |S_i|`,
        :math:`h_i \in \{0, 1\}`, so those rows get :math:`x + 0` and :math:`P - 0`, and the
        others the same floats as :meth:`update`. This skips gathering the updated rows
        and scattering them back, which cost more than the arithmetic on the extra rows
        (a fancy-index assignment of (A, 4, 4) rows takes several microseconds).
        ``z`` (N, 2) and ``r`` (N, 2, 2) must be finite in every row (e.g. any detection's).

        The arithmetic runs on a transposed copy of the covariances, (16, N): each index
        gather then copies whole rows instead of single entries (about 2.5x cheaper at
        N = 100), and entry :math:`(i, j)` of :math:`K P_c^\top` is computed as
        :math:`(\min(i, j), \max(i, j))`, the same products as :meth:`update`'s mirrored
        upper triangle.

        Parameters
        ----------
        hit : ndarray of bool, shape (N,)
            Tracks to update.
        z : ndarray, shape (N, 2)
            A finite measured position per track, m.
        r : ndarray, shape (N, 2, 2)
            Finite measurement covariances, m^2 (not read when ``common_r`` is given).
        common_r : ndarray, shape (2, 2), optional
            The covariance shared by every measurement.
        innovation : ndarray, shape (N, 4), optional
            Every track's :math:`(s_{00}, s_{01}, s_{11}, |S|)` from the gate, used with
            ``common_r``.

        Raises
        ------
        ValidationError
            If some :math:`S` is not positive definite (only checked when it is computed here,
            not with ``innovation`` and ``common_r``).
        """
        n = self._n
        if n == 0 or not np.count_nonzero(hit):
            return
        x, _, P = self._live
        # The intermediates go to a buffer kept across scans (C-contiguous (k, N) blocks, as
        # take's out= wants): at N = 1000 fresh ones are large enough for malloc to map and
        # return them to the system each scan, and the page faults cost 5x the arithmetic.
        cache = self.__dict__.get("_update_views")  # absent in a bank pickled before it
        if cache is None:
            cache = self._update_views = {}
        views = cache.get(n)
        if views is None or views[0].base is not self._update_work:
            if len(cache) >= 64:
                cache.clear()
            work = self._update_work[: _UPDATE_ROWS * n].reshape(_UPDATE_ROWS, n)
            views = cache[n] = (
                work, work[:16], work[16:32], work[32:40], work[40:48], work[48:80], work[80:96],
                work[96:], work[80:], work[48:52], work[52:56], work[48:56],
                work[32:40].reshape(4, 2, n), work[40:48].reshape(4, 2, n),
            )
        work, PT, s_inv, K, kn, g_k, g, g_p, g_both, s_scaled, s_negated, s_signed, K3, kn3 = views
        np.copyto(PT, P.T)
        # the gain's P factors and the correction's, adjacent rows: one gather for both
        PT.take(_GAIN_FULL_P, axis=0, out=g_both, mode="clip")
        if innovation is not None and common_r is not None:
            # the gate's rows: it built them from these covariances and checked |S| > 0
            S = innovation.T  # rows S00, S01, S11, |S|
            det = S[3]
            gain_s = _PACKED_SIGNED_S
        else:
            R = r if common_r is None else common_r
            S = PT.take(_S_ENTRIES, axis=0)  # rows S00, S01, S10, S11, less R
            S += R.reshape(-1, 4).T
            ad = S * S.take(_REVERSED, axis=0)  # S00 S11, S01 S10, ...
            det = ad[0] - ad[1]
            if not (np.minimum.reduce(det) > 0.0 and np.minimum.reduce(S[0]) > 0.0):  # also catches NaN
                raise ValidationError("S: expected positive-definite matrices")
            gain_s = _FULL_SIGNED_S
        # S^-1 gathered straight into the gain's factor layout: the same floats as
        # update()'s (entry * sign) * (1 / |S|) (True / |S| is its 1.0 / |S|), as
        # +-(entry * (h / |S|)): the four rows scaled, then negated (a sign flip is exact
        # and commutes with rounding), and the sixteen factors gathered from both
        np.multiply(S, np.divide(hit, det), out=s_scaled)
        np.negative(s_scaled, out=s_negated)
        s_signed.take(gain_s, axis=0, out=s_inv, mode="clip")  # valid indices; "clip" avoids a copy
        g *= s_inv
        np.add(g[:8], g[8:], out=K)  # K_ij at row 2 i + j
        # K_ij nu_j, nu broadcast over the rows i of K (4, 2, N)
        np.multiply(K3, (z - x[:, :2]).T, out=kn3)
        x += (kn[0::2] + kn[1::2]).T
        K.take(_FULL_K, axis=0, out=g_k, mode="clip")
        g_k *= g_p
        np.add(g_k[:16], g_k[16:], out=g_p[:16])
        P -= g_p[:16].T

    def update_jpda(
        self, pairs: GatedPairs, beta: Array, beta0: Array, z: Array, r: Array,
        mode_weights: tuple[float | Array, float | Array, Array] | None = None,
    ) -> None:
        r"""PDA update of every track with the JPDA weights (module docstring).

        Parameters
        ----------
        pairs : GatedPairs
            The ``P`` gated (track, detection) pairs; nothing changes when there are none.
        beta : ndarray, shape (P,)
            :math:`\beta_{ij}` of each pair.
        beta0 : ndarray, shape (N,)
            :math:`\beta_{i0}`, each track's probability of no detection.
        z : ndarray, shape (M, 2)
            Detections, m.
        r : ndarray, shape (M, 2, 2)
            Their covariances, m^2.
        mode_weights : tuple, optional
            Ignored (one mode).
        """
        if len(pairs) == 0:
            return
        n = self._n
        x, p = self._x[:n], self._P[:n]
        mean, cov, _, _ = _pda(x, p, pairs, beta, beta0, z, _nominal_r(pairs, beta, r))
        x[:] = mean
        p[:] = cov


class IMMKinematics(Kinematics):
    r"""``N`` IMM estimators of two motion models on one :class:`~estimation.kalman.imm.IMMBank`.

    Parameters
    ----------
    models : list of MotionModel
        Moving and stopped models on :math:`[x, y, v_x, v_y]`.
    switch_rate : float
        IMM mode switching rate :math:`\lambda` (1/s).
    """

    def __init__(self, models: list[MotionModel], switch_rate: float) -> None:
        self.models = models
        self.switch_rate = float(switch_rate)
        self._imm_bank: IMMBank | None = None
        self._imm_dt: float | None = None
        self._by_r: dict[bytes, IMMBank] = {}
        r = len(models)
        self._state = IMMBankState(np.zeros((0, r, 4)), np.zeros((0, r, 4, 4)), np.zeros((0, r)))
        self._combined: tuple[Array, Array] | None = None

    def _bank(self) -> IMMBank:
        """The one IMM bank (its mode transition as the last :meth:`_imm` set it)."""
        if self._imm_bank is None:
            self._imm_bank = IMMBank(self.models, np.eye(2), _MEASUREMENT)
        return self._imm_bank

    def _imm(self, dt: float) -> IMMBank:
        # One bank whose mode transition is set from the step itself: the switch probability
        # (1 - e^(-2 lambda dt)) / 2 of this dt (a key rounded to 1 ms moved it by 2e-4 at 9 Hz and
        # kept the chain from switching below 0.5 ms; a bank per exact step was rebuilt on every
        # scan of a real scanner, whose stamps jitter by microseconds).
        bank = self._bank()
        if dt != self._imm_dt:
            p = 0.5 * -np.expm1(-2.0 * self.switch_rate * dt)
            # column-stochastic by construction: set unchecked (the setter's check would cost tens of
            # microseconds a scan)
            bank._transition = np.array([[1.0 - p, p], [p, 1.0 - p]])
            self._imm_dt = dt
        return bank

    @property
    def n(self) -> int:
        return self._state.n

    @property
    def mu(self) -> Array:
        return self._state.probs

    def mode_probs(self) -> Array | None:
        """Mode probabilities of every track.

        Returns
        -------
        ndarray, shape (N, r)
            A copy of the IMM mode probabilities (moving, stopped).
        """
        return self._state.probs.copy()

    def mode_states(self) -> tuple[Array, Array]:
        """Mode-conditioned states of every track (the bank state's arrays, not copies).

        Returns
        -------
        means : ndarray, shape (N, r, 4)
            Per-mode states (m, m/s).
        covs : ndarray, shape (N, r, 4, 4)
            Per-mode covariances.
        """
        return self._state.means, self._state.covs

    def append(self, mean: Array, cov: Array) -> None:
        """Add tracks with every mode at the given state and uniform mode probabilities.

        Parameters
        ----------
        mean : ndarray, shape (n, 4)
            States :math:`[x, y, v_x, v_y]` of the new tracks (m, m/s).
        cov : ndarray, shape (n, 4, 4)
            Their covariances.
        """
        r = self.n_modes
        new = IMMBankState(
            np.repeat(mean[:, None], r, axis=1),
            np.repeat(cov[:, None], r, axis=1),
            np.full((mean.shape[0], r), 1.0 / r),
        )
        self._state = self._state.concatenate(new)
        self._combined = None

    def keep(self, mask: NDArray[np.bool_], count: int | None = None) -> None:
        """Keep the tracks where ``mask`` is True, in their order.

        Parameters
        ----------
        mask : ndarray of bool, shape (N,)
            Tracks to keep.
        count : int, optional
            Accepted and unused.
        """
        self._state = self._state.take(mask)
        self._combined = None

    def snapshot(self) -> tuple[IMMBankState, tuple[Array, Array] | None]:
        """The tracks' states now, for :meth:`restore` (no copies: every change makes new ones).

        Returns
        -------
        state : IMMBankState
            The current bank state.
        combined : (ndarray (N, 4), ndarray (N, 4, 4)) or None
            The cached moment-matched estimate, if computed.
        """
        # every change makes a new state (IMMBank's steps, take, concatenate): keep the objects
        return self._state, self._combined

    def restore(self, snap: object) -> None:
        """Go back to the states of :meth:`snapshot` (taken on this object).

        Parameters
        ----------
        snap : tuple (IMMBankState, tuple or None)
            A value returned by :meth:`snapshot`.
        """
        self._state, self._combined = cast(tuple[IMMBankState, tuple[Array, Array] | None], snap)

    def predict(self, dt: float) -> None:
        r"""IMM mixing and prediction of every track, with the mode transition of this step.

        The switch probability is :math:`\tfrac12 (1 - e^{-2\lambda\Delta t})`.

        Parameters
        ----------
        dt : float
            Time step in s, ``>= 0`` (not validated when there are no tracks).
        """
        if self.n == 0:
            return
        self._state = self._imm(dt).predict(self._state, dt)
        self._combined = None

    def combined(self) -> tuple[Array, Array]:
        r"""Moment-matched estimates of the IMM mixtures, cached until the next change.

        Returns
        -------
        mean : ndarray, shape (N, 4)
            :math:`\hat x_n = \sum_m \mu_{nm} x_{nm}` (m, m/s).
        cov : ndarray, shape (N, 4, 4)
            The mixture's covariance.
        """
        if self._combined is None:
            self._combined = self._state.combined()
        return self._combined

    def update(
        self,
        tracks: NDArray[np.int64],
        z: Array,
        r: Array,
        common_r: Array | None = None,
        innovation: Array | None = None,
    ) -> None:
        """IMM update of the listed tracks (the others keep their states and modes).

        Parameters
        ----------
        tracks : ndarray of int, shape (A,)
            Indices of the tracks to update.
        z : ndarray, shape (A, 2)
            Their measured positions, m.
        r : ndarray, shape (A, 2, 2)
            The measurements' covariances, m^2; when they are all equal they are used as
            ``common_r``.
        common_r : ndarray, shape (2, 2), optional
            The covariance shared by every measurement.
        innovation : ndarray, shape (N, 4), optional
            Accepted and unused.
        """
        if tracks.size == 0:
            return
        mask = np.zeros(self.n, dtype=bool)
        mask[tracks] = True
        zz = np.zeros((self.n, 2))
        zz[tracks] = z
        if common_r is None and (r == r[0]).all():
            common_r = r[0]
        if common_r is not None:
            # a bank whose model R is the shared covariance: the bank then checks no R
            self._state = self._update_bank(common_r).update(self._state, zz, mask)
        else:
            rr = np.broadcast_to(np.eye(2), (self.n, 2, 2)).copy()
            rr[tracks] = r
            self._state = self._bank().update(self._state, zz, mask, rr)  # the transition is not used
        self._combined = None

    def update_jpda(
        self, pairs: GatedPairs, beta: Array, beta0: Array, z: Array, r: Array,
        mode_weights: tuple[float | Array, float | Array, Array] | None = None,
    ) -> None:
        r"""IMM-PDAF update: each mode's PDA update, then the modes weighed by
        :math:`\Lambda_m` (module docstring).

        Parameters
        ----------
        pairs : GatedPairs
            The ``P`` gated (track, detection) pairs; nothing changes when there are none.
        beta : ndarray, shape (P,)
            :math:`\beta_{ij}` of each pair.
        beta0 : ndarray, shape (N,)
            :math:`\beta_{i0}`, each track's probability of no detection.
        z : ndarray, shape (M, 2)
            Detections, m.
        r : ndarray, shape (M, 2, 2)
            Their covariances, m^2.
        mode_weights : tuple (float or ndarray (N,), float or ndarray (N,), ndarray (P,)), optional
            :math:`(P_D P_G, P_D / \lambda, \rho)`; default ``(1, 1, ones)``. A track without a
            gated detection (or with :math:`\sum_m \mu_m \Lambda_m = 0`) keeps its mode
            probabilities.
        """
        if len(pairs) == 0:
            return
        pd_pg, pd_over_lambda, rho = (1.0, 1.0, np.ones(len(pairs))) if mode_weights is None else mode_weights
        st = self._state
        n, n_modes = st.probs.shape
        means, covs = st.means.copy(), st.covs.copy()
        lik = np.empty((n, n_modes))
        r_nom = _nominal_r(pairs, beta, r)
        mixed = r_nom.ndim == 3
        for m in range(n_modes):
            mean, cov, nu, s = _pda(st.means[:, m], st.covs[:, m], pairs, beta, beta0, z, r_nom)
            means[:, m], covs[:, m] = mean, cov
            # each pair's mode likelihood with its own S_ij = P_xy + R_j when the covariances differ
            s_p = st.covs[:, m, :2, :2][pairs.rows] + r[pairs.cols] if mixed else s[pairs.rows]
            det = s_p[:, 0, 0] * s_p[:, 1, 1] - s_p[:, 0, 1] * s_p[:, 1, 0]
            d2 = np.einsum("pi,pij,pj->p", nu, np.linalg.inv(s_p), nu)
            g = np.exp(-0.5 * d2) / (2.0 * np.pi * np.sqrt(det))
            lik[:, m] = (1.0 - pd_pg) + pd_over_lambda * np.bincount(pairs.rows, rho * g, minlength=n)
        post = st.probs * lik
        total = post.sum(axis=1, keepdims=True)
        # A track with no gated detection keeps its modes (every Lambda_m = 1 - P_D P_G).
        gated = np.bincount(pairs.rows, minlength=n) > 0
        probs = np.where(gated[:, None] & (total > 0), post / np.where(total > 0, total, 1.0), st.probs)
        self._state = IMMBankState(means, covs, probs)
        self._combined = None

    def _update_bank(self, r: Array) -> IMMBank:
        """An IMM bank measuring positions with covariance ``r`` (2, 2) (cached per ``r``)."""
        key = r.tobytes()
        bank = self._by_r.get(key)
        if bank is None:
            if len(self._by_r) >= _MAX_CACHED_STEPS:
                self._by_r.clear()
            # update() does not use the mode transition; dt = 0 gives the identity
            # a copy: the measurement model freezes its matrix, and r may be the caller's buffer
            bank = IMMBank(self.models, np.eye(len(self.models)), PositionMeasurement(np.array(r, dtype=float)))
            self._by_r[key] = bank
        return bank
