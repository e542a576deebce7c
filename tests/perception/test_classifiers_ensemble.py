"""Tests of MeanEnsembleDetector: scikit-learn as the oracle of the members, the mean by hand, the file form."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from safetensors import safe_open
from safetensors.numpy import load_file, save_file
from sklearn.ensemble import RandomForestClassifier
from sklearn.neural_network import MLPClassifier

from estimation.errors import ModelFormatError, ValidationError
from perception.classifiers import (
    MODEL_KINDS,
    Calibrator,
    ClusterClassifier,
    FlatForest,
    MeanEnsembleDetector,
    MLPDetector,
    RandomForestDetector,
)
from perception.classifiers.model import _arrays_digest, _header_digest
from perception.features import FeatureExtractor, Rasteriser


def _data(n: int = 400, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 6)).astype(np.float32)
    y = np.where(x[:, 0] + x[:, 1] ** 2 + 0.5 * rng.normal(size=n) > 1.0, "chair", "other")
    return x, y


@pytest.fixture(scope="module")
def fitted() -> tuple[MeanEnsembleDetector, np.ndarray, np.ndarray]:
    x, y = _data()
    ens = MeanEnsembleDetector((RandomForestDetector(20, max_depth=6, random_state=1, n_jobs=1),
                                MLPDetector((8,), max_iter=40, standardize=False, random_state=0)),
                               weights=(2.0, 1.0)).fit(x, y)
    return ens, x, y


def test_probabilities_are_the_weighted_mean_of_scikit_learns_members(
    fitted: tuple[MeanEnsembleDetector, np.ndarray, np.ndarray],
) -> None:
    ens, x, y = fitted
    xt = np.random.default_rng(7).normal(size=(120, 6)).astype(np.float32)
    # The oracle members: scikit-learn's own models with the same settings and seeds.
    rf = RandomForestClassifier(20, max_depth=6, random_state=1).fit(x, y)
    mlp = MLPClassifier((8,), max_iter=40, random_state=0).fit(x.astype(float), y)
    p_rf, p_mlp = rf.predict_proba(xt), mlp.predict_proba(xt.astype(float))
    # P = (w_0 P_0 + w_1 P_1) / (w_0 + w_1) = (2 P_rf + 1 P_mlp) / 3.
    np.testing.assert_allclose(ens.predict_proba(xt), (2.0 * p_rf + 1.0 * p_mlp) / 3.0, rtol=0, atol=1e-10)
    # And exactly the members' own outputs combined in that order.
    m0, m1 = ens.members_
    np.testing.assert_array_equal(ens.predict_proba(xt), (2.0 * m0.predict_proba(xt) + m1.predict_proba(xt)) / 3.0)
    np.testing.assert_allclose(m0.predict_proba(xt), p_rf, rtol=0, atol=1e-12)
    assert list(ens.classes_) == ["chair", "other"] and ens.n_features_in_ == 6
    np.testing.assert_array_equal(ens.predict(xt), ens.classes_[np.argmax(ens.predict_proba(xt), axis=1)])


def test_fit_clones_the_members_and_leaves_them_unfitted() -> None:
    x, y = _data(100)
    rf = RandomForestDetector(5, random_state=0, n_jobs=1)
    ens = MeanEnsembleDetector((rf, MLPDetector((4,), max_iter=5, random_state=0))).fit(x, y)
    assert not hasattr(rf, "classes_") and ens.members_[0] is not rf
    np.testing.assert_array_equal(ens.weights_, [1.0, 1.0])


def test_the_forest_member_is_evaluated_by_the_flat_forest(
    fitted: tuple[MeanEnsembleDetector, np.ndarray, np.ndarray], monkeypatch: pytest.MonkeyPatch,
) -> None:
    ens, x, _ = fitted
    back = MeanEnsembleDetector.from_state(*ens.get_state())
    forest = back.members_[0]
    assert isinstance(forest.forest_, FlatForest)
    calls: list[int] = []
    walk = FlatForest._walk
    monkeypatch.setattr(FlatForest, "_walk", lambda self, v: calls.append(v.shape[0]) or walk(self, v))
    back.predict_proba(x[:13])  # a scan's few clusters: the walk, not scikit-learn
    assert calls == [13]


def _geometric(n: int, seed: int) -> tuple[list[np.ndarray], np.ndarray]:
    rng = np.random.default_rng(seed)
    out, lab = [], []
    for i in range(n):
        c, k = rng.uniform(1, 4, 2), int(rng.integers(5, 15))
        if i % 2:
            t = rng.uniform(0, 2 * np.pi, k)
            out.append(c + 0.2 * np.column_stack((np.cos(t), np.sin(t))))
        else:
            s = np.linspace(-0.3, 0.3, k)
            out.append(c + np.column_stack((s, 0.1 * s)) + 0.005 * rng.normal(size=(k, 2)))
        lab.append("ab"[i % 2])
    return out, np.asarray(lab)


def _saved(tmp_path: Path) -> tuple[ClusterClassifier, Path]:
    clusters, y = _geometric(60, 1)
    fe = FeatureExtractor(Rasteriser(size=8), geometric=True).fit(clusters)
    ens = MeanEnsembleDetector((RandomForestDetector(10, random_state=0, n_jobs=1),
                                MLPDetector((8,), alpha=1e-3, max_iter=30, random_state=0)), (1.0, 3.0))
    clf = ClusterClassifier(fe, ens.fit(fe.transform(clusters), y),
                            Calibrator("isotonic").fit(ens.predict_proba(fe.transform(clusters)),
                                                       np.searchsorted(ens.classes_, y)))
    return clf, clf.save(tmp_path / "ens.safetensors")


def test_save_load_roundtrip_is_bit_for_bit(tmp_path: Path) -> None:
    clf, path = _saved(tmp_path)
    back = ClusterClassifier.load(path, expected_fingerprint=clf.extractor.fingerprint)
    assert isinstance(back.model, MeanEnsembleDetector)
    p0, a0 = clf.model.get_state()
    p1, a1 = back.model.get_state()
    assert json.dumps(p0, sort_keys=True) == json.dumps(p1, sort_keys=True)
    assert sorted(a0) == sorted(a1)
    for k in a0:
        assert a0[k].dtype == a1[k].dtype and a0[k].shape == a1[k].shape, k
        assert a0[k].tobytes() == a1[k].tobytes(), k
    clusters, _ = _geometric(40, 9)
    assert back.predict_proba(clusters).tobytes() == clf.predict_proba(clusters).tobytes()
    # Members' arrays under "m<k>." keys; their kinds in the parameters; no other tensors.
    keys = set(load_file(str(path)))
    assert {"m0.feature", "m0.values", "m1.W0", "m1.mean"} <= keys
    assert all(k.startswith(("m0.", "m1.")) for k in keys)
    doc = ClusterClassifier.read_header(path)
    assert doc["kind"] == "mean_ensemble" and MODEL_KINDS["mean_ensemble"] is MeanEnsembleDetector
    assert [m["kind"] for m in doc["params"]["members"]] == ["random_forest", "mlp"]
    assert doc["params"]["weights"] == [1.0, 3.0] and doc["format_version"] == 1
    assert back.model.get_params()["weights"] == [1.0, 3.0]


def _edit(path: Path, params: Any = None, drop: str | None = None) -> None:
    """Rewrite a saved ensemble: ``params(doc_params)`` edits the parameters, ``drop`` removes an array.

    An array dropped from a file with a digest fails the digest first, and an edited header the
    header's digest; the digests are recomputed after the edit (a consistent forgery), so that the
    parser's own check is reached."""
    with safe_open(str(path), framework="numpy") as f:
        doc = json.loads(f.metadata()["wheelsense"])
    if params is not None:
        params(doc["params"])
    arrays = load_file(str(path))
    if drop is not None:
        del arrays[drop]
        doc["sha256"] = _arrays_digest(arrays)
    doc["header_sha256"] = _header_digest(doc)
    save_file(arrays, str(path), metadata={"wheelsense": json.dumps(doc)})


