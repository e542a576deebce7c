r"""Track management: M-of-N confirmation, deletion, and the track score.

Each track carries the bits of its last ``N`` scans (1 = a detection was
associated). A tentative track is **confirmed** when at least ``M`` of its last
``N`` scans were hits, and **deleted** once that can no longer happen within its
first ``N`` scans. A confirmed track is deleted when it has gone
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

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimation.errors import ValidationError

__all__ = ["ManagementPolicy", "score_increment"]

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
        Detections with a lower class probability start no track.
    max_births_per_scan : int
        Most tracks started in one scan (the most probable detections first), so
        that a burst of clutter cannot swamp the tracker.
    """

    confirm_m: int = 3
    confirm_n: int = 4
    max_coast_time: float = 1.5
    max_position_std: float = 1.5
    min_birth_probability: float = 0.0
    max_births_per_scan: int = 500

    def __post_init__(self) -> None:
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
        if self.max_births_per_scan < 0:
            raise ValidationError(
                f"max_births_per_scan: expected an integer >= 0, got {self.max_births_per_scan}"
            )

    def push(self, history: NDArray[np.int64], hit: NDArray[np.bool_]) -> NDArray[np.int64]:
        """Shift each track's hit bits (N,) and record this scan's hit."""
        window = (1 << self.confirm_n) - 1
        return ((history << 1) | hit.astype(np.int64)) & window

    def confirmable(self, history: NDArray[np.int64]) -> NDArray[np.bool_]:
        """True where at least ``M`` of the last ``N`` bits are set."""
        return _popcount(history) >= self.confirm_m

    def hopeless(self, history: NDArray[np.int64], age: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Tentative tracks that cannot reach ``M`` hits within their first ``N`` scans."""
        remaining = np.maximum(self.confirm_n - age, 0)
        return _popcount(history) + remaining < self.confirm_m


def _popcount(x: NDArray[np.int64]) -> NDArray[np.int64]:
    return np.bitwise_count(x.astype(np.uint64)).astype(np.int64)


def score_increment(
    hit: NDArray[np.bool_],
    d2: Array,
    log_det_s: Array,
    detection_probability: float,
    clutter_density: float,
) -> Array:
    """Score change of each track (N,) this scan, see the module docstring."""
    m = 2
    gain = (
        np.log(detection_probability / clutter_density)
        - 0.5 * (d2 + log_det_s + m * np.log(2.0 * np.pi))
    )
    return np.where(hit, gain, np.log1p(-detection_probability))
