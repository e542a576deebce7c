"""Review round five of the tracker's heading and existence models: each test fails without its fix."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.discrete import ConfusionMatrixModel
from estimation.errors import ValidationError
from estimation.kalman import ConstantVelocity
from estimation.orientation import EIGHT_CLASS, SIX_CLASS
from estimation.tracking import ExistenceModel, HeadingModel, ObjectClass, Tracker


def test_a_zero_clip_is_refused() -> None:
    # clip 0: a birth with p = 1 gives existence exactly 1; a detection with p = 0 then has
    # likelihoods (0, 1) and the update is 0 * 1 / (0 * 1 + 1 * 0) = NaN.
    with pytest.raises(ValidationError, match=r"clip: expected a value in \(0, 0.5\), got 0.0"):
        ExistenceModel(clip=0.0)


@pytest.mark.parametrize(("field", "value"), [("time_constant", "a"), ("detection_probability", None),
                                              ("clip", "x"), ("repeat_probability", True)])
def test_existence_settings_that_are_no_numbers_are_named(field: str, value: object) -> None:
    with pytest.raises(ValidationError, match=f"{field}: expected a real number"):
        ExistenceModel(**{field: value})  # type: ignore[arg-type]


def test_a_sharp_velocity_likelihood_keeps_its_best_bin() -> None:
    # kappa = 1e7 with the direction half a bin off a centre (72 bins): exp(kappa (cos(pi / 72) - 1))
    # = exp(-7.6e3) underflows, so every bin was 0 and the update raised ZeroEvidenceError mid-scan.
    # Shifted by the row's best cosine, the two nearest bins (equally near) are 1.
    m = HeadingModel(n_bins=72, max_kappa=1e7)
    th = np.pi / 72
    lik = m.velocity_likelihood(np.array([[np.cos(th), np.sin(th)]]), 1e-12 * np.eye(2)[None])
    assert lik.max() == 1.0 and set(np.flatnonzero(lik[0] > 0.5).tolist()) <= {0, 1}
    # the default kappa: the likelihood's shape is unchanged, only its scale (posteriors alike)
    d = HeadingModel()
    v = np.array([[0.5, 0.2]])
    got = d.velocity_likelihood(v, 0.01 * np.eye(2)[None])
    theta = np.arctan2(0.2, 0.5)
    kappa = min(d.max_kappa, 0.29 / 0.01)
    want = np.exp(kappa * (np.cos(d.centres - theta) - 1.0))
    np.testing.assert_allclose(got[0] / got[0].sum(), want / want.sum(), rtol=1e-12)
    # the whole tracker: no error, and the heading lands on the two bins either side of pi / 72
    trk = Tracker([ObjectClass("wheelchair", motion=ConstantVelocity(1e-9), heading=m, initial_velocity_std=2.0)],
                  include_tentative=True)
    for s in range(5):
        rep = trk.step_arrays(np.array([[1.0, 1.0]]) + 0.1 * s * np.array([np.cos(th), np.sin(th)]), 0.1 * s,
                              np.eye(2) * 1e-8)
    assert abs(rep[0].heading - th) < 2 * np.pi / 72


def test_n_bins_is_stored_as_an_int_and_refused_when_no_integer() -> None:
    # 72.0 passed the check and was stored: the tracker then raised TypeError in a later scan.
    m = HeadingModel(n_bins=72.0)  # type: ignore[arg-type]
    assert m.n_bins == 72 and isinstance(m.n_bins, int)
    for bad in (None, float("inf"), 72.5, "72"):
        with pytest.raises(ValidationError, match="n_bins: expected an integer >= 4"):
            HeadingModel(n_bins=bad)  # type: ignore[arg-type]


def test_heading_settings_that_are_no_numbers_are_named() -> None:
    with pytest.raises(ValidationError, match="likelihood_floor: expected a real number"):
        HeadingModel(likelihood_floor="0.1")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="turn_std: expected a finite value >= 0"):
        HeadingModel(turn_std=10**400)


def test_a_confusion_model_with_its_labels_in_another_order_is_refused() -> None:
    # The matrix is read by position: the same table with its columns reversed, labelled so,
    # gave likelihoods 0.93 apart.
    c = np.random.default_rng(0).integers(1, 100, (8, 6)).astype(float)
    ok = ConfusionMatrixModel(c, SIX_CLASS.labels, EIGHT_CLASS.labels, alpha=0.0)
    HeadingModel(confusion=ok, truth_scheme="eight")
    reversed_cols = ConfusionMatrixModel(c[:, ::-1], SIX_CLASS.labels[::-1], EIGHT_CLASS.labels, alpha=0.0)
    with pytest.raises(ValidationError, match="confusion: expected reported labels"):
        HeadingModel(confusion=reversed_cols, truth_scheme="eight")
    reversed_rows = ConfusionMatrixModel(c[::-1], SIX_CLASS.labels, EIGHT_CLASS.labels[::-1], alpha=0.0)
    with pytest.raises(ValidationError, match="true labels"):
        HeadingModel(confusion=reversed_rows, truth_scheme="eight")


@pytest.mark.parametrize(("field", "value", "match"), [
    ("confirm_n", 4.5, "confirm_n: expected an integer"),
    ("max_births_per_scan", 2.5, "max_births_per_scan: expected an integer"),
    ("confirm_m", True, "confirm_m: expected an integer"),
    ("max_coast_time", "1", "max_coast_time: expected a real number"),
    ("max_position_std", None, "max_position_std: expected a real number"),
    ("merge_distance", "0.3", "merge_distance: expected a real number"),
])
def test_policy_settings_of_the_wrong_kind_are_named(field: str, value: object, match: str) -> None:
    from estimation.tracking import ManagementPolicy

    with pytest.raises(ValidationError, match=match):
        ManagementPolicy(**{field: value})  # type: ignore[arg-type]


def test_an_integral_float_count_is_stored_as_an_int() -> None:
    # confirm_n = 4.0 passed and broke ``1 << confirm_n`` in the second scan, after the tracker
    # had moved its clock and predictions (no snapshot without in_view).
    from estimation.tracking import ManagementPolicy

    pol = ManagementPolicy(confirm_n=4.0)  # type: ignore[arg-type]
    assert pol.confirm_n == 4 and isinstance(pol.confirm_n, int)
    tr = Tracker([ObjectClass.person(policy=pol)])
    r = 0.01 * np.eye(2)
    tr.step_arrays([[1.0, 1.0], [3.0, 3.0]], 0.0, r, label="person")
    tr.step_arrays([[1.0, 1.0]], 0.1, r, label="person")
    assert tr.time == pytest.approx(0.1)


def test_the_track_writer_refuses_what_it_would_corrupt(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from estimation.errors import ShapeError
    from estimation.tracking import TrackWriter, read_tracks_jsonl

    path = tmp_path / "w.jsonl"
    with TrackWriter(path) as w:
        for ids in ([np.inf], [1e20], np.array([2**63 + 5], np.uint64)):  # wrapped to int64's minimum
            with pytest.raises(ValidationError, match="ids: expected integers of int64's range"):
                w.write_arrays(0.1, ids, [[0.0, 0.0]])
        with pytest.raises(ShapeError, match=r"xy: expected shape \(3, 2\), one position per id, got \(2, 3\)"):
            w.write_arrays(0.1, [1, 2, 3], [[0, 1, 2], [3, 4, 5]])
        with pytest.raises(ValidationError, match="stamp: expected a real number"):
            w.write_arrays(None, [1], [[0.0, 0.0]])  # type: ignore[arg-type]
        w.write_arrays(0.2, [7, 2**62], [[1.0, 2.0], [3.0, 4.0]])
        w.write_arrays(0.3, [], [])
    lines = list(read_tracks_jsonl(path))
    assert [f[0] for f in lines] == [0.2, 0.3] and lines[0][1].tolist() == [7, 2**62]


def test_a_track_line_nested_too_deep_is_named(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from estimation.errors import DataFormatError
    from estimation.tracking import read_tracks_jsonl

    path = tmp_path / "deep.jsonl"
    path.write_bytes(b"[" * 100000 + b"]" * 100000 + b"\n")
    with pytest.raises(DataFormatError, match="deep.jsonl:1"):
        list(read_tracks_jsonl(path))
