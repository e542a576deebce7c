"""Review round twelve, perception.classifiers: labels, model-file metadata, the flat forest's depth and inputs.

Expected values come from scikit-learn (its estimator check ``check_supervised_y_no_nan``, its
forests' ``predict_proba``) and from the JSON / safetensors formats themselves, never from the
library's own output.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from safetensors import safe_open
from safetensors.numpy import load_file, save_file
from sklearn.ensemble import RandomForestClassifier, RandomForestRegressor
from sklearn.tree import DecisionTreeClassifier

from estimation.errors import ModelFormatError, NonFiniteError, ValidationError
from perception.classifiers import (
    ClusterClassifier,
    CNNDetector,
    FlatForest,
    MLPDetector,
    RandomForestDetector,
)
from perception.classifiers.model import _header_digest
from perception.features import FeatureExtractor


def _xy(n: int = 40, f: int = 16, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = (rng.random((n, f)) < 0.4).astype(np.float32)
    return x, (x[:, 0] > 0).astype(float)


def _clusters(n: int = 30, seed: int = 3) -> tuple[list[np.ndarray], np.ndarray]:
    rng = np.random.default_rng(seed)
    out, lab = [], []
    for i in range(n):
        c = rng.uniform(1, 4, 2)
        k = int(rng.integers(5, 12))
        if i % 2:
            t = rng.uniform(0, 2 * np.pi, k)
            out.append(c + 0.2 * np.column_stack((np.cos(t), np.sin(t))))
            lab.append("a")
        else:
            s = np.linspace(-0.3, 0.3, k)
            out.append(c + np.column_stack((s, 0.1 * s)) + 0.005 * rng.normal(size=(k, 2)))
            lab.append("b")
    return out, np.asarray(lab)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("make", [
    lambda: CNNDetector(image_size=4, channels=(1, 1), epochs=1, batch_size=64, random_state=0),
    lambda: RandomForestDetector(3, random_state=0),
    lambda: MLPDetector((4,), max_iter=5, random_state=0),
], ids=["cnn", "forest", "mlp"])
def test_nan_or_infinite_labels_are_refused_naming_y(make, bad: float) -> None:  # type: ignore[no-untyped-def]
    """A NaN (or inf) label is no class. scikit-learn refuses it (``check_supervised_y_no_nan``:
    "Input y contains NaN"); the CNN, which reads ``np.unique(y)`` itself, trained a third class
    ``nan`` (``classes_ == [0, 1, nan]``) and could predict NaN labels; the other models failed with
    scikit-learn's bare ValueError. Now ``check_y`` raises NonFiniteError naming y for every model."""
    x, y = _xy()
    y[3] = bad
    with pytest.raises(NonFiniteError, match="y: expected class labels"):
        make().fit(x, y)


def test_float_labels_still_train_control() -> None:
    """Control: finite float labels are classes as before (sklearn's classes_ are np.unique(y))."""
    x, y = _xy()
    m = CNNDetector(image_size=4, channels=(1, 1), epochs=1, random_state=0).fit(x, y)
    np.testing.assert_array_equal(m.classes_, [0.0, 1.0])


@pytest.mark.parametrize("metadata, key", [
    ({"conf": {1: "x", "b": 2}}, r"metadata\['conf'\]"),
    ({1: "x", "b": 2}, "metadata: expected"),
])
def test_metadata_with_keys_of_mixed_types_is_a_validation_error(tmp_path: Path, metadata: dict,  # type: ignore[type-arg]
                                                                  key: str) -> None:
    """``save`` writes the header with ``json.dumps(..., sort_keys=True)``, which cannot order an
    int key against a str key (Python: ``'<' not supported between instances of 'str' and 'int'``).
    The per-key check before it used ``json.dumps(value)`` unsorted and let such a dict through, so
    save failed with that bare TypeError, where its docstring promises a ValidationError naming the key."""
    clusters, y = _clusters()
    fe = FeatureExtractor(None, geometric=True)
    clf = ClusterClassifier(fe, RandomForestDetector(3, random_state=0).fit(fe.transform(clusters), y),
                            metadata=metadata)
    with pytest.raises(ValidationError, match=key):
        clf.save(tmp_path / "m.safetensors")
    assert not list(tmp_path.iterdir())  # nothing written


def test_metadata_with_int_keys_still_saves_control(tmp_path: Path) -> None:
    """Control: keys of one type sort (the leg detector's ``metrics.by_step`` is keyed by int beam
    steps); JSON writes them as strings, as ``json.loads(json.dumps({1: 2}))`` gives ``{'1': 2}``."""
    clusters, y = _clusters()
    fe = FeatureExtractor(None, geometric=True)
    clf = ClusterClassifier(fe, RandomForestDetector(3, random_state=0).fit(fe.transform(clusters), y),
                            metadata={"by_step": {1: [0.5, 0.5, 0.5], -1: [0.4, 0.4, 0.4]}})
    back = ClusterClassifier.load(clf.save(tmp_path / "m.safetensors"))
    assert back.metadata == json.loads(json.dumps(clf.metadata))


