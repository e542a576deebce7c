"""Mirror augmentation of the wheelchair training data (perception.classifiers.train)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.orientation import SIX_CLASS, relative_orientation
from perception.classifiers.train import mirror_alpha, mirror_clusters
from perception.simulation.geometry import cast_rays
from perception.simulation.objects import manual_wheelchair


def test_mirror_of_a_cluster_on_the_x_axis_flips_y_and_the_point_order() -> None:
    # Centroid (2, 0): bearing 0, so the reflection is y -> -y; the order is reversed.
    pts = np.array([[2.0, -0.1], [2.1, 0.0], [1.9, 0.1]])
    (m,) = mirror_clusters([pts])
    np.testing.assert_allclose(m, [[1.9, -0.1], [2.1, 0.0], [2.0, 0.1]], atol=1e-12)


def test_mirror_about_the_45_degree_line_swaps_x_and_y() -> None:
    # Centroid (1.5, 1.5): bearing 45 deg, cos 90 = 0, sin 90 = 1, so p' = (y, x):
    # (1, 2), (2, 1), (1.5, 1.5) -> (2, 1), (1, 2), (1.5, 1.5), then reversed.
    pts = np.array([[1.0, 2.0], [2.0, 1.0], [1.5, 1.5]])
    (m,) = mirror_clusters([pts])
    np.testing.assert_allclose(m, [[1.5, 1.5], [1.0, 2.0], [2.0, 1.0]], atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(0.5, 5.0), st.integers(2, 12), st.integers(0, 10_000))
def test_mirroring_twice_is_the_identity_and_keeps_the_centroid(
    bearing: float, rng_range: float, n: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    c = rng_range * np.array([np.cos(bearing), np.sin(bearing)])
    pts = c + rng.normal(scale=0.2, size=(n, 2))
    (m,) = mirror_clusters([pts])
    np.testing.assert_allclose(m.mean(axis=0), pts.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(m, axis=1), np.linalg.norm(pts, axis=1)[::-1], atol=1e-9)
    np.testing.assert_allclose(mirror_clusters([m])[0], pts, atol=1e-9)


def test_mirror_alpha_swaps_left_and_right_classes() -> None:
    alpha = np.deg2rad([0.0, 45.0, 90.0, 180.0, -45.0, -90.0])
    names = np.asarray(SIX_CLASS.labels)[SIX_CLASS.classify(mirror_alpha(alpha))]
    assert list(names) == ["front", "left45", "left", "back", "right45", "right"]
    assert np.isnan(mirror_alpha(np.array([np.nan]))[0])


@pytest.mark.parametrize("bearing_deg", [0.0, 37.0, -120.0])
@pytest.mark.parametrize("psi_deg", [0.0, 30.0, 75.0, 135.0, 200.0, 290.0])
def test_mirrored_scan_of_a_chair_is_the_scan_of_the_mirrored_chair(bearing_deg: float, psi_deg: float) -> None:
    # Oracle: the ray caster, run on the chair whose heading is reflected about the line of
    # sight (psi' = 2 theta - psi), on beams symmetric about that line.
    th, psi = np.deg2rad(bearing_deg), np.deg2rad(psi_deg)
    centre = 2.2 * np.array([np.cos(th), np.sin(th)])
    beams = th + np.deg2rad(np.arange(-400, 401) * 0.05)
    chair = manual_wheelchair()
    scans = []
    for heading in (psi, 2 * th - psi):
        r, owner = cast_rays([0.0, 0.0], beams, chair.primitives([*centre, heading], 1))
        hit = owner == 1
        scans.append(np.column_stack((r[hit] * np.cos(beams[hit]), r[hit] * np.sin(beams[hit]))))
    # mirror_clusters reflects about the centroid's bearing; the visible part of a turned chair
    # is off-centre, so one extra point q puts the centroid on the chair centre's line of sight:
    # (sum(scan) + q) / (n + 1) = centre. The mirrored q comes first (order reversed); drop it.
    n = scans[0].shape[0]
    q = (n + 1) * centre - scans[0].sum(axis=0)
    (m,) = mirror_clusters([np.vstack([scans[0], q])])
    np.testing.assert_allclose(m[1:], scans[1], atol=1e-8)
    a = relative_orientation(psi, centre, (0.0, 0.0))
    a_m = relative_orientation(2 * th - psi, centre, (0.0, 0.0))
    assert np.isclose(np.cos(float(a_m)), np.cos(float(mirror_alpha(np.array([float(a)]))[0])))
    assert np.isclose(np.sin(float(a_m)), np.sin(float(mirror_alpha(np.array([float(a)]))[0])))


def test_training_data_with_real_negatives_keeps_scans_apart(monkeypatch) -> None:
    # The simulated datasets replaced by one tiny one; the real negatives by two fake groups. Every
    # (dataset or group, mirror copy) must get scan ids of its own, so that the scan-neighbourhood
    # features never link clusters of different scans.
    import perception.classifiers.train as train
    import perception.datasets as datasets

    tiny = datasets.generate_dataset(datasets.DatasetConfig(n_trials=1, frames_min=3, frames_max=3,
                                                            total_frames=3), seed=0)
    monkeypatch.setattr(datasets, "load_or_generate", lambda *a, **k: tiny)
    rng = np.random.default_rng(0)
    fake = [(f"bag{g}:/scan", [rng.normal(size=(4, 2)) + (2, 0) for _ in range(5)], rng.normal(size=(5, 9)),
             np.array([0, 0, 1, 2, 2])) for g in range(2)]
    monkeypatch.setattr(train, "real_negative_clusters", lambda seg, split: fake)
    base = train.wheelchair_training_data({}, scanners=(), mirror=True)
    pts, lab, alp, sc, oid, cx = train.wheelchair_training_data({}, scanners=(), mirror=True, real_negatives=True)
    n_sim = len(base[0]) // 2
    n_jobs = len(train.TRAIN_ROOMS_SEEDS) + len(train.TRAIN_CORRIDOR_SEEDS) + len(train.TRAIN_WARD_SEEDS)
    assert len(pts) == 2 * (n_sim + 10) == lab.size == alp.size == sc.size == oid.size == cx.shape[0]
    real = lab == "real_negative"
    assert real.sum() == 20 and np.isnan(alp[real]).all() and (oid[real] == -1).all()
    # the simulated rows are those of the run without real negatives, in the same order
    np.testing.assert_array_equal(lab[~real], base[1])
    # scan ids: the group's own scan index + its place (n_jobs, n_jobs + 1), then the mirror copies
    # offset by the number of groups (n_jobs + 2)
    groups = n_jobs + 2
    expected = np.concatenate([fake[0][3] + n_jobs * 10**9, fake[1][3] + (n_jobs + 1) * 10**9])
    np.testing.assert_array_equal(sc[n_sim:n_sim + 10], expected)
    np.testing.assert_array_equal(sc[2 * n_sim + 10:], expected + groups * 10**9)
    # no scan id is shared between a real group and anything else
    real_ids, other_ids = set(sc[real].tolist()), set(sc[~real].tolist())
    assert not real_ids & other_ids
    assert len(set(sc[real][:10].tolist()) & set(sc[real][10:].tolist())) == 0


def test_eight_class_confusion_hand_counted() -> None:
    # Four chairs and one "other" over two validation sets; a fake six-class classifier reports
    # the class stored in each cluster's first value. Counts (rows = true eight-class,
    # columns = reported six-class) worked by hand.
    from types import SimpleNamespace

    from estimation.orientation import EIGHT_CLASS, SIX_CLASS
    from perception.classifiers.train import eight_class_confusion

    class Fake:
        classes_ = np.array(SIX_CLASS.labels)

        def predict_proba(self, clusters: list) -> np.ndarray:
            return np.eye(6)[[int(c[0, 0]) for c in clusters]]

    i6, i8 = SIX_CLASS.index, EIGHT_CLASS.index
    val = [SimpleNamespace(orient8=np.array([i8("back_right45"), i8("front"), -1])),
           SimpleNamespace(orient8=np.array([i8("back_right45"), i8("left")]))]
    reported = [i6("right45"), i6("front"), i6("back"), i6("back"), i6("left")]
    merged = [np.array([[float(r), 0.0]]) for r in reported]
    labels = np.array(["wheelchair", "wheelchair", "wheelchair", "wheelchair", "other"])
    t = eight_class_confusion(Fake(), val, merged, labels, "hand")
    counts = np.asarray(t["counts_true_pred"])
    assert counts.shape == (8, 6) and counts.sum() == 3  # the third cluster has no orientation, the last is "other"
    assert counts[i8("back_right45"), i6("right45")] == 1
    assert counts[i8("back_right45"), i6("back")] == 1
    assert counts[i8("front"), i6("front")] == 1
    p = np.asarray(t["P_pred_given_true"])  # (6, 8), columns = truth
    assert p[i6("right45"), i8("back_right45")] == pytest.approx(0.5)
    np.testing.assert_allclose(p[:, i8("left")], 1 / 6)  # no chair seen: uniform
    assert t["true_labels"] == list(EIGHT_CLASS.labels) and t["labels"] == list(SIX_CLASS.labels)
