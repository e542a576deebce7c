"""GradientBoostingDetector against scikit-learn's HistGradientBoostingClassifier (the oracle)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.ensemble import HistGradientBoostingClassifier

from estimation.errors import ModelFormatError, NonFiniteError, ShapeError, ValidationError
from perception.classifiers import Calibrator, ClusterClassifier, GradientBoostingDetector, MeanEnsembleDetector
from perception.classifiers.gbdt import flatten_hist_gradient_boosting
from perception.features import FeatureExtractor


def _data(n: int, classes: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training and test features (float32, with a coarsely rounded column so test values sit on
    the training values the thresholds are midpoints of) and labels."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n + 300, 6)).astype(np.float32)
    x[:, 3] = np.round(x[:, 3] * 2) / 2
    score = x[:, 0] + x[:, 1] ** 2 - x[:, 3] + 0.5 * rng.normal(size=n + 300)
    y = np.digitize(score, np.quantile(score, np.linspace(0, 1, classes + 1)[1:-1]))
    return x[:n], np.array(list("abcdef"))[y[:n]], x[n:]


def _pair(classes: int, seed: int, **kw: object) -> tuple[GradientBoostingDetector, HistGradientBoostingClassifier,
                                                         np.ndarray, np.ndarray]:
    x, y, xt = _data(600, classes, seed)
    ours = GradientBoostingDetector(max_iter=40, random_state=seed, **kw).fit(x, y)  # type: ignore[arg-type]
    ref = HistGradientBoostingClassifier(max_iter=40, early_stopping=False, random_state=seed, **kw).fit(x, y)
    return ours, ref, x, xt


@pytest.mark.parametrize("classes", [2, 3, 6])
def test_decision_and_probabilities_equal_scikit_learns(classes: int) -> None:
    ours, ref, x, xt = _pair(classes, 1)
    for data in (x, xt):
        np.testing.assert_array_equal(ours.decision_function(data), ref.decision_function(data))
        np.testing.assert_allclose(ours.predict_proba(data), ref.predict_proba(data), rtol=1e-13, atol=0)
        np.testing.assert_array_equal(ours.predict(data), ref.predict(data))
    np.testing.assert_array_equal(ours.classes_, ref.classes_)
    # One tree per class and iteration, or one per iteration for two classes.
    assert ours.trees_.n_trees == 40 * (1 if classes == 2 else classes)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), leaves=st.integers(2, 40), classes=st.sampled_from([2, 4]))
def test_any_fit_is_reproduced_bit_for_bit(seed: int, leaves: int, classes: int) -> None:
    ours, ref, _, xt = _pair(classes, seed, max_leaf_nodes=leaves)
    np.testing.assert_array_equal(ours.decision_function(xt), ref.decision_function(xt))
    p = ours.predict_proba(xt)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    assert np.all((p >= 0) & (p <= 1))


def test_a_one_node_tree_and_the_large_batch_walk() -> None:
    # Constant labels for one class column give single-leaf trees; 5000 rows take the compacting walk.
    x, y, _ = _data(600, 2, 3)
    ours = GradientBoostingDetector(max_iter=5, max_leaf_nodes=2, random_state=0).fit(x, y)
    ref = HistGradientBoostingClassifier(max_iter=5, max_leaf_nodes=2, early_stopping=False, random_state=0).fit(x, y)
    big = np.random.default_rng(4).normal(size=(5000, 6)).astype(np.float32)
    np.testing.assert_array_equal(ours.decision_function(big), ref.decision_function(big))


def test_hand_computed_one_split_model() -> None:
    # One tree with one split at 0 and learning rate 1: by hand, with baseline b = log(p / (1 - p)) of
    # the class share and each leaf the Newton step -sum(g) / sum(h) of its samples.
    x = np.array([[-1.0], [-1.0], [-1.0], [1.0], [1.0], [1.0]], dtype=np.float32)
    y = np.array([0, 0, 1, 1, 1, 1])
    m = GradientBoostingDetector(max_iter=1, learning_rate=1.0, max_leaf_nodes=2, min_samples_leaf=1).fit(x, y)
    b = np.log(4 / 2)
    p = 1 / (1 + np.exp(-b))
    g_left, h_left = (p - 0) * 2 + (p - 1), 3 * p * (1 - p)
    g_right, h_right = 3 * (p - 1), 3 * p * (1 - p)
    expected = np.array([b - g_left / h_left, b - g_right / h_right])
    # scikit-learn accumulates gradients and hessians in float32: agreement to float32 precision.
    np.testing.assert_allclose(m.decision_function(np.array([[-1.0], [1.0]])), expected, rtol=1e-6)


def test_saved_and_loaded_alone_and_in_an_ensemble(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    clusters = [rng.normal(size=(int(rng.integers(3, 12)), 2)) * (0.1 if k % 2 else 0.3) for k in range(80)]
    y = np.array(["a", "b"] * 40)
    fe = FeatureExtractor(None, geometric=True).fit(clusters)
    feats = fe.transform(clusters)
    for model in (GradientBoostingDetector(max_iter=10, random_state=0),
                  MeanEnsembleDetector((GradientBoostingDetector(max_iter=10, random_state=0),
                                        GradientBoostingDetector(max_iter=5, learning_rate=0.3, random_state=0)))):
        clf = ClusterClassifier(fe, model.fit(feats, y), Calibrator("none"))
        back = ClusterClassifier.load(clf.save(tmp_path / "m.safetensors"))
        np.testing.assert_array_equal(back.predict_proba(clusters), clf.predict_proba(clusters))


def test_bad_input_and_bad_state_are_refused() -> None:
    x, y, _ = _data(300, 2, 0)
    m = GradientBoostingDetector(max_iter=5, random_state=0)
    with pytest.raises(ValidationError, match="not fitted"):
        m.predict_proba(x)
    m.fit(x, y)
    with pytest.raises(ShapeError, match=r"X: expected shape \(N, 6\)"):
        m.predict_proba(x[:, :4])
    bad = x.copy()
    bad[3, 2] = np.inf
    with pytest.raises(NonFiniteError, match="X"):
        m.decision_function(bad)
    with pytest.raises(ValidationError, match="two classes"):
        GradientBoostingDetector().fit(x, np.zeros(len(x)))
    params, arrays = m.get_state()
    arrays["baseline"] = np.zeros(2)  # 5 trees cannot be split into 2 raw columns
    with pytest.raises(ModelFormatError, match="baseline"):
        GradientBoostingDetector.from_state(params, arrays)


def test_categorical_splits_are_refused() -> None:
    x = np.column_stack([np.repeat(np.arange(4), 50), np.zeros(200)]).astype(np.float32)
    y = (x[:, 0] % 2).astype(int)
    ref = HistGradientBoostingClassifier(max_iter=2, categorical_features=[0]).fit(x, y)
    with pytest.raises(ValidationError, match="categorical"):
        flatten_hist_gradient_boosting(ref)
