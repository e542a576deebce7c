"""Tests of perception.classifiers against scikit-learn as the oracle, persistence and calibration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from safetensors import safe_open
from safetensors.numpy import load_file, save_file
from sklearn.ensemble import AdaBoostClassifier, RandomForestClassifier
from sklearn.isotonic import IsotonicRegression
from sklearn.neural_network import MLPClassifier
from sklearn.tree import DecisionTreeClassifier

from estimation.errors import ModelFormatError, NonFiniteError, ShapeError, ValidationError
from perception.classifiers import (
    AdaBoostDetector,
    Calibrator,
    ClusterClassifier,
    CNNDetector,
    FlatForest,
    MLPDetector,
    OrientationMLP,
    RandomForestDetector,
    expected_calibration_error,
    fit_evaluate,
    reliability_curve,
)
from perception.classifiers.model import _header_digest
from perception.features import FeatureExtractor, Rasteriser


def _data(n: int = 400, classes: int = 2, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 6)).astype(np.float32)
    score = x[:, 0] + x[:, 1] ** 2 + 0.5 * rng.normal(size=n)
    y = np.digitize(score, np.quantile(score, np.linspace(0, 1, classes + 1)[1:-1]))
    return x, y


@pytest.mark.parametrize("classes", [2, 3])
def test_flat_forest_equals_sklearn_predict_proba(classes: int) -> None:
    x, y = _data(classes=classes)
    rf = RandomForestClassifier(n_estimators=40, random_state=1).fit(x, y)
    ff = FlatForest.from_sklearn(rf)
    xt = np.random.default_rng(5).normal(size=(300, 6))
    # Bit for bit: the stored leaf fractions, added tree after tree (n_jobs=1 adds in that order).
    np.testing.assert_array_equal(ff.predict_proba(xt), rf.predict_proba(xt))
    # Exactly on the training values (thresholds are midpoints between them) too.
    np.testing.assert_array_equal(ff.predict_proba(x), rf.predict_proba(x))


@pytest.mark.parametrize("seed", range(6))
def test_flat_forest_is_bit_identical_with_weights_and_depth_limits(seed: int) -> None:
    # class_weight makes leaf fractions that sum to 1 - 1e-16; renormalising them moved the
    # last bit of 132 of 180 random cases.
    x, y = _data(n=300, classes=3, seed=seed)
    rf = RandomForestClassifier(n_estimators=25, random_state=seed, class_weight="balanced_subsample",
                                max_depth=[None, 4][seed % 2], min_samples_leaf=1 + seed % 3).fit(x, y)
    xt = np.random.default_rng(seed + 50).normal(size=(500, 6))
    np.testing.assert_array_equal(FlatForest.from_sklearn(rf).predict_proba(xt), rf.predict_proba(xt))


def ff_source(x, y):
    return RandomForestClassifier(n_estimators=5, random_state=0).fit(x, y).estimators_


def test_flat_forest_refuses_what_it_cannot_walk() -> None:
    x, y = _data()
    ff = FlatForest.from_sklearn(RandomForestClassifier(n_estimators=5, random_state=0).fit(x, y))
    bad = x[:3].copy()
    bad[1, 2] = np.nan
    with pytest.raises(NonFiniteError, match="X"):  # NaN always went left
        ff.predict_proba(bad)
    with pytest.raises(ShapeError, match="X"):
        ff.apply(x[0])
    # Too few columns walked into the next sample's features: wrong leaves, no error
    assert ff.min_features == int(np.max([t.tree_.feature.max() for t in ff_source(x, y)])) + 1
    with pytest.raises(ShapeError, match=f"at least {ff.min_features} feature columns"):
        ff.predict_proba(x[:4, : ff.min_features - 1])
    multi = RandomForestClassifier(n_estimators=3, random_state=0).fit(x, np.column_stack([y, 1 - y]))
    with pytest.raises(ValidationError, match="single-output"):
        FlatForest.from_sklearn(multi)


def test_random_forest_detector_matches_sklearn_with_same_seed() -> None:
    x, y = _data()
    ours = RandomForestDetector(n_estimators=30, random_state=3).fit(x, y)
    ref = RandomForestClassifier(n_estimators=30, random_state=3).fit(x, y)
    np.testing.assert_allclose(ours.predict_proba(x[:50]), ref.predict_proba(x[:50]), atol=1e-12)
    np.testing.assert_array_equal(ours.predict(x), ref.predict(x))
    assert ours.forest_.n_trees == 30


@pytest.mark.parametrize("classes", [2, 3])
def test_adaboost_equals_sklearn_samme(classes: int) -> None:
    x, y = _data(classes=classes)
    ours = AdaBoostDetector(n_estimators=40, random_state=0).fit(x, y)
    ref = AdaBoostClassifier(DecisionTreeClassifier(max_depth=1), n_estimators=40,
                             random_state=0).fit(x, y)
    np.testing.assert_allclose(ours.predict_proba(x), ref.predict_proba(x), atol=1e-12)


def test_mlp_forward_pass_equals_sklearn() -> None:
    x, y = _data(classes=3)
    ours = MLPDetector((16, 8), max_iter=30, standardize=False, random_state=0).fit(x, y)
    ref = MLPClassifier((16, 8), max_iter=30, random_state=0).fit(x.astype(float), y)
    np.testing.assert_allclose(ours.predict_proba(x), ref.predict_proba(x.astype(float)),
                               atol=1e-10)


def test_paper_hyperparameters_are_the_defaults() -> None:
    # Table I of the paper.
    assert RandomForestDetector().n_estimators == 300 and RandomForestDetector().max_depth is None
    assert AdaBoostDetector().n_estimators == 300
    assert MLPDetector().hidden_layer_sizes == (500, 50)
    assert CNNDetector().channels == (36, 24)
    o = OrientationMLP()
    assert o.hidden_layer_sizes == (200,) and o.alpha > 0


def test_cnn_learns_a_toy_image_problem() -> None:
    rng = np.random.default_rng(0)
    y = rng.integers(0, 2, 80)
    img = np.zeros((80, 8, 8), dtype=np.float32)
    for i in range(80):  # class 1 lights the top half, class 0 the bottom half
        img[i, rng.integers(0, 4, 4) + (0 if y[i] else 4), rng.integers(0, 8, 4)] = 1.0
    cnn = CNNDetector(image_size=8, channels=(4, 4), epochs=12, batch_size=8,
                      learning_rate=1e-2, random_state=0).fit(img.reshape(80, -1), y)
    assert np.mean(cnn.predict(img.reshape(80, -1)) == y) > 0.9


def _clusters(n: int, seed: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Round blobs (label 'a') and straight sticks (label 'b') at random places."""
    rng = np.random.default_rng(seed)
    out, lab = [], []
    for i in range(n):
        c = rng.uniform(1, 4, 2)
        k = int(rng.integers(5, 15))
        if i % 2:
            t = rng.uniform(0, 2 * np.pi, k)
            out.append(c + 0.2 * np.column_stack((np.cos(t), np.sin(t))))
            lab.append("a")
        else:
            s = np.linspace(-0.3, 0.3, k)
            out.append(c + np.column_stack((s, 0.1 * s)) + 0.005 * rng.normal(size=(k, 2)))
            lab.append("b")
    return out, np.asarray(lab)