def _forest() -> tuple[RandomForestClassifier, FlatForest, np.ndarray]:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 4)).astype(np.float32)
    y = (x[:, 0] + 0.3 * rng.normal(size=200) > 0).astype(int)
    rf = RandomForestClassifier(5, max_depth=4, random_state=0).fit(x, y)
    return rf, FlatForest.from_sklearn(rf), x


def test_a_depth_beyond_the_deepest_leaf_is_refused() -> None:
    """Every walk takes ``depth`` steps (five numpy calls each); ``depth`` is documented as the
    largest root-to-leaf depth (scikit-learn's ``tree_.max_depth``, 4 here), but any larger value was
    accepted: a model file edited to depth 10**9 (its digests recomputed, as any editor can) loaded
    and then hung in every prediction. Now the constructor names ``depth`` and the deepest leaf."""
    rf, flat, _ = _forest()
    assert flat.depth == max(e.tree_.max_depth for e in rf.estimators_) == 4
    a = flat.arrays()
    with pytest.raises(ValidationError, match="depth: expected the depth of the deepest leaf, 4, got 5"):
        FlatForest(a["feature"], a["threshold"], a["left"], a["leaf_row"], a["values"], a["roots"], 5)


def test_a_model_file_with_a_huge_depth_is_refused_at_load(tmp_path: Path) -> None:
    """The same through the file: a consistent edit of ``params.depth`` is a ModelFormatError at
    load (within a second), not a prediction that walks 10**9 levels."""
    clusters, y = _clusters()
    fe = FeatureExtractor(None, geometric=True)
    clf = ClusterClassifier(fe, RandomForestDetector(3, random_state=0).fit(fe.transform(clusters), y))
    path = clf.save(tmp_path / "m.safetensors")
    with safe_open(str(path), framework="numpy") as f:
        doc = json.loads(f.metadata()["wheelsense"])
    doc["params"]["depth"] = 10**9
    doc["header_sha256"] = _header_digest(doc)
    save_file(load_file(str(path)), str(path), metadata={"wheelsense": json.dumps(doc)})
    t0 = time.perf_counter()
    with pytest.raises(ModelFormatError, match="depth"):
        ClusterClassifier.load(path)
    assert time.perf_counter() - t0 < 5.0


def test_the_exact_depth_still_equals_scikit_learn_control() -> None:
    """Control: rebuilt from its own arrays and depth the forest still gives scikit-learn's
    ``predict_proba`` bit for bit (values on the thresholds included)."""
    rf, flat, x = _forest()
    a = flat.arrays()
    back = FlatForest(a["feature"], a["threshold"], a["left"], a["leaf_row"], a["values"], a["roots"], flat.depth)
    thr = np.concatenate([e.tree_.threshold[e.tree_.feature >= 0] for e in rf.estimators_])
    feat = np.concatenate([e.tree_.feature[e.tree_.feature >= 0] for e in rf.estimators_])
    q = np.tile(x[:1].astype(np.float64), (thr.size, 1))
    q[np.arange(thr.size), feat] = thr
    for data in (x, q):
        np.testing.assert_array_equal(back.predict_proba(data), rf.predict_proba(data))


def test_from_sklearn_refuses_a_regression_forest() -> None:
    """A regression tree's leaves hold the mean target, not class fractions: ``from_sklearn``
    took them and "normalised" each leaf to 1 (or 0 / 0 = NaN for a leaf of mean 0), so the
    "probabilities" of a RandomForestRegressor fitted on 0/1 targets were 1.0 and NaN where the
    regressor predicts 1 and 0 (scikit-learn's ``predict``)."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(100, 3)).astype(np.float32)
    y = (x[:, 0] > 0).astype(float)
    reg = RandomForestRegressor(3, random_state=0).fit(x, y)
    with pytest.raises(ValidationError, match="forest: expected classification trees"):
        FlatForest.from_sklearn(reg)


def test_from_sklearn_refuses_trees_of_different_class_counts() -> None:
    """Trees of two and of three classes have no common probability columns: numpy's concatenate
    failed with "all the input array dimensions except for the concatenation axis must match"."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(100, 3)).astype(np.float32)
    t2 = DecisionTreeClassifier(random_state=0).fit(x, (x[:, 0] > 0).astype(int))
    t3 = DecisionTreeClassifier(random_state=0).fit(x, np.digitize(x[:, 1], [-0.5, 0.5]))
    with pytest.raises(ValidationError, match="forest: expected trees of one set of classes"):
        FlatForest.from_sklearn([t2, t3])
    # Control: a list of fitted classification trees of one class set is still taken.
    t2b = DecisionTreeClassifier(random_state=1, max_features=1).fit(x, (x[:, 0] > 0).astype(int))
    flat = FlatForest.from_sklearn([t2, t2b])
    expected = (t2.predict_proba(x) + t2b.predict_proba(x)) / 2
    np.testing.assert_array_equal(flat.predict_proba(x), expected)
