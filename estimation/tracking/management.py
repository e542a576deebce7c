r"""Track management: M-of-N confirmation, deletion, and the track score.

Each track carries the bits of its last ``N`` scans (1 = a detection was
associated). A tentative track is **confirmed** when at least ``M`` of its last
``N`` scans were hits, or (optionally, ``confirm_score``) as soon as its score
passes the upper threshold of Wald's sequential probability ratio test,

.. math:: L \ge T = \ln\frac{1 - \beta}{\alpha},

with :math:`\alpha` the accepted chance of confirming clutter and :math:`\beta` that
of missing a target (Blackman and Popoli 1999, sec. 6.2), while its existence
probability is at least ``confirm_min_existence`` (the detector's class
probabilities agree). A tentative track is **deleted** once M of N can no longer
happen within its first ``N`` scans. A confirmed track is deleted when it has gone
``max_coast_time`` seconds without a detection, or when its position standard
deviation :math:`\sqrt{\lambda_{\max}(P_{xy})}` exceeds ``max_position_std``.

The track score is the sequential log-likelihood ratio of "target" against
"clutter" (Blackman and Popoli 1999, ch. 6):

.. math::
    \Delta L = \begin{cases}
      \ln \dfrac{P_D}{\lambda} - \tfrac12\bigl(d^2 + \ln|2\pi S|\bigr) & \text{detection}\\[4pt]
      \ln(1 - P_D) & \text{miss}
    \end{cases}

with :math:`\lambda` the clutter density (per square metre) and :math:`d^2` the
squared Mahalanobis distance of the associated detection.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimation._validation import check_int, real_scalar
from estimation.errors import ValidationError

__all__ = ["ManagementPolicy", "score_increment", "sprt_reject_threshold", "sprt_threshold"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ManagementPolicy:
    """Initiation, confirmation and deletion rules.

    Parameters
    ----------
    confirm_m, confirm_n : int
        Confirm after ``M`` hits in the last ``N`` scans (``1 <= M <= N <= 62``).
    max_coast_time : float
        Seconds a confirmed track survives without a detection.
    max_position_std : float
        Metres; a track less certain than this is deleted.
    min_birth_probability : float
        Detections with a lower class probability start no track; in [0, 1].
    max_births_per_scan : int
        Most tracks started in one scan (the most probable detections first), so
        that a burst of clutter cannot swamp the tracker.
    confirm_score : float, optional
        SPRT threshold :math:`T` on the track score (e.g. :func:`sprt_threshold`);
        None (default): M of N only.
    confirm_min_existence : float
        Existence probability a track needs for the score confirmation.
    reject_score : float, optional
        Wald's lower SPRT threshold on the track score (e.g. :func:`sprt_reject_threshold`,
        negative). None (default): a tentative track dies as soon as ``M`` hits in its first
        ``N`` scans are out of reach. Set: such a track lives on, tentative, until its
        score falls to ``reject_score`` or it goes ``max_coast_time`` without a detection,
        so the score can still confirm an object the sensor sees in only some scans (a far
        one). Needs ``confirm_score``.
    merge_distance : float, optional
        Metres. Two confirmed tracks of the class whose position means are closer than
        this are one object tracked twice (e.g. a coasting track and the one born
        when its prediction drifted off the gate): the younger (later first detection,
        then larger id) is deleted. Set it below the smallest centre distance two real
        objects of the class can have. None (default): never.
    strong_probability : float
        Detections whose class probability is below this are *weak* (ByteTrack's
        low-score detections; Zhang et al., ECCV 2022). The strong ones are assigned
        first, as usual; then the weak ones are assigned (GNN, same gate) only to the
        confirmed tracks that no strong detection took and that had a detection in the
        previous scan (a lost, coasting track takes only strong ones, as in ByteTrack's
        implementation). A weak detection never starts a
        track and never updates a tentative one, so clutter the detector scores low
        cannot build a track, while a confirmed track keeps its object where the
        detector is unsure of it (far, partly hidden). Give the detector a threshold
        below this one to have weak detections at all. 0 (default): every detection is
        strong.
    """

    confirm_m: int = 3
    confirm_n: int = 4
    max_coast_time: float = 1.5
    max_position_std: float = 1.5
    min_birth_probability: float = 0.0
    max_births_per_scan: int = 500
    confirm_score: float | None = None
    confirm_min_existence: float = 0.0
    merge_distance: float | None = None
    strong_probability: float = 0.0
    reject_score: float | None = None

    def __post_init__(self) -> None:
        # Counts are stored as ints (4.0 passed the range check and broke ``1 << N`` mid-scan);
        # the other settings are named when they are no numbers, not a TypeError later.
        for name in ("confirm_m", "confirm_n", "max_births_per_scan"):
            object.__setattr__(self, name, check_int(getattr(self, name), name))
        for name in ("max_coast_time", "max_position_std", "min_birth_probability", "confirm_min_existence",
                     "strong_probability"):
            real_scalar(getattr(self, name), name)
        for name in ("confirm_score", "merge_distance", "reject_score"):  # None switches these off
            if getattr(self, name) is not None:
                real_scalar(getattr(self, name), name)
        if not 1 <= self.confirm_m <= self.confirm_n <= 62:
            raise ValidationError(
                f"confirm_m, confirm_n: expected 1 <= M <= N <= 62, got {self.confirm_m}, "
                f"{self.confirm_n}"
            )
        if not self.max_coast_time > 0:
            raise ValidationError(f"max_coast_time: expected seconds > 0, got {self.max_coast_time}")
        if not self.max_position_std > 0:
            raise ValidationError(
                f"max_position_std: expected metres > 0, got {self.max_position_std}"
            )
        if self.confirm_score is not None and not np.isfinite(self.confirm_score):
            raise ValidationError(f"confirm_score: expected a finite threshold, got {self.confirm_score}")
        if not 0.0 <= self.confirm_min_existence <= 1.0:
            raise ValidationError(
                f"confirm_min_existence: expected a value in [0, 1], got {self.confirm_min_existence}"
            )
        if self.reject_score is not None:
            if self.confirm_score is None:
                raise ValidationError("reject_score: needs confirm_score (the SPRT's upper threshold); got None")
            if not (np.isfinite(self.reject_score) and self.reject_score < self.confirm_score):
                raise ValidationError(
                    f"reject_score: expected a finite threshold below confirm_score ({self.confirm_score}), "
                    f"got {self.reject_score}"
                )
        if self.merge_distance is not None and not self.merge_distance > 0:
            raise ValidationError(f"merge_distance: expected metres > 0 or None, got {self.merge_distance}")
        if not 0.0 <= self.min_birth_probability <= 1.0:  # 1.5 had silently started no track at all
            raise ValidationError(
                f"min_birth_probability: expected a value in [0, 1], got {self.min_birth_probability}"
            )
        if not 0.0 <= self.strong_probability <= 1.0:
            raise ValidationError(
                f"strong_probability: expected a value in [0, 1], got {self.strong_probability}"
            )
        if self.max_births_per_scan < 0:
            raise ValidationError(
                f"max_births_per_scan: expected an integer >= 0, got {self.max_births_per_scan}"
            )

    def push(self, history: NDArray[np.int64], hit: NDArray[np.bool_]) -> NDArray[np.int64]:
        """Shift each track's hit bits (N,) and record this scan's hit.

        Parameters
        ----------
        history : ndarray of int64, shape (N,)
            Each track's hit bits, the latest scan in bit 0.
        hit : ndarray of bool, shape (N,)
            Whether each track had a detection this scan.

        Returns
        -------
        ndarray of int64, shape (N,)
            ``((history << 1) | hit)`` keeping the last ``confirm_n`` bits.
        """
        window = (1 << self.confirm_n) - 1
        return ((history << 1) | hit.astype(np.int64)) & window

    def confirmable(
        self,
        history: NDArray[np.int64],
        score: Array | None = None,
        existence: Array | None = None,
    ) -> NDArray[np.bool_]:
        r"""True where at least ``M`` of the last ``N`` bits are set, or, with
        ``confirm_score`` and the tracks' ``score`` and ``existence`` (N,) given, where
        :math:`L \ge T` and the existence is at least ``confirm_min_existence``.

        Parameters
        ----------
        history : ndarray of int64, shape (N,)
            Each track's hit bits (see :meth:`push`).
        score : ndarray, shape (N,), optional
            Track scores :math:`L` (nats).
        existence : ndarray, shape (N,), optional
            Existence probabilities.

        Returns
        -------
        ndarray of bool, shape (N,)
            Tracks that may be confirmed.
        """
        ok = _popcount(history) >= self.confirm_m
        if self.confirm_score is not None and score is not None and existence is not None:
            ok |= (score >= self.confirm_score) & (existence >= self.confirm_min_existence)
        return ok

    def duplicates(self, positions: Array, first_seen: Array, ids: NDArray[np.int64]) -> NDArray[np.bool_]:
        r"""Which of N confirmed tracks (positions (N, 2)) duplicate an older one.

        Track :math:`j` is a duplicate when some track :math:`i` with
        :math:`\|p_i - p_j\| <` ``merge_distance`` is older:
        :math:`(t^{first}_i, \mathrm{id}_i) < (t^{first}_j, \mathrm{id}_j)`. Only pairs
        of tracks that are both kept count, taken oldest first, so of three tracks on
        one object the oldest survives. All False when ``merge_distance`` is None.

        Parameters
        ----------
        positions : ndarray, shape (N, 2)
            Position means, m.
        first_seen : ndarray, shape (N,)
            Time of each track's first detection, s.
        ids : ndarray of int64, shape (N,)
            Track ids (the tie-break of equal ``first_seen``).

        Returns
        -------
        ndarray of bool, shape (N,)
            True for the tracks to delete as duplicates.
        """
        n = positions.shape[0]
        out = np.zeros(n, dtype=bool)
        if self.merge_distance is None or n < 2:
            return out
        if n <= 64:
            d = np.hypot(positions[:, None, 0] - positions[None, :, 0], positions[:, None, 1] - positions[None, :, 1])
            pairs = np.argwhere(np.triu(d < self.merge_distance, 1))
        else:
            from scipy.spatial import cKDTree

            pairs = cKDTree(positions).query_pairs(self.merge_distance, output_type="ndarray")
            # query_pairs keeps d <= r; "closer than" is strict, as above
            d = np.hypot(positions[pairs[:, 0], 0] - positions[pairs[:, 1], 0],
                         positions[pairs[:, 0], 1] - positions[pairs[:, 1], 1])
            pairs = pairs[d < self.merge_distance]
        if pairs.size == 0:
            return out
        order = np.lexsort((ids, first_seen))  # oldest first
        rank = np.empty(n, dtype=np.int64)
        rank[order] = np.arange(n)
        for i in order:  # few pairs: only tracks that nearly coincide
            if out[i]:
                continue
            mine = pairs[(pairs[:, 0] == i) | (pairs[:, 1] == i)]
            for a, b in mine:
                other = b if a == i else a
                if rank[other] > rank[i]:
                    out[other] = True
        return out

    def hopeless(self, history: NDArray[np.int64], age: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Tentative tracks that cannot reach ``M`` hits within their first ``N`` scans.

        With ``reject_score`` such a track is not yet dead (:meth:`review`).

        Parameters
        ----------
        history : ndarray of int64, shape (N,)
            Each track's hit bits.
        age : ndarray of int64, shape (N,)
            Scans since each track was born.

        Returns
        -------
        ndarray of bool, shape (N,)
            True where ``popcount(history) + max(N - age, 0) < M``.
        """
        remaining = np.maximum(self.confirm_n - age, 0)
        return _popcount(history) + remaining < self.confirm_m

    def review(
        self,
        history: NDArray[np.int64],
        age: NDArray[np.int64],
        score: Array | None = None,
        existence: Array | None = None,
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        r""":meth:`confirmable` and the tentative tracks to delete (N,), counting the hit bits
        once (what the tracker asks every scan).

        The second array is :meth:`hopeless`; with ``reject_score`` and ``score`` given, only
        where also :math:`L \le` ``reject_score`` (the tracker also deletes a tentative track
        unseen for ``max_coast_time``).

        Parameters
        ----------
        history : ndarray of int64, shape (N,)
            Each track's hit bits.
        age : ndarray of int64, shape (N,)
            Scans since each track was born.
        score : ndarray, shape (N,), optional
            Track scores :math:`L` (nats).
        existence : ndarray, shape (N,), optional
            Existence probabilities.

        Returns
        -------
        confirmable : ndarray of bool, shape (N,)
            As :meth:`confirmable`.
        dead : ndarray of bool, shape (N,)
            Tentative tracks to delete.
        """
        m, n, m_less_n = _counts(self.confirm_m, self.confirm_n)
        hits = np.bitwise_count(history)  # _popcount, without its call
        ok = hits >= m
        if self.confirm_score is not None and score is not None and existence is not None:
            ok |= (score >= self.confirm_score) & (existence >= self.confirm_min_existence)
        # hits + max(N - age, 0) < M, in integers: one operation fewer
        dead = np.minimum(age, n)
        np.subtract(hits, dead, out=dead)
        dead = dead < m_less_n
        if self.reject_score is not None and score is not None:
            dead &= score <= self.reject_score
        return ok, dead


@functools.lru_cache(maxsize=64)
def _counts(m: int, n: int) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """``M``, ``N`` and ``M - N`` as 0-d int64 arrays (a ufunc takes them for less than ints)."""
    return np.array(m, dtype=np.int64), np.array(n, dtype=np.int64), np.array(m - n, dtype=np.int64)


def _sprt_errors(false_confirm: float, missed_target: float) -> tuple[float, float]:
    """``(alpha, beta)`` checked to lie in (0, 1)."""
    if not (0.0 < false_confirm < 1.0 and 0.0 < missed_target < 1.0):
        raise ValidationError(
            f"false_confirm, missed_target: expected values in (0, 1), got {false_confirm}, "
            f"{missed_target}"
        )
    return float(false_confirm), float(missed_target)


def sprt_threshold(false_confirm: float, missed_target: float) -> float:
    r"""Wald's upper SPRT threshold :math:`T = \ln\bigl((1 - \beta) / \alpha\bigr)`.

    Parameters
    ----------
    false_confirm : float
        :math:`\alpha` in (0, 1), the accepted probability of confirming clutter.
    missed_target : float
        :math:`\beta` in (0, 1), the accepted probability of rejecting a target.

    Returns
    -------
    float
        :math:`T`, in nats.

    Raises
    ------
    ValidationError
        If either probability is not in (0, 1).
    """
    alpha, beta = _sprt_errors(false_confirm, missed_target)
    return float(np.log((1.0 - beta) / alpha))


def sprt_reject_threshold(false_confirm: float, missed_target: float) -> float:
    r"""Wald's lower SPRT threshold :math:`T_0 = \ln\bigl(\beta / (1 - \alpha)\bigr)`.

    A track whose score falls to :math:`T_0` is taken for clutter
    (``ManagementPolicy.reject_score``); :func:`sprt_threshold` is the upper one, with the
    same ``false_confirm`` (:math:`\alpha`) and ``missed_target`` (:math:`\beta`), each in (0, 1).

    Parameters
    ----------
    false_confirm : float
        :math:`\alpha` in (0, 1), the accepted probability of confirming clutter.
    missed_target : float
        :math:`\beta` in (0, 1), the accepted probability of rejecting a target.

    Returns
    -------
    float
        :math:`T_0`, in nats (negative when :math:`\alpha + \beta < 1`).

    Raises
    ------
    ValidationError
        If either probability is not in (0, 1).
    """
    alpha, beta = _sprt_errors(false_confirm, missed_target)
    return float(np.log(beta / (1.0 - alpha)))


def _popcount(x: NDArray[np.int64]) -> NDArray[np.uint8]:
    """Set bits of each (non-negative) history, as uint8."""
    return np.bitwise_count(x)


def score_increment(
    hit: NDArray[np.bool_],
    d2: Array,
    log_det_s: Array,
    detection_probability: float | Array,
    clutter_density: float,
) -> Array:
    r"""Score change of each track (N,) this scan, see the module docstring.

    ``detection_probability``: :math:`P_D`, one value or one per track (N,).

    Parameters
    ----------
    hit : ndarray of bool, shape (N,)
        Whether each track had an associated detection.
    d2 : ndarray, shape (N,)
        Squared Mahalanobis distance of the associated detection (read only where ``hit``).
    log_det_s : ndarray, shape (N,)
        :math:`\ln|S|` of each track's innovation covariance (2-D positions).
    detection_probability : float or ndarray, shape (N,)
        :math:`P_D`.
    clutter_density : float
        :math:`\lambda`, false detections per square metre per scan.

    Returns
    -------
    ndarray, shape (N,)
        :math:`\Delta L` in nats (not validated: a :math:`P_D` of 1 gives :math:`-\infty`
        for a miss).
    """
    m = 2
    rest = 0.5 * (d2 + log_det_s + m * math.log(2.0 * math.pi))
    if isinstance(detection_probability, float):
        gain = math.log(detection_probability / clutter_density) - rest
        return np.where(hit, gain, math.log1p(-detection_probability))
    p_d = np.asarray(detection_probability, dtype=np.float64)
    return np.where(hit, np.log(p_d / clutter_density) - rest, np.log1p(-p_d))


_HALF = np.array(0.5)


@functools.lru_cache(maxsize=64)
def _score_constants(detection_probability: float, clutter_density: float) -> tuple[NDArray[np.float64], ...]:
    r"""0-d arrays of :func:`_score_into`'s constants: :math:`2 \ln 2\pi`, :math:`\ln(P_D / \lambda)`,
    :math:`\ln(1 - P_D)`."""
    return (np.array(2 * math.log(2.0 * math.pi)), np.array(math.log(detection_probability / clutter_density)),
            np.array(math.log1p(-detection_probability)))


def _score_into(
    score: Array,
    hit: NDArray[np.bool_],
    not_hit: NDArray[np.bool_],
    d2: Array,
    log_det_s: Array,
    detection_probability: float,
    clutter_density: float,
) -> None:
    """``score += score_increment(hit, d2, log_det_s, detection_probability, clutter_density)``
    for one P_D, the same floats; ``d2`` (N,) is overwritten (scratch), ``not_hit`` is ``~hit``.
    The constants are 0-d arrays, which a ufunc takes for less than Python floats."""
    norm, gain, miss = _score_constants(detection_probability, clutter_density)
    rest = np.add(d2, log_det_s, out=d2)  # 0.5 (d2 + log|S| + m log 2 pi), m = 2
    rest += norm
    rest *= _HALF
    np.subtract(gain, rest, out=rest)
    np.copyto(rest, miss, where=not_hit)
    score += rest
