"""Gaussian and Categorical value types: validation, hand-computed quantities, immutability."""

from __future__ import annotations

import dataclasses
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import multivariate_normal

from estimation.beliefs import Categorical, Gaussian
from estimation.errors import (
    NegativeProbabilityError,
    NonFiniteError,
    NotStochasticError,
    ShapeError,
    UnknownLabelError,
    ValidationError,
)

# --- Gaussian --------------------------------------------------------------------------------


def test_gaussian_mahalanobis_by_hand_and_logpdf_against_scipy() -> None:
    g = Gaussian([1.0, 2.0], [[4.0, 0.0], [0.0, 9.0]])
    # (3 - 1)^2 / 4 + (5 - 2)^2 / 9 = 1 + 1 = 2
    assert g.mahalanobis2([3.0, 5.0]) == pytest.approx(2.0)
    # log p = -1/2 (2 log 2 pi + log 36 + 2)
    assert g.logpdf([3.0, 5.0]) == pytest.approx(-0.5 * (2 * np.log(2 * np.pi) + np.log(36.0) + 2))
    full = Gaussian([0.5, -1.0], [[2.0, 0.3], [0.3, 1.0]])
    assert full.logpdf([1.0, 0.0]) == pytest.approx(
        multivariate_normal([0.5, -1.0], [[2.0, 0.3], [0.3, 1.0]]).logpdf([1.0, 0.0]), abs=1e-12
    )
    assert g.ndim == 2


def test_gaussian_is_frozen_and_copies_its_input() -> None:
    mean = np.array([1.0, 2.0])
    g = Gaussian(mean, np.eye(2))
    mean[0] = 99.0
    assert g.mean[0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        g.mean[0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.mean = np.zeros(2)  # type: ignore[misc]
    assert g == Gaussian([1.0, 2.0], np.eye(2)) and g != Gaussian([1.0, 2.5], np.eye(2))


@pytest.mark.parametrize(
    ("mean", "cov", "error", "match"),
    [
        ([[1.0, 2.0]], np.eye(2), ShapeError, r"mean: expected shape \(N,\), got \(1, 2\)"),
        ([1.0, 2.0], np.eye(3), ShapeError, r"cov: expected shape \(2, 2\), got \(3, 3\)"),
        ([np.nan, 0.0], np.eye(2), NonFiniteError, r"mean: expected finite values"),
        ([0.0, 0.0], [[1.0, np.inf], [0.0, 1.0]], NonFiniteError, r"cov: expected finite"),
        ([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]], ValidationError, r"cov: expected a symmetric"),
        ([0.0, 0.0], [[1.0, 2.0], [2.0, 1.0]], ValidationError, r"cov: expected a positive semi"),
        ("ab", np.eye(2), ValidationError, r"mean: expected a numeric array"),
    ],
)
def test_gaussian_rejects_bad_input(mean, cov, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        Gaussian(mean, cov)


def test_gaussian_logpdf_needs_positive_definite() -> None:
    g = Gaussian([0.0, 0.0], [[1.0, 0.0], [0.0, 0.0]])  # PSD is a valid belief
    with pytest.raises(ValidationError, match=r"cov: log density needs a positive-definite"):
        g.logpdf([0.0, 0.0])
    with pytest.raises(ShapeError, match=r"x: expected shape \(2,\)"):
        Gaussian([0.0, 0.0], np.eye(2)).mahalanobis2([1.0, 2.0, 3.0])


# --- Categorical -----------------------------------------------------------------------------


def test_categorical_exact_and_float() -> None:
    c = Categorical([F(1, 2), F(1, 4), F(1, 4)], ("a", "b", "c"))
    assert c.exact and c["b"] == F(1, 4) and c[0] == F(1, 2)
    assert c.argmax() == "a" and c.index("c") == 2 and c.size == 3
    # H = 1/2 log 2 + 2 * 1/4 log 4 = 1.5 log 2
    assert c.entropy() == pytest.approx(1.5 * np.log(2))
    f = Categorical([0.2, 0.8])
    assert not f.exact and f.labels == ("0", "1")
    assert f.as_float().tolist() == [0.2, 0.8]
    assert repr(c) == "Categorical(a=1/2, b=1/4, c=1/4)"


def test_categorical_uniform_and_equality() -> None:
    u = Categorical.uniform(("x", "y", "z", "w"), exact=True)
    assert u.probs.tolist() == [F(1, 4)] * 4
    assert Categorical.uniform(4).entropy() == pytest.approx(np.log(4))
    assert Categorical([0.5, 0.5], ("a", "b")) != Categorical([0.5, 0.5], ("b", "a"))
    with pytest.raises(ValueError, match="read-only"):
        u.probs[0] = F(1, 2)


@pytest.mark.parametrize(
    ("probs", "labels", "error", "match"),
    [
        ([F(1, 2), F(1, 3)], (), NotStochasticError, r"probs: expected exact Fractions summing to 1, got sum 5/6"),
        ([0.5, 0.4], (), NotStochasticError, r"probs: expected a sum of 1, got 0.9"),
        ([1.5, -0.5], (), NegativeProbabilityError, r"probs: expected probabilities >= 0"),
        ([F(3, 2), F(-1, 2)], (), NegativeProbabilityError, r"probs: expected probabilities >= 0"),
        ([[0.5, 0.5]], (), ShapeError, r"probs: expected a non-empty 1-D vector \(K,\)"),
        ([], (), ShapeError, r"probs: expected a non-empty 1-D vector"),
        ([0.5, 0.5], ("a",), ShapeError, r"labels: expected 2 labels, got 1"),
        ([0.5, 0.5], ("a", "a"), ValidationError, r"labels: expected unique names"),
        ([np.nan, 1.0], (), NonFiniteError, r"probs: expected finite values"),
    ],
)
def test_categorical_rejects_bad_input(probs, labels, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        Categorical(probs, labels)


def test_categorical_unknown_label() -> None:
    with pytest.raises(UnknownLabelError, match=r"label: 'c' is not one of \('a', 'b'\)"):
        Categorical([0.5, 0.5], ("a", "b"))["c"]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=10))
def test_any_normalised_vector_is_accepted_and_entropy_is_bounded(w: list[float]) -> None:
    p = np.asarray(w) + 1e-9
    c = Categorical(p / p.sum())
    assert 0.0 <= c.entropy() <= np.log(c.size) + 1e-9


@pytest.mark.parametrize(
    ("probs", "match"),
    [
        ([0.5 + 0j, 0.5], r"probs: expected a numeric array of real numbers, got complex entries"),
        (np.array([0.5, 0.5], dtype=complex), r"probs: expected a numeric array of real numbers, got complex"),
        (["0.5", "0.5"], r"probs: expected a numeric array of real numbers, got str entries"),
        ([None, 1.0], r"probs: expected a numeric array of real numbers, got NoneType entries"),
    ],
)
def test_categorical_rejects_complex_and_text(probs: object, match: str) -> None:
    # [0.5+0j, 0.5] raised a bare TypeError; ["0.5", "0.5"] was silently converted
    with pytest.raises(ValidationError, match=match):
        Categorical(probs)  # type: ignore[arg-type]


def test_gaussian_rejects_text_and_complex() -> None:
    with pytest.raises(ValidationError, match=r"mean: expected a numeric array of real numbers, got str"):
        Gaussian(["0", "0"], np.eye(2))  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"cov: expected a numeric array of real numbers, got complex"):
        Gaussian([0.0, 0.0], np.eye(2) + 0j)  # type: ignore[arg-type]
    assert Gaussian([F(1, 2)], [[1]]).mean.tolist() == [0.5]  # numbers in object arrays convert
