r"""Scan segmentation: line (wall) removal, DBSCAN clustering and a jump-distance baseline.

The paper's pre-processing (Sec. III-A) first removes consecutive points that
fit a straight line -- walls and other long flat surfaces, whose dense rows of
points would otherwise chain sparse objects such as wheelchairs into one
cluster -- and then clusters the remaining points with DBSCAN.

All functions take points in **beam order** (as :meth:`LaserScan.cartesian`
returns them): line removal works on runs of consecutive beams; DBSCAN does not
need the order.

Defaults
--------
``Segmenter()`` uses ``eps=0.15`` m, ``min_samples=3``, ``line_residual=0.01`` m,
``min_line_points=12``, ``line_max_gap=0.3`` m, ``min_points=3``, ``max_range=10`` m:
generic values for a 1-degree scanner (walls of 12 beams, objects a few beams
wide). The shipped wheelchair detector does not use them: its segmenter comes
from the reproducible grid search :func:`perception.classifiers.train.tune_segmenter`
on a tuning split of the simulator (mean best IoU between wheelchairs and
clusters), and is saved with the models (``perception/models/wheelchair_pipeline.json``;
see ``docs/detection.md``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from estimation._validation import as_finite_array, real_scalar
from estimation.errors import ShapeError, ValidationError
from perception.scan import LaserScan

__all__ = ["Segment", "remove_lines", "scan_noise", "dbscan", "jump_distance", "circular_cut", "Segmenter"]


@dataclass(frozen=True, eq=False)
class Segment:
    r"""One cluster of laser points.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Cartesian points in the sensor frame, in beam order, ``n >= 1``.
    beam_indices : array_like of int, shape (n,)
        Index of the beam of each point in the scan it came from.
    """

    points: NDArray[np.float64]
    beam_indices: NDArray[np.int64]

    def __post_init__(self) -> None:
        p = as_finite_array(self.points, "points", (None, 2))
        if p.shape[0] == 0:
            raise ShapeError("points: expected at least one point, got shape (0, 2)")
        b = np.asarray(self.beam_indices)
        if b.shape != (p.shape[0],) or (b.size and not np.issubdtype(b.dtype, np.integer)):
            raise ShapeError(
                f"beam_indices: expected integer shape ({p.shape[0]},), got {b.dtype} {b.shape}"
            )
        p = p.copy()
        b = b.astype(np.int64, copy=True)
        p.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "beam_indices", b)

    @classmethod
    def _trusted(cls, points: NDArray[np.float64], beam_indices: NDArray[np.int64]) -> Segment:
        """Build from arrays already checked by the caller (the per-scan hot path)."""
        seg = object.__new__(cls)
        points.setflags(write=False)
        beam_indices.setflags(write=False)
        object.__setattr__(seg, "points", points)
        object.__setattr__(seg, "beam_indices", beam_indices)
        return seg

    @property
    def n_points(self) -> int:
        """Number of points ``n``."""
        return int(self.points.shape[0])

    @property
    def centroid(self) -> NDArray[np.float64]:
        r"""Mean point :math:`\bar p = \frac1n \sum_i p_i`, shape (2,)."""
        return np.asarray(self.points.mean(axis=0), dtype=float)


def _check_points(points: ArrayLike, name: str = "points") -> NDArray[np.float64]:
    """Finite points of shape (M, 2); an empty sequence is M = 0."""
    if np.size(points) == 0 and np.ndim(points) == 1:
        return np.zeros((0, 2))
    return as_finite_array(points, name, (None, 2))


def _checked_distance(value: object, name: str) -> float:
    """A positive distance setting (m): text, None, bools, arrays and NaN are refused by name,
    where ``not value > 0`` raised a bare TypeError for text or None."""
    x = real_scalar(value, name)
    if not x > 0:
        raise ValidationError(f"{name}: expected a positive distance, got {value}")
    return x


def _checked_count(value: object, name: str, minimum: int) -> int:
    """An integer setting of at least ``minimum`` (an integral float such as ``3.0`` too): text,
    None, bools, NaN and infinity are refused by name, where ``int()`` raised a bare TypeError,
    ValueError or OverflowError (and took True as 1)."""
    x = real_scalar(value, name)
    if not (np.isfinite(x) and x.is_integer() and x >= minimum):
        raise ValidationError(f"{name}: expected an integer >= {minimum}, got {value}")
    return int(x)


def _window_sums(v: NDArray[np.float64], w: int) -> NDArray[np.float64]:
    """Sum of every window of ``w`` consecutive rows of ``v`` (shape (M - w + 1, ...))."""
    c = np.zeros((v.shape[0] + 1, *v.shape[1:]))
    v.cumsum(axis=0, out=c[1:])
    return np.asarray(c[w:] - c[:-w])


def remove_lines(
    points: ArrayLike,
    line_residual: float = 0.01,
    min_line_points: int = 12,
    line_max_gap: float = 0.3,
    *,
    beam_indices: ArrayLike | None = None,
    angle_increment: float | None = None,
    min_line_angle: float | None = None,
    min_line_length: float | None = None,
) -> NDArray[np.bool_]:
    r"""Mask of the points that do **not** lie on a straight run of consecutive points.

    A window of ``L = min_line_points`` consecutive points is a *line* when its
    total-least-squares fit has a root-mean-square orthogonal residual below
    ``line_residual`` and no two neighbours in it are further apart than
    ``line_max_gap``. The RMS residual of a window is the square root of the
    smallest eigenvalue of its 2x2 scatter matrix,

    .. math:: r = \sqrt{\lambda_{min}(\Sigma)},\quad
              \Sigma = \frac1n \sum_{i \in W} (p_i - \bar p)(p_i - \bar p)^\top,

    computed for every window at once from running sums (O(M)). Every point of
    every line window is removed; a longer straight run is the union of its
    windows, so a wall of any length goes while a cluster that is straight over
    fewer than ``L`` points stays.

    ``L`` points span :math:`(L - 1)\,\Delta\theta` seen from the sensor whatever the beam
    spacing :math:`\Delta\theta`: on a fine scanner that is a few centimetres, and a smooth
    patch of a leg or a caster passes as a line. ``min_line_angle`` and ``min_line_length``
    make the window starting at point :math:`s` (range :math:`r_s`) reach at least

    .. math:: k_s = \max\Big(\Big\lceil \frac{A}{\Delta\theta} \Big\rceil,\;
              \Big\lceil \frac{\ell}{r_s\,\Delta\theta} \Big\rceil\Big)

    beams, :math:`b_{e-1} - b_s + 1 \ge k_s` (:math:`A` = ``min_line_angle``, :math:`\ell` =
    ``min_line_length``; a term is left out when its setting is None): the window is then
    the shortest run of at least ``L`` points that also covers :math:`k_s` beams, :math:`n =
    e - s` points, and a window that would run past the last point is no line. With
    :math:`A = L\,\Delta\theta_0` nothing changes on a scanner of spacing
    :math:`\Delta\theta_0` or coarser (``L`` points cover at least ``L`` beams), and a finer
    one gets the angular window that :math:`\Delta\theta_0` had; :math:`\ell` holds the window
    to a width across the ray.

    Parameters
    ----------
    points : array_like, shape (M, 2)
        Points in beam order, sensor frame (the ranges :math:`r_s` are their norms).
    line_residual : float
        RMS residual threshold in metres, > 0.
    min_line_points : int
        Window length ``L >= 3``.
    line_max_gap : float
        Largest distance between consecutive points of a line, metres, > 0.
    beam_indices : array_like of int, shape (M,), optional
        Beam of each point, strictly increasing; ``arange(M)`` when omitted. Read only with
        ``min_line_angle`` or ``min_line_length``.
    angle_increment : float, optional
        :math:`\Delta\theta` (rad, either sign); needed by ``min_line_angle`` and
        ``min_line_length``.
    min_line_angle : float, optional
        :math:`A` (rad, > 0): the fewest radians of beams a line window covers.
    min_line_length : float, optional
        :math:`\ell` (m, > 0): the fewest metres across the ray at its first point's range
        that a line window covers.

    Returns
    -------
    keep : ndarray of bool, shape (M,)
        True for points to keep.

    Raises
    ------
    ShapeError, NonFiniteError, ValidationError
    """
    p = _check_points(points)
    line_residual = _checked_distance(line_residual, "line_residual")
    min_line_points = _checked_count(min_line_points, "min_line_points", 3)
    line_max_gap = _checked_distance(line_max_gap, "line_max_gap")
    _check_line_span(min_line_angle, min_line_length)
    if min_line_angle is None and min_line_length is None:
        return _remove_lines(p, line_residual, min_line_points, line_max_gap)
    if angle_increment is None:
        raise ValidationError("angle_increment: expected the beam spacing (rad) with min_line_angle or "
                              "min_line_length, got None")
    b = _checked_beams(beam_indices, p.shape[0])
    inc = _checked_spacing(angle_increment, b)
    span = _line_span(p, b, abs(inc), min_line_angle, min_line_length, min_line_points)
    return _remove_lines(p, line_residual, min_line_points, line_max_gap, b, span)


def _checked_beams(beam_indices: ArrayLike | None, m: int) -> NDArray[Any]:
    """The beams of ``m`` points: integers of shape (m,), ``arange(m)`` when None."""
    b = np.arange(m) if beam_indices is None else np.asarray(beam_indices)
    if b.shape != (m,) or (b.size and not np.issubdtype(b.dtype, np.integer)):
        raise ShapeError(f"beam_indices: expected integers of shape ({m},), got {b.dtype} {b.shape}")
    return b


def _checked_spacing(angle_increment: float, b: NDArray[Any]) -> float:
    """A beam spacing that windows can be measured in: finite and non-zero, with strictly
    increasing beams ``b`` (points in beam order)."""
    inc = real_scalar(angle_increment, "angle_increment")
    if not (np.isfinite(inc) and inc != 0):
        raise ValidationError(f"angle_increment: expected a finite non-zero angle, got {angle_increment}")
    if b.size > 1 and not (np.diff(b) > 0).all():
        raise ValidationError("beam_indices: expected strictly increasing beams (points in beam order)")
    return inc


def _check_line_span(min_line_angle: float | None, min_line_length: float | None) -> None:
    """Refuse a ``min_line_angle`` or ``min_line_length`` that is not None or positive and finite."""
    for name, v in (("min_line_angle", min_line_angle), ("min_line_length", min_line_length)):
        if v is not None:
            x = real_scalar(v, name)
            if not (np.isfinite(x) and x > 0):
                unit = "angle (rad)" if name == "min_line_angle" else "distance (m)"
                raise ValidationError(f"{name}: expected None or a positive finite {unit}, got {v}")


def _line_span(
    p: NDArray[np.float64], b: NDArray[Any], inc: float, min_line_angle: float | None,
    min_line_length: float | None, w: int,
) -> NDArray[np.intp] | None:
    r"""The beams :math:`k_s` each line window of :func:`remove_lines` must cover (shape (M,)), or
    None when no window needs more than ``w`` beams (``w`` points cover at least ``w`` beams).

    ``p`` (M, 2) are the points, ``b`` (M,) their increasing beams, ``inc`` is
    :math:`|\Delta\theta| > 0`. The ratios are taken down by one part in :math:`10^6` before the
    ceiling, so that a spacing stored in float32 (ROS) is not one beam short of
    :math:`A / \Delta\theta` = 12 and made 13; they are capped one beam beyond the points'
    beams, which no window can cover.
    """
    m = p.shape[0]
    if m == 0:
        return None
    cap = float(b[-1] - b[0] + 2)
    k = 0
    if min_line_angle is not None:
        k = int(np.ceil(min(min_line_angle / inc, cap) * (1 - 1e-6)))
    if min_line_length is not None:
        r = np.sqrt(p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1])
        with np.errstate(divide="ignore"):
            x = np.minimum(min_line_length / (r * inc), cap)
        ks = np.maximum(np.ceil(x * (1 - 1e-6)).astype(np.intp), k)
        return ks if (ks > w).any() else None
    return np.full(m, k, dtype=np.intp) if k > w else None


#: Fewest triples of neighbouring returns :func:`scan_noise` needs for an estimate.
MIN_NOISE_TRIPLES = 20


def scan_noise(points: ArrayLike, beam_indices: ArrayLike | None = None, max_gap: float = 0.3) -> float:
    r"""Robust estimate of a scan's range noise across the surface, from its own returns.

    For every three returns on consecutive beams :math:`p_{i-1}, p_i, p_{i+1}` whose outer two
    are less than ``max_gap`` apart (one surface), the distance of the middle one from the chord
    of the outer two is

    .. math:: e_i = \frac{\lvert (p_{i+1} - p_{i-1}) \times (p_i - p_{i-1}) \rvert}
                          {\lVert p_{i+1} - p_{i-1} \rVert} .

    On a straight surface with independent noise of standard deviation :math:`\sigma` normal
    to it, :math:`e_i = n_i - (n_{i-1} + n_{i+1})/2` has variance :math:`\tfrac32 \sigma^2`,
    so :math:`\hat\sigma = 1.4826\,\operatorname{median}_i e_i / \sqrt{3/2}`. The median
    ignores corners, edges and curved objects as long as most neighbouring returns lie on
    flat surfaces (walls, furniture sides). It is the noise a line fit sees: normal to the
    surface, so an oblique surface shows less of the range noise. Neighbouring returns should
    lie further apart than the noise: where they do not (fine beams, a noisy scanner), the
    chord tilts with the noise and :math:`\hat\sigma` comes out low (the simulated S300, 3 cm
    at 0.5 deg, reads about 2 cm in corridors and rooms).

    Parameters
    ----------
    points : array_like, shape (M, 2)
        Returns in beam order.
    beam_indices : array_like of int, shape (M,), optional
        Beam of each return; only triples on consecutive beams count. ``arange(M)`` when
        omitted.
    max_gap : float
        Largest distance (m) between the outer two returns of a triple.

    Returns
    -------
    float
        :math:`\hat\sigma` in metres; NaN with fewer than :data:`MIN_NOISE_TRIPLES` triples.

    Raises
    ------
    ShapeError, NonFiniteError, ValidationError
    """
    p = _check_points(points)
    b = np.arange(p.shape[0]) if beam_indices is None else np.asarray(beam_indices)
    if b.shape != (p.shape[0],):
        raise ShapeError(f"beam_indices: expected shape ({p.shape[0]},), got {b.shape}")
    return _scan_noise(p, b, _checked_distance(max_gap, "max_gap"))


def _scan_noise(p: NDArray[np.float64], b: NDArray[Any], max_gap: float) -> float:
    """:func:`scan_noise` of checked points ``p`` (M, 2) and beams ``b`` (M,)."""
    if p.shape[0] < 3:
        return float("nan")
    chord = p[2:] - p[:-2]
    mid = p[1:-1] - p[:-2]
    length = np.hypot(chord[:, 0], chord[:, 1])
    ok = (b[2:] - b[:-2] == 2) & (length < max_gap) & (length > 0)
    if np.count_nonzero(ok) < MIN_NOISE_TRIPLES:
        return float("nan")
    e = np.abs(chord[ok, 0] * mid[ok, 1] - chord[ok, 1] * mid[ok, 0]) / length[ok]
    return float(1.4826 * np.median(e) / np.sqrt(1.5))


def _remove_lines(
    p: NDArray[np.float64], line_residual: float, w: int, line_max_gap: float,
    b: NDArray[Any] | None = None, span: NDArray[np.intp] | None = None,
) -> NDArray[np.bool_]:
    """:func:`remove_lines` of checked points ``p`` (M, 2) with checked parameters, window ``w``;
    ``span`` (M,): the beams each window must cover (:func:`_line_span`), of beams ``b`` (M,)."""
    m = p.shape[0]
    keep = np.ones(m, dtype=bool)
    if m < w:
        return keep
    if span is not None:
        return _remove_lines_spanning(p, line_residual, w, line_max_gap, np.asarray(b), span)
    v = _moments(p)
    # Window means of x, y, x^2, y^2, xy in one division, then the scatter entries.
    is_line = _min_eigenvalue(_window_sums(v, w) / w) < line_residual**2
    big = _big_gaps(p, line_max_gap)
    # A window [s, s + w) contains the gaps s .. s + w - 2; it may hold no gap above the limit.
    is_line &= big[w - 1:] == big[:m - w + 1]
    starts = is_line.nonzero()[0]
    if starts.size:
        # +1 where a line window starts, -1 where it ends (starts are distinct, so are ends).
        cover = np.zeros(m + 1, dtype=np.intp)
        cover[starts] = 1
        cover[starts + w] -= 1
        keep = cover[:m].cumsum() == 0
    return keep


def _moments(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows ``(x, y, x^2, y^2, xy)`` of the points ``p`` (M, 2) centred on their mean, shape (M, 5)."""
    # Centre on the scan mean so the running sums do not lose precision far from the origin
    # (the sum and division of ``p.mean(axis=0)``, without its wrapper).
    q = p - np.add.reduce(p, axis=0) / p.shape[0]
    x, y = q[:, 0], q[:, 1]
    # The five running sums in one cumulative sum down the columns (the same additions).
    v = np.empty((p.shape[0], 5))
    v[:, :2] = q
    np.multiply(x, x, out=v[:, 2])
    np.multiply(y, y, out=v[:, 3])
    np.multiply(x, y, out=v[:, 4])
    return v


