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

from estimation._validation import as_finite_array
from estimation.errors import ShapeError, ValidationError

__all__ = ["nis", "nees"]

Array = NDArray[np.float64]


def _quadratic(v: ArrayLike, M: ArrayLike, vname: str, mname: str) -> Array:
    x = as_finite_array(v, vname)
    A = as_finite_array(M, mname)
    if x.ndim < 1:
        raise ShapeError(f"{vname}: expected shape (..., k), got {x.shape}")
    k = x.shape[-1]
    if A.shape != (*x.shape, k):
        raise ShapeError(f"{mname}: expected shape {(*x.shape, k)} matching {vname}, got {A.shape}")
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
        Innovation covariances.

    Returns
    -------
    ndarray, shape (...)
        A 0-d array for a single innovation.
    """
    return _quadratic(nu, S, "nu", "S")


def nees(err: ArrayLike, P: ArrayLike) -> Array:
    r"""Normalised estimation error squared :math:`e^\top P^{-1} e`, ``e = x_true - x_hat``.

    Parameters
    ----------
    err : array_like, shape (..., d)
        Estimation errors.
    P : array_like, shape (..., d, d)
        Estimated covariances.

    Returns
    -------
    ndarray, shape (...)
    """
    return _quadratic(err, P, "err", "P")