@pytest.mark.parametrize("make", [
    lambda: RandomForestDetector(n_estimators=10, random_state=0),
    lambda: AdaBoostDetector(n_estimators=10, random_state=0),
    lambda: MLPDetector((8,), max_iter=50, random_state=0),
    lambda: OrientationMLP(max_iter=50, random_state=0),
])
def test_cluster_classifier_save_load_roundtrip(make, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    clusters, y = _clusters(60, 1)
    fe = FeatureExtractor(Rasteriser(size=8), geometric=True).fit(clusters)
    model = make().fit(fe.transform(clusters), y)
    clf = ClusterClassifier(fe, model, Calibrator("none"), {"note": "test"})
    path = clf.save(tmp_path / "m.safetensors")
    back = ClusterClassifier.load(path, expected_fingerprint=fe.fingerprint)
    np.testing.assert_array_equal(back.predict_proba(clusters), clf.predict_proba(clusters))
    assert back.metadata == {"note": "test"}
    assert list(back.classes_) == ["a", "b"]


def test_cnn_save_load_roundtrip(tmp_path: Path) -> None:
    clusters, y = _clusters(40, 2)
    fe = FeatureExtractor(Rasteriser(size=8), geometric=False).fit(clusters)
    m = CNNDetector(image_size=8, channels=(2, 2), epochs=1, random_state=0)
    clf = ClusterClassifier(fe, m.fit(fe.transform(clusters), y))
    back = ClusterClassifier.load(clf.save(tmp_path / "cnn.safetensors"))
    np.testing.assert_allclose(back.predict_proba(clusters), clf.predict_proba(clusters))


def _rewrite_header(path: Path, change: dict, keep_digest: bool = False) -> None:  # type: ignore[type-arg]
    """Edit a saved model's header; without ``keep_digest`` its header digest is recomputed
    (a consistent edit), so that the loader's own checks of the edited field are reached."""
    with safe_open(str(path), framework="numpy") as f:
        doc = json.loads(f.metadata()["wheelsense"])
    doc.update(change)
    if not keep_digest:
        doc["header_sha256"] = _header_digest(doc)
    save_file(load_file(str(path)), str(path), metadata={"wheelsense": json.dumps(doc)})


def test_model_files_of_another_version_or_layout_are_refused(tmp_path: Path) -> None:
    clusters, y = _clusters(30, 3)
    fe = FeatureExtractor(None, geometric=True)
    clf = ClusterClassifier(fe, RandomForestDetector(5, random_state=0).fit(fe.transform(clusters), y))
    good = clf.save(tmp_path / "good.safetensors")
    with pytest.raises(ModelFormatError, match="fingerprint.*expected"):
        ClusterClassifier.load(good, expected_fingerprint="0123456789abcdef")
    old = clf.save(tmp_path / "old.safetensors")
    _rewrite_header(old, {"format_version": 0})
    with pytest.raises(ModelFormatError, match="format_version"):
        ClusterClassifier.load(old)
    other = clf.save(tmp_path / "other.safetensors")
    layout = fe.layout()
    layout["raster"] = {"size": 4, "rotate_to_bearing": False, "extent": 1.0}
    _rewrite_header(other, {"layout": layout})  # layout no longer matches its fingerprint
    with pytest.raises(ModelFormatError, match="fingerprint"):
        ClusterClassifier.load(other)
    edited = clf.save(tmp_path / "edited.safetensors")
    _rewrite_header(edited, {"layout": layout}, keep_digest=True)  # the header's digest sees it first
    with pytest.raises(ModelFormatError, match="header_sha256"):
        ClusterClassifier.load(edited)
    alien = clf.save(tmp_path / "alien.safetensors")
    _rewrite_header(alien, {"kind": "pickle"})
    with pytest.raises(ModelFormatError, match="kind"):
        ClusterClassifier.load(alien)
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"not a model at all")
    with pytest.raises(ModelFormatError, match="path"):
        ClusterClassifier.load(junk)
    with pytest.raises(ModelFormatError, match="no such"):
        ClusterClassifier.load(tmp_path / "missing.safetensors")