def _min_eigenvalue(mean: NDArray[np.float64]) -> NDArray[np.float64]:
    r""":math:`\max(\lambda_{min}(\Sigma), 0)` of each window's scatter from its means of
    ``(x, y, x^2, y^2, xy)`` (rows of ``mean``, shape (N, 5)), shape (N,)."""
    cxx, cyy = (mean[:, 2:4] - mean[:, :2] ** 2).T
    cxy = mean[:, 4] - mean[:, 0] * mean[:, 1]
    half_tr = 0.5 * (cxx + cyy)
    lam_min = half_tr - np.sqrt(np.maximum(half_tr**2 - (cxx * cyy - cxy**2), 0.0))
    return np.asarray(np.maximum(lam_min, 0.0))


def _big_gaps(p: NDArray[np.float64], line_max_gap: float) -> NDArray[np.intp]:
    """``big[i]``: how many of the gaps between consecutive points before point ``i`` exceed
    ``line_max_gap`` (shape (M,)); a window ``[s, e)`` holds none when ``big[e - 1] == big[s]``."""
    d = p[1:] - p[:-1]
    # sqrt of the sum of squares: what np.linalg.norm(axis=1) computes, without its wrapper.
    gaps = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    big = np.zeros(p.shape[0], dtype=np.intp)
    (gaps > line_max_gap).cumsum(out=big[1:])
    return big


