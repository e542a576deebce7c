"""Review twelve: segmentation, rasterisation and geometric features against the formulas.

Every expected value here comes from outside the library: a hand computation, a closed
form (a circle of known radius, a straight line), :class:`sklearn.cluster.DBSCAN`, or the
functions' own documented contracts (``Raises`` sections, parameter types).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from sklearn.cluster import DBSCAN

from estimation.errors import ValidationError
from perception.features import (
    GEOMETRIC_FEATURE_NAMES,
    FeatureExtractor,
    Rasteriser,
    geometric_features,
    neighbour_links,
)
from perception.segmentation import Segmenter, circular_cut, dbscan, jump_distance, remove_lines, scan_noise

_WALL = np.c_[np.arange(20) * 0.1, np.ones(20)]

# ---------------------------------------------------------------------------------------------
# Finding: the free functions compare their settings with ``>`` and ``int()``, so a setting
# that is text, None, NaN or infinity (a YAML ``.nan`` / ``.inf``, an argparse string, a
# missing key) raised a bare TypeError / ValueError / OverflowError that names no field --
# while their ``Raises`` sections promise ValidationError, and Segmenter names the same
# settings when they are text.
# ---------------------------------------------------------------------------------------------

_BAD_SETTINGS: list[tuple[str, Callable[[], Any], str]] = [
    ("remove_lines residual text", lambda: remove_lines(_WALL, line_residual="0.01"), "line_residual"),
    ("remove_lines residual None", lambda: remove_lines(_WALL, line_residual=None), "line_residual"),
    ("remove_lines residual array", lambda: remove_lines(_WALL, line_residual=np.array([0.01, 0.02])),
     "line_residual"),
    ("remove_lines window NaN", lambda: remove_lines(_WALL, min_line_points=float("nan")), "min_line_points"),
    ("remove_lines window None", lambda: remove_lines(_WALL, min_line_points=None), "min_line_points"),
    ("remove_lines gap text", lambda: remove_lines(_WALL, line_max_gap="a"), "line_max_gap"),
    ("dbscan eps text", lambda: dbscan(_WALL, "0.1", 3), "eps"),
    ("dbscan eps None", lambda: dbscan(_WALL, None, 3), "eps"),
    ("dbscan min_samples None", lambda: dbscan(_WALL, 0.1, None), "min_samples"),
    ("dbscan min_samples NaN", lambda: dbscan(_WALL, 0.1, float("nan")), "min_samples"),
    ("dbscan min_samples inf", lambda: dbscan(_WALL, 0.1, float("inf")), "min_samples"),
    ("dbscan min_samples True", lambda: dbscan(_WALL, 0.1, True), "min_samples"),
    ("jump threshold text", lambda: jump_distance(_WALL, "0.1"), "threshold"),
    ("jump threshold None", lambda: jump_distance(_WALL, None), "threshold"),
    ("jump min_points NaN", lambda: jump_distance(_WALL, 0.1, float("nan")), "min_points"),
    ("jump min_points None", lambda: jump_distance(_WALL, 0.1, None), "min_points"),
    ("scan_noise gap text", lambda: scan_noise(_WALL, max_gap="a"), "max_gap"),
    ("Segmenter min_points NaN", lambda: Segmenter(min_points=float("nan")), "min_points"),
    ("Segmenter min_points inf", lambda: Segmenter(min_points=float("inf")), "min_points"),
    ("Segmenter min_line_points NaN", lambda: Segmenter(min_line_points=float("nan")), "min_line_points"),
    ("Segmenter min_samples inf", lambda: Segmenter(min_samples=float("inf")), "min_samples"),
    ("Segmenter min_samples NaN", lambda: Segmenter(min_samples=float("nan")), "min_samples"),
    ("circular_cut n_beams text", lambda: circular_cut([[0, 1]], "a"), "n_beams"),
    ("Rasteriser quantile text", lambda: Rasteriser(extent_quantile="0.5"), "extent_quantile"),
    ("Rasteriser quantile None", lambda: Rasteriser(extent_quantile=None), "extent_quantile"),
    ("Rasteriser extent text", lambda: Rasteriser().set_extent("1"), "extent"),
    ("Rasteriser extent None", lambda: Rasteriser().set_extent(None), "extent"),
    ("FeatureExtractor radius text", lambda: FeatureExtractor(neighbour_radius="1"), "neighbour_radius"),
    ("neighbour_links radius None", lambda: neighbour_links([_WALL], radius=None), "radius"),
]


@pytest.mark.parametrize("call, field", [(c, f) for _, c, f in _BAD_SETTINGS],
                         ids=[n for n, _, _ in _BAD_SETTINGS])
def test_a_setting_that_is_no_number_is_named(call: Callable[[], Any], field: str) -> None:
    """A non-number (text, None, an array), a NaN or infinite count or a bool count is a
    ValidationError naming the setting, as each function's ``Raises`` section says and as
    Segmenter already does for text; it was a bare TypeError ("'>' not supported between
    'str' and 'int'"), ValueError ("cannot convert float NaN to integer") or OverflowError,
    naming nothing, or (``min_samples=True``) was taken as 1."""
    with pytest.raises(ValidationError, match=field):
        call()


def test_control_numeric_settings_are_still_taken() -> None:
    """Control: integral floats, numpy scalars and 0-d arrays are settings as before, and give
    the hand-computed results (a straight wall of 20 points is one line window run: all
    removed; DBSCAN equals scikit-learn's; jumps of 0.4 m split at 0.2 m)."""
    assert not remove_lines(_WALL, np.float32(0.01), 12.0, np.array(0.3)).any()
    p = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [1.0, 0.0], [1.1, 0.0], [3.0, 0.0]])
    ref = DBSCAN(eps=0.15, min_samples=2).fit(p).labels_
    np.testing.assert_array_equal(dbscan(p, np.float64(0.15), np.int64(2)), ref)
    np.testing.assert_array_equal(dbscan(p, 0.15, 2.0), ref)
    np.testing.assert_array_equal(jump_distance(p, 0.2, 2.0), [0, 0, 0, 1, 1, -1])
    assert Segmenter(min_points=3.0, min_samples=np.int64(3), min_line_points=12.0).min_points == 3
    assert Rasteriser(extent_quantile=np.float32(0.5)).set_extent(np.float64(2.0)).extent_ == 2.0
    assert circular_cut([np.array([0, 1])], np.int64(10)) == 0


