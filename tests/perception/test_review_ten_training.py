"""Review round ten: training a detector of one's own, saving it and loading model files.

A robotics engineer fits the library's models on their own labelled clusters (another object
class, their own scanner) and ships the files. The expected values come from scikit-learn (the
models' oracles: ``RandomForestClassifier``, ``HistGradientBoostingClassifier``) or from what a
valid file must hold (a tree walk that ends on a leaf, one probability column per class, a
temperature > 0), never from the library's own output.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier

from estimation.errors import ModelFormatError, ValidationError
from perception.classifiers import (
    Calibrator,
    ClusterClassifier,
    FlatForest,
    GradientBoostingDetector,
    MLPDetector,
    RandomForestDetector,
)
from perception.classifiers.model import _arrays_digest, _header_digest
from perception.features import FeatureExtractor


def _data(n: int = 200, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 6)).astype(np.float32)
    y = np.where(x[:, 0] + 0.5 * x[:, 1] > 0, "walker", "other")
    return x, y


def _clusters(n: int = 120, seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """Small synthetic clusters: 'walker' the ones with many points, else 'other'."""
    rng = np.random.default_rng(seed)
    pts = [rng.normal(size=(int(rng.integers(3, 12)), 2)) * 0.2 + rng.uniform(1, 5, size=2) for _ in range(n)]
    y = np.where(np.array([len(p) for p in pts]) > 7, "walker", "other")
    return pts, y


def _saved_forest(tmp_path: Path) -> tuple[Path, ClusterClassifier, list[np.ndarray]]:
    pts, y = _clusters()
    ext = FeatureExtractor().fit(pts)
    model = RandomForestDetector(4, random_state=0, n_jobs=1).fit(ext.transform(pts), y)
    clf = ClusterClassifier(ext, model, Calibrator("none"))
    return clf.save(tmp_path / "walker.safetensors"), clf, pts


def _rewritten(path: Path, out: Path, edit_doc: Any = None, edit_arrays: Any = None) -> Path:
    """``path`` with its header or arrays edited and both digests recomputed: a file another
    tool (or a hand) wrote consistently, so only the library's own checks stand between it and a
    silently wrong model."""
    from safetensors.numpy import load_file, save_file

    arrays = load_file(str(path))
    doc = ClusterClassifier.read_header(path)
    if edit_doc is not None:
        edit_doc(doc)
    if edit_arrays is not None:
        edit_arrays(arrays)
    doc["sha256"] = _arrays_digest(arrays)
    doc["header_sha256"] = _header_digest(doc)
    save_file(arrays, str(out), metadata={"wheelsense": json.dumps(doc)})
    return out


# ----------------------------------------------------------------------------------------------
# FlatForest: arrays that no walk can finish


def test_flat_forest_refuses_a_depth_shorter_than_its_trees() -> None:
    """A ``FlatForest`` walks every sample exactly ``depth`` levels. Given a ``depth`` below the
    trees' real depth, the walk stopped on an internal node, whose ``leaf_row`` is -1, and
    ``values.take(-1)`` read the *last* leaf's class fractions: probabilities far from
    scikit-learn's (expected: ``RandomForestClassifier.predict_proba``), without an error."""
    x, y = _data()
    rf = RandomForestClassifier(5, max_depth=6, random_state=0).fit(x, y)
    flat = FlatForest.from_sklearn(rf)
    a = flat.arrays()
    assert flat.depth >= 3
    with pytest.raises(ValidationError, match="depth"):
        FlatForest(a["feature"], a["threshold"], a["left"], a["leaf_row"], a["values"], a["roots"], 1)