def test_bad_feature_input_is_rejected() -> None:
    x, y = _data()
    rf = RandomForestDetector(5, random_state=0).fit(x, y)
    with pytest.raises(ShapeError, match=r"X: expected shape \(N, 6\)"):
        rf.predict_proba(x[:, :3])
    bad = x.copy()
    bad[0, 0] = np.nan
    with pytest.raises(NonFiniteError, match="X"):
        rf.predict_proba(bad)
    # A cast to float would keep only the real part: 1 + 1j would read as 1.
    with pytest.raises(ValidationError, match="X: expected real feature values, got dtype complex"):
        rf.predict_proba(x + 1j)
    with pytest.raises(ValidationError, match="two classes"):
        RandomForestDetector(5).fit(x, np.zeros(len(x)))
    with pytest.raises(ValidationError, match="not fitted"):
        RandomForestDetector().predict_proba(x)


def test_isotonic_calibrator_equals_sklearn_and_is_clipped() -> None:
    s = np.array([0.1, 0.2, 0.3, 0.4, 0.6, 0.8])
    y = np.array([0, 1, 0, 1, 1, 1])
    cal = Calibrator("isotonic", eps=0.01).fit(np.column_stack((1 - s, s)), y)
    q = np.array([0.05, 0.15, 0.25, 0.5, 0.9])
    ref = IsotonicRegression(y_min=0, y_max=1, out_of_bounds="clip").fit(s, y).predict(q)
    out = cal.transform(np.column_stack((1 - q, q)))[:, 1]
    np.testing.assert_allclose(out, np.clip(ref, 0.01, 0.99))
    # Pool-adjacent-violators by hand: 0 | (1, 0) -> 0.5, 0.5 | 1, 1, 1, so 0.25 -> 0.5.
    assert out[2] == pytest.approx(0.5)
    assert out[0] == pytest.approx(0.01) and out[-1] == pytest.approx(0.99)


def test_temperature_calibrator_recovers_the_temperature() -> None:
    rng = np.random.default_rng(0)
    logits = rng.normal(size=(4000, 3)) * 2.0
    true_p = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
    y = np.array([rng.choice(3, p=p) for p in true_p])
    # An over-confident model reports p^2 (renormalised), i.e. temperature 1/2 too cold.
    over = true_p**2 / (true_p**2).sum(axis=1, keepdims=True)
    cal = Calibrator("temperature").fit(over, y)
    assert cal.temperature_ == pytest.approx(2.0, rel=0.1)
    np.testing.assert_allclose(cal.transform(over).sum(axis=1), 1.0)


