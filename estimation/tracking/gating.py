r"""Gating: which detections may belong to which track.

A detection :math:`z_j` is inside the gate of track :math:`i` when its squared
Mahalanobis distance to the predicted measurement is below a chi-square quantile,

.. math::
    d^2_{ij} = (z_j - \hat z_i)^\top S_i^{-1} (z_j - \hat z_i) \le \chi^2_{m}(P_G),

with :math:`S_i = H P_i H^\top + R` the innovation covariance and :math:`P_G` the
gate probability. Pairs are kept in a sparse form (rows, cols, d2) so that
association scales to thousands of tracks: a KD-tree over the detections first
finds, for each track, the detections within the Euclidean radius that bounds
its ellipse (:math:`\sqrt{\lambda_{\max}(S_i)\,\gamma}`), and only those pairs get a
Mahalanobis distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.stats import chi2

from estimation._validation import as_finite_array
from estimation.errors import ValidationError

__all__ = ["GatedPairs", "chi2_threshold", "gate", "mahalanobis2_dense"]

_DENSE_LIMIT = 4096
"""Below this many track-detection pairs a dense computation beats the KD-tree."""


def chi2_threshold(probability: float, dim: int = 2) -> float:
    r"""Gate threshold :math:`\gamma = F^{-1}_{\chi^2_m}(P_G)`.

    Parameters
    ----------
    probability : float
        Gate probability :math:`P_G` in (0, 1).
    dim : int
        Measurement dimension :math:`m`.
    """
    if not 0.0 < probability < 1.0:
        raise ValidationError(f"gate_probability: expected a value in (0, 1), got {probability}")
    return float(chi2.ppf(probability, dim))


@dataclass(frozen=True)
class GatedPairs:
    """Sparse track-detection pairs inside the gate.

    Attributes
    ----------
    rows : ndarray of int, shape (P,)
        Track indices.
    cols : ndarray of int, shape (P,)
        Detection indices.
    d2 : ndarray, shape (P,)
        Squared Mahalanobis distances.
    log_det_s : ndarray, shape (N,)
        :math:`\\log|S_i|` of every track (for likelihood-based costs).
    n_tracks, n_detections : int
    """

    rows: NDArray[np.int64]
    cols: NDArray[np.int64]
    d2: NDArray[np.float64]
    log_det_s: NDArray[np.float64]
    n_tracks: int
    n_detections: int

    def __len__(self) -> int:
        return int(self.rows.size)


def mahalanobis2_dense(
    z_pred: NDArray[np.float64], s_inv: NDArray[np.float64], z: NDArray[np.float64]
) -> NDArray[np.float64]:
    r"""All-pairs :math:`d^2_{ij} = \nu_{ij}^\top S_i^{-1}\nu_{ij}`, :math:`\nu_{ij} = z_j - \hat z_i`.

    Shapes: ``z_pred`` (N, m), ``s_inv`` (N, m, m), ``z`` (M, m) -> (N, M).
    """
    nu = z[None, :, :] - z_pred[:, None, :]
    return np.einsum("nmi,nij,nmj->nm", nu, s_inv, nu)


def gate(
    z_pred: ArrayLike,
    s: ArrayLike,
    z: ArrayLike,
    threshold: float,
    use_kdtree: bool | None = None,
) -> GatedPairs:
    r"""Pairs of tracks and detections with :math:`d^2_{ij} \le \gamma`.

    Parameters
    ----------
    z_pred : array_like, shape (N, m)
        Predicted measurements :math:`\hat z_i = H \hat x_i`.
    s : array_like, shape (N, m, m)
        Innovation covariances :math:`S_i`.
    z : array_like, shape (M, m)
        Detections.
    threshold : float
        :math:`\gamma`, e.g. from :func:`chi2_threshold`.
    use_kdtree : bool, optional
        Force (True) or forbid (False) KD-tree pre-gating; by default it is used
        when :math:`N M` exceeds a few thousand.

    Returns
    -------
    GatedPairs
    """
    zp = as_finite_array(z_pred, "z_pred", (None, None))
    n, m = zp.shape
    ss = as_finite_array(s, "S", (n, m, m))
    zz = np.asarray(z, dtype=float)
    if zz.size == 0:
        zz = zz.reshape(0, m)
    zz = as_finite_array(zz, "z", (None, m))
    if not threshold > 0:
        raise ValidationError(f"threshold: expected a gate threshold > 0, got {threshold}")
    empty_i = np.zeros(0, dtype=np.int64)
    if n == 0:
        return GatedPairs(empty_i, empty_i, np.zeros(0), np.zeros(0), 0, len(zz))
    if m == 2:
        # Closed forms for 2x2: a batched LAPACK call costs more than the arithmetic.
        a, b, d = ss[:, 0, 0], ss[:, 0, 1], ss[:, 1, 1]
        det = a * d - b * b
        if not np.all(det > 0):
            raise ValidationError("S: expected positive-definite innovation covariances")
        log_det = np.log(det)
        s_inv = np.empty_like(ss)
        s_inv[:, 0, 0], s_inv[:, 1, 1] = d / det, a / det
        s_inv[:, 0, 1] = s_inv[:, 1, 0] = -b / det
        lam_max = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    else:
        chol = np.linalg.cholesky(ss)
        log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        s_inv = np.asarray(np.linalg.inv(ss), dtype=np.float64)
        lam_max = np.asarray(np.linalg.eigvalsh(ss)[:, -1], dtype=np.float64)
    if len(zz) == 0:
        return GatedPairs(empty_i, empty_i, np.zeros(0), log_det, n, 0)
    if use_kdtree is None:
        use_kdtree = n * len(zz) > _DENSE_LIMIT
    if not use_kdtree:
        if m == 2:
            nx = zz[None, :, 0] - zp[:, None, 0]
            ny = zz[None, :, 1] - zp[:, None, 1]
            d2 = (s_inv[:, 0, 0, None] * nx * nx + 2.0 * s_inv[:, 0, 1, None] * nx * ny
                  + s_inv[:, 1, 1, None] * ny * ny)
        else:
            d2 = mahalanobis2_dense(zp, s_inv, zz)
        rows, cols = np.nonzero(d2 <= threshold)
        return GatedPairs(
            rows.astype(np.int64), cols.astype(np.int64), d2[rows, cols], log_det, n, len(zz)
        )
    # The gate ellipse lies inside the ball of radius sqrt(lambda_max * gamma).
    radius = np.sqrt(lam_max * threshold)
    tree = cKDTree(zz)
    rows, cols = _ball_pairs(tree, zp, radius, len(zz))
    nu = zz[cols] - zp[rows]
    si = s_inv[rows]
    if m == 2:
        d2 = (si[:, 0, 0] * nu[:, 0] ** 2 + 2.0 * si[:, 0, 1] * nu[:, 0] * nu[:, 1]
              + si[:, 1, 1] * nu[:, 1] ** 2)
    else:
        d2 = np.einsum("pi,pij,pj->p", nu, si, nu)
    keep = d2 <= threshold
    return GatedPairs(rows[keep], cols[keep], d2[keep], log_det, n, len(zz))



_K_NEAREST = 8
"""Neighbours fetched per track by the vectorised query before falling back to ball lists."""


def _ball_pairs(
    tree: cKDTree, centres: NDArray[np.float64], radius: NDArray[np.float64], m: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """All (track, detection) pairs closer than each track's radius.

    A k-nearest query returns arrays (no Python lists); only tracks whose k-th
    neighbour is still inside their radius (so there may be more) are re-queried
    with a ball query.
    """
    k = min(_K_NEAREST, m)
    dist, idx = tree.query(centres, k=k, distance_upper_bound=float(radius.max()))
    dist, idx = dist.reshape(len(centres), k), idx.reshape(len(centres), k)
    inside = dist <= radius[:, None]
    rows, slot = np.nonzero(inside)
    cols = idx[rows, slot].astype(np.int64)
    rows = rows.astype(np.int64)
    full = np.flatnonzero(inside[:, -1]) if k < m else np.zeros(0, dtype=np.int64)
    if full.size:
        keep = ~np.isin(rows, full)
        extra = tree.query_ball_point(centres[full], radius[full])
        er = np.repeat(full, [len(e) for e in extra]).astype(np.int64)
        ec = np.fromiter((j for e in extra for j in e), dtype=np.int64, count=er.size)
        rows = np.concatenate([rows[keep], er])
        cols = np.concatenate([cols[keep], ec])
    return rows, cols
