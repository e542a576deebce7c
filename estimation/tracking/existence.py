r"""Per-track existence: a two-state discrete Bayes filter, "is a <label>" vs. "is not".

States :math:`e \in \{\text{yes}, \text{no}\}` per track:

* **predict** with a symmetric leak towards ignorance over the time constant
  :math:`\tau`, :math:`T(\Delta t) = \begin{bmatrix} 1-a & a \\ a & 1-a \end{bmatrix}`,
  :math:`a = \tfrac12(1 - e^{-\Delta t/\tau})`;
* **update, detected** with the detector's calibrated class probability
  :math:`p = P(\text{label} \mid \text{cluster})`. Under an even base rate the
  likelihood ratio of a calibrated probability is :math:`p / (1-p)`, so
  :math:`L = (p, 1-p)` (clipped to :math:`[\epsilon, 1-\epsilon]`);
* **update, missed** (a track in view with no detection, tentative or confirmed: a
  tentative track's misses are evidence too):
  :math:`L = (1 - \max(P_D, P_R),\; 1 - P_R)` where :math:`P_R` is the chance that a
  non-object (clutter) is detected again at the same place (the max keeps a miss from
  ever raising the belief, e.g. for a far chair whose measured :math:`P_D` is low).

The posterior :math:`P(e = \text{yes})` is what a planner asks: how sure are we
that this track is a wheelchair.

The filter is :class:`estimation.discrete.BatchDiscreteBayesFilter` on
:meth:`ExistenceModel.transition` and :meth:`ExistenceModel.likelihoods`; the
tracker runs its closed form (two states) to save the per-scan set-up.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import as_array, real_scalar
from estimation.discrete import MarkovTransition
from estimation.discrete.transition import check_dt
from estimation.errors import NegativeProbabilityError, NonFiniteError, ShapeError, ValidationError

__all__ = ["ExistenceModel"]

Array = NDArray[np.float64]


def _seconds(dt: object) -> float:
    """``dt`` as seconds >= 0 (:func:`check_dt`: text, NaN, inf and negative steps named); None too."""
    checked = check_dt(dt)  # type: ignore[arg-type]
    if checked is None:
        raise ValidationError("dt: expected finite seconds >= 0, got None")
    return checked


def _probabilities(value: object, name: str, shape: tuple[int, ...] | None = None,
                   read: NDArray[np.bool_] | None = None) -> Array:
    """``value`` as a float array of probabilities in [0, 1] (of ``shape``, or () too for a
    ``read`` mask): NaN, inf, negative entries and entries above one are named, in the rows
    ``read`` where given (the others are not read). NaN passed the clipping as NaN, 1.5 was read
    as 0.99 and a p_yes of 1.5 predicted to 1.45."""
    arr = as_array(value, name)  # type: ignore[arg-type]  # as_array names what is no number
    if shape is not None and arr.shape != shape and not (read is not None and arr.ndim == 0):
        raise ShapeError(f"{name}: expected shape {shape}{' or one value' if read is not None else ''}, "
                         f"got {arr.shape}")
    seen = arr[read] if read is not None and arr.ndim else arr
    if seen.size:
        if not np.isfinite(seen).all():
            raise NonFiniteError(f"{name}: expected finite probabilities in [0, 1], got NaN or inf")
        if seen.min() < 0.0:
            raise NegativeProbabilityError(f"{name}: expected probabilities in [0, 1], got {seen.min():.6g}")
        if seen.max() > 1.0:
            raise ValidationError(f"{name}: expected probabilities in [0, 1], got {seen.max():.6g}")
    return arr


def _flags(value: object, name: str, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """``value`` as a bool mask of ``shape`` (0/1 integers taken as bools); a mask of another
    length was numpy's bare broadcast ValueError."""
    arr = np.asarray(value)
    if arr.size == 0 and arr.dtype.kind == "f":  # [] is a float array to numpy: no tracks, no flags
        arr = arr.astype(bool)
    if arr.dtype.kind not in "biu" or (arr.dtype.kind != "b" and arr.size and not np.isin(arr, (0, 1)).all()):
        raise ValidationError(f"{name}: expected a bool mask, got {arr.dtype} entries")
    if arr.shape != shape:
        raise ShapeError(f"{name}: expected a bool mask of shape {shape}, got {arr.shape}")
    return arr.astype(bool, copy=False)


