r"""The wheelchair orientation convention, written once.

Frames follow ROS REP-103 (x forward, y left, angles counter-clockwise, radians).

* ``psi`` is the world heading of a wheelchair: the direction its user faces.
* ``bearing`` is the direction from the chair's centre to the sensor.
* The *relative orientation* is

  .. math:: \alpha = \operatorname{wrap}(\psi - \beta_{\text{chair}\to\text{sensor}})

  so :math:`\alpha = 0` means the chair faces the sensor (the sensor sees its
  front), :math:`\alpha = \pi` means it faces away (the sensor sees its back),
  and :math:`\alpha = +\pi/2` means it has turned counter-clockwise by a quarter
  turn from facing the sensor, which shows the sensor the chair's **right** side.

Orientation schemes bin :math:`\alpha` into classes by their centres:

* ``SIX`` (the paper's): front 0, right45 +45 deg, right +90 deg, back 180 deg,
  left45 -45 deg, left -90 deg. The two back-45 orientations are excluded, as in
  the paper; :meth:`OrientationScheme.classify` assigns them -1 (no class).
* ``EIGHT``: the six above plus back_right45 +135 deg and back_left45 -135 deg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import as_finite_array, is_finite_real, real_array
from estimation.errors import ShapeError, UnknownLabelError, ValidationError

__all__ = [
    "wrap_angle",
    "relative_orientation",
    "world_heading",
    "OrientationScheme",
    "SIX_CLASS",
    "EIGHT_CLASS",
    "scheme",
]


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    r"""Wrap angles to :math:`[-\pi, \pi)`: :math:`\operatorname{wrap}(a) = ((a + \pi) \bmod 2\pi) - \pi`.

    Parameters
    ----------
    angle : array_like, any shape
        Angles in radians.

    Returns
    -------
    ndarray of float, same shape as ``angle``
        Wrapped angles in rad, in :math:`[-\pi, \pi)` (a rounded :math:`+\pi` is mapped to
        :math:`-\pi`).

    Raises
    ------
    ValidationError
        For text or other non-real entries (numpy's bare "could not convert string to float").
    """
    # Rounding can give +pi for an angle just below -pi (np.mod returns 2 pi - ulp + pi - pi):
    # keep the documented half-open interval.
    if isinstance(angle, float):  # a float (numpy float64 too), per ray or step: no checks needed
        s = np.mod(np.float64(angle) + np.pi, 2.0 * np.pi) - np.pi
        return np.asarray(-np.pi if s >= np.pi else s)
    w = np.mod(real_array(angle, "angle") + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w >= np.pi, -np.pi, w)


def relative_orientation(
    heading: ArrayLike, chair_xy: ArrayLike, sensor_xy: ArrayLike = (0.0, 0.0)
) -> NDArray[np.float64]:
    r"""Relative orientation :math:`\alpha = \operatorname{wrap}(\psi - \operatorname{atan2}(s_y - c_y, s_x - c_x))`.

    Parameters
    ----------
    heading : array_like, shape (...)
        World heading :math:`\psi` of each chair.
    chair_xy : array_like, shape (..., 2)
        Chair centres.
    sensor_xy : array_like, shape (2,) or (..., 2)
        Sensor position in the same frame.

    Returns
    -------
    ndarray of float, shape (...)
        :math:`\alpha` in rad, in :math:`[-\pi, \pi)`, broadcast over the inputs.

    Raises
    ------
    ShapeError
        If ``chair_xy`` or ``sensor_xy`` does not end in an axis of length 2, or ``heading`` is
        not one angle per chair (its shape would broadcast the chairs to more).
    NonFiniteError, ValidationError
        For NaN/inf or non-real inputs.
    """
    bearing = _bearing(chair_xy, sensor_xy)
    return wrap_angle(_per_chair(_angle(heading, "heading"), "heading", bearing) - bearing)


def world_heading(
    alpha: ArrayLike, chair_xy: ArrayLike, sensor_xy: ArrayLike = (0.0, 0.0)
) -> NDArray[np.float64]:
    r"""Inverse of :func:`relative_orientation`: :math:`\psi = \operatorname{wrap}(\alpha + \beta)`.

    Parameters
    ----------
    alpha : array_like, shape (...)
        Relative orientation :math:`\alpha` of each chair, rad.
    chair_xy : array_like, shape (..., 2)
        Chair centres.
    sensor_xy : array_like, shape (2,) or (..., 2)
        Sensor position in the same frame; :math:`\beta = \operatorname{atan2}(s_y - c_y,
        s_x - c_x)` is the bearing from the chair to it.

    Returns
    -------
    ndarray of float, shape (...)
        World heading :math:`\psi` in rad, in :math:`[-\pi, \pi)`, broadcast over the inputs.

    Raises
    ------
    ShapeError
        If ``chair_xy`` or ``sensor_xy`` does not end in an axis of length 2, or ``alpha`` is
        not one angle per chair.
    NonFiniteError, ValidationError
        For NaN/inf or non-real inputs.
    """
    bearing = _bearing(chair_xy, sensor_xy)
    return wrap_angle(_per_chair(_angle(alpha, "alpha"), "alpha", bearing) + bearing)


def _per_chair(angle: NDArray[np.float64], name: str, bearing: NDArray[np.float64]) -> NDArray[np.float64]:
    """``angle``, checked to be one per chair of ``bearing``: a shape that broadcasts the chairs
    to more (a (3, 1) heading against (3, 2) chairs gave a (3, 3) table) is a ShapeError; leading
    axes may be added ((T, N) headings of N chairs), and one chair takes any number of angles."""
    if bearing.size > 1 and angle.size > 1:
        # the angles' trailing axes are the chairs' own (leading axes may be added: (T, N)
        # headings of N chairs); a (3, 1) heading against 3 chairs broadcast to a (3, 3) table
        if angle.shape[max(0, angle.ndim - bearing.ndim):] != bearing.shape:
            raise ShapeError(
                f"{name}: expected one angle per chair, shape {bearing.shape} (or one for all), "
                f"got {angle.shape}"
            )
    return angle


def _angle(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """Finite real angles (text parsed and NaN passed through before)."""
    return as_finite_array(real_array(value, name), name)


def _bearing(chair_xy: ArrayLike, sensor_xy: ArrayLike) -> NDArray[np.float64]:
    r"""Bearing :math:`\operatorname{atan2}(s_y - c_y, s_x - c_x)` from each chair (..., 2) to the
    sensor; points must have exactly two coordinates (a (1,) chair was broadcast, a third
    coordinate ignored)."""
    c = as_finite_array(real_array(chair_xy, "chair_xy"), "chair_xy")
    s = as_finite_array(real_array(sensor_xy, "sensor_xy"), "sensor_xy")
    for name, v in (("chair_xy", c), ("sensor_xy", s)):
        if v.ndim == 0 or v.shape[-1] != 2:
            raise ShapeError(f"{name}: expected points of shape (..., 2), got {v.shape}")
    d = s - c
    return np.arctan2(d[..., 1], d[..., 0])


@dataclass(frozen=True)
class OrientationScheme:
    r"""A set of relative-orientation classes with their centre angles.

    A relative orientation :math:`\alpha` belongs to the class whose centre is
    nearest in angle, provided it is within ``half_width`` of it.

    Parameters
    ----------
    name : str
        Scheme name (``"six"``, ``"eight"``).
    labels : tuple of str, length C
        Class names, in class-index order.
    centres_deg : tuple of float, length C
        Class centres in degrees, in the convention above.
    half_width_deg : float
        Angles further than this from every centre get no class.
    """

    name: str
    labels: tuple[str, ...]
    centres_deg: tuple[float, ...]
    half_width_deg: float = 22.5

    def __post_init__(self) -> None:
        if isinstance(self.labels, str) or not all(isinstance(s, str) for s in self.labels):
            raise ValidationError(f"labels: expected a sequence of class names, got {self.labels!r}")
        object.__setattr__(self, "labels", tuple(self.labels))
        if not all(is_finite_real(c) for c in self.centres_deg):
            raise ValidationError(f"centres_deg: expected finite angles in degrees, got {self.centres_deg!r}")
        hw = self.half_width_deg
        if not (is_finite_real(hw) and hw > 0):  # NaN made every angle "no class"
            raise ValidationError(f"half_width_deg: expected a finite angle > 0, got {hw!r}")
        if len(self.labels) != len(self.centres_deg) or not self.labels:
            raise ValidationError("labels: expected one label per class centre")
        if len(set(self.labels)) != len(self.labels):
            raise ValidationError(f"labels: expected unique names, got {self.labels}")

    @property
    def n_classes(self) -> int:
        """Number of classes ``C``."""
        return len(self.labels)

    @property
    def centres(self) -> NDArray[np.float64]:
        """Class centres in radians, shape (C,)."""
        return np.deg2rad(np.asarray(self.centres_deg, dtype=float))

    def index(self, label: str) -> int:
        """Class index of ``label``.

        Parameters
        ----------
        label : str
            Class name.

        Returns
        -------
        int
            Index of ``label`` in :attr:`labels`, in ``0 .. C-1``.

        Raises
        ------
        UnknownLabelError
            If ``label`` is not one of :attr:`labels`.
        """
        try:
            return self.labels.index(label)
        except ValueError:
            raise UnknownLabelError(f"orientation class: {label!r} is not one of {self.labels}") from None

    def classify(self, alpha: ArrayLike) -> NDArray[np.int64]:
        r"""Class index of each relative orientation, ``-1`` where none applies.

        .. math:: c(\alpha) = \arg\min_k |\operatorname{wrap}(\alpha - \theta_k)|
                  \text{ if } \min_k |\cdot| \le w \text{ else } -1

        Parameters
        ----------
        alpha : array_like, shape (...)
            Relative orientations in radians.

        Returns
        -------
        ndarray of int, shape (...)
        """
        a = np.asarray(alpha, dtype=float)
        diff = np.abs(wrap_angle(a[..., None] - self.centres))
        k = np.argmin(diff, axis=-1)
        ok = np.take_along_axis(diff, k[..., None], axis=-1)[..., 0] <= np.deg2rad(self.half_width_deg) + 1e-12
        return np.where(ok, k, -1).astype(np.int64)


SIX_CLASS = OrientationScheme(
    "six",
    ("front", "right45", "right", "back", "left45", "left"),
    (0.0, 45.0, 90.0, 180.0, -45.0, -90.0),
)
EIGHT_CLASS = OrientationScheme(
    "eight",
    ("front", "right45", "right", "back", "left45", "left", "back_right45", "back_left45"),
    (0.0, 45.0, 90.0, 180.0, -45.0, -90.0, 135.0, -135.0),
)


def scheme(name: str) -> OrientationScheme:
    """Look an orientation scheme up by name (``"six"`` or ``"eight"``).

    Parameters
    ----------
    name : str
        ``"six"`` or ``"eight"``.

    Returns
    -------
    OrientationScheme
        :data:`SIX_CLASS` or :data:`EIGHT_CLASS`.

    Raises
    ------
    UnknownLabelError
        For any other name.
    """
    table = {"six": SIX_CLASS, "eight": EIGHT_CLASS}
    try:
        return table[name]
    except KeyError:
        raise UnknownLabelError(f"scheme: {name!r} is not one of {sorted(table)}") from None