# ---------------------------------------------------------------------------------------------
# Finding: circular_cut truncated a non-integral beam count and non-integral beams with
# int() / astype(int64), silently answering for another circle.
# ---------------------------------------------------------------------------------------------


def test_circular_cut_refuses_a_beam_count_that_is_no_integer() -> None:
    """``n_beams`` is documented as an int; 10.5 was read as 10 (``int()``), answering for
    another circle. Expected: ValidationError naming ``n_beams``."""
    with pytest.raises(ValidationError, match="n_beams"):
        circular_cut([[9, 0]], 10.5)


def test_circular_cut_refuses_beams_that_are_no_integers() -> None:
    """Beams are documented as ints; [9.7, 0.2] on a 10-beam circle was truncated to [9, 0]
    (a cluster round the end) and answered 5 instead of refusing a fractional beam. Expected:
    ValidationError naming ``beam_indices``."""
    with pytest.raises(ValidationError, match="beam_indices"):
        circular_cut([np.array([9.7, 0.2])], 10)


def test_control_circular_cut_by_hand() -> None:
    """Control: on a 10-beam circle a cluster on beams 9 and 0 wraps round the end, and every
    start but 0 leaves it whole; the longest run of such starts is 1..9, its middle 5 (hand
    count). Integer lists and empty clusters are still taken."""
    assert circular_cut([[9, 0]], 10) == 5
    assert circular_cut([[9, 0], []], 10.0) == 5


# ---------------------------------------------------------------------------------------------
# Controls against closed forms (these held): a circle and a line.
# ---------------------------------------------------------------------------------------------