def test_flat_forest_refuses_a_leaf_without_a_value_row() -> None:
    """A leaf (left pointing to itself, threshold +inf) whose ``leaf_row`` is -1 read the last
    row of ``values``; its probabilities belonged to another leaf. Expected: refused."""
    x, y = _data()
    flat = FlatForest.from_sklearn(RandomForestClassifier(3, max_depth=4, random_state=0).fit(x, y))
    a = flat.arrays()
    rows = a["leaf_row"].copy()
    rows[np.flatnonzero(rows >= 0)[0]] = -1
    with pytest.raises(ValidationError, match="left"):
        FlatForest(a["feature"], a["threshold"], a["left"], rows, a["values"], a["roots"], flat.depth)


def test_flat_forest_rebuilt_from_its_arrays_is_scikit_learns_forest() -> None:
    """Control: the arrays with their own depth rebuild a forest whose probabilities are
    scikit-learn's bit for bit (three string classes, max_features=None, class_weight)."""
    x, _ = _data()
    y = np.array(["bin", "walker", "cart"])[(x[:, 0] > 0).astype(int) + (x[:, 1] > 0.5)]
    rf = RandomForestClassifier(6, max_features=None, class_weight="balanced", random_state=1).fit(x, y)
    flat = FlatForest.from_sklearn(rf)
    a = flat.arrays()
    back = FlatForest(a["feature"], a["threshold"], a["left"], a["leaf_row"], a["values"], a["roots"], flat.depth)
    xt = np.random.default_rng(5).normal(size=(300, 6)).astype(np.float32)
    np.testing.assert_array_equal(back.predict_proba(xt), rf.predict_proba(xt))


# ----------------------------------------------------------------------------------------------
# Files whose header and arrays disagree (digests recomputed)


def test_loading_a_file_with_more_classes_than_probability_columns_is_refused(tmp_path: Path) -> None:
    """The header names three classes, the forest's leaves hold two columns. It loaded; its
    ``predict`` mapped column argmaxes onto the wrong names and a ``LaserDetector`` with
    ``target`` the third class indexed a column that does not exist. Expected: a
    ``ModelFormatError`` naming ``classes``."""
    path, _, _ = _saved_forest(tmp_path)
    bad = _rewritten(path, tmp_path / "bad.safetensors",
                     lambda d: d["params"].__setitem__("classes", ["bin", "other", "walker"]))
    with pytest.raises(ModelFormatError, match="classes"):
        ClusterClassifier.load(bad)


def test_loading_a_file_with_wrong_json_types_names_the_field(tmp_path: Path) -> None:
    """``n_features_in`` the string "15" and ``classes`` a single string loaded (``int("15")``,
    ``np.asarray("walker")`` a 0-d array of classes). Expected: ``ModelFormatError`` naming the
    field; and a forest ``depth`` too small for the trees is refused, not walked short."""
    path, _, _ = _saved_forest(tmp_path)
    cases = {
        "n_features_in": lambda d: d["params"].__setitem__("n_features_in", "15"),
        "classes": lambda d: d["params"].__setitem__("classes", "walker"),
        "depth": lambda d: d["params"].__setitem__("depth", 1),
    }
    for k, (field, edit) in enumerate(cases.items()):
        bad = _rewritten(path, tmp_path / f"bad{k}.safetensors", edit)
        with pytest.raises(ModelFormatError, match=field):
            ClusterClassifier.load(bad)


def test_loading_a_forest_whose_child_pointers_were_moved_is_refused(tmp_path: Path) -> None:
    """Child indices past the end were clipped by the walk's ``take(mode="clip")`` or failed deep
    inside numpy at the first prediction (IndexError). Expected: refused at load."""
    path, _, _ = _saved_forest(tmp_path)
    bad = _rewritten(path, tmp_path / "bad.safetensors",
                     edit_arrays=lambda a: a.__setitem__("left", a["left"] + 100_000))
    with pytest.raises(ModelFormatError, match="left"):
        ClusterClassifier.load(bad)


