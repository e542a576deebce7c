"""The :class:`LaserScan` value type, mirroring ``sensor_msgs/LaserScan``.

Beam ``i`` points at :math:`\\theta_i = \\theta_{min} + i\\,\\Delta\\theta` in the
sensor frame (REP-103: x forward, y left, counter-clockwise). Ranges that are
NaN, infinite, zero, below ``range_min`` or above ``range_max`` mean "no
return"; they are kept as given in ``ranges`` and masked out by :attr:`valid`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from estimation._validation import as_array, as_finite_array
from estimation.errors import ShapeError, ValidationError

__all__ = ["LaserScan"]


@dataclass(frozen=True, eq=False)
class LaserScan:
    r"""One 2D laser scan.

    Parameters
    ----------
    ranges : array_like, shape (B,)
        Range of each beam in metres; NaN, inf and 0 mean no return.
    angle_min : float
        Angle of beam 0 in radians.
    angle_increment : float
        Angle between beams in radians, non-zero.
    range_min, range_max : float
        Valid range interval in metres, ``0 <= range_min < range_max``.
    stamp : float
        Time in seconds.
    intensities : array_like, shape (B,) or (0,), optional
    frame_id : str
    time_increment, scan_time : float
        As in ``sensor_msgs/LaserScan``.

    Raises
    ------
    ShapeError, NonFiniteError, ValidationError
    """

    ranges: NDArray[np.float64]
    angle_min: float
    angle_increment: float
    range_min: float = 0.0
    range_max: float = 30.0
    stamp: float = 0.0
    intensities: NDArray[np.float64] | None = None
    frame_id: str = "laser"
    time_increment: float = 0.0
    scan_time: float = 0.0

    def __post_init__(self) -> None:
        r = as_array(self.ranges, "ranges", (None,))
        if r.size == 0:
            raise ShapeError("ranges: expected at least one beam, got an empty array")
        for name in ("angle_min", "angle_increment", "range_min", "range_max", "stamp",
                     "time_increment", "scan_time"):
            object.__setattr__(self, name, float(as_finite_array(getattr(self, name), name, ())))
        if self.angle_increment == 0.0:
            raise ValidationError("angle_increment: expected a non-zero angle between beams")
        if not 0.0 <= self.range_min < self.range_max:
            raise ValidationError(
                f"range_min, range_max: expected 0 <= range_min < range_max, got "
                f"{self.range_min}, {self.range_max}"
            )
        r = r.copy()
        r.setflags(write=False)
        object.__setattr__(self, "ranges", r)
        if self.intensities is not None:
            inten = as_array(self.intensities, "intensities", (None,))
            if inten.size not in (0, r.size):
                raise ShapeError(f"intensities: expected shape ({r.size},) or (0,), got {inten.shape}")
            inten = inten.copy()
            inten.setflags(write=False)
            object.__setattr__(self, "intensities", inten)

    @property
    def n_beams(self) -> int:
        """Number of beams ``B``."""
        return int(self.ranges.size)

    @property
    def angle_max(self) -> float:
        r""":math:`\theta_{min} + (B - 1)\Delta\theta`."""
        return self.angle_min + (self.n_beams - 1) * self.angle_increment

    @property
    def angles(self) -> NDArray[np.float64]:
        r"""Beam angles :math:`\theta_i`, shape (B,)."""
        return np.asarray(self.angle_min + self.angle_increment * np.arange(self.n_beams), dtype=np.float64)

    @property
    def valid(self) -> NDArray[np.bool_]:
        """Mask of beams with a return, shape (B,)."""
        r = self.ranges
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r > 0) & (r >= self.range_min) & (r <= self.range_max)

    def polar(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Valid returns as ``(ranges, angles)``, each shape (M,)."""
        m = self.valid
        return self.ranges[m], self.angles[m]

    def cartesian(self) -> NDArray[np.float64]:
        r"""Valid returns as points :math:`(r\cos\theta, r\sin\theta)`, shape (M, 2), in beam order."""
        r, a = self.polar()
        return np.column_stack((r * np.cos(a), r * np.sin(a)))
