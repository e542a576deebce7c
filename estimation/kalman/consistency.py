r"""Filter-consistency statistics: NIS and NEES (vectorised).

For a consistent filter both are chi-square distributed: NIS with ``m``
degrees of freedom (measurement dimension), NEES with ``d`` (state dimension),

.. math::
    \epsilon_\nu = \nu^\top S^{-1} \nu \sim \chi^2_m, \qquad
    \epsilon_x = (x - \hat x)^\top P^{-1} (x - \hat x) \sim \chi^2_d .
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import as_finite_array, check_symmetric_psd, real_array
from estimation.errors import ShapeError, ValidationError

__all__ = ["nis", "nees"]

Array = NDArray[np.float64]


def _check_positive_definite(A: Array, name: str) -> None:
    """Every ``A[...]`` is symmetric positive definite (a Cholesky factor exists)."""
    check_symmetric_psd(A, name)  # names a non-symmetric or indefinite matrix
    try:
        np.linalg.cholesky(A)
    except np.linalg.LinAlgError as exc:
        raise ValidationError(
            f"{name}: expected invertible (positive-definite) covariance matrices, got a singular one"
        ) from exc


def _quadratic(v: ArrayLike, M: ArrayLike, vname: str, mname: str) -> Array:
    x = as_finite_array(real_array(v, vname), vname)
    A = as_finite_array(real_array(M, mname), mname)
    if x.ndim < 1:
        raise ShapeError(f"{vname}: expected shape (..., k), got {x.shape}")
    k = x.shape[-1]
    if A.shape != (*x.shape, k):
        raise ShapeError(f"{mname}: expected shape {(*x.shape, k)} matching {vname}, got {A.shape}")
    _check_positive_definite(A, mname)
    try:
        sol = np.linalg.solve(A, x[..., None])[..., 0]
    except np.linalg.LinAlgError as exc:
        raise ValidationError(f"{mname}: expected invertible covariance matrices") from exc
    return np.einsum("...i,...i->...", x, sol)


def nis(nu: ArrayLike, S: ArrayLike) -> Array:
    r"""Normalised innovation squared :math:`\nu^\top S^{-1} \nu`.

    Parameters
    ----------
    nu : array_like, shape (..., m)
        Innovations.
    S : array_like, shape (..., m, m)
        Innovation covariances, symmetric positive definite.

    Returns
    -------
    ndarray, shape (...)
        A 0-d array for a single innovation.

    Raises
    ------
    ShapeError
        If ``S`` is not ``(..., m, m)`` matching ``nu``.
    NonFiniteError
        For NaN/inf entries.
    ValidationError
        If an ``S`` is not symmetric positive definite (a non-PSD matrix would give
        a negative statistic, a singular one has no inverse).
    """
    return _quadratic(nu, S, "nu", "S")


def nees(err: ArrayLike, P: ArrayLike) -> Array:
    r"""Normalised estimation error squared :math:`e^\top P^{-1} e`, ``e = x_true - x_hat``.

    Parameters
    ----------
    err : array_like, shape (..., d)
        Estimation errors.
    P : array_like, shape (..., d, d)
        Estimated covariances, symmetric positive definite.

    Returns
    -------
    ndarray, shape (...)
        Non-negative.

    Raises
    ------
    ShapeError
        If ``P`` is not ``(..., d, d)`` matching ``err``.
    NonFiniteError
        For NaN/inf entries.
    ValidationError
        If a ``P`` is not symmetric positive definite (a non-PSD matrix would give
        a negative NEES, a singular one has no inverse).
    """
    return _quadratic(err, P, "err", "P")
