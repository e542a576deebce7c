"""Review round twelve, perception.classifiers: labels, model-file metadata, the flat forest's depth and inputs.

Expected values come from scikit-learn (its estimator check ``check_supervised_y_no_nan``, its
forests' ``predict_proba``) and from the JSON / safetensors formats themselves, never from the
library's own output.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from estimation.errors import NonFiniteError, ValidationError
from perception.classifiers import (
    ClusterClassifier,
    CNNDetector,
    MLPDetector,
    RandomForestDetector,
)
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

