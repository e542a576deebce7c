"""Review round twelve, perception.classifiers: labels, model-file metadata, the flat forest's depth and inputs.

Expected values come from scikit-learn (its estimator check ``check_supervised_y_no_nan``, its
forests' ``predict_proba``) and from the JSON / safetensors formats themselves, never from the
library's own output.
"""

from __future__ import annotations

import numpy as np
import pytest

from estimation.errors import NonFiniteError
from perception.classifiers import (
    CNNDetector,
    MLPDetector,
    RandomForestDetector,
)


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