def test_reliability_curve_and_ece_by_hand() -> None:
    p = np.array([0.05, 0.15, 0.15, 0.95])
    y = np.array([0, 0, 1, 1])
    mp, fr, n = reliability_curve(y, p, n_bins=10)
    assert list(n[[0, 1, 9]]) == [1, 2, 1]
    assert fr[1] == pytest.approx(0.5) and mp[1] == pytest.approx(0.15)
    # ECE = (1*|0.05-0| + 2*|0.15-0.5| + 1*|0.95-1|) / 4 = (0.05 + 0.7 + 0.05) / 4 = 0.2
    assert expected_calibration_error(y, p, 10) == pytest.approx(0.2)
    # Edges go up: 0.5 and 0.7 are in bins 5 and 7 (the docstring's rule), 1.0 in the last.
    assert reliability_curve([0, 1, 1], [0.5, 0.7, 1.0], 10)[2].nonzero()[0].tolist() == [5, 7, 9]


@pytest.mark.parametrize(("y", "p", "match"), [
    ([0, 1], [-0.05, 0.5], "prob: expected probabilities in"),  # went into bin 0 silently
    ([0, 1], [0.5, 1.5], "prob: expected probabilities in"),  # went into the last bin
    ([0, 2], [0.5, 0.5], "y_true: expected labels 0 or 1"),
    ([], [], "at least one prediction"),  # was NaN with a RuntimeWarning
])
def test_reliability_curve_refuses_what_is_no_probability(y: list, p: list, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        expected_calibration_error(y, p, 10)


def test_fit_evaluate_follows_the_paper_protocol() -> None:
    clusters, y = _clusters(200, 4)
    clf, ev = fit_evaluate(lambda: RandomForestDetector(10, random_state=0),
                           FeatureExtractor(None, True), clusters, y, test_fraction=0.1, seed=0)
    # 10 % of 200 held out, stratified: 10 of each class.
    assert ev.test_index.size == 20 and np.sum(ev.y_test == "a") == 10
    assert np.intersect1d(ev.train_index, ev.test_index).size == 0
    assert ev.fold_accuracy.shape == (4,)
    assert ev.oof_proba.shape == (180, 2)
    assert ev.test_accuracy > 0.9  # blobs and sticks are easy
    assert clf.calibrator.method == "isotonic"


def test_fit_evaluate_names_what_cannot_be_split() -> None:
    clusters, y = _clusters(40, 4)

    def run(yy: np.ndarray, **kw: object) -> None:
        fit_evaluate(lambda: RandomForestDetector(5, random_state=0), FeatureExtractor(None, True),
                     clusters, yy, **{"test_fraction": 0.1, "seed": 0, **kw})  # type: ignore[arg-type]

    with pytest.raises(ValidationError, match=r"y: expected at least two classes, got \['a'\]"):
        run(np.full(40, "a"))
    rare = np.where(np.arange(40) < 4, "b", "a")  # 4 of "b": the test split and 4 folds need 5
    with pytest.raises(ValidationError, match="y: class 'b' has 4 clusters; the test split and 4 folds need at least 5"
                       ):
        run(rare)
    with pytest.raises(ValidationError, match=r"test_fraction: expected a fraction in \(0, 1\)"):
        run(y, test_fraction=1.0)
    with pytest.raises(ValidationError, match="n_splits: expected an int >= 2"):
        run(y, n_splits=1)
    with pytest.raises(ValidationError, match="n_splits"):
        run(y, n_splits=2.0)


def test_fit_evaluate_with_groups_keeps_each_group_on_one_side() -> None:
    clusters, y = _clusters(200, 5)
    groups = np.arange(200) // 10  # 20 "trials" of 10 clusters
    _, ev = fit_evaluate(lambda: RandomForestDetector(10, random_state=0),
                         FeatureExtractor(None, True), clusters, y, test_fraction=0.1, seed=0,
                         groups=groups)
    assert np.intersect1d(groups[ev.train_index], groups[ev.test_index]).size == 0
    # one of round(1 / 0.1) = 10 group folds: 2 of the 20 trials, 20 clusters
    assert ev.test_index.size == 20
    with pytest.raises(ShapeError, match="groups"):
        fit_evaluate(lambda: RandomForestDetector(10), FeatureExtractor(None, True), clusters, y,
                     0.1, 0, groups=groups[:5])