@functools.lru_cache(maxsize=64)
def _leak(dt: float, time_constant: float) -> float:
    r"""Leak :math:`a = \tfrac12 (1 - e^{-\Delta t / \tau})` per step (steps repeat scan after scan)."""
    return float(0.5 * -np.expm1(-dt / time_constant))


_ONE = np.array(1.0)
"""1.0 as a 0-d array: a ufunc takes it for less than a Python float."""


@functools.lru_cache(maxsize=64)
def _leak_factors(dt: float, time_constant: float) -> tuple[Array, Array]:
    """:func:`_leak` ``a`` and ``1 - a`` as 0-d arrays (cheaper ufunc operands than floats)."""
    a = _leak(dt, time_constant)
    return np.array(a), np.array(1.0 - a)


@functools.lru_cache(maxsize=64)
def _likelihood_rows(detection_probability: float, repeat_probability: float, clip: float,
                     class_probability: float) -> Array:
    """Rows (2, 2), read-only: the likelihoods (yes, no) of a miss (row 0) and of a detection of
    class probability ``class_probability`` (row 1), as :meth:`ExistenceModel.update` computes them."""
    c = min(max(class_probability, clip), 1.0 - clip)
    q = 1.0 - max(detection_probability, repeat_probability)
    rows = np.array([[q, 1.0 - repeat_probability], [c, 1.0 - c]])
    rows.setflags(write=False)
    return rows


