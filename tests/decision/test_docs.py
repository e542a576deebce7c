"""Code in the docs that this package's findings touched runs as written and says what it computes."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from decision.pipeline import DemoConfig

ROOT = Path(__file__).resolve().parents[2]


def _python_block(path: Path, after: str) -> str:
    """The first ```python block after the heading ``after`` in ``path``."""
    text = path.read_text()
    m = re.search(re.escape(after) + r".*?```python\n(.*?)```", text, re.S)
    assert m, f"no python block after {after!r} in {path}"
    return m.group(1)


def test_kalman_api_block_runs_as_written():
    # docs/concepts/kalman.md's API sketch used Gaussian, x0, P0, z, mean, cov, dt, Z, has_det and
    # mask without defining them (NameError: Gaussian).
    block = _python_block(ROOT / "docs" / "concepts" / "kalman.md", "## API")
    ns: dict[str, object] = {}
    exec(compile(block, "docs/concepts/kalman.md", "exec"), ns)  # noqa: S102 - the docs are ours
    assert np.shape(ns["cost"]) == (3, 2)  # (N, M) gating matrix for 3 tracks and 2 detections
    assert np.shape(ns["x"]) == (3, 4) and np.allclose(np.sum(ns["mode_probs"], axis=-1), 1.0)


def test_readme_planner_example_prints_what_it_measures(monkeypatch, capsys):
    # The README prints "cost 0.9 m ahead ..., 0.9 m behind ...": the query points must be 0.9 m
    # ahead of and behind the chair's tracked position along its heading (+x).
    from decision.planning import KeepOutCostmap

    text = (ROOT / "README.md").read_text()
    block = _python_block(ROOT / "README.md", "## In a planner")
    queried = []
    real = KeepOutCostmap.cost_at

    def spy(self, tracks, points):
        tracks = list(tracks)
        queried.append(([t.position.copy() for t in tracks], np.asarray(points, dtype=float)))
        return real(self, tracks, points)

    monkeypatch.setattr(KeepOutCostmap, "cost_at", spy)
    exec(compile(block, "README.md", "exec"), {})  # noqa: S102 - the README is ours
    out = capsys.readouterr().out
    said = [float(d) for d in re.findall(r"([0-9.]+) m (?:ahead|behind)", out)]
    ((position,), points) = queried[0]
    np.testing.assert_allclose(points[:, 0] - position[0], [said[0], -said[1]], atol=1e-12)
    np.testing.assert_allclose(points[:, 1], position[1], atol=1e-12)
    # ... and `make demo` runs DemoConfig's scenario, which the README names.
    demo = re.search(r"`make demo` simulates (.*?)\. See", text, re.S).group(1)
    assert DemoConfig().scenario in demo and "hospital corridor" not in demo
