"""The exception hierarchy and the shared array checks of estimation._validation."""

from __future__ import annotations

import numpy as np
import pytest

from estimation import errors
from estimation._validation import as_array, as_finite_array, as_square_matrix, check_symmetric_psd
from estimation.errors import NonFiniteError, ShapeError, UnknownLabelError, ValidationError


def test_hierarchy_keeps_builtin_bases() -> None:
    assert issubclass(errors.ShapeError, errors.ValidationError)
    assert issubclass(errors.ValidationError, ValueError)
    for name in ("NonFiniteError", "NotStochasticError", "NegativeProbabilityError", "TimeOrderError"):
        assert issubclass(getattr(errors, name), errors.ValidationError)
    assert issubclass(errors.UnknownLabelError, KeyError)
    assert issubclass(errors.ZeroEvidenceError, ArithmeticError)
    assert issubclass(errors.DataFormatError, OSError)
    assert issubclass(errors.ModelFormatError, errors.DataFormatError)
    for name in errors.__all__:
        assert issubclass(getattr(errors, name), errors.WheelsenseError)


def test_unknown_label_message_is_not_quoted() -> None:
    # KeyError would print "'u: ...'" with quotes; ours prints the message as written.
    assert str(UnknownLabelError("u: expected one of ('a',), got 'b'")) == "u: expected one of ('a',), got 'b'"
    assert str(UnknownLabelError()) == ""


def test_as_array_shapes() -> None:
    assert as_array([[1, 2], [3, 4]], "x", (None, 2)).dtype == np.float64
    with pytest.raises(ShapeError, match=r"x: expected shape \(N, 2\), got \(2, 3\)"):
        as_array(np.zeros((2, 3)), "x", (None, 2))
    with pytest.raises(ShapeError, match=r"v: expected shape \(3,\), got \(2,\)"):
        as_array([1.0, 2.0], "v", (3,))
    # Strings are refused, even those that parse as numbers, and so are complex numbers, whose
    # imaginary part a float conversion would drop with only a warning.
    for text in ("abc", "0.5", ["0.5", "0.5"]):
        with pytest.raises(ValidationError, match=r"v: expected real numbers, got strings"):
            as_array(text, "v")
    with pytest.raises(ValidationError, match=r"v: expected real numbers, got complex"):
        as_array([0.5 + 0j, 0.5], "v")
    with pytest.raises(ValidationError, match=r"v: expected a numeric array, got list"):
        as_array([[1.0, 2.0], [3.0]], "v")


def test_as_finite_array_counts_bad_entries() -> None:
    with pytest.raises(NonFiniteError, match=r"z: expected finite values, got 2 NaN/inf entries"):
        as_finite_array([1.0, np.nan, np.inf], "z")
    np.testing.assert_array_equal(as_finite_array([1, 2], "z", (2,)), [1.0, 2.0])


def test_as_square_matrix() -> None:
    assert as_square_matrix(np.eye(3), "F").shape == (3, 3)
    assert as_square_matrix(np.eye(2), "F", 2).shape == (2, 2)
    with pytest.raises(ShapeError, match=r"F: expected a square \(K, K\) matrix, got shape \(2, 3\)"):
        as_square_matrix(np.zeros((2, 3)), "F")
    with pytest.raises(ShapeError, match=r"F: expected shape \(2, 2\)"):
        as_square_matrix(np.eye(3), "F", 2)


def test_check_symmetric_psd() -> None:
    check_symmetric_psd(np.array([[2.0, 1.0], [1.0, 2.0]]), "P")  # eigenvalues 1 and 3
    check_symmetric_psd(np.zeros((2, 2)), "P")
    with pytest.raises(ValidationError, match=r"P: expected a symmetric matrix"):
        check_symmetric_psd(np.array([[1.0, 0.1], [0.0, 1.0]]), "P")
    # eigenvalues of [[1, 2], [2, 1]] are 3 and -1
    with pytest.raises(ValidationError, match=r"smallest eigenvalue -1"):
        check_symmetric_psd(np.array([[1.0, 2.0], [2.0, 1.0]]), "P")
