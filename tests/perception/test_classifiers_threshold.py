"""The shipped-threshold rule of perception.classifiers.train: per-scan F1 by hand, the choice among thresholds."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from estimation.errors import ValidationError
from perception.classifiers.train import choose_threshold, threshold_table


@dataclass
class _Det:
    position: np.ndarray


@dataclass
class _Obj:
    id: int
    cls: str
    x: float
    y: float


@dataclass
class _Scan:
    valid: np.ndarray


@dataclass
class _Frame:
    """One scan: the objects, which beams hit each, and the candidate detections with their scores."""

    objects: list[_Obj]
    beam_owner: np.ndarray
    scan: _Scan
    candidates: list[tuple[float, tuple[float, float]]] = field(default_factory=list)

    def to_sensor(self, xy: np.ndarray) -> np.ndarray:
        return np.asarray(xy, dtype=float)


@dataclass
class _Detector:
    """Reports the frame's candidates whose score reaches ``threshold`` (what threshold_table varies)."""

    frames: list[_Frame]
    threshold: float = 0.5

    def detect(self, scan: Any) -> list[_Det]:
        fr = next(f for f in self.frames if f.scan is scan)
        return [_Det(np.array(p)) for s, p in fr.candidates if s >= self.threshold]


def _frames() -> list[_Frame]:
    # Frame 1: chair A at (2, 0) seen by 4 beams, a person at (3, 1); candidates: A's cluster
    # (score 0.7, 0.1 m off), the person (0.45). Frame 2: chair B at (1, 1) seen by 2 beams only
    # (not visible: fewer than 3), chair C at (4, 0) by 3 beams; candidates: C (0.35), a wall
    # blob at (0, 3) (0.65).
    f1 = _Frame([_Obj(1, "wheelchair", 2.0, 0.0), _Obj(2, "person", 3.0, 1.0)],
                np.array([1, 1, 1, 1, 2, 2, 0]), _Scan(np.ones(7, dtype=bool)),
                [(0.7, (2.1, 0.0)), (0.45, (3.0, 1.0))])
    f2 = _Frame([_Obj(3, "wheelchair", 1.0, 1.0), _Obj(4, "wheelchair", 4.0, 0.0)],
                np.array([3, 3, 4, 4, 4, 0]), _Scan(np.ones(6, dtype=bool)),
                [(0.35, (4.0, 0.2)), (0.65, (0.0, 3.0))])
    return [f1, f2]


def test_threshold_table_counts_hits_and_false_detections_by_hand() -> None:
    frames = _frames()
    rows = threshold_table(_Detector(frames), frames, (0.3, 0.4, 0.5, 0.7))
    # Visible chair-scans V = 2 (A; C), B has 2 beams. At 0.3: all four reported; hits A, C (H = 2),
    # false: the person and the wall blob (F = 2): F1 = 2H / (H + V + F) = 4 / 6.
    # At 0.4: C lost (H = 1), F = 2: F1 = 2 / 5. At 0.5: the person gone, H = 1, F = 1: 2 / 4.
    # At 0.7: only A, H = 1, F = 0: 2 / 3.
    assert [r["threshold"] for r in rows] == [0.3, 0.4, 0.5, 0.7]
    assert [r["visible"] for r in rows] == [2, 2, 2, 2]
    assert [r["false"] for r in rows] == [2, 2, 1, 0]
    assert [r["detections"] for r in rows] == [4, 3, 2, 1]
    np.testing.assert_allclose([r["hit_rate"] for r in rows], [1.0, 0.5, 0.5, 0.5])
    np.testing.assert_allclose([r["f1"] for r in rows], [4 / 6, 2 / 5, 2 / 4, 2 / 3])


def test_choose_threshold_takes_the_best_f1_within_the_false_detection_cap() -> None:
    # The forest's own table on the CHOICE scenes (docs/detection_generalisation.md): with the
    # cap 79 of the models before it, 0.2 and 0.3 exceed it and 0.4 has the best F1 of the rest.
    forest = [{"threshold": 0.2, "f1": 0.829, "false": 362}, {"threshold": 0.3, "f1": 0.816, "false": 113},
              {"threshold": 0.4, "f1": 0.799, "false": 48}, {"threshold": 0.5, "f1": 0.795, "false": 41},
              {"threshold": 0.6, "f1": 0.789, "false": 35}]
    assert choose_threshold(forest, 79) == 0.4
    assert choose_threshold(forest, 48) == 0.4  # the cap is inclusive
    assert choose_threshold(forest, 47) == 0.5
    assert choose_threshold(forest, 1000) == 0.2
    # Ties go to the earlier (lower) threshold.
    assert choose_threshold([{"threshold": 0.3, "f1": 0.8, "false": 1}, {"threshold": 0.4, "f1": 0.8, "false": 0}],
                            5) == 0.3
    with pytest.raises(ValidationError, match="max_false: .*within 10 .*fewest: 35"):
        choose_threshold(forest, 10)

