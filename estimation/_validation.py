"""Array checks shared by every public constructor (internal)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation.errors import NonFiniteError, ShapeError, ValidationError

__all__ = ["as_array", "as_finite_array", "as_square_matrix", "check_symmetric_psd", "real_array",
           "real_scalar", "check_int", "is_finite_real", "unwrap_0d"]


def _shape_text(shape: Sequence[int | None]) -> str:
    inner = ", ".join("N" if s is None else str(s) for s in shape)
    return f"({inner},)" if len(shape) == 1 else f"({inner})"


def as_array(
    value: ArrayLike, name: str, shape: Sequence[int | None] | None = None, dtype: type = float
) -> NDArray[np.float64]:
    """Convert ``value`` to an array of ``dtype`` and check its shape.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        Field name used in error messages.
    shape : sequence of int or None, optional
        Expected shape; ``None`` entries match any length.
    """
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and dtype is float:
        arr = value  # what np.asarray(value, dtype=float) returns, without its call
    else:
        arr = _convert(value, name, dtype)
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            s is None or s == a for s, a in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            raise ShapeError(f"{name}: expected shape {_shape_text(shape)}, got {arr.shape}")
    return arr


_FLOAT64 = np.dtype(np.float64)


def _convert(value: ArrayLike, name: str, dtype: type) -> NDArray[np.float64]:
    """:func:`as_array`'s conversion: real numbers of ``dtype``, or :class:`ValidationError`."""
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
        # Complex numbers would lose their imaginary part and strings be parsed: refuse both.
        if raw.dtype.kind in "cUS":
            kind = "complex numbers" if raw.dtype.kind == "c" else "strings"
            raise ValidationError(f"{name}: expected real numbers, got {kind}")
        arr: NDArray[np.float64] = np.asarray(raw, dtype=dtype)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ValidationError):
            raise
        raise ValidationError(f"{name}: expected a numeric array, got {type(value).__name__}") from exc
    return arr


def as_finite_array(
    value: ArrayLike, name: str, shape: Sequence[int | None] | None = None
) -> NDArray[np.float64]:
    """Like :func:`as_array` and also reject NaN and infinity."""
    arr = as_array(value, name, shape)
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise NonFiniteError(f"{name}: expected finite values, got {bad} NaN/inf entries")
    return arr


def as_square_matrix(value: ArrayLike, name: str, n: int | None = None) -> NDArray[np.float64]:
    """A finite square matrix, ``(n, n)`` when ``n`` is given, else ``(K, K)`` for any ``K``."""
    arr = as_finite_array(value, name, (n, n) if n is not None else None)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ShapeError(f"{name}: expected a square (K, K) matrix, got shape {arr.shape}")
    return arr


