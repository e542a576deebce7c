"""Review round five of the features, calibration and evaluation helpers against hand values
and scikit-learn: each test fails without its fix."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.errors import NonFiniteError, ShapeError, ValidationError
from perception.classifiers import CNNDetector, RandomForestDetector
from perception.classifiers.calibration import Calibrator
from perception.classifiers.evaluation import fit_evaluate, precision_threshold, tpr_at_precision
from perception.features import FeatureExtractor, Rasteriser, geometric_features


def test_the_angle_at_a_repeated_point_is_zero_whatever_its_neighbour() -> None:
    # Column 10, the mean angular difference: the triple (1,1), (1,1), (2,2) has a side of zero
    # length, so its angle is undefined and counts 0, as the curvature's does. The same cluster
    # turned by 180 deg about (1,1) gave pi one way and 0 the other (arctan2(0, -0) = pi).
    a = geometric_features([np.array([[1.0, 1.0], [1.0, 1.0], [2.0, 2.0]])])[0][10]
    b = geometric_features([np.array([[1.0, 1.0], [1.0, 1.0], [0.0, 0.0]])])[0][10]
    c = geometric_features([np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]])])[0][10]
    assert a == b == c == 0.0
    # a real corner is unchanged: (0,0), (1,0), (1,1): the turn between the sides is pi / 2
    assert geometric_features([np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])])[0][10] == pytest.approx(np.pi / 2)


def test_a_saved_raster_draws_what_the_fitted_one_draws() -> None:
    # The extent (span x (1 + 1e-9)) was stored rounded to 9 decimals: for a span under 0.5 m
    # the rounding cut the margin and the reloaded raster drew nothing of the largest object.
    p = np.array([[0.0, 0.0], [0.1234567891234, 0.05]])
    fe = FeatureExtractor(raster=Rasteriser(10), geometric=False).fit([p])
    back = FeatureExtractor.from_layout(fe.layout())
    assert fe.raster is not None and back.raster is not None
    np.testing.assert_array_equal(back.raster.transform([p]), fe.raster.transform([p]))
    assert fe.raster.transform([p]).sum() == 2


@pytest.mark.parametrize("bad", ["a", float("nan"), 1.5, None])
def test_a_raster_size_that_is_no_integer_is_named(bad: object) -> None:
    with pytest.raises(ValidationError, match="size: expected an integer >= 2"):
        Rasteriser(bad)  # type: ignore[arg-type]


def test_splits_that_cannot_be_made_are_named() -> None:
    cl = [np.random.default_rng(i).normal(size=(5, 2)) for i in range(12)]
    y = np.array([0] * 6 + [1] * 6)

    def make() -> RandomForestDetector:
        return RandomForestDetector(n_estimators=5)

    with pytest.raises(ValidationError, match="test_fraction: 0.02 cannot split y stratified"):
        fit_evaluate(make, FeatureExtractor(), cl, y, 0.02, seed=0)
    with pytest.raises(ValidationError, match="n_splits: 4 folds cannot be made"):
        fit_evaluate(make, FeatureExtractor(), cl, y, 0.5, seed=0)
    # a numpy float is a fraction like any other (it was refused): float32(0.1) is 0.100000001,
    # so scikit-learn's ceil(40 x 0.100000001) = 5 clusters are held out, against 4 for 0.1
    cl40 = [np.random.default_rng(i).normal(size=(5, 2)) for i in range(40)]
    _, ev = fit_evaluate(make, FeatureExtractor(), cl40, np.arange(40) % 2, np.float32(0.1), seed=0)
    assert ev.test_index.size == 5
    _, ev = fit_evaluate(make, FeatureExtractor(), cl40, np.arange(40) % 2, np.float64(0.1), seed=0)
    assert ev.test_index.size == 4


def test_positive_flags_and_the_precision_are_checked() -> None:
    # Every string counted as a positive: TPR 1.0 at precision 0.97 for two negatives.
    with pytest.raises(ValidationError, match="positive: expected booleans"):
        tpr_at_precision(["no", "yes", "no"], [0.1, 0.9, 0.2], 0.97)
    with pytest.raises(ValidationError, match="positive"):
        precision_threshold([2, 0, 1], [0.9, 0.8, 0.7], 0.9)
    for bad in (float("nan"), 1.5, -0.1, "0.9"):
        with pytest.raises(ValidationError, match="min_precision: expected a precision in"):
            precision_threshold([1, 0, 1], [0.9, 0.8, 0.7], bad)  # type: ignore[arg-type]
    # 0 / 1 and booleans by hand: scores 0.9 (pos), 0.8 (neg), 0.7 (pos); precision >= 0.6 at 0.7:
    # 2 of 3 accepted are positive -> threshold 0.7; TPR at precision 1.0 is 1/2
    assert precision_threshold([1, 0, 1], [0.9, 0.8, 0.7], 0.6) == pytest.approx(0.7)
    assert tpr_at_precision([True, False, True], [0.9, 0.8, 0.7], 1.0) == pytest.approx(0.5)


def test_calibrated_probabilities_are_checked() -> None:
    rng = np.random.default_rng(0)
    p = rng.dirichlet([1, 1, 1], 50)
    ct = Calibrator("temperature").fit(p, np.arange(50) % 3)
    with pytest.raises(NonFiniteError, match="proba"):
        ct.transform([[np.nan, 0.5, 0.5]])  # came back NaN
    with pytest.raises(ShapeError, match="proba"):
        ct.transform([0.2, 0.8])  # numpy's AxisError before


def test_cnn_settings_are_named() -> None:
    x = np.zeros((8, 16), dtype=np.float32)
    y = np.arange(8) % 2
    for field in ("epochs", "batch_size"):
        with pytest.raises(ValidationError, match=f"{field}: expected an integer >= 1"):
            CNNDetector(image_size=4, channels=(2, 2), **{field: 0}).fit(x, y)
    net = CNNDetector(image_size=4, channels=(2, 2), epochs=1).fit(x, y)
    with pytest.raises(ShapeError, match="CNNDetector"):
        net.predict_proba(x[:, :3])