def _remove_lines_spanning(
    p: NDArray[np.float64], line_residual: float, w: int, line_max_gap: float,
    b: NDArray[Any], span: NDArray[np.intp],
) -> NDArray[np.bool_]:
    """:func:`_remove_lines` with windows of at least ``w`` points that also cover ``span[s]`` beams.

    The window starting at point ``s`` ends (exclusive) at ``e_s = max(s + w, j_s + 1)``, ``j_s``
    the first point whose beam is at least ``b[s] + span[s] - 1``; windows with ``e_s > M`` are
    no lines. The same running sums as the fixed window, differenced at ``(s, e_s)``.
    """
    m = p.shape[0]
    s = np.arange(m)
    j = np.searchsorted(b, b + (span - 1), side="left")
    e = np.maximum(s + w, j + 1)
    ok = e <= m
    s, e = s[ok], e[ok]
    keep = np.ones(m, dtype=bool)
    if s.size == 0:
        return keep
    c = np.zeros((m + 1, 5))
    _moments(p).cumsum(axis=0, out=c[1:])
    is_line = _min_eigenvalue((c[e] - c[s]) / (e - s)[:, None]) < line_residual**2
    big = _big_gaps(p, line_max_gap)
    is_line &= big[e - 1] == big[s]
    if is_line.any():
        # +1 where a line window starts, -1 where it ends (several windows may end together).
        cover = np.bincount(s[is_line], minlength=m + 1) - np.bincount(e[is_line], minlength=m + 1)
        keep = cover[:m].cumsum() == 0
    return keep