def check_symmetric_psd(cov: NDArray[np.float64], name: str, atol: float = 1e-9) -> None:
    r"""Raise :class:`ValidationError` unless ``cov`` (..., d, d) is symmetric positive semi-definite.

    Symmetry is relative to each matrix's own size, :math:`|A - A^T| \le t\,s` with
    :math:`s = \max_{ij} |A_{ij}|` and :math:`t` = ``atol``. Definiteness allows round-off of
    :math:`\epsilon = 10^4\,\mathrm{ulp}(1)\,s` (about :math:`2\cdot10^{-12} s`) and is tested on the
    Jacobi-scaled :math:`B = D^{-1/2} (A + \epsilon I) D^{-1/2}`, :math:`D` the diagonal of
    :math:`A + \epsilon I`: :math:`\lambda_{\min}(B) \ge -t \max(1, \max_{ij}|B_{ij}|)`, and every
    :math:`A_{ii} \ge -\epsilon`. So round-off passes at any scale, also on a state of zero variance,
    while a negative variance beside large ones is refused (a velocity variance of :math:`-10^{-4}`
    beside positions of :math:`10^6` passed the unscaled test, and an absolute floor of 1 let
    :math:`-5\cdot10^{-10}` in a matrix of :math:`10^{-8}` through). A negative diagonal entry is
    named as such.

    Parameters
    ----------
    cov : ndarray, shape (..., d, d)
        Finite matrices.
    name : str
        Field name for the message.
    atol : float
        Relative tolerance :math:`t`.

    Raises
    ------
    ValidationError
        For a matrix that is not symmetric, has a negative variance, or is indefinite.
    """
    if cov.size == 0:
        return
    scale = np.max(np.abs(cov), axis=(-2, -1), keepdims=True)
    if not np.all(np.abs(cov - np.swapaxes(cov, -1, -2)) <= atol * scale):
        raise ValidationError(f"{name}: expected a symmetric matrix")
    diag = np.diagonal(cov, axis1=-2, axis2=-1)
    # Round-off of a computed covariance (E[xx^T] - mu mu^T, a Kalman update) reaches a few
    # thousand ulps of its largest entry, also on a state of zero variance: that much is allowed
    # below zero, nothing more (-1e-4 beside 1e6 is 1e-10 of the scale, 450 000 ulps).
    slack = _ROUNDOFF_ULPS * np.finfo(float).eps * scale  # (..., 1, 1)
    if np.any(diag < -slack[..., 0]):
        i = np.unravel_index(int(np.argmin(diag + slack[..., 0])), diag.shape)
        raise ValidationError(
            f"{name}: expected a positive semi-definite matrix, got the negative variance "
            f"{float(diag[i]):.3g} at [{i[-1]}, {i[-1]}]"
        )
    lifted = cov + slack * np.eye(cov.shape[-1])
    d = np.sqrt(np.maximum(np.diagonal(lifted, axis1=-2, axis2=-1), np.finfo(float).tiny))
    b = lifted / (d[..., :, None] * d[..., None, :])
    eig = np.linalg.eigvalsh(b)
    tol = atol * np.maximum(1.0, np.max(np.abs(b), axis=(-2, -1)))
    if np.any(eig < -tol[..., None]):
        lam = np.linalg.eigvalsh(cov)
        raise ValidationError(
            f"{name}: expected a positive semi-definite matrix, smallest eigenvalue {lam.min():.3g}"
        )


_ROUNDOFF_ULPS = 1e4
"""Round-off, in units of the largest entry's ulp, that :func:`check_symmetric_psd` allows below
zero (about 2e-12 of the matrix's scale)."""


def _numpy_dtype(dtype: Any) -> np.dtype[Any] | None:
    """``dtype`` as a numpy dtype: numpy's own, a torch dtype by its name (``torch.float32``
    -> float32), None for anything else (unknown: float64's tolerance)."""
    if dtype is None:
        return None
    try:
        return np.dtype(dtype)
    except TypeError:
        try:
            return np.dtype(str(dtype).rpartition(".")[2])
        except TypeError:
            return None


def sum_tolerance(dtype: Any, n: int) -> tuple[float, bool]:
    r"""How far ``n`` probabilities of ``dtype`` may sum from one, and whether ``dtype`` is a
    low-precision float (its vectors are then renormalised in float64 after the check).

    float64 (or unknown) input: :math:`10^{-9} n`. float32 / float16, good to a few ulps: 8 ulps
    per entry (9 of 10 float32 softmax vectors failed the float64 tolerance). At most
    :math:`10^{-2}` in all: float16's 8 ulps times 72 states let a row summing to 1.5 pass.

    Parameters
    ----------
    dtype : numpy dtype, torch dtype or None
        The caller's dtype, before any conversion (a torch tensor's by its name).
    n : int
        Entries per vector.

    Returns
    -------
    (float, bool)
        The tolerance on :math:`|\sum p - 1|`, and whether the dtype is low precision.
    """
    dt = _numpy_dtype(dtype)
    low = dt is not None and np.issubdtype(dt, np.floating) and dt.itemsize < 8
    per_entry = 8.0 * float(np.finfo(dt).eps) if low else 1e-9
    return min(per_entry * max(1, n), 1e-2), low