def test_an_array_dropped_from_a_file_with_a_digest_fails_the_digest(tmp_path: Path) -> None:
    _, path = _saved(tmp_path)
    with safe_open(str(path), framework="numpy") as f:
        doc = json.loads(f.metadata()["wheelsense"])
    arrays = load_file(str(path))
    del arrays["m1.W0"]
    save_file(arrays, str(path), metadata={"wheelsense": json.dumps(doc)})
    with pytest.raises(ModelFormatError, match="sha256"):
        ClusterClassifier.load(path)


@pytest.mark.parametrize(("edit", "drop", "field"), [
    (lambda p: p["members"][1].update(kind="pickle"), None, r"members\[1\]\.kind: 'pickle'"),
    (lambda p: p["members"][0].pop("kind"), None, r"members\[0\]\.kind: None"),
    (None, "m1.W0", r"members\[1\] \(mlp\): incomplete; missing 'W0'"),
    (None, "m0.threshold", r"members\[0\] \(random_forest\): incomplete; missing 'threshold'"),
    (lambda p: p.update(weights=[1.0, 0.0]), None, "weights: expected finite weights > 0"),
    (lambda p: p.update(weights=[1.0, -2.0]), None, "weights: expected finite weights > 0"),
    (lambda p: p.update(weights=[1.0, float("nan")]), None, "weights: expected finite weights > 0"),
    (lambda p: p.update(weights=[1.0, float("inf")]), None, "weights: expected finite weights > 0"),
    (lambda p: p.update(weights=[1.0]), None, "weights: expected 2 weights"),
    (lambda p: p.update(weights="equal"), None, "weights: expected a list of numbers"),
    (lambda p: p.update(members={}), None, "members: expected a list"),
    (lambda p: p.update(members=[], weights=[]), None, "members: expected at least one member"),
    (lambda p: p["members"][1]["params"].update(classes=["a", "c"]), None, r"members\[1\]\.classes"),
    (lambda p: p["members"][1]["params"].update(n_features_in=3), None, r"members\[1\]\.n_features_in"),
    (lambda p: p.update(classes=["b", "a"]), None, "classes: .* differ from the members'"),
])
def test_bad_ensemble_files_are_refused_naming_the_field(tmp_path: Path, edit: Any, drop: str | None,
                                                         field: str) -> None:
    _, path = _saved(tmp_path)
    _edit(path, edit, drop)
    with pytest.raises(ModelFormatError, match=field):
        ClusterClassifier.load(path)


