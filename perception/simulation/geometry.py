r"""World primitives and vectorised 2D ray casting.

The whole world at one instant is two arrays: segments ``(S, 4)`` rows
``(x_1, y_1, x_2, y_2)`` and circles ``(C, 3)`` rows ``(c_x, c_y, r)``, each
with a pass-through probability (the chance a ray crosses the primitive
without a return, used for the spokes of a manual wheelchair's wheels) and the
id of the object it belongs to. :func:`cast_rays` intersects every beam with
every primitive at once.

A beam from origin :math:`o` in direction :math:`d = (\cos\theta, \sin\theta)`
meets the segment :math:`p + u\,e`, :math:`e = q - p`, :math:`u \in [0, 1]`, at

.. math:: t = \frac{(p - o) \times e}{d \times e}, \qquad
          u = \frac{(p - o) \times d}{d \times e},

with :math:`a \times b = a_x b_y - a_y b_x`, and the circle
:math:`\|x - c\| = r` at its entry point

.. math:: t = b - \sqrt{b^2 - \|c - o\|^2 + r^2}, \qquad b = d \cdot (c - o).

The range of the beam is the smallest :math:`t > 0` over all primitives that
the ray does not pass through.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from estimation._validation import as_array, as_finite_array
from estimation.errors import ShapeError, ValidationError

__all__ = [
    "Primitives",
    "cast_rays",
    "polygon_segments",
    "point_in_polygon",
    "check_polygon",
    "transform_points",
]

_EPS = 1e-9


def transform_points(points: ArrayLike, pose: ArrayLike) -> NDArray[np.float64]:
    r"""Local points to the world: :math:`x_w = R(\psi)\,x_l + (x, y)`.

    Parameters
    ----------
    points : array_like, shape (n, 2)
    pose : array_like, shape (3,)
        ``(x, y, psi)``.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    x, y, psi = np.asarray(pose, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    return np.column_stack((c * p[:, 0] - s * p[:, 1] + x, s * p[:, 0] + c * p[:, 1] + y))


def check_polygon(vertices: ArrayLike, name: str = "polygon") -> NDArray[np.float64]:
    """Validate a simple polygon ``(k, 2)``, ``k >= 3``, finite, with non-zero area.

    Raises
    ------
    ShapeError, NonFiniteError, ValidationError
    """
    v = as_finite_array(vertices, name)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ShapeError(f"{name}: expected shape (k, 2) with k >= 3 vertices, got {v.shape}")
    x, y = v[:, 0], v[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    if area < 1e-8:
        raise ValidationError(f"{name}: degenerate polygon, area {area:.3g} m^2; expected > 0")
    return v


def polygon_segments(vertices: ArrayLike, closed: bool = True) -> NDArray[np.float64]:
    """Edges of a polyline or closed polygon as segments, shape (k or k-1, 4)."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    w = np.vstack((v, v[:1])) if closed else v
    return np.hstack((w[:-1], w[1:]))


def point_in_polygon(points: ArrayLike, vertices: ArrayLike) -> NDArray[np.bool_]:
    """Even-odd rule test of points ``(n, 2)`` against a polygon ``(k, 2)``; shape (n,)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    x1, y1 = v[:, 0], v[:, 1]
    x2, y2 = np.roll(x1, -1), np.roll(y1, -1)
    px, py = p[:, 0:1], p[:, 1:2]
    straddle = (y1 > py) != (y2 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xcross = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
    return np.asarray(np.count_nonzero(straddle & (px < xcross), axis=1) % 2 == 1)


@dataclass(frozen=True, eq=False)
class Primitives:
    """Segments and circles of a world or an object, with pass-through and owners.

    Parameters
    ----------
    segments : array_like, shape (S, 4)
        Rows ``(x1, y1, x2, y2)``; zero-length segments are refused.
    circles : array_like, shape (C, 3)
        Rows ``(cx, cy, r)`` with ``r > 0``.
    seg_pass, circ_pass : array_like, shape (S,) / (C,), optional
        Probability in [0, 1] that a ray crosses the primitive (default 0: solid).
    seg_owner, circ_owner : array_like of int, shape (S,) / (C,), optional
        Object id of each primitive (default -1).

    Raises
    ------
    ShapeError, NonFiniteError, ValidationError
    """

    segments: NDArray[np.float64]
    circles: NDArray[np.float64]
    seg_pass: NDArray[np.float64] | None = None
    circ_pass: NDArray[np.float64] | None = None
    seg_owner: NDArray[np.int64] | None = None
    circ_owner: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        seg = as_finite_array(np.asarray(self.segments, dtype=float).reshape(-1, 4)
                              if np.size(self.segments) == 0 else self.segments, "segments",
                              (None, 4))
        circ = as_finite_array(np.asarray(self.circles, dtype=float).reshape(-1, 3)
                               if np.size(self.circles) == 0 else self.circles, "circles",
                               (None, 3))
        length = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
        if np.any(length < 1e-9):
            i = int(np.flatnonzero(length < 1e-9)[0])
            raise ValidationError(f"segments[{i}]: degenerate segment of zero length")
        if np.any(circ[:, 2] <= 0):
            i = int(np.flatnonzero(circ[:, 2] <= 0)[0])
            raise ValidationError(f"circles[{i}]: expected a radius > 0, got {circ[i, 2]}")
        object.__setattr__(self, "segments", seg)
        object.__setattr__(self, "circles", circ)
        for name, n in (("seg_pass", len(seg)), ("circ_pass", len(circ))):
            v = getattr(self, name)
            v = np.zeros(n) if v is None else as_finite_array(v, name, (n,))
            if np.any((v < 0) | (v > 1)):
                raise ValidationError(f"{name}: expected probabilities in [0, 1]")
            object.__setattr__(self, name, v)
        for name, n in (("seg_owner", len(seg)), ("circ_owner", len(circ))):
            v = getattr(self, name)
            v = np.full(n, -1, dtype=np.int64) if v is None else np.asarray(v, dtype=np.int64)
            if v.shape != (n,):
                raise ShapeError(f"{name}: expected shape ({n},), got {v.shape}")
            object.__setattr__(self, name, v)

    @staticmethod
    def concat(parts: Sequence[Primitives]) -> Primitives:
        """All primitives of ``parts`` in one :class:`Primitives`."""
        if not parts:
            return Primitives(np.zeros((0, 4)), np.zeros((0, 3)))
        return Primitives(
            np.vstack([p.segments for p in parts]),
            np.vstack([p.circles for p in parts]),
            np.concatenate([p.seg_pass for p in parts]),  # type: ignore[misc]
            np.concatenate([p.circ_pass for p in parts]),  # type: ignore[misc]
            np.concatenate([p.seg_owner for p in parts]),  # type: ignore[misc]
            np.concatenate([p.circ_owner for p in parts]),  # type: ignore[misc]
        )


@overload
def cast_rays(
    origin: ArrayLike, angles: ArrayLike, world: Primitives,
    rng: np.random.Generator | None = ..., with_primitive: Literal[False] = ...,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]: ...


@overload
def cast_rays(
    origin: ArrayLike, angles: ArrayLike, world: Primitives,
    rng: np.random.Generator | None, with_primitive: Literal[True],
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]: ...


def cast_rays(
    origin: ArrayLike,
    angles: ArrayLike,
    world: Primitives,
    rng: np.random.Generator | None = None,
    with_primitive: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.int64]] | tuple[
        NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    r"""True range of every beam against every primitive, all at once.

    Parameters
    ----------
    origin : array_like, shape (2,)
        Sensor position in the world.
    angles : array_like, shape (B,)
        World-frame beam directions (sensor yaw plus beam angle), radians.
    world : Primitives
    rng : numpy.random.Generator, optional
        Draws the pass-through of primitives with ``pass > 0``; without it
        every primitive is solid.
    with_primitive : bool
        Also return the index of the primitive each beam hit.

    Returns
    -------
    ranges : ndarray, shape (B,)
        Smallest positive :math:`t` (see the module docstring), ``inf`` where none.
    owner : ndarray of int, shape (B,)
        Object id of the primitive hit, ``-1`` where none.
    primitive : ndarray of int, shape (B,)
        Only with ``with_primitive``: index of the primitive hit, segments
        ``0..S-1`` then circles ``S..S+C-1``; ``-1`` where none.

    Raises
    ------
    ValidationError
        If the origin is inside a circle (the scanner inside an object).
    """
    o = as_finite_array(origin, "origin", (2,))
    a = as_finite_array(angles, "angles", (None,))
    dx, dy = np.cos(a)[:, None], np.sin(a)[:, None]
    seg, circ = world.segments, world.circles
    best = np.full(a.size, np.inf)
    owner = np.full(a.size, -1, dtype=np.int64)
    prim = np.full(a.size, -1, dtype=np.int64)
    if len(seg):
        wx, wy = seg[:, 0] - o[0], seg[:, 1] - o[1]
        ex, ey = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
        denom = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / denom
            t = (wx * ey - wy * ex) * inv
            u = (wx * dy - wy * dx) * inv
        t[~((t > _EPS) & (u >= 0.0) & (u <= 1.0))] = np.inf
        _pass_through(t, world.seg_pass, rng)  # type: ignore[arg-type]
        k = np.argmin(t, axis=1)
        tk = t[np.arange(a.size), k]
        hit = tk < best
        best[hit] = tk[hit]
        owner[hit] = world.seg_owner[k[hit]]  # type: ignore[index]
        prim[hit] = k[hit]
    if len(circ):
        wx, wy, r = circ[:, 0] - o[0], circ[:, 1] - o[1], circ[:, 2]
        cc = wx * wx + wy * wy - r * r
        if np.any(cc < 0):
            i = int(np.flatnonzero(cc < 0)[0])
            raise ValidationError(
                f"origin: the scanner at ({o[0]:.3f}, {o[1]:.3f}) is inside circle {i} of object "
                f"{int(world.circ_owner[i])}; expected it outside every object"  # type: ignore[index]
            )
        b = dx * wx + dy * wy
        disc = b * b - cc
        with np.errstate(invalid="ignore"):
            t = b - np.sqrt(disc)
        t[~((disc >= 0.0) & (t > _EPS))] = np.inf
        _pass_through(t, world.circ_pass, rng)  # type: ignore[arg-type]
        k = np.argmin(t, axis=1)
        tk = t[np.arange(a.size), k]
        hit = tk < best
        best[hit] = tk[hit]
        owner[hit] = world.circ_owner[k[hit]]  # type: ignore[index]
        prim[hit] = len(seg) + k[hit]
    if with_primitive:
        return best, owner, prim
    return best, owner


def _pass_through(
    t: NDArray[np.float64], p: NDArray[np.float64], rng: np.random.Generator | None
) -> None:
    """Let rays cross see-through primitives (columns with ``p > 0``) at random, in place."""
    if rng is None:
        return
    cols = np.flatnonzero(p > 0)
    if cols.size == 0:
        return
    sub = t[:, cols]
    sub[rng.random(sub.shape) < p[cols]] = np.inf
    t[:, cols] = sub


def as_pose(value: ArrayLike, name: str = "pose") -> NDArray[np.float64]:
    """A finite pose ``(x, y, psi)``, shape (3,)."""
    return as_finite_array(value, name, (3,))


def as_points(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """Finite points, shape (n, 2)."""
    return as_finite_array(as_array(value, name), name, (None, 2))