#: Marker of "no core neighbour" in the border pass of :func:`dbscan`.
_NO_CLUSTER = int(np.iinfo(np.int64).max)


def _components(m: int, a: NDArray[np.intp], b: NDArray[np.intp]) -> NDArray[np.intp]:
    """Lowest node index of the connected component of each of ``m`` nodes, edges ``(a, b)``.

    Vectorised hooking and pointer jumping (Shiloach-Vishkin style): every round
    hooks each edge's larger root onto the smaller one, then compresses paths
    until every node points at its root; labels only decrease, so each component
    ends on its lowest index. About log(diameter) rounds.
    """
    lab = np.arange(m)
    if a.size == 0:
        return lab
    # Every node is its own root at first: the first round reads the edges themselves.
    la, lb = a, b
    while True:
        lo = np.minimum(la, lb)
        new = lab.copy()
        np.minimum.at(new, la, lo)
        np.minimum.at(new, lb, lo)
        # (Plain comparisons: np.array_equal's checks cost more than the tiny arrays.)
        while True:
            nxt = new[new]
            if not (nxt != new).any():
                break
            new = nxt
        if not (new != lab).any():
            return lab
        lab = new
        la, lb = lab[a], lab[b]


def dbscan(points: ArrayLike, eps: float, min_samples: int) -> NDArray[np.int64]:
    r"""DBSCAN labels, identical to :class:`sklearn.cluster.DBSCAN` with the Euclidean metric.

    A point is *core* when at least ``min_samples`` points (itself included) lie
    within distance ``eps``, :math:`|N_\epsilon(p)| \ge \eta`. Clusters are the
    connected components of core points linked by :math:`\|p - q\| \le \epsilon`;
    a non-core point within ``eps`` of a core point is a border point; the rest
    is noise (``-1``). Like scikit-learn, clusters are numbered in the order of
    their lowest-index core point and a border point reachable from several
    clusters joins the lowest-numbered one.

    This implementation uses a k-d tree for the ``eps`` pairs and a vectorised
    connected-components pass, many times faster than scikit-learn on a scan
    (``docs/benchmarks/detector.md``). Pairs whose distance is ``eps`` to within rounding
    (points on a grid) are read as scikit-learn's tree searches (``algorithm="kd_tree"`` or
    ``"ball_tree"``) read them; its brute-force search, which ``algorithm="auto"`` picks for
    up to 11 points, computes distances by the dot-product expansion and can read such a pair
    the other way.

    Parameters
    ----------
    points : array_like, shape (M, 2)
    eps : float
        Neighbourhood radius :math:`\epsilon` in metres, > 0.
    min_samples : int
        :math:`\eta \ge 1`.

    Returns
    -------
    labels : ndarray of int, shape (M,)
        Cluster index ``0..K-1`` or ``-1`` for noise.

    Raises
    ------
    ShapeError, NonFiniteError, ValidationError
    """
    p = _check_points(points)
    return _dbscan(p, _checked_distance(eps, "eps"), _checked_count(min_samples, "min_samples", 1))


