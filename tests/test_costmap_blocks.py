"""KeepOutCostmap evaluates the cells in blocks: the same numbers as the formula, bounded memory."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

import decision.planning as planning
from decision.planning import GridSpec, KeepOutCostmap, KeepOutShape, TrackView

CENTRES = np.linspace(-np.pi, np.pi, 72, endpoint=False) + np.pi / 72


def _views() -> list[TrackView]:
    rng = np.random.default_rng(4)
    views = []
    for i in range(3):
        p = np.ones(72) if i == 0 else rng.uniform(0.5, 1.5, 72)
        views.append(TrackView(i, "trolley", rng.uniform(-2, 2, 2), np.zeros(2),
                               np.diag([0.04, 0.03, 0.1, 0.1]), p / p.sum(), CENTRES, 0.9))
    return views


def _by_hand(views: list[TrackView], q: np.ndarray, shape: KeepOutShape) -> np.ndarray:
    """The module docstring's cost, one cell and one heading at a time:
    ``1 - prod_j (1 - e_j sum_h p_h exp(-(u^2 / (s_u^2 + sigma^2) + v^2 / (s_v^2 + sigma^2)) / 2))``."""
    free = np.ones(len(q))
    for tv in views:
        s2 = np.linalg.eigvalsh(tv.cov[:2, :2]).max()
        assert tv.heading_probs is not None
        for k, (x, y) in enumerate(q):
            dx, dy = x - tv.position[0], y - tv.position[1]
            total = 0.0
            for h, p in zip(CENTRES, tv.heading_probs, strict=True):
                u = dx * np.cos(h) + dy * np.sin(h)
                v = -dx * np.sin(h) + dy * np.cos(h)
                su2 = (shape.front**2 if u >= 0 else shape.rear**2) + s2
                total += p * np.exp(-0.5 * (u * u / su2 + v * v / (shape.side**2 + s2)))
            free[k] *= 1.0 - tv.existence * total
    return 1.0 - free


def test_blocks_give_the_formula_across_block_edges(monkeypatch: pytest.MonkeyPatch) -> None:
    """Blocks of 7 cells (504 elements / 72 headings) over 60 cells: every block edge is crossed."""
    monkeypatch.setattr(planning, "_BLOCK_ELEMENTS", 504, raising=False)
    shape = KeepOutShape(front=0.8, rear=0.3, side=0.4)
    spec = GridSpec((-3.0, -3.0), (6, 10), 0.6)
    views = _views()
    got = KeepOutCostmap(default_shape=shape).grid(views, spec)
    q = spec.cell_centres().reshape(-1, 2)
    np.testing.assert_allclose(got.ravel(), _by_hand(views, q, shape), rtol=1e-12, atol=1e-15)


def test_a_large_grid_against_flat_headings_holds_bounded_memory() -> None:
    """250 x 250 cells against three 72-bin beliefs: (cells, headings) float64 temporaries of
    62500 x 72 are 36 MB each, and evaluated at once they peaked at about 180 MB."""
    spec = GridSpec((-5.0, -5.0), (250, 250), 0.04)
    tracemalloc.start()
    try:
        KeepOutCostmap().grid(_views(), spec)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 80e6, f"peak {peak / 1e6:.0f} MB"