def real_array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """``value`` as a float array; text, complex numbers and other non-numbers are rejected.

    Internal helper shared by the belief, Kalman and discrete models: numpy's
    ``asarray(value, dtype=float)`` silently turns ``"0.5"`` into ``0.5`` and
    drops imaginary parts, where the library's inputs must be real numbers.
    Numbers in object arrays (e.g. :class:`fractions.Fraction`) are converted.

    Parameters
    ----------
    value : array_like
        The input, of any shape.
    name : str
        Field name used in error messages.

    Returns
    -------
    ndarray of float64
        ``value`` itself when it already is a float64 array, else a converted copy.

    Raises
    ------
    ShapeError
        For ragged nested sequences.
    ValidationError
        For text, complex, ``None`` or other non-real entries, and for numbers too large for a
        float (a Python ``10**400``).
    """
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        return value
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise ShapeError(f"{name}: expected a rectangular array of real numbers ({exc})") from exc
    kind = arr.dtype.kind
    if kind in "fiub":
        return arr.astype(np.float64, copy=False)
    if kind == "O" and all(isinstance(v, numbers.Real) for v in arr.flat):
        try:
            return arr.astype(np.float64)
        except OverflowError as exc:  # a Python int or Fraction beyond float64 (10**400)
            raise ValidationError(f"{name}: expected real numbers within float64's range (about 1.8e308), "
                                  f"got one too large for a float") from exc
    if kind == "O":
        bad = next(v for v in arr.flat if not isinstance(v, numbers.Real))
        what = type(bad).__name__
    else:
        what = {"U": "str", "S": "bytes", "c": "complex"}.get(kind, str(arr.dtype))
    raise ValidationError(f"{name}: expected a numeric array of real numbers, got {what} entries")


def unwrap_0d(value: object) -> object:
    """A 0-d real array as its numpy scalar (``np.array(0.8)`` -> ``np.float64(0.8)``, what
    ``np.load`` of a saved scalar gives), so that a check of ``numbers.Real`` takes it as
    :func:`real_scalar` does; anything else (a bool array among them) as it is."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu":
        return value[()]
    return value


def is_finite_real(value: object) -> bool:
    """Whether ``value`` is a finite real number: an int or float (numpy's too), not a bool, not
    text, not NaN or inf (an int too large for a float, 10**400, is not finite)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def is_library_model(model: object) -> bool:
    """Whether ``model`` is one of this package's classes, whose matrices are checked when
    built; a user's own model's matrices are checked whenever they are computed."""
    return type(model).__module__.startswith("estimation.")


def as_generator(rng: object, name: str = "rng") -> np.random.Generator:
    """``rng`` as a numpy Generator: a Generator itself, an int seed (numpy's too), or what
    ``numpy.random.default_rng`` also takes, a ``SeedSequence`` (``SeedSequence.spawn``'s
    children) or a ``BitGenerator`` (whose state the Generator then shares).

    Raises
    ------
    ValidationError
        For anything else (a bool, a float, text).
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, np.random.SeedSequence | np.random.BitGenerator):
        return np.random.default_rng(rng)
    if isinstance(rng, bool) or not isinstance(rng, numbers.Integral):
        raise ValidationError(f"{name}: expected a numpy Generator, SeedSequence, BitGenerator or an int "
                              f"seed, got {rng!r}")
    return np.random.default_rng(int(rng))


def real_scalar(value: object, name: str) -> float:
    """``value`` as a Python float; text, ``None``, bools and complex numbers are rejected.

    Internal helper (see :func:`real_array`); 0-d numeric arrays are accepted.

    Raises
    ------
    ValidationError
        If ``value`` is not a real number, or is one too large for a float (``10**400``).
    """
    if isinstance(value, float):  # includes numpy.float64
        return float(value)
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError as exc:  # a Python int or Fraction beyond float64 (10**400)
            raise ValidationError(f"{name}: expected a real number within float64's range (about 1.8e308), "
                                  f"got one too large for a float ({type(value).__name__})") from exc
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu":
        return float(value)
    raise ValidationError(f"{name}: expected a real number, got {type(value).__name__} {value!r}")


def check_int(value: object, name: str, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer count or index: ``int``, a numpy integer or an integral float such as ``3.0``.

    Non-integral values (``2.7``), bools, strings and ``None`` raise
    :class:`ValidationError` instead of being truncated by ``int()``, as do values below
    ``minimum`` or above ``maximum`` (e.g. ``sys.maxsize`` for a ``deque(maxlen=)``). A 0-d
    array is read as its number (:func:`unwrap_0d`).
    """
    value = unwrap_0d(value)
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)
    if ok and not isinstance(value, numbers.Integral):
        f = float(value)  # type: ignore[arg-type]
        ok = f.is_integer()
    if not ok:
        bound = f" >= {minimum}" if minimum is not None else ""
        raise ValidationError(f"{name}: expected an integer{bound}, got {value!r}")
    out = int(value)  # type: ignore[call-overload]
    if minimum is not None and out < minimum:
        raise ValidationError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    if maximum is not None and out > maximum:
        bound = f" >= {minimum} and" if minimum is not None else ""
        raise ValidationError(f"{name}: expected an integer{bound} <= {maximum}, got {value!r}")
    return out
