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