def test_saved_forest_round_trip_is_exact(tmp_path: Path) -> None:
    """Control: a file written by ``save`` loads with the same probabilities, bit for bit."""
    path, clf, pts = _saved_forest(tmp_path)
    np.testing.assert_array_equal(ClusterClassifier.load(path).predict_proba(pts), clf.predict_proba(pts))


def test_gradient_boosting_with_an_empty_baseline_is_a_format_error() -> None:
    """An empty ``baseline`` array raised ``ZeroDivisionError`` (``n_trees % 0``), which
    ``ClusterClassifier.load`` does not turn into a ``ModelFormatError``; a baseline of three raw
    columns for two classes loaded and gave three probability columns for two class names.
    Expected: ``ModelFormatError`` naming ``baseline`` / ``classes``."""
    x, y = _data()
    m = GradientBoostingDetector(max_iter=6, random_state=0).fit(x, y)
    params, arrays = m.get_state()
    with pytest.raises(ModelFormatError, match="baseline"):
        GradientBoostingDetector.from_state(params, {**arrays, "baseline": np.zeros(0)})
    with pytest.raises(ModelFormatError, match="classes"):
        GradientBoostingDetector.from_state(params, {**arrays, "baseline": np.zeros(3)})


# ----------------------------------------------------------------------------------------------
# Calibrator.from_json


def _temperature_json(t: Any) -> dict[str, Any]:
    return {"method": "temperature", "eps": 1e-3, "knots_x": [], "knots_y": [], "temperature": t}


def test_calibrator_refuses_a_temperature_that_is_not_positive() -> None:
    """Temperature scaling is :math:`p_k \\propto p_k^{1/T}` with :math:`T > 0` (calibration
    module docstring). ``from_json`` took ``T = -1``, which turns the most probable class into
    the least probable (``(0.9, 0.1)`` became ``(0.1, 0.9)``, by hand: :math:`0.9^{-1} /
    (0.9^{-1} + 0.1^{-1}) = 0.1`), and ``T = 0``, which gave NaN rows. Expected: refused,
    naming ``temperature``."""
    for t in (-1.0, 0.0, float("inf"), "1.5", None):
        with pytest.raises(ValidationError, match="temperature"):
            Calibrator.from_json(_temperature_json(t))


def test_calibrator_refuses_knots_that_no_isotonic_fit_gives() -> None:
    """Isotonic knots are increasing positions with non-decreasing values in [0, 1], one value
    per position (``IsotonicRegression.X_thresholds_`` / ``y_thresholds_``). Unequal lengths
    loaded and failed at the first prediction inside ``np.interp`` ("fp and xp are not of the
    same length"); decreasing positions loaded and ``np.interp`` returned wrong values. Expected:
    refused at ``from_json``, naming the field."""
    base = {"method": "isotonic", "eps": 1e-3, "temperature": 1.0}
    for knots, field in ((([0.0, 1.0], [0.0, 0.5, 1.0]), "knots_x, knots_y"),
                         (([1.0, 0.0], [0.0, 1.0]), "knots_x"),
                         (([0.0, 1.0], [1.0, 0.0]), "knots_y"),
                         (([0.0, 1.0], [0.0, 2.0]), "knots_y"),
                         (("ab", [0.0, 1.0]), "knots_x")):
        with pytest.raises(ValidationError, match=field):
            Calibrator.from_json({**base, "knots_x": knots[0], "knots_y": knots[1]})
    with pytest.raises(ValidationError, match="eps"):
        Calibrator.from_json({**base, "eps": "0.1", "knots_x": [0.0, 1.0], "knots_y": [0.0, 1.0]})