@pytest.mark.parametrize(("members", "weights", "field"), [
    ((), None, "members: expected at least one member"),
    ((RandomForestDetector(3),), (0.0,), "weights: expected finite weights > 0"),
    ((RandomForestDetector(3),), (np.nan,), "weights: expected finite weights > 0"),
    ((RandomForestDetector(3), RandomForestDetector(4)), (1.0,), "weights: expected 2 weights"),
])
def test_bad_hyper_parameters_are_refused_at_fit(members: tuple[Any, ...], weights: Any, field: str) -> None:
    x, y = _data(50)
    with pytest.raises(ValidationError, match=field):
        MeanEnsembleDetector(members, weights).fit(x, y)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(1e-3, 1e3), min_size=2, max_size=2))
def test_mean_is_a_probability_between_the_members(
    fitted: tuple[MeanEnsembleDetector, np.ndarray, np.ndarray], weights: list[float],
) -> None:
    ens = fitted[0]
    params, arrays = ens.get_state()
    params["weights"] = weights
    m = MeanEnsembleDetector.from_state(params, arrays)
    xt = np.random.default_rng(3).normal(size=(50, 6)).astype(np.float32)
    p = m.predict_proba(xt)
    lo = np.minimum(*(mk.predict_proba(xt) for mk in m.members_))
    hi = np.maximum(*(mk.predict_proba(xt) for mk in m.members_))
    # A convex combination lies between its terms and keeps rows summing to one.
    assert np.all(p >= lo - 1e-12) and np.all(p <= hi + 1e-12)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)

