"""Tests of perception.features: hand-computed geometric features and the shared raster scale."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from perception.features import (
    GEOMETRIC_FEATURE_NAMES,
    FeatureExtractor,
    Rasteriser,
    geometric_features,
)
from perception.segmentation import Segment

COL = {n: i for i, n in enumerate(GEOMETRIC_FEATURE_NAMES)}


def test_geometric_features_of_a_right_angle_triple() -> None:
    # Points (1,0), (1,1), (2,1): centroid (4/3, 2/3).
    f = geometric_features([np.array([[1.0, 0.0], [1.0, 1.0], [2.0, 1.0]])])[0]
    assert f[COL["n_points"]] == 3
    # squared distances to the centroid: 1/9+4/9, 1/9+1/9, 4/9+1/9 -> sum 12/9 = 4/3;
    # std_dev = sqrt((4/3)/(3-1)) = sqrt(2/3).
    assert f[COL["std_dev"]] == pytest.approx(np.sqrt(2 / 3))
    # mean distance: (sqrt(5) + sqrt(2) + sqrt(5)) / 9 * 3 / 3 = (2 sqrt5 + sqrt2) / 9
    assert f[COL["mean_deviation"]] == pytest.approx((2 * np.sqrt(5) + np.sqrt(2)) / 9)
    # first to last: (1,0) -> (2,1) = sqrt 2; boundary 1 + 1 = 2, steps equal -> regularity 0.
    assert f[COL["width"]] == pytest.approx(np.sqrt(2))
    assert f[COL["boundary_length"]] == pytest.approx(2.0)
    assert f[COL["boundary_regularity"]] == pytest.approx(0.0, abs=1e-12)
    # Interior angle at (1,1) between (0,-1) and (1,0) is 90 deg.
    assert f[COL["mean_angular_difference"]] == pytest.approx(np.pi / 2)
    # Menger curvature: triangle with legs 1, 1, hypotenuse sqrt2, area 1/2 ->
    # 4 * (1/2) / (1 * 1 * sqrt2) = sqrt2; the circle through the three points has R = sqrt2/2.
    assert f[COL["mean_curvature"]] == pytest.approx(np.sqrt(2))
    assert f[COL["radius"]] == pytest.approx(np.sqrt(2) / 2)
    assert f[COL["circularity"]] == pytest.approx(0.0, abs=1e-12)
    assert f[COL["distance"]] == pytest.approx(np.hypot(4 / 3, 2 / 3))


def test_circle_fit_recovers_a_noise_free_arc() -> None:
    t = np.linspace(0.2, 2.5, 25)
    arc = np.column_stack((3.0 + 0.25 * np.cos(t), -1.0 + 0.25 * np.sin(t)))
    f = geometric_features([arc])[0]
    assert f[COL["radius"]] == pytest.approx(0.25, rel=1e-9)
    assert f[COL["circularity"]] == pytest.approx(0.0, abs=1e-12)
    # 25 points of an arc: curvature 1/R = 4 at every interior point.
    assert f[COL["mean_curvature"]] == pytest.approx(4.0, rel=1e-6)


def test_straight_line_has_zero_linearity_and_capped_radius() -> None:
    line = np.column_stack((np.linspace(0, 1, 11), 2 * np.linspace(0, 1, 11) + 1))
    f = geometric_features([line])[0]
    assert f[COL["linearity"]] == pytest.approx(0.0, abs=1e-12)
    assert f[COL["radius"]] == 10.0
    # On the principal axis the extent is the length sqrt(1 + 4); across it, 0.
    assert f[COL["extent_major"]] == pytest.approx(np.sqrt(5))
    assert f[COL["extent_minor"]] == pytest.approx(0.0, abs=1e-9)


def test_single_points_and_pairs_have_zero_shape_terms() -> None:
    f = geometric_features([np.array([[3.0, 4.0]]), np.array([[0.0, 1.0], [0.0, 1.5]])])
    assert f[0, COL["distance"]] == pytest.approx(5.0)
    assert f[0, COL["width"]] == 0.0 and f[0, COL["std_dev"]] == 0.0
    assert f[1, COL["width"]] == pytest.approx(0.5)
    assert f[1, COL["mean_curvature"]] == 0.0 and f[1, COL["radius"]] == 0.0
    # ranges 1 and 1.5: spread = 0.25
    assert f[1, COL["range_spread"]] == pytest.approx(0.25)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(-np.pi, np.pi))
def test_shape_features_are_rotation_invariant(seed: int, angle: float) -> None:
    pts = np.random.default_rng(seed).normal(size=(8, 2)) * 0.3 + [2.0, 1.0]
    c, s = np.cos(angle), np.sin(angle)
    rot = pts @ np.array([[c, s], [-s, c]])
    a, b = geometric_features([pts])[0], geometric_features([rot])[0]
    # Rotation about the sensor keeps every feature (ranges included).
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9)


def test_features_accept_segments_and_reject_bad_clusters() -> None:
    s = Segment(np.array([[1.0, 0.0], [1.0, 1.0]]), np.array([0, 1]))
    assert geometric_features([s]).shape == (1, len(GEOMETRIC_FEATURE_NAMES))
    with pytest.raises(ShapeError, match="clusters"):
        geometric_features([])
    with pytest.raises(ShapeError, match=r"clusters\[0\]"):
        geometric_features([np.zeros((0, 2))])
    with pytest.raises(NonFiniteError, match=r"clusters\[1\]"):
        geometric_features([np.ones((2, 2)), np.array([[np.nan, 1.0]])])


def test_rasteriser_scale_is_set_by_the_largest_object() -> None:
    small = np.array([[0.0, 0.0], [0.1, 0.1]])
    big = np.array([[5.0, 5.0], [6.0, 5.5]])  # bounding box 1.0 x 0.5 -> extent 1.0
    r = Rasteriser(size=10).fit([small, big])
    assert r.extent_ == pytest.approx(1.0)
    img = r.transform([small, big])
    assert img.shape == (2, 10, 10)
    # small: bbox centre (0.05, 0.05), pixel = floor((p - c) * 10/1 + 5):
    # (0,0) -> (4.5, 4.5) -> (4, 4); (0.1, 0.1) -> (5.5, 5.5) -> (5, 5).
    assert set(zip(*np.nonzero(img[0]), strict=True)) == {(4, 4), (5, 5)}
    # big: centre (5.5, 5.25): (5,5) -> (0, 2.5) -> (0, 2); (6, 5.5) -> (10, 7.5) -> outside the
    # image by the last half pixel, the scale is inflated by 1e-9 so it lands in row 9.
    assert set(zip(*np.nonzero(img[1]), strict=True)) == {(0, 2), (9, 7)}
    sparse = r.transform_sparse([small, big]).toarray().reshape(2, 10, 10)
    np.testing.assert_array_equal(sparse, img)


def test_rasteriser_rotation_makes_bearing_irrelevant() -> None:
    # Coordinates chosen off the pixel edges so rounding of the rotation cannot move a point.
    shape = np.array([[0.013, -0.2], [0.1, 0.031], [0.007, 0.17], [0.3, -0.052]])
    ahead = shape + [2.0, 0.0]
    c, s = np.cos(1.0), np.sin(1.0)
    left = ahead @ np.array([[c, s], [-s, c]])
    r = Rasteriser(size=20, rotate_to_bearing=True).fit([ahead])
    np.testing.assert_array_equal(r.transform([ahead]), r.transform([left]))


def test_rasteriser_errors() -> None:
    with pytest.raises(ValidationError, match="not fitted"):
        Rasteriser().transform([np.ones((2, 2))])
    with pytest.raises(ValidationError, match="size"):
        Rasteriser(size=1)
    with pytest.raises(ValidationError, match="extent"):
        Rasteriser().set_extent(-1.0)


def test_feature_extractor_layout_roundtrip_and_fingerprint() -> None:
    clusters = [np.random.default_rng(0).normal(size=(6, 2)) for _ in range(4)]
    fe = FeatureExtractor(Rasteriser(size=8), geometric=True).fit(clusters)
    x = fe.transform(clusters)
    assert x.shape == (4, len(GEOMETRIC_FEATURE_NAMES) + 64) == (4, fe.n_features)
    np.testing.assert_allclose(fe.transform_sparse(clusters).toarray(), x)
    again = FeatureExtractor.from_layout(fe.layout())
    assert again.fingerprint == fe.fingerprint
    np.testing.assert_array_equal(again.transform(clusters), x)
    assert FeatureExtractor(None, True).fingerprint != fe.fingerprint
    with pytest.raises(ValidationError, match="geometric"):
        FeatureExtractor.from_layout({"geometric": ["n_points"], "raster": None})
    with pytest.raises(ValidationError, match="at least one"):
        FeatureExtractor(None, False)


def test_a_precomputed_geometric_block_of_another_shape_is_refused() -> None:
    from perception.features import FeatureExtractor

    a = np.array([[2.0, 0.0], [2.05, 0.05], [2.0, 0.1]])
    b = a + [0.0, 1.0]
    fe = FeatureExtractor(signed=True)
    g = geometric_features([a, b])
    np.testing.assert_array_equal(fe.transform([a, b], geometric=g), fe.transform([a, b]))
    for bad in (g[:, :3], g[:1]):  # silently shifted or broadcast before
        with pytest.raises(ShapeError, match="geometric"):
            fe.transform([a, b], geometric=bad)


def test_calibrator_refuses_labels_and_settings_it_cannot_mean() -> None:
    from perception.classifiers import Calibrator

    rng = np.random.default_rng(0)
    p1 = rng.uniform(0, 1, 100)
    proba, y = np.column_stack([1 - p1, p1]), (rng.uniform(0, 1, 100) < p1).astype(int)
    for bad in (np.where(y == 1, 5, 0), np.full(100, 0.7), np.where(y == 1, -1, 0)):
        for method in ("isotonic", "temperature"):
            with pytest.raises(ValidationError, match="y_index"):
                Calibrator(method).fit(proba, bad)
    for eps in (0.7, float("nan")):
        with pytest.raises(ValidationError, match="eps"):
            Calibrator(eps=eps)
    with pytest.raises(ShapeError, match="proba"):
        Calibrator().fit(proba, y).transform(np.tile([0.2, 0.3, 0.5], (2, 1)))


def test_the_raster_scale_is_the_largest_object_even_when_small() -> None:
    # Three points spanning 0.2 m x 0.1 m: by the paper's rule the extent is the largest side,
    # 0.2 m (to the 1e-9 margin); a 1 cm-per-pixel floor made it 1 m at 100 x 100.
    from perception.features import Rasteriser

    r = Rasteriser(100).fit([np.array([[1.0, 0.0], [1.1, 0.08], [1.2, 0.1]])])
    assert r.extent_ == pytest.approx(0.2, rel=1e-8)
    # single points still get a defined scale: one pixel of 1 cm
    assert Rasteriser(100).fit([np.array([[1.0, 0.0]])]).extent_ == pytest.approx(1.0)