def test_calibrator_round_trip_control() -> None:
    """Control: fitted isotonic and temperature calibrators survive ``to_json`` / ``from_json``
    through JSON text with identical outputs, rows in [0, 1] summing to one."""
    rng = np.random.default_rng(0)
    p1 = rng.uniform(size=300)
    proba = np.column_stack((1 - p1, p1))
    yi = (rng.uniform(size=300) < p1).astype(int)
    for method in ("isotonic", "temperature"):
        c = Calibrator(method).fit(proba, yi)
        back = Calibrator.from_json(json.loads(json.dumps(c.to_json())))
        out = back.transform(proba)
        np.testing.assert_array_equal(out, c.transform(proba))
        assert out.min() >= 0 and out.max() <= 1
        np.testing.assert_allclose(out.sum(axis=1), 1.0, atol=1e-12)


# ----------------------------------------------------------------------------------------------
# Hyper-parameters scikit-learn accepts


def test_forest_with_a_class_weight_dict_saves_loads_and_refits(tmp_path: Path) -> None:
    """``class_weight={0: 1, 1: np.float32(3)}`` is scikit-learn's way to weight int labels.
    ``save`` failed with json's bare ``TypeError`` (a numpy number inside the dict), and with
    Python numbers the file's dict came back keyed ``"0"``, ``"1"`` (JSON keys are text), so the
    loaded model's clone could not be fitted ("The classes, [0, 1], are not in class_weight").
    Expected: the loaded model's ``get_params`` equals the original's, and its probabilities
    are scikit-learn's forest's with the same weights, bit for bit."""
    from sklearn.base import clone

    pts, names = _clusters()
    y = (names == "walker").astype(int)
    ext = FeatureExtractor().fit(pts)
    x = ext.transform(pts)
    for weights in ({0: 1, 1: 3}, {0: 1.0, 1: np.float32(3.0)}):
        model = RandomForestDetector(4, class_weight=weights, random_state=0, n_jobs=1).fit(x, y)
        path = ClusterClassifier(ext, model).save(tmp_path / "w.safetensors")
        back = ClusterClassifier.load(path).model
        assert back.get_params()["class_weight"] == {0: 1, 1: 3}
        refit = clone(back).fit(x, y)
        rf = RandomForestClassifier(4, class_weight={0: 1, 1: 3}, random_state=0).fit(x, y)
        np.testing.assert_array_equal(refit.predict_proba(x), rf.predict_proba(x))
        np.testing.assert_array_equal(back.predict_proba(x), rf.predict_proba(x))


