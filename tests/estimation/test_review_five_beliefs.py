"""Review round five of the beliefs and the decision rules: each test fails without its fix."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from estimation.beliefs import Categorical, Gaussian
from estimation.discrete.decision import LastPosteriorDecision, averaged_posterior_decision
from estimation.errors import NotStochasticError, ShapeError, UnknownLabelError, ValidationError


@pytest.mark.parametrize("threshold", [np.float64(0.8), np.float32(0.8)])
def test_a_numpy_float_threshold_is_read_as_its_decimal(threshold: float) -> None:
    # numpy 2's repr is "np.float64(0.8)", no Fraction literal: the first update raised ValueError;
    # float32(0.8) is 0.800000011920929, which an exact 4/5 did not reach.
    assert LastPosteriorDecision("FS", threshold).update(F(4, 5)) is True
    assert averaged_posterior_decision([F(4, 5)] * 3, threshold=threshold, window=3) is True


def test_argmax_of_an_exact_belief_is_exact() -> None:
    # b / (2b + 1) and (b + 1) / (2b + 1) both round to 0.5 as floats: the first index won.
    b = 10**30
    assert Categorical([F(b, 2 * b + 1), F(b + 1, 2 * b + 1)], ("a", "b")).argmax() == "b"


def test_mahalanobis_of_a_singular_covariance_is_named() -> None:
    with pytest.raises(ValidationError, match="cov: the Mahalanobis distance needs a positive-definite"):
        Gaussian([0.0, 0.0], [[1.0, 0.0], [0.0, 0.0]]).mahalanobis2([1.0, 0.0])  # LinAlgError before


def test_float32_probabilities_are_checked_at_their_own_precision() -> None:
    z = np.random.default_rng(0).normal(size=6).astype(np.float32)
    p = np.exp(z) / np.exp(z).sum()
    c = Categorical(p)  # refused: sum 0.99999999255 against a tolerance of 6e-9
    assert abs(float(c.probs.sum()) - 1.0) < 1e-12 and c.probs.dtype == np.float64
    with pytest.raises(NotStochasticError):
        Categorical(np.array([0.1, 0.8], dtype=np.float32))  # 10 % off is still refused
    with pytest.raises(NotStochasticError):
        Categorical([0.5, 0.5 + 1e-7])  # float64 keeps its tolerance


def test_uniform_counts_and_indices_are_checked() -> None:
    assert Categorical.uniform(np.int64(3)).labels == ("0", "1", "2")
    for bad in (0, True, 2.5):
        with pytest.raises(ValidationError, match="labels: expected an integer >= 1"):
            Categorical.uniform(bad)  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="labels: expected at least one state"):
        Categorical.uniform([], exact=True)  # ZeroDivisionError before
    c = Categorical([0.25, 0.75])
    assert c[np.int64(1)] == 0.75  # was read as a label name
    with pytest.raises(UnknownLabelError, match="index 5 is outside the 2 states"):
        c[5]
    with pytest.raises(ValidationError, match="label: expected a state's name or index, got True"):
        c[True]  # type: ignore[index]
    with pytest.raises(ValidationError, match="bool entries"):
        Categorical([True, False])  # read as [1.0, 0.0] before


@pytest.mark.parametrize(("kw", "match"), [
    ({"half_width_deg": float("nan")}, "half_width_deg: expected a finite angle > 0"),  # every angle: no class
    ({"centres_deg": (0.0, "180")}, "centres_deg: expected finite angles"),
    ({"labels": "ab"}, "labels: expected a sequence of class names"),  # stored as a str
])
def test_orientation_scheme_settings_are_checked(kw: dict, match: str) -> None:
    from estimation.orientation import OrientationScheme

    args = {"name": "x", "labels": ("a", "b"), "centres_deg": (0.0, 180.0), **kw}
    with pytest.raises(ValidationError, match=match):
        OrientationScheme(**args)


def test_sprt_names_a_log_likelihood_ratio_that_is_no_number() -> None:
    from estimation.discrete.decision import SPRT

    for bad in ("1.0", None):
        with pytest.raises(ValidationError, match="llr: expected a real number"):
            SPRT().update_llr(bad)  # type: ignore[arg-type]


def test_relative_orientation_checks_its_points_and_angles() -> None:
    from estimation.errors import NonFiniteError
    from estimation.orientation import relative_orientation, world_heading

    # by hand: a chair at (1, 0) facing -x (psi = pi) looks at a sensor at the origin: alpha = 0
    assert float(relative_orientation(np.pi, [1.0, 0.0])) == pytest.approx(0.0, abs=1e-12)
    assert abs(float(world_heading(0.0, [1.0, 0.0]))) == pytest.approx(np.pi)  # wrap_angle gives -pi
    with pytest.raises(ShapeError, match=r"chair_xy: expected points of shape \(\.\.\., 2\)"):
        relative_orientation(0.0, [1.0])  # broadcast to (1, 1) before: 2.356
    with pytest.raises(ShapeError, match="chair_xy"):
        relative_orientation(0.0, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0])  # the third coordinate was ignored
    with pytest.raises(NonFiniteError, match="heading"):
        relative_orientation(float("nan"), [1.0, 0.0])
    with pytest.raises(ValidationError, match="alpha: expected a numeric array"):
        world_heading("1.5", [1.0, 0.0])  # type: ignore[arg-type]