def test_control_geometric_features_of_a_circular_arc() -> None:
    """Control: 15 points on an arc of radius 0.3 m (centre (3, 1)) have a Kasa radius of
    0.3 m, zero circularity, Menger curvature 1/0.3 everywhere, and a boundary length of 14
    chords of 2 R sin(dt / 2) (closed forms); linearity is the smallest scatter eigenvalue
    times n (numpy)."""
    t = np.linspace(0.2, 2.0, 15)
    p = np.c_[3 + 0.3 * np.cos(t), 1 + 0.3 * np.sin(t)]
    g = dict(zip(GEOMETRIC_FEATURE_NAMES, geometric_features([p])[0], strict=True))
    dt = t[1] - t[0]
    assert g["radius"] == pytest.approx(0.3, rel=1e-9)
    assert g["circularity"] == pytest.approx(0.0, abs=1e-20)
    assert g["mean_curvature"] == pytest.approx(1 / 0.3, rel=1e-9)
    assert g["boundary_length"] == pytest.approx(14 * 2 * 0.3 * np.sin(dt / 2), rel=1e-12)
    assert g["boundary_regularity"] == pytest.approx(0.0, abs=1e-9)
    assert g["mean_angular_difference"] == pytest.approx(np.pi - dt, rel=1e-9)
    q = p - p.mean(axis=0)
    assert g["linearity"] == pytest.approx(np.linalg.eigvalsh(q.T @ q)[0], rel=1e-9)
    assert g["width"] == pytest.approx(2 * 0.3 * np.sin((t[-1] - t[0]) / 2), rel=1e-12)


def test_control_geometric_features_of_a_straight_line() -> None:
    """Control: 10 evenly spaced points on a 1 m segment have zero linearity and curvature,
    a straight angle (pi) at every interior point, boundary length and width 1 m, the radius
    cap of 10 m, and std_dev sqrt(sum (x_i - mean)^2 / 9) (numpy)."""
    s = np.linspace(0.0, 1.0, 10)
    p = np.c_[1 + 0.6 * s, 0.5 + 0.8 * s]
    g = dict(zip(GEOMETRIC_FEATURE_NAMES, geometric_features([p])[0], strict=True))
    assert g["linearity"] == pytest.approx(0.0, abs=1e-24)
    assert g["mean_curvature"] == pytest.approx(0.0, abs=1e-9)
    assert g["mean_angular_difference"] == pytest.approx(np.pi, rel=1e-12)
    assert g["boundary_length"] == pytest.approx(1.0, rel=1e-12)
    assert g["width"] == pytest.approx(1.0, rel=1e-12)
    assert g["radius"] == 10.0
    assert g["std_dev"] == pytest.approx(np.std(s, ddof=1), rel=1e-12)
    assert g["extent_major"] == pytest.approx(1.0, rel=1e-12)
    assert g["extent_minor"] == pytest.approx(0.0, abs=1e-12)


def test_control_raster_edges_and_scale() -> None:
    """Control: the scale is the largest bounding-box side (1.2 m); that cluster's extreme
    points land in pixels 0 and 99, a one-point cluster in the centre pixel (50, 50), and a
    cluster symmetric about its box centre draws a picture symmetric under i -> 99 - i."""
    big = np.array([[2.0, 0.0], [3.2, 0.3]])
    sym = np.array([[1.0, 1.0], [1.2, 1.1], [1.3, 1.1], [1.5, 1.0]])
    r = Rasteriser().fit([big, sym, np.array([[4.0, 4.0]])])
    assert r.extent_ == pytest.approx(1.2, rel=1e-8)
    img = r.transform([big, sym, np.array([[4.0, 4.0]])])
    assert img[0, 0].any() and img[0, 99].any()
    assert img[2, 50, 50] == 1 and img[2].sum() == 1
    np.testing.assert_array_equal(img[1], img[1][::-1, :])


def test_control_dbscan_equals_scikit_learn_trees_at_grid_ties() -> None:
    """Control for the dbscan docstring: on grid points, where many pairs lie exactly eps
    apart up to rounding, the labels equal scikit-learn's kd-tree DBSCAN (12 points or fewer
    too, where scikit-learn's default picks its brute-force search and its dot-product
    distances can read a tie the other way: e.g. (0.09, 0.12) - (0.12, 0.08) at eps = 0.05)."""
    rng = np.random.default_rng(4)
    for t in range(60):
        m = int(rng.integers(3, 30))
        p = rng.integers(0, 8, (m, 2)) * [0.05, 0.03, 0.1, 0.15][t % 4]
        eps = [0.05, 0.15, 0.1, 0.25, 0.3][t % 5]
        ms = int(rng.integers(2, 6))
        ref = DBSCAN(eps=eps, min_samples=ms, algorithm="kd_tree").fit(p).labels_
        np.testing.assert_array_equal(dbscan(p, eps, ms), ref)
