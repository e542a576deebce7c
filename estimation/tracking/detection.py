"""The :class:`Detection` value type: one perceived object at one time.

Perception produces detections; the tracker consumes them. A detection lives in
the frame named by ``frame`` (``"sensor"`` unless said otherwise); the tracker
moves it into its fixed frame with the sensor pose of the scan.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation._validation import as_finite_array, check_symmetric_psd
from estimation.errors import NegativeProbabilityError, NotStochasticError, ValidationError

__all__ = ["Detection"]


@dataclass(frozen=True, eq=False)
class Detection:
    r"""One detected object: a noisy position measurement with class and orientation evidence.

    The position is a measurement :math:`z = H x + v`, :math:`v \sim \mathcal{N}(0, R)`
    with ``R = covariance``; ``class_probability`` is the detector's calibrated
    :math:`P(\text{label} \mid \text{cluster})`; ``orientation_probs`` is the
    orientation classifier's calibrated posterior over the relative-orientation
    classes of ``orientation_scheme`` (see :mod:`estimation.orientation`).

    Parameters
    ----------
    stamp : float
        Time in seconds.
    position : array_like, shape (2,)
        x, y in metres, in ``frame``.
    covariance : array_like, shape (2, 2)
        Measurement covariance :math:`R` in square metres.
    label : str
        Object class (``"wheelchair"``, ``"person"``, ``"leg"``...).
    class_probability : float
        Calibrated probability in [0, 1] that the cluster is of ``label``.
    orientation_probs : array_like, shape (C,), optional
        Probabilities over orientation classes, summing to one.
    orientation_scheme : str, optional
        Name of the scheme the probabilities refer to (``"six"`` or ``"eight"``).
    frame : str
        Frame the position is expressed in.
    n_points : int
        Laser points in the cluster (0 if unknown).
    extras : dict
        Free-form extra information (not used by the estimators).
    """

    stamp: float
    position: NDArray[np.float64]
    covariance: NDArray[np.float64]
    label: str = "wheelchair"
    class_probability: float = 1.0
    orientation_probs: NDArray[np.float64] | None = None
    orientation_scheme: str | None = None
    frame: str = "sensor"
    n_points: int = 0
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        stamp = float(as_finite_array(self.stamp, "stamp", ()))
        pos = as_finite_array(self.position, "position", (2,))
        cov = as_finite_array(self.covariance, "covariance", (2, 2))
        check_symmetric_psd(cov, "covariance")
        p = float(as_finite_array(self.class_probability, "class_probability", ()))
        if not 0.0 <= p <= 1.0:
            raise ValidationError(f"class_probability: expected a value in [0, 1], got {p}")
        object.__setattr__(self, "stamp", stamp)
        object.__setattr__(self, "position", _ro(pos))
        object.__setattr__(self, "covariance", _ro(cov))
        object.__setattr__(self, "class_probability", p)
        if self.orientation_probs is not None:
            q = as_finite_array(self.orientation_probs, "orientation_probs", (None,))
            if np.any(q < 0):
                raise NegativeProbabilityError("orientation_probs: expected probabilities >= 0")
            if abs(q.sum() - 1.0) > 1e-6:
                raise NotStochasticError(f"orientation_probs: expected a sum of 1, got {q.sum():.6g}")
            if self.orientation_scheme is None:
                raise ValidationError("orientation_scheme: required when orientation_probs is given")
            object.__setattr__(self, "orientation_probs", _ro(q))

    @classmethod
    def _trusted(
        cls, stamp: float, position: NDArray[np.float64], covariance: NDArray[np.float64], label: str,
        class_probability: float, orientation_probs: NDArray[np.float64] | None,
        orientation_scheme: str | None, frame: str, n_points: int, extras: dict[str, Any],
    ) -> Detection:
        """Build from values the caller has already checked (a detector's per-scan hot path).

        The arrays must be fresh float64 arrays of the right shapes (they are made read-only,
        not copied): finite ``position`` (2,), symmetric PSD ``covariance`` (2, 2), and
        ``orientation_probs`` (C,) summing to one; ``class_probability`` in [0, 1]. The result
        equals what :class:`Detection` would build from the same values.
        """
        det = object.__new__(cls)
        position.setflags(write=False)
        covariance.setflags(write=False)
        if orientation_probs is not None:
            orientation_probs.setflags(write=False)
        for name, value in (("stamp", float(stamp)), ("position", position), ("covariance", covariance),
                            ("label", label), ("class_probability", float(class_probability)),
                            ("orientation_probs", orientation_probs),
                            ("orientation_scheme", orientation_scheme), ("frame", frame),
                            ("n_points", n_points), ("extras", extras)):
            object.__setattr__(det, name, value)
        return det


def _ro(a: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.array(a, copy=True)
    out.setflags(write=False)
    return out
