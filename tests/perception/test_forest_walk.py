"""FlatForest's two walks (fixed-depth buffers for a scan's clusters, compacting for large batches).

The oracle is scikit-learn: the leaf each tree reaches (compared through the leaf's class
fractions, since the node numbering differs) and ``predict_proba``.
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier

from perception.classifiers import FlatForest


def _forest(classes: int = 2, seed: int = 0) -> tuple[RandomForestClassifier, FlatForest, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(500, 7)).astype(np.float32)
    y = np.digitize(x[:, 0] + x[:, 1] * x[:, 2] + 0.3 * rng.normal(size=500),
                    np.linspace(-1, 1, classes + 1)[1:-1])
    rf = RandomForestClassifier(n_estimators=25, random_state=seed).fit(x, y)
    return rf, FlatForest.from_sklearn(rf), x


def _leaf_fractions_sklearn(rf: RandomForestClassifier, x: np.ndarray) -> np.ndarray:
    """Class fractions of the leaf reached in each tree, shape (N, T, C), from scikit-learn's apply."""
    leaves = rf.apply(x)
    out = []
    for t, est in enumerate(rf.estimators_):
        v = est.tree_.value[leaves[:, t], 0, :]
        out.append(v / v.sum(axis=1, keepdims=True))
    return np.stack(out, axis=1)


@pytest.mark.parametrize("n", [1, 13, 163, 400])
def test_both_walks_reach_scikit_learns_leaves(n: int) -> None:
    # 25 trees: n = 1, 13, 163 give 25, 325, 4075 walks (<= 4096: the fixed-depth walk),
    # n = 400 gives 10 000 (the compacting walk).
    rf, ff, x = _forest()
    xt = np.vstack((x, np.random.default_rng(1).normal(size=(400, 7)).astype(np.float32)))[::2][:n]
    leaves = ff.apply(xt)
    assert leaves.shape == (n, 25) and leaves.dtype == np.int32
    got = ff.values[ff.leaf_row[leaves]]
    np.testing.assert_allclose(got, _leaf_fractions_sklearn(rf, xt), rtol=0, atol=1e-15)
    np.testing.assert_allclose(ff.predict_proba(xt), rf.predict_proba(xt), rtol=0, atol=1e-12)


def test_the_two_walks_give_the_same_leaves_and_probabilities() -> None:
    rf, ff, x = _forest(classes=3, seed=2)
    big = ff.apply(x)  # 500 x 25 walks: compacting
    for lo in range(0, 500, 100):
        np.testing.assert_array_equal(ff.apply(x[lo:lo + 10]), big[lo:lo + 10])
    small = ff.predict_proba(x[:10])
    np.testing.assert_array_equal(small, ff.predict_proba(x)[:10])


@pytest.mark.parametrize(("classes", "n"), [(2, 13), (3, 12), (2, 500), (3, 500)])
def test_predict_proba_is_the_plain_mean_of_the_leaf_fractions(classes: int, n: int) -> None:
    # Bit for bit: the fast path sums the trees in the order numpy's mean(axis=1) does.
    _, ff, x = _forest(classes=classes, seed=4)
    leaves = ff.apply(x[:n])
    plain = ff.values[ff.leaf_row[leaves]].mean(axis=1)
    np.testing.assert_array_equal(ff.predict_proba(x[:n]), plain)
    assert ff.apply(x[:n]).flags.c_contiguous


def test_values_exactly_on_the_thresholds_go_left_like_scikit_learn() -> None:
    # scikit-learn sends x <= threshold left; a feature value equal to a (float32-rounded)
    # threshold must take the same branch in the fixed-depth walk.
    rf, ff, x = _forest(seed=5)
    internal = ff.leaf_row < 0
    thr, feat = ff.threshold[internal][:13], ff.feature[internal][:13]
    xt = np.tile(x[:1], (13, 1))
    xt[np.arange(13), feat] = thr
    np.testing.assert_allclose(ff.predict_proba(xt), rf.predict_proba(xt), rtol=0, atol=1e-12)