def _dbscan(p: NDArray[np.float64], eps: float, min_samples: int) -> NDArray[np.int64]:
    """:func:`dbscan` of checked points ``p`` (M, 2) with checked parameters."""
    m = p.shape[0]
    labels = np.full(m, -1, dtype=np.int64)
    if m == 0:
        return labels
    pairs = cKDTree(p).query_pairs(eps, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    # Both ends of every pair: the degrees, and below the border pass.
    a = np.concatenate((i, j))
    degree = np.bincount(a, minlength=m) + 1
    core = degree >= min_samples
    if not core.any():
        return labels
    both = core[i] & core[j]
    root = _components(m, i[both], j[both])
    core_idx = core.nonzero()[0]
    # Each component is labelled by its lowest index, so ranking the labels of the core
    # points numbers clusters by their lowest-index core point, as scikit-learn's scan does.
    # (The rank of each root among the roots, by a mark-and-count instead of a sort.)
    is_root = np.zeros(m, dtype=bool)
    is_root[root[core_idx]] = True
    labels[core_idx] = (is_root.cumsum() - 1)[root[core_idx]]
    if min_samples <= 2:
        # Every point with a neighbour is then core (degree >= 2): there are no border points.
        return labels
    # Border points: the lowest cluster number among their core neighbours.
    border = np.full(m, _NO_CLUSTER, dtype=np.int64)
    b = np.concatenate((j, i))
    sel = core[b] & ~core[a]
    np.minimum.at(border, a[sel], labels[b[sel]])
    has = (~core) & (border != _NO_CLUSTER)
    labels[has] = border[has]
    return labels


def jump_distance(points: ArrayLike, threshold: float, min_points: int = 1) -> NDArray[np.int64]:
    r"""Classic jump-distance segmentation (baseline).

    Consecutive points start a new segment when
    :math:`\|p_{i+1} - p_i\| > \tau`. Segments with fewer than ``min_points``
    points are labelled ``-1``.

    Parameters
    ----------
    points : array_like, shape (M, 2)
        Points in beam order.
    threshold : float
        Jump distance :math:`\tau` in metres, > 0.
    min_points : int
        Smallest segment kept, >= 1.

    Returns
    -------
    labels : ndarray of int, shape (M,)
        Segment index ``0..K-1`` in beam order, or ``-1``.

    Raises
    ------
    ShapeError, NonFiniteError, ValidationError
    """
    p = _check_points(points)
    threshold = _checked_distance(threshold, "threshold")
    min_points = _checked_count(min_points, "min_points", 1)
    m = p.shape[0]
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    jumps = np.linalg.norm(np.diff(p, axis=0), axis=1) > threshold
    raw = np.concatenate(([0], np.cumsum(jumps))).astype(np.int64)
    sizes = np.bincount(raw)
    ok = sizes >= min_points
    new = np.full(sizes.size, -1, dtype=np.int64)
    new[ok] = np.arange(int(ok.sum()))
    return new[raw]


def circular_cut(beam_indices: Sequence[ArrayLike], n_beams: int) -> int:
    r"""Where to start a full circle of ``n_beams`` beams so that no cluster wraps round the end.

    A cluster's beams :math:`b_1 < \dots < b_m` lie on a circle of :math:`B` beams; they cover
    its shortest arc, the circle less the widest gap between consecutive beams (the gap
    round the end, :math:`b_1 + B - b_m`, included; on ties the one round the end). Starting
    the scan at beam :math:`k` (:meth:`~perception.scan.LaserScan.rolled`) cuts the cluster
    exactly when :math:`k` lies in that arc after its first beam.

    Parameters
    ----------
    beam_indices : sequence of array_like of int
        The beams of each cluster, in ``[0, B)``.
    n_beams : int
        :math:`B`.

    Returns
    -------
    int
        0 when starting at beam 0 cuts no cluster; otherwise the middle of the longest run of
        starts that cut none, or, when every start cuts one, the start that cuts fewest.

    Raises
    ------
    ValidationError
        ``n_beams`` not an integer >= 1, or a cluster's beams not integers.
    """
    n = _checked_count(n_beams, "n_beams", 1)
    # cuts[k]: clusters cut by starting at k, from a difference array over the starts.
    diff = np.zeros(n + 1, dtype=np.int64)
    wraps = False
    for k, beams in enumerate(beam_indices):
        b = np.asarray(beams)
        if b.size and not np.issubdtype(b.dtype, np.integer):
            # astype(int64) truncated 9.7 to 9: another cluster, silently
            raise ValidationError(f"beam_indices[{k}]: expected integer beams, got {b.dtype}")
        b = np.unique(b.astype(np.int64) % n)
        if b.size < 2:
            continue
        gaps = np.diff(b)
        j = int(np.argmax(gaps))
        if gaps[j] <= b[0] + n - b[-1]:
            diff[b[0] + 1] += 1  # arc b[0] .. b[-1]: starts b[0] + 1 .. b[-1]
            diff[b[-1] + 1] -= 1
        else:
            wraps = True  # arc b[j + 1] .. B - 1, 0 .. b[j]: starts b[j + 1] + 1 .. B - 1 and 0 .. b[j]
            diff[b[j + 1] + 1] += 1
            diff[n] -= 1
            diff[0] += 1
            diff[b[j] + 1] -= 1
    if not wraps:
        return 0
    cuts = np.cumsum(diff[:n])
    free = cuts == cuts.min()
    if free.all():
        return 0
    # The longest circular run of the best starts: unroll the circle twice over.
    twice = np.concatenate([free, free]).astype(np.int8)
    edges = np.diff(np.concatenate([[0], twice, [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    longest = int(np.argmax(ends - starts))
    return int((starts[longest] + (ends[longest] - starts[longest]) // 2) % n)


def _segments(
    p: NDArray[np.float64], b: NDArray[Any], labels: NDArray[np.int64], min_points: int,
) -> list[Segment]:
    """Clusters of ``labels`` with at least ``min_points`` points, ordered by their first point.

    All clusters are gathered with one permutation (clusters by first point, points in
    their order within each), so a scan costs one fancy index rather than one per cluster;
    each Segment holds read-only views of that one copy. ``p`` must be finite (checked by
    the caller) and ``b`` increasing along the points, as a scan's beams are.
    """
    if labels.size == 0 or labels.max() < 0:
        return []
    noise = labels < 0
    lab = np.where(noise, labels.max() + 1, labels)
    size = np.bincount(lab)
    if noise.any():
        size[-1] = 0
    # First point of each cluster: clusters are reported in that order.
    first = np.full(size.size, labels.size, dtype=np.intp)
    np.minimum.at(first, lab, np.arange(labels.size))
    kept = (size >= min_points).nonzero()[0]
    if kept.size == 0:
        return []
    kept = kept[first[kept].argsort(kind="stable")]
    rank = np.full(size.size, -1, dtype=np.intp)
    rank[kept] = np.arange(kept.size)
    key = rank[lab]
    inside = (key >= 0).nonzero()[0]
    perm = inside[key[inside].argsort(kind="stable")]
    pts = p[perm]
    beams = b[perm].astype(np.int64)
    ends = size[kept].cumsum().tolist()
    # Views of one read-only copy are read-only themselves: no per-segment flag setting.
    pts.setflags(write=False)
    beams.setflags(write=False)
    out = []
    for s, e in zip([0, *ends[:-1]], ends, strict=True):
        seg = object.__new__(Segment)
        seg.__dict__.update(points=pts[s:e], beam_indices=beams[s:e])
        out.append(seg)
    return out


@dataclass(frozen=True)
class Segmenter:
    r"""Scan to clusters: optional line removal, then DBSCAN (or jump distance).

    Parameters
    ----------
    eps : float
        DBSCAN radius :math:`\epsilon` (m); the jump threshold for ``method="jump"``.
    min_samples : int
        DBSCAN :math:`\eta`.
    line_residual, min_line_points, line_max_gap
        Passed to :func:`remove_lines`.
    min_line_angle, min_line_length : float, optional
        Passed to :func:`remove_lines` with the scan's ``angle_increment``: a line window also
        covers at least ``min_line_angle`` radians of beams and ``min_line_length`` metres
        across the ray. None (default): ``min_line_points`` alone. Only :meth:`segment`,
        :meth:`segment_ring` and :meth:`segment_points` given an ``angle_increment`` read them.
    line_noise_factor : float, optional
        :math:`\kappa`: raise the line threshold to the scan's own noise,
        :math:`\tau = \max(\text{line\_residual}, \kappa\,\hat\sigma)` with :math:`\hat\sigma`
        the :func:`scan_noise` of the returns within ``max_range``, so that the walls of a
        noisier scanner still go (unchanged when :math:`\hat\sigma` is NaN). None (default):
        :math:`\tau` = ``line_residual``.
    remove_walls : bool
        Run :func:`remove_lines` first.
    min_points : int
        Clusters with fewer points are dropped.
    max_range : float
        Returns further than this (m) are ignored; the paper keeps chairs within 4 m
        for shape detail but the sensor reaches 10 m, so the default keeps 10 m.
    method : {"dbscan", "jump"}
        Clustering method.
    """

    eps: float = 0.15
    min_samples: int = 3
    line_residual: float = 0.01
    min_line_points: int = 12
    line_max_gap: float = 0.3
    remove_walls: bool = True
    min_points: int = 3
    max_range: float = 10.0
    method: str = "dbscan"
    line_noise_factor: float | None = None
    min_line_angle: float | None = None
    min_line_length: float | None = None

    def __post_init__(self) -> None:
        for name in ("remove_walls",):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValidationError(f"{name}: expected True or False, got {getattr(self, name)!r}")
        if self.method not in ("dbscan", "jump"):
            raise ValidationError(f"method: expected 'dbscan' or 'jump', got {self.method!r}")
        for name in ("eps", "min_samples", "line_residual", "min_line_points", "line_max_gap", "min_points",
                     "max_range", "line_noise_factor", "min_line_angle", "min_line_length"):
            if getattr(self, name) is not None:
                real_scalar(getattr(self, name), name)  # text from argparse or YAML, by name
        if not self.eps > 0:
            raise ValidationError(f"eps: expected a positive distance, got {self.eps}")
        _checked_count(self.min_points, "min_points", 1)
        if not self.max_range > 0:
            raise ValidationError(f"max_range: expected a positive distance, got {self.max_range}")
        # The parameters of the steps this segmenter runs, checked once here rather than by
        # remove_lines and dbscan on every scan.
        if self.remove_walls:
            if not self.line_residual > 0:
                raise ValidationError(f"line_residual: expected a positive distance, got {self.line_residual}")
            _checked_count(self.min_line_points, "min_line_points", 3)
            if not self.line_max_gap > 0:
                raise ValidationError(f"line_max_gap: expected a positive distance, got {self.line_max_gap}")
            f = self.line_noise_factor
            if f is not None and not (np.isfinite(f) and f > 0):
                raise ValidationError(f"line_noise_factor: expected None or a positive finite factor, got {f}")
            _check_line_span(self.min_line_angle, self.min_line_length)
        if self.method == "dbscan":
            _checked_count(self.min_samples, "min_samples", 1)

    def line_threshold(self, points: NDArray[np.float64], beam_indices: NDArray[Any]) -> float:
        r"""The RMS residual :math:`\tau` (m) under which a window of these returns is a line:
        ``line_residual``, raised to :math:`\kappa\,\hat\sigma` by ``line_noise_factor``.

        ``points`` (M, 2) are finite returns within ``max_range`` in beam order, ``beam_indices``
        (M,) their beams.

        Parameters
        ----------
        points : ndarray, shape (M, 2)
            The returns, m, sensor frame, in beam order.
        beam_indices : ndarray of int, shape (M,)
            Beam index of each return.

        Returns
        -------
        float
            :math:`\tau = \max(\text{line\_residual}, \kappa\,\hat\sigma)` with
            :math:`\hat\sigma` the :func:`scan_noise` of the returns (gaps up to
            ``line_max_gap``); ``line_residual`` itself when ``line_noise_factor`` is None
            or :math:`\hat\sigma` is undefined (too few adjacent triples).
        """
        if self.line_noise_factor is None:
            return float(self.line_residual)
        sigma = _scan_noise(points, beam_indices, self.line_max_gap)
        if not np.isfinite(sigma):
            return float(self.line_residual)
        return max(float(self.line_residual), float(self.line_noise_factor) * sigma)

    def segment_points(
        self, points: ArrayLike, beam_indices: ArrayLike | None = None, angle_increment: float | None = None,
    ) -> list[Segment]:
        """Segment points given in beam order.

        Parameters
        ----------
        points : array_like, shape (M, 2)
        beam_indices : array_like of int, shape (M,), optional
            Beam of each point; ``arange(M)`` when omitted.
        angle_increment : float, optional
            The scan's beam spacing (rad), read by ``min_line_angle`` and ``min_line_length``;
            None: the windows are ``min_line_points`` long.

        Returns
        -------
        list of Segment
            In the order of their first beam; empty when nothing clusters.
        """
        p = _check_points(points)
        b = _checked_beams(beam_indices, p.shape[0])
        if angle_increment is not None:
            _checked_spacing(angle_increment, b)
        return self._segment_checked(p, b, angle_increment)

    def _segment_checked(
        self, p: NDArray[np.float64], b: NDArray[Any], increment: float | None = None,
    ) -> list[Segment]:
        """:meth:`segment_points` of finite points ``p`` (M, 2) and their beams ``b`` (M,, increasing),
        of a scan with beam spacing ``increment`` (rad; None: unknown; 0: one beam)."""
        near = np.hypot(p[:, 0], p[:, 1]) <= self.max_range
        if not near.all():
            p, b = p[near], b[near]
        if self.remove_walls and p.shape[0]:
            w = int(self.min_line_points)
            span = None
            # A scan of one beam has no spacing (0): one point, shorter than any window.
            if increment and (self.min_line_angle is not None or self.min_line_length is not None):
                span = _line_span(p, b, abs(float(increment)), self.min_line_angle, self.min_line_length, w)
            keep = _remove_lines(p, self.line_threshold(p, b), w, self.line_max_gap, b, span)
            p, b = p[keep], b[keep]
        if p.shape[0] == 0:
            return []
        if self.method == "dbscan":
            labels = _dbscan(p, float(self.eps), int(self.min_samples))
        else:
            labels = jump_distance(p, self.eps)
        return _segments(p, b, labels, self.min_points)

    def segment(self, scan: LaserScan) -> list[Segment]:
        """Segment one scan; a scan without valid returns gives an empty list.

        Parameters
        ----------
        scan : LaserScan

        Returns
        -------
        list of Segment
            Beam indices refer to ``scan.ranges``. The beams are read in the scan's own order
            and a full circle from its first beam; :meth:`LaserDetector.detect
            <perception.pipeline.LaserDetector.detect>` reads ``segment_ring(scan.ascending())``
            instead, which is what its models were trained on: use that to score segments
            yourself (:meth:`~perception.pipeline.LaserDetector.score`).
        """
        if not isinstance(scan, LaserScan):
            raise ValidationError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        beams = np.flatnonzero(scan.valid)
        return self._segment_checked(scan.cartesian(), beams, scan.angle_increment)

    def segment_ring(self, scan: LaserScan) -> tuple[LaserScan, list[Segment], int]:
        r"""Segment a counter-clockwise :attr:`~perception.scan.LaserScan.full_circle` scan
        started where no cluster is cut in two.

        The first and last beams of a full circle are neighbours, but features read a
        cluster's beams in order. The scan is first started at its
        :meth:`~perception.scan.LaserScan.seam` (the widest gap between returns) and
        segmented; if a cluster still wraps round the new start (the widest gap can be a ray
        through a see-through chair, or the clusters can link round the end through other
        points), it is started again at the cut :func:`circular_cut` gives for those clusters
        and segmented once more.

        Parameters
        ----------
        scan : LaserScan
            Counter-clockwise (``angle_increment > 0``, see :meth:`~perception.scan.LaserScan.ascending`).

        Returns
        -------
        rolled : LaserScan
            ``scan.rolled(k)``: :math:`B'` beams (:attr:`~perception.scan.LaserScan.turn_beams`;
            :math:`B` unless the scan's last beams repeat its first directions, which are dropped).
        segments : list of Segment
            ``segment(rolled)``; beam indices refer to ``rolled``.
        k : int
            The start, a beam of ``scan``: beam ``i`` of ``rolled`` is beam ``(i + k) mod B'``.
        """
        if not isinstance(scan, LaserScan):
            raise ValidationError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        if scan.angle_increment < 0:
            raise ValidationError("scan: expected a counter-clockwise scan (angle_increment > 0); "
                                  "use scan.ascending()")
        scan = scan.one_turn()  # a ring of one turn and a beam: its repeated beams dropped
        n = scan.n_beams
        k = scan.seam(min_gap=self.eps) if scan.full_circle else 0
        rolled = scan.rolled(k)
        segs = self.segment(rolled)
        if not scan.full_circle:
            return rolled, segs, k
        dk = circular_cut([s.beam_indices for s in segs], n)
        if dk:
            k = (k + dk) % n
            rolled = scan.rolled(k)
            segs = self.segment(rolled)
        return rolled, segs, k