@dataclass(frozen=True)
class ExistenceModel:
    r"""Parameters of the existence filter.

    Parameters
    ----------
    time_constant : float
        :math:`\tau` in seconds (> 0).
    detection_probability : float
        :math:`P_D` used for misses.
    repeat_probability : float
        :math:`P_R`, chance a non-object is detected again, in [0, 1).
    clip : float
        :math:`\epsilon` in (0, 0.5), keeps a single detection from making the belief certain
        (with 0, a belief of exactly 1 met by a probability of 0 was 0/0).
    """

    time_constant: float = 20.0
    detection_probability: float = 0.9
    repeat_probability: float = 0.3
    clip: float = 0.01

    def __post_init__(self) -> None:
        for name in ("time_constant", "detection_probability", "repeat_probability", "clip"):
            # text, None, bools: named, not a TypeError; stored as floats (a 0-d array passed
            # here, and the tracker's leak cache, keyed by the settings, raised TypeError later)
            object.__setattr__(self, name, real_scalar(getattr(self, name), name))
        if not self.time_constant > 0:
            raise ValidationError(f"time_constant: expected seconds > 0, got {self.time_constant}")
        if not 0.0 < self.detection_probability < 1.0:
            raise ValidationError(
                f"detection_probability: expected a value in (0, 1), got {self.detection_probability}"
            )
        if not 0.0 <= self.repeat_probability < 1.0:
            raise ValidationError(
                f"repeat_probability: expected a value in [0, 1), got {self.repeat_probability}"
            )
        # A clip of 0.5 or more inverts or erases the evidence: p -> clip(p, c, 1 - c); one of
        # 0 lets a belief of exactly 1 meet a probability of 0, and the update is 0/0.
        if not 0.0 < self.clip < 0.5:
            raise ValidationError(f"clip: expected a value in (0, 0.5), got {self.clip}")

    def transition(self, dt: float) -> MarkovTransition:
        """The two-state transition :math:`T(\\Delta t)` (column-stochastic, states yes/no).

        Parameters
        ----------
        dt : float
            Seconds since the last step (>= 0).

        Returns
        -------
        MarkovTransition
            :math:`\\begin{bmatrix} 1-a & a \\\\ a & 1-a \\end{bmatrix}`,
            :math:`a = \\tfrac12 (1 - e^{-\\Delta t / \\tau})`.
        """
        a = _leak(_seconds(dt), self.time_constant)
        return MarkovTransition([[1.0 - a, a], [a, 1.0 - a]], ("yes", "no"))

    def predict(self, p_yes: ArrayLike, dt: float) -> Array:
        r"""Predict the probabilities of "yes" (N,): :math:`p' = (1-a) p + a (1-p)`.

        The closed form of :meth:`transition` applied by a
        :class:`~estimation.discrete.BatchDiscreteBayesFilter` (the tests check
        they agree); two states do not need the general machinery per scan.

        Parameters
        ----------
        p_yes : array_like, shape (N,)
            :math:`P(\text{yes})` of each track, in [0, 1] (any shape; a number gives a 0-d array).
        dt : float
            Seconds (>= 0).

        Returns
        -------
        ndarray, shape (N,)
            ``p_yes`` itself (a float array) when ``dt == 0`` or it is empty.

        Raises
        ------
        TimeOrderError, NonFiniteError, ValidationError
            For a negative, NaN or infinite ``dt``, or one that is no number (``-5`` gave
            probabilities of 1.14); for a ``p_yes`` outside [0, 1] or NaN (1.5 gave 1.45).
        """
        if not (isinstance(dt, float) and 0.0 <= dt < math.inf):  # the tracker's floats: two checks
            dt = _seconds(dt)
        p_yes = _probabilities(p_yes, "p_yes")
        if p_yes.size == 0 or dt == 0.0:
            return p_yes
        a = _leak(dt, self.time_constant)
        return (1.0 - a) * p_yes + a * (1.0 - p_yes)

    def _predict_into(self, p_yes: Array, dt: float) -> None:
        """:meth:`predict` written into ``p_yes`` (the same floats; for the tracker, whose
        existence column is updated in place every scan)."""
        if not (isinstance(dt, float) and 0.0 <= dt < math.inf):
            dt = _seconds(dt)
        if p_yes.size == 0 or dt == 0.0:
            return
        a, keep = _leak_factors(dt, self.time_constant)
        moved = np.subtract(_ONE, p_yes)  # a (1 - p)
        moved *= a
        p_yes *= keep  # (1 - a) p
        p_yes += moved

    def _update_into(self, p_yes: Array, detected: NDArray[np.bool_], class_probability: float) -> None:
        """:meth:`update` written into ``p_yes`` for one class probability and every track in
        view (``missed`` and ``detection_probability`` None): the same floats, with each
        row's likelihoods (yes, no) one gathered row of a table kept per probability."""
        if p_yes.size == 0:
            return
        lik = _likelihood_rows(self.detection_probability, self.repeat_probability, self.clip,
                               class_probability).take(detected, axis=0)
        num = lik[:, 0] * p_yes
        den = np.subtract(_ONE, p_yes)
        den *= lik[:, 1]
        den += num
        np.divide(num, den, out=p_yes)

    def likelihoods(self, detected: ArrayLike, class_probability: ArrayLike, missed: ArrayLike) -> Array:
        r"""Likelihoods (N, 2) of "yes" and "no"; rows with neither a detection nor a miss are ones.

        Parameters
        ----------
        detected : ndarray of bool, shape (N,)
            Rows with a detection: :math:`(c, 1 - c)`, ``c`` the clipped class probability.
        class_probability : ndarray, shape (N,)
            The detector's calibrated :math:`P(\text{label} \mid \text{cluster})` (read where detected).
        missed : ndarray of bool, shape (N,)
            Rows in view without a detection: :math:`(1 - \max(P_D, P_R), 1 - P_R)`.

        Returns
        -------
        ndarray, shape (N, 2)

        Raises
        ------
        ShapeError, ValidationError, NonFiniteError, NegativeProbabilityError
            For masks or probabilities of another length than ``detected``, or a class
            probability outside [0, 1] or NaN where it is read.
        """
        det = _flags(detected, "detected", (np.size(detected),))
        miss = _flags(missed, "missed", det.shape)
        cp = _probabilities(class_probability, "class_probability", det.shape, det)
        c = np.broadcast_to(np.clip(cp, self.clip, 1.0 - self.clip), det.shape)
        lik = np.ones((det.size, 2))
        lik[det, 0] = c[det]
        lik[det, 1] = 1.0 - c[det]
        lik[miss] = (1.0 - max(self.detection_probability, self.repeat_probability), 1.0 - self.repeat_probability)
        return lik

    def update(
        self,
        p_yes: ArrayLike,
        detected: ArrayLike,
        class_probability: ArrayLike,
        missed: ArrayLike | None,
        detection_probability: ArrayLike | None = None,
    ) -> Array:
        r"""Update "yes" probabilities (N,): :math:`p' = L_y p / (L_y p + L_n (1-p))`.

        The closed form of a two-state Bayes update with :meth:`likelihoods`' rows.

        Parameters
        ----------
        p_yes : array_like, shape (N,)
            :math:`P(\text{yes})` of each track, in [0, 1] (any shape; a number gives a 0-d array).
        detected : array_like of bool, shape (N,)
            Rows that use their ``class_probability``.
        class_probability : array_like, shape (N,), or float
            One per row, or one for all, in [0, 1] (read where detected).
        missed : array_like of bool, shape (N,), or None
            Rows that take the miss likelihood; None: every row not detected (every track in view).
        detection_probability : array_like, shape (N,), optional
            Each row's :math:`P_D` for a miss (e.g. a
            :class:`~estimation.tracking.RangeDetectionProbability` at the track's range), in
            [0, 1]; None: this model's one value. A miss uses :math:`\max(P_D, P_R)`, so that it
            never raises the belief.

        Returns
        -------
        ndarray, shape (N,)

        Raises
        ------
        ShapeError
            For a mask or probabilities of another shape than ``p_yes`` (numpy's broadcast error).
        NonFiniteError, NegativeProbabilityError, ValidationError
            For a probability that is NaN, negative or above one (a NaN class probability gave a
            NaN existence, 1.5 was read as 0.99, a ``p_yes`` of -0.2 became -2).
        """
        p = _probabilities(p_yes, "p_yes")
        det = _flags(detected, "detected", p.shape)
        miss = None if missed is None else _flags(missed, "missed", p.shape)
        c = _probabilities(class_probability, "class_probability", p.shape, det)
        pd = (None if detection_probability is None
              else _probabilities(detection_probability, "detection_probability", p.shape))
        return self._update(p, det, float(c) if c.ndim == 0 else c, miss, pd)

    def _update(
        self,
        p_yes: Array,
        detected: NDArray[np.bool_],
        class_probability: Array | float,
        missed: NDArray[np.bool_] | None,
        detection_probability: Array | None = None,
    ) -> Array:
        """:meth:`update` of checked arrays (the tracker's own: its class probabilities were
        checked with the scan, its existences and masks are its own)."""
        if p_yes.size == 0:
            return p_yes
        # The rows of :meth:`likelihoods` without building the (N, 2) array (and
        # np.clip's Python wrapper costs more than the two ufuncs at tracker sizes).
        c: Array | float
        if isinstance(class_probability, float):
            c = min(max(class_probability, self.clip), 1.0 - self.clip)
        else:
            c = np.minimum(np.maximum(class_probability, self.clip), 1.0 - self.clip)
        # A miss is never evidence for existence: a P_D below the clutter's repeat probability
        # P_R (a far chair's measured P_D) would make every miss raise the belief, so the miss
        # likelihood uses max(P_D, P_R) (then a far miss is no evidence either way).
        q: Array | float = (1.0 - max(self.detection_probability, self.repeat_probability)
                             if detection_probability is None
                             else 1.0 - np.maximum(detection_probability, self.repeat_probability))
        if missed is None:
            l_yes = np.where(detected, c, q)
            l_no = np.where(detected, 1.0 - c, 1.0 - self.repeat_probability)
        else:
            l_yes = np.where(missed, q, np.where(detected, c, 1.0))
            l_no = np.where(missed, 1.0 - self.repeat_probability, np.where(detected, 1.0 - c, 1.0))
        num = l_yes * p_yes
        return num / (num + l_no * (1.0 - p_yes))

    def birth(self, class_probability: ArrayLike) -> Array:
        r""""Yes" probabilities (n,) of new tracks: :meth:`update` of the prior 1/2 with a detection,

        .. math:: p' = \frac{c / 2}{c / 2 + (1 - c) / 2}, \qquad c = \operatorname{clip}(p, \epsilon, 1 - \epsilon).

        Parameters
        ----------
        class_probability : array_like, shape (n,)
            The detector's class probability of each new track's detection, in [0, 1].

        Returns
        -------
        ndarray, shape (n,)

        Raises
        ------
        NonFiniteError, NegativeProbabilityError, ValidationError
            For a class probability that is NaN, negative or above one (NaN gave a NaN existence).
        """
        return self._birth(_probabilities(class_probability, "class_probability"))

    def _birth(self, class_probability: Array) -> Array:
        """:meth:`birth` of checked probabilities (the tracker's, checked with the scan)."""
        c = np.minimum(np.maximum(class_probability, self.clip), 1.0 - self.clip)
        num = c * 0.5
        return num / (num + (1.0 - c) * 0.5)