def test_mlp_takes_one_int_as_one_hidden_layer() -> None:
    """scikit-learn's ``MLPClassifier(hidden_layer_sizes=8)`` is one hidden layer of 8 units (its
    parameter constraints accept an int); ``MLPDetector(8)`` failed in ``fit`` with
    ``TypeError: 'int' object is not iterable``. Expected: a (F, 8) first weight matrix and
    scikit-learn's probabilities."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPClassifier

    x, y = _data()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        mine = MLPDetector(8, max_iter=20, standardize=False, random_state=0).fit(x, y)
        ref = MLPClassifier(8, max_iter=20, random_state=0).fit(x.astype(np.float64), y)
    assert mine.coefs_[0].shape == (6, 8)
    np.testing.assert_allclose(mine.predict_proba(x), ref.predict_proba(x), rtol=0, atol=1e-12)
    params, arrays = mine.get_state()
    back = MLPDetector.from_state(json.loads(json.dumps(params)), arrays)
    np.testing.assert_array_equal(back.predict_proba(x), mine.predict_proba(x))


def test_values_beyond_float32_are_not_called_nan() -> None:
    """The models compute in float32 (as scikit-learn's forest does). A finite 1e39 became inf in
    the cast and was reported as "expected finite feature values, got NaN/inf", though the
    caller passed no NaN or inf. Expected: the message says the value is beyond float32's range
    (scikit-learn: "a value too large for dtype('float32')"); a real NaN keeps its message."""
    from estimation.errors import NonFiniteError

    x, y = _data()
    m = RandomForestDetector(3, random_state=0).fit(x, y)
    big = x.astype(np.float64)
    big[0, 0] = 1e39
    with pytest.raises(NonFiniteError, match="float32"):
        m.predict_proba(big)
    nan = x.copy()
    nan[0, 0] = np.nan
    with pytest.raises(NonFiniteError, match="NaN"):
        m.predict_proba(nan)


# ----------------------------------------------------------------------------------------------
# Format versions that only compare equal


def test_model_and_dataset_files_refuse_a_version_that_only_compares_equal(tmp_path: Path) -> None:
    """``format_version`` 1.0 in a model file (and ``true`` or 3.0 in a dataset file) compared
    equal to the int version and loaded as it; ``LaserDetector.load`` already refuses them in a
    pipeline file. Expected: ``ModelFormatError`` / ``DataFormatError`` naming
    ``format_version``; a string "1" is shown as text, not as the version it is not."""
    from estimation.errors import DataFormatError
    from perception.datasets import ClusterDataset, DatasetConfig, generate_dataset

    path, _, _ = _saved_forest(tmp_path)
    for k, v in enumerate((1.0, True, "1")):
        bad = _rewritten(path, tmp_path / f"v{k}.safetensors", lambda d, v=v: d.__setitem__("format_version", v))
        with pytest.raises(ModelFormatError, match="format_version"):
            ClusterClassifier.load(bad)
    with pytest.raises(ModelFormatError, match="version '1'"):
        ClusterClassifier.load(tmp_path / "v2.safetensors")
    ds = generate_dataset(DatasetConfig(n_trials=1, total_frames=3, frames_min=3, frames_max=3), seed=0,
                          progress=False)
    ds.save(tmp_path / "ds.npz")
    data = dict(np.load(tmp_path / "ds.npz", allow_pickle=False))
    for v in (True, 3.0):
        header = json.loads(str(data["meta"]))
        header["format_version"] = v
        np.savez_compressed(tmp_path / "bad.npz", **{**data, "meta": np.array(json.dumps(header))})
        with pytest.raises(DataFormatError, match="format_version"):
            ClusterDataset.load(tmp_path / "bad.npz")
    assert len(ClusterDataset.load(tmp_path / "ds.npz")) == len(ds)  # control


# ----------------------------------------------------------------------------------------------
# The other model kinds: arrays that do not fit the header


def test_mlp_and_adaboost_arrays_that_do_not_fit_their_classes_are_refused() -> None:
    """An MLP with one logistic output (two classes) whose parameters name three classes loaded
    and returned two probability columns for three names; an AdaBoost stump voting class index
    5 of two never won a vote, so the probabilities were silently those of the other stumps.
    Expected (what scikit-learn's fitted models hold: ``MLPClassifier.n_outputs_`` is 1 for two
    classes, else the class count; a stump votes one of ``classes_``): ``ModelFormatError``
    naming the field. Control: the unedited state rebuilds the same probabilities."""
    from perception.classifiers import AdaBoostDetector

    x, y = _data()
    mlp = MLPDetector((5,), max_iter=5, random_state=0).fit(x, y)
    params, arrays = mlp.get_state()
    params = json.loads(json.dumps(params))
    with pytest.raises(ModelFormatError, match="classes"):
        MLPDetector.from_state({**params, "classes": ["a", "b", "c"]}, arrays)
    with pytest.raises(ModelFormatError, match="W0"):
        MLPDetector.from_state({**params, "n_features_in": 5}, {**arrays, "mean": arrays["mean"][:5],
                                                                  "scale": arrays["scale"][:5]})
    np.testing.assert_array_equal(MLPDetector.from_state(params, arrays).predict_proba(x), mlp.predict_proba(x))
    ab = AdaBoostDetector(5, random_state=0).fit(x, y)
    params, arrays = ab.get_state()
    moved = arrays["class_left"].copy()
    moved[0] = 5
    with pytest.raises(ModelFormatError, match="class_left"):
        AdaBoostDetector.from_state(params, {**arrays, "class_left": moved})
    np.testing.assert_array_equal(AdaBoostDetector.from_state(params, arrays).predict_proba(x), ab.predict_proba(x))


def test_cnn_file_with_tensors_that_do_not_fit_is_a_format_error(tmp_path: Path) -> None:
    """A CNN file with a tensor missing, an extra one or one of another shape raised torch's
    ``RuntimeError`` out of ``ClusterClassifier.load``, which documents ``ModelFormatError``
    for a file that does not hold a complete model. Expected: ``ModelFormatError`` naming
    ``arrays``. Control: the saved file loads with the same probabilities."""
    from perception.classifiers import CNNDetector
    from perception.features import Rasteriser

    pts, y = _clusters(60)
    ext = FeatureExtractor(Rasteriser(8), geometric=False).fit(pts)
    model = CNNDetector(image_size=8, channels=(2, 2), epochs=1, batch_size=64, random_state=0)
    model.fit(ext.transform(pts), y)
    path = ClusterClassifier(ext, model).save(tmp_path / "cnn.safetensors")
    expected = model.predict_proba(ext.transform(pts))
    np.testing.assert_array_equal(ClusterClassifier.load(path).predict_proba(pts), expected)
    edits = (lambda a: a.pop("0.weight"), lambda a: a.__setitem__("0.weight", np.zeros(1, dtype=np.float32)),
             lambda a: a.__setitem__("evil", np.zeros(2, dtype=np.float32)))
    for k, edit in enumerate(edits):
        bad = _rewritten(path, tmp_path / f"bad{k}.safetensors", edit_arrays=edit)
        with pytest.raises(ModelFormatError, match="arrays"):
            ClusterClassifier.load(bad)


def test_fit_evaluate_with_too_few_groups_names_groups() -> None:
    """``fit_evaluate(groups=...)`` holds out one of ``round(1 / test_fraction)`` grouped folds;
    with five trials and ``test_fraction=0.1`` (ten folds) scikit-learn's bare ``ValueError``
    escaped, where the docstring promises ``ValidationError`` for splits that cannot be made
    (the ungrouped branch already wraps its own). Expected: ``ValidationError`` naming
    ``groups``; control: with ``test_fraction=0.2`` the five groups give a split whose test
    and training parts share no group."""
    from perception.classifiers import fit_evaluate

    pts, y = _clusters(150)
    groups = np.arange(150) % 5
    with pytest.raises(ValidationError, match="groups"):
        fit_evaluate(lambda: RandomForestDetector(3, random_state=0), FeatureExtractor(), pts, y, 0.1, seed=0,
                     groups=groups, n_splits=2)
    _, ev = fit_evaluate(lambda: RandomForestDetector(3, random_state=0), FeatureExtractor(), pts, y, 0.2, seed=0,
                         groups=groups, n_splits=2)
    assert not set(groups[ev.test_index]) & set(groups[ev.train_index])


def test_cnn_fit_leaves_the_callers_torch_random_stream_alone() -> None:
    """``CNNDetector.fit`` called ``torch.manual_seed(random_state)`` on torch's global generator:
    a caller's own ``torch.rand`` after a fit restarted from seed 0 (scikit-learn's convention:
    an estimator's ``random_state`` does not reseed the global state). Expected: the draw after
    a fit equals the draw without one (the same generator state, by construction of
    ``torch.manual_seed``); control: the same seed still gives the same network."""
    torch = pytest.importorskip("torch")
    from perception.classifiers import CNNDetector

    x = (np.random.default_rng(0).uniform(size=(40, 64)) > 0.7).astype(np.float32)
    y = np.where(x[:, :10].sum(axis=1) > 3, "a", "b")
    torch.manual_seed(1234)
    expected = torch.rand(3)
    torch.manual_seed(1234)
    a = CNNDetector(image_size=8, channels=(2, 2), epochs=1, batch_size=64, random_state=0).fit(x, y)
    assert torch.equal(torch.rand(3), expected)
    b = CNNDetector(image_size=8, channels=(2, 2), epochs=1, batch_size=64, random_state=0).fit(x, y)
    np.testing.assert_array_equal(a.predict_proba(x), b.predict_proba(x))


# ----------------------------------------------------------------------------------------------
# Large batches


def test_large_batches_are_scikit_learns_probabilities_in_bounded_memory() -> None:
    """``FlatForest.predict_proba`` walked a whole batch at once: N x T walk arrays and the
    (T, N, C) leaf values. 2e5 samples of a 100-tree unpruned forest held 1.2 GB (tracemalloc)
    and took 17 s where scikit-learn took 0.6 s with 8 MB; a user scoring a large validation set
    could run out of memory. Expected: the same probabilities as scikit-learn's
    ``predict_proba``, bit for bit, and a peak of a few MB (here 4e4 samples x 50 trees, whose
    walked-whole peak was 120 MB); the boosted trees' decision values and probabilities over
    several chunks likewise equal ``HistGradientBoostingClassifier``'s."""
    import tracemalloc

    from sklearn.ensemble import HistGradientBoostingClassifier

    from perception.classifiers.forest import CHUNK_WALKS

    x, y = _data(1000)
    model = RandomForestDetector(50, random_state=0, n_jobs=1).fit(x, y)
    rf = RandomForestClassifier(50, random_state=0).fit(x, y)
    xt = np.random.default_rng(7).normal(size=(40_000, 6)).astype(np.float32)
    tracemalloc.start()
    try:
        out = model.forest_.predict_proba(xt)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    np.testing.assert_array_equal(out, rf.predict_proba(xt))
    assert peak < 40e6, f"peak {peak / 1e6:.0f} MB"
    # 6 iterations x 3 classes = 18 trees: 5000 rows are 90000 walks, more than one chunk
    xs, ys = x[:300], np.array(["a", "b", "c"])[(x[:300, 0] > 0).astype(int) + (x[:300, 1] > 0.5)]
    g = GradientBoostingDetector(max_iter=6, random_state=0).fit(xs, ys)
    h = HistGradientBoostingClassifier(max_iter=6, early_stopping=False, random_state=0).fit(xs, ys)
    assert 5000 * g.trees_.n_trees > CHUNK_WALKS  # walked in more than one chunk
    np.testing.assert_array_equal(g.decision_function(xt[:5000]), h.decision_function(xt[:5000]))
    np.testing.assert_array_equal(g.predict_proba(xt[:5000]), h.predict_proba(xt[:5000]))


def test_centre_offset_table_is_each_true_class_mean_by_hand() -> None:
    """centre_offset_table: the mean (radial, tangential) offset of each true class, by hand:
    class 0 rows (0.2, 0.0) and (0.3, -0.1) give (0.25, -0.05); the other classes one row each."""
    from perception.classifiers.train import centre_offset_table

    q = [1 / 6] * 6
    rows = [[0, 0.2, 0.0, *q], [0, 0.3, -0.1, *q]] + [[k, -0.01 * k, 0.02 * k, *q] for k in range(1, 6)]
    table = centre_offset_table(rows)
    assert table.shape == (6, 2)
    np.testing.assert_allclose(table[0], [0.25, -0.05], atol=1e-12)
    for k in range(1, 6):
        np.testing.assert_allclose(table[k], [-0.01 * k, 0.02 * k], atol=1e-12)


def test_centre_offset_table_without_a_class_names_it() -> None:
    """A class no detection was matched to has no mean: a ValidationError naming the class."""
    from estimation.errors import ValidationError
    from perception.classifiers.train import centre_offset_table

    rows = [[k, 0.1, 0.0] + [1 / 6] * 6 for k in range(5)]  # no 'left' (class 5)
    with pytest.raises(ValidationError, match="'left'"):
        centre_offset_table(rows)
