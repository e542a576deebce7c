r"""A detection probability that falls with range: :math:`P_D(r)` for the tracker.

A laser's returns on an object thin out with range (about :math:`w / (r\,\Delta\theta)`
beams on an object of width :math:`w` at range :math:`r` from a scanner of angular step
:math:`\Delta\theta`), and so does the chance that a detector finds it. A flat
:math:`P_D` makes every miss of a far object strong evidence against its track
(:math:`\ln(1 - 0.9) = -2.3` per scan), so a far object that is seen in one scan of
three never builds a track; lowering the flat :math:`P_D` weakens the misses of near
objects too, where the detector rarely misses.

:class:`RangeDetectionProbability` is :math:`P_D` as a piecewise-linear function of the
range from the sensor, constant beyond its first and last knot,

.. math::
    P_D(r) = p_k + (p_{k+1} - p_k)\,\frac{r - r_k}{r_{k+1} - r_k}, \qquad r_k \le r \le r_{k+1},

and :meth:`RangeDetectionProbability.fit` measures it from labelled scans: the share of
visible objects the detector found in each range bin, with a Beta(1, 1) prior (Laplace's
rule, so an empty or perfect bin is not 0 or 1),

.. math:: \hat p_b = \frac{h_b + 1}{n_b + 2},

placed at the bin's centre and clipped to :math:`[p_{\min}, p_{\max}]`. Give it to an
:class:`~estimation.tracking.ObjectClass` as ``detectability``; the track score, the
existence filter and JPDA then use each track's :math:`P_D(r)` at its range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import as_finite_array, real_array, real_scalar
from estimation.errors import NonFiniteError, ShapeError, ValidationError

__all__ = ["RangeDetectionProbability"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RangeDetectionProbability:
    r"""Detection probability :math:`P_D(r)`, piecewise linear in the range :math:`r` (m).

    Parameters
    ----------
    ranges : sequence of float, shape (K,)
        Knots :math:`r_k` in metres, finite, >= 0 and strictly increasing (K >= 1).
    probabilities : sequence of float, shape (K,)
        :math:`P_D(r_k)`, each in (0, 1). Below the first knot the first value holds, beyond
        the last the last.

    Raises
    ------
    ValidationError
        For knots that are not increasing or negative, or probabilities outside (0, 1).
    ShapeError
        When the two sequences differ in length or are empty.

    Examples
    --------
    >>> pd = RangeDetectionProbability([4.0, 6.0, 8.0], [0.9, 0.4, 0.1])
    >>> pd(np.array([1.0, 5.0, 7.0, 20.0])).round(3).tolist()
    [0.9, 0.65, 0.25, 0.1]
    """

    ranges: tuple[float, ...]
    probabilities: tuple[float, ...]

    def __post_init__(self) -> None:
        r = as_finite_array(self.ranges, "ranges")
        p = as_finite_array(self.probabilities, "probabilities")
        if r.ndim != 1 or r.size == 0:
            raise ShapeError(f"ranges: expected a non-empty 1-D sequence of metres, got shape {r.shape}")
        if p.shape != r.shape:
            raise ShapeError(f"probabilities: expected shape {r.shape}, one per range, got shape {p.shape}")
        if np.any(r < 0.0) or np.any(np.diff(r) <= 0.0):
            raise ValidationError(f"ranges: expected metres >= 0, strictly increasing, got {r.tolist()}")
        if np.any(p <= 0.0) or np.any(p >= 1.0):
            raise ValidationError(f"probabilities: expected values in (0, 1), got {p.tolist()}")
        object.__setattr__(self, "ranges", tuple(float(v) for v in r))
        object.__setattr__(self, "probabilities", tuple(float(v) for v in p))

    def __call__(self, ranges: ArrayLike) -> Array:
        """:math:`P_D` at each range (N,) in metres; returns (N,) values in (0, 1).

        Raises
        ------
        NonFiniteError
            For a NaN range (``np.interp`` would return NaN); an infinite one takes the last knot.
        """
        r = real_array(ranges, "ranges")
        if np.isnan(r).any():
            raise NonFiniteError(f"ranges: expected ranges in metres, got {int(np.isnan(r).sum())} NaN entries")
        return np.interp(r, self.ranges, self.probabilities)

    @classmethod
    def fit(
        cls,
        ranges: ArrayLike,
        detected: ArrayLike,
        edges: ArrayLike,
        floor: float = 0.02,
        ceiling: float = 0.98,
        min_count: int = 30,
    ) -> RangeDetectionProbability:
        r""":math:`P_D(r)` measured on labelled scans.

        Parameters
        ----------
        ranges : array_like, shape (N,)
            Range (m) of each visible object in each scan (one entry per object-scan).
        detected : array_like of bool, shape (N,)
            Whether the detector found that object in that scan.
        edges : array_like, shape (B + 1,)
            Increasing bin edges (m); bin ``b`` is :math:`[e_b, e_{b+1})`, half open, so an
            object-scan at or beyond the last edge (or below the first) is not counted.
        floor, ceiling : float
            :math:`p_{\min} < p_{\max}` in (0, 1) that the estimates are clipped to.
        min_count : int
            Bins with fewer object-scans than this (>= 1) get no knot: the neighbouring
            knots' line (or the end value) holds there instead of a guess from a few scans.

        Returns
        -------
        RangeDetectionProbability
            Knots at the centres of the bins with at least ``min_count`` object-scans,
            :math:`\hat p_b = (h_b + 1) / (n_b + 2)` clipped.

        Raises
        ------
        ValidationError
            When no bin has ``min_count`` object-scans, or for bad edges or bounds.
        """
        r = as_finite_array(ranges, "ranges")
        d = np.asarray(detected)
        e = as_finite_array(edges, "edges")
        if r.ndim != 1:
            raise ShapeError(f"ranges: expected shape (N,), got {r.shape}")
        if d.shape != r.shape or d.dtype != np.bool_:
            raise ShapeError(f"detected: expected a bool array of shape {r.shape}, got {d.dtype} {d.shape}")
        if e.ndim != 1:
            raise ShapeError(f"edges: expected a 1-D sequence of metres, got shape {e.shape}")
        floor, ceiling = real_scalar(floor, "floor"), real_scalar(ceiling, "ceiling")
        if e.size < 2 or np.any(np.diff(e) <= 0.0) or e[0] < 0.0:
            raise ValidationError(f"edges: expected at least two increasing metres >= 0, got {e.tolist()}")
        if isinstance(min_count, bool) or not isinstance(min_count, int | np.integer) or min_count < 1:
            raise ValidationError(f"min_count: expected an int >= 1, got {min_count!r}")
        if not 0.0 < floor < ceiling < 1.0:
            raise ValidationError(f"floor, ceiling: expected 0 < floor < ceiling < 1, got {floor}, {ceiling}")
        inside = (r >= e[0]) & (r < e[-1])
        b = np.searchsorted(e, r[inside], side="right") - 1
        n = np.bincount(b, minlength=e.size - 1)
        h = np.bincount(b, weights=d[inside], minlength=e.size - 1)
        p = np.clip((h + 1.0) / (n + 2.0), floor, ceiling)
        keep = n >= min_count
        if not keep.any():
            raise ValidationError(
                f"ranges: expected at least {min_count} object-scans (min_count) in some bin of the edges, "
                f"got at most {int(n.max(initial=0))}"
            )
        return cls(tuple(0.5 * (e[:-1] + e[1:])[keep]), tuple(p[keep]))
