"""Probability-array checks shared by the discrete models (internal).

A model keeps every table twice when its entries are exact: a float copy for the
fast path and an object array of :class:`fractions.Fraction` for exact
arithmetic. Entries count as exact when every one is an ``int`` (numpy's integers too) or a
``Fraction`` (``bool`` and ``float`` do not).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import sum_tolerance
from estimation.beliefs import Categorical
from estimation.errors import (
    NegativeProbabilityError,
    NonFiniteError,
    NotStochasticError,
    ShapeError,
    ValidationError,
)

FloatArray = NDArray[np.float64]
ObjArray = NDArray[np.object_]

ExactArrayLike = ArrayLike | Sequence[Any]
"""What the models and filters take for a probability vector or table: any array_like, and
nested lists of :class:`fractions.Fraction` (which numpy's ``ArrayLike`` does not name, so mypy
refused the documented ``[[1, Fraction(4, 5)], [0, Fraction(1, 5)]]``)."""


def is_exact_scalar(x: object) -> bool:
    """True for ``int`` and ``Fraction`` (exact numbers), False for bool, float, numpy floats."""
    return isinstance(x, Fraction | int) and not isinstance(x, bool | np.bool_)


def to_arrays(value: ExactArrayLike, name: str) -> tuple[FloatArray, ObjArray | None]:
    """Return read-only ``(float copy, exact copy or None)`` of a numeric array, rejecting NaN/inf."""
    if isinstance(value, np.ndarray) and value.dtype.kind in "fiu":
        # no per-element object scan: numpy floats are never exact, numpy integers always are
        # (np.eye(2, dtype=int) made a float model, and an exact belief float, where the same
        # matrix as a list of ints, or a Categorical of numpy ints, stayed exact)
        arr = value.astype(float)
        if not np.isfinite(arr).all():
            raise NonFiniteError(f"{name}: expected finite values, got NaN or infinity")
        arr.setflags(write=False)
        exact_ints: ObjArray | None = None
        if value.dtype.kind in "iu" and value.size:
            exact_ints = np.vectorize(Fraction, otypes=[object])(value.astype(object))
            exact_ints.setflags(write=False)
        return arr, exact_ints
    try:
        raw = np.asarray(value, dtype=object)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise ShapeError(f"{name}: expected a rectangular numeric array ({exc})") from exc
    if any(isinstance(x, list | tuple | np.ndarray) for x in raw.flat):
        raise ShapeError(f"{name}: expected a rectangular numeric array, got rows of unequal length")
    bad = [x for x in raw.flat if not isinstance(x, numbers.Real)]
    if bad:  # numpy would turn "0.5" into 0.5 and fail on complex with a bare TypeError
        raise ValidationError(f"{name}: expected real numbers, got {type(bad[0]).__name__} entries")
    exact: ObjArray | None = None
    if raw.size and all(is_exact_scalar(x) for x in raw.flat):
        exact = np.vectorize(Fraction, otypes=[object])(raw)
        exact.setflags(write=False)
    try:
        arr = np.asarray(raw, dtype=float)
    except OverflowError as exc:  # an int or Fraction beyond float64 (10**400), as real_array says
        raise ValidationError(f"{name}: expected real numbers within float64's range (about 1.8e308), "
                              "got one too large for a float") from exc
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name}: expected numbers, got {raw.dtype} entries") from exc
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name}: expected finite values, got NaN or infinity in {arr.tolist()}")
    arr.setflags(write=False)
    return arr, exact


TINY = float(np.finfo(float).tiny)  # the smallest normal float, 2.2e-308


def log_exact(arr: FloatArray, exact: ObjArray | None) -> FloatArray:
    r"""``np.log(arr)`` (``-inf`` for 0), with the log of every entry that ``exact`` holds as a
    positive Fraction below the normal float range (``Fraction(1, 10**400)``, 0.0 as a float, or
    ``Fraction(1, 10**322)``, a subnormal 1.2 % off) taken from its integers,
    :math:`\ln a - \ln b`: the log-space filter read the first as impossible (``-inf``) where the
    exact filter gave its posterior."""
    with np.errstate(divide="ignore"):
        out = np.log(arr)
    if exact is not None:
        for idx in zip(*np.nonzero((arr < TINY) & np.asarray(exact > 0, dtype=bool)), strict=True):
            x = Fraction(exact[idx])
            out[idx] = math.log(x.numerator) - math.log(x.denominator)
    return out


def underflowed(prod: FloatArray, lik: FloatArray, pbar: FloatArray) -> Any:
    r"""Where a product :math:`L_i \bar p_i` of two non-zero factors fell below the normal float
    range (to 0, or to a subnormal of a few digits), over the last axis: a bool, or one per row.

    Its posterior :math:`L_i \bar p_i / \eta` may still be a normal float: ``L = (1e-200, 1e-100)``
    on the belief ``(1e-200, 1)`` gives :math:`10^{-400} / 10^{-100} = 10^{-300}`, which dividing
    the underflowed product set to 0, losing the state for good.
    """
    return np.any((prod < TINY) & (lik > 0) & (pbar > 0), axis=-1)


def normalise_columns(arr: FloatArray) -> FloatArray:
    r"""A read-only copy of a float matrix with every column divided by its sum.

    Column sums accepted within the tolerance (``1e-9 K``) are otherwise kept
    forever: :math:`\sum_i (Tp)_i = \sum_j s_j p_j` would drift by the column error
    :math:`s_j - 1` on every prediction. After the division each column sums
    to 1 within a few ulps; a column that already sums to exactly 1.0 is unchanged.
    """
    out = arr / arr.sum(axis=0, keepdims=True)
    out.setflags(write=False)
    return out


def check_nonnegative(arr: FloatArray, name: str) -> None:
    """Raise :class:`NegativeProbabilityError` if any entry is below zero."""
    if np.any(arr < 0):
        idx = tuple(int(i) for i in np.argwhere(arr < 0)[0])
        raise NegativeProbabilityError(
            f"{name}: expected probabilities >= 0, got {arr[idx]:.6g} at index {idx}"
        )


def low_precision_dtype(*values: object) -> Any:
    """The dtype of the first of ``values`` that is a float32 / float16 array (numpy's or torch's),
    else None: its columns are checked at its own precision (:func:`check_column_stochastic`)."""
    for v in values:
        dtype = getattr(v, "dtype", None)
        if dtype is not None and sum_tolerance(dtype, 1)[1]:
            return dtype
    return None


def check_column_stochastic(
    arr: FloatArray, exact: ObjArray | None, name: str, dtype: Any = None
) -> None:
    r"""Raise :class:`NotStochasticError` unless every column sums to one, :math:`\sum_i A_{ij} = 1`.

    Float columns may be off by ``1e-9 K``; those of a float32 / float16 source (``dtype``, the
    caller's array's before conversion) by 8 ulps of that type per entry, as a
    :class:`~estimation.beliefs.Categorical` of that type (a float32 ``[[0.9, 0.2], [0.1, 0.8]]``
    sums to 0.99999998 in float64 and was refused).
    """
    if exact is not None:
        sums = [sum(exact[:, j], Fraction(0)) for j in range(exact.shape[1])]
        bad = [j for j, s in enumerate(sums) if s != 1]
        if bad:
            j = bad[0]
            raise NotStochasticError(
                f"{name}: expected every column to sum to exactly 1 (column-stochastic, "
                f"A[i, j] = P(i | j)), column {j} sums to {sums[j]}"
            )
        return
    sums_f = arr.sum(axis=0)
    tol, _ = sum_tolerance(dtype, arr.shape[0])
    bad_f = np.flatnonzero(np.abs(sums_f - 1.0) > tol)
    if bad_f.size:
        j = int(bad_f[0])
        raise NotStochasticError(
            f"{name}: expected every column to sum to 1 (column-stochastic, A[i, j] = P(i | j)), "
            f"column {j} sums to {sums_f[j]:.12g}"
        )


def check_labels(
    labels: Sequence[str] | None, n: int, name: str, strict: bool = False
) -> tuple[str, ...] | None:
    """Normalise optional labels to a tuple of ``n`` unique strings.

    With ``strict`` (measurement labels, looked up by value later) a label that
    is not a ``str`` raises :class:`ValidationError` instead of being converted,
    so that ``likelihood(1)`` cannot miss a key stored as ``"1"``.
    """
    if labels is None:
        return None
    if isinstance(labels, str):  # a str is a sequence of letters: "FS" would be ('F', 'S')
        raise ValidationError(f"{name}: expected a sequence of {n} labels, got the string {labels!r} "
                              f"(for one name per letter, write {list(labels)!r})")
    if strict:
        bad = [s for s in labels if not isinstance(s, str)]
        if bad:
            raise ValidationError(
                f"{name}: expected str labels, got {type(bad[0]).__name__} {bad[0]!r} "
                f"(write it as {str(bad[0])!r})"
            )
    out = tuple(str(s) for s in labels)
    if len(out) != n:
        raise ShapeError(f"{name}: expected {n} labels, got {len(out)}")
    if len(set(out)) != len(out):
        raise ValidationError(f"{name}: expected unique names, got {out}")
    return out


def trusted_categorical(probs: NDArray[Any], labels: tuple[str, ...]) -> Categorical:
    """Wrap an already validated, freshly computed probability vector without re-checking it.

    The filters compute beliefs from validated inputs by operations that keep
    them stochastic, so the per-step constructor checks would only cost time.
    """
    probs.setflags(write=False)
    out = object.__new__(Categorical)
    object.__setattr__(out, "probs", probs)
    object.__setattr__(out, "labels", labels)
    return out


def fmt(x: object) -> str:
    """Format a probability for derivation tables: Fractions exactly, floats to 12 digits."""
    if isinstance(x, Fraction):
        return str(x)
    return f"{float(x):.12g}"  # type: ignore[arg-type]
