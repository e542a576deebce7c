"""tools/detector_golden.py's comparison: bitwise, not by value."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from detector_golden import compare  # noqa: E402


def test_identical_records_compare_equal() -> None:
    a = {"x": np.array([1.0, 2.0]), "n": np.array([3], dtype=np.int64)}
    assert compare(a, {k: v.copy() for k, v in a.items()}) == []


def test_differences_are_named() -> None:
    a = {"x": np.array([0.0, 1.0]), "y": np.zeros(2), "z": np.zeros(1)}
    # -0.0 == 0.0 by value, but its bits differ; a float32 copy and a missing key differ too.
    b = {"x": np.array([-0.0, 1.0]), "y": np.zeros(2, dtype=np.float32), "w": np.zeros(1)}
    assert compare(a, b) == ["w", "z", "x", "y"]


def test_kinds_strip_the_set_and_the_scan_index() -> None:
    from detector_golden import kind_of, tally

    # Set keys hold underscores themselves ("room_a_lms200_0"); a scan index follows for kernels.
    names = ["room_a_lms200_0_leg", "room_a_lms200_0_leg_lengths", "room_a_lms200_0_12_score",
             "ward_corridor_urg04lx_6_3_score", "hospital_corridor_lms200_4_wheelchair", "other"]
    assert [kind_of(n) for n in names] == ["leg", "leg_lengths", "score", "score", "wheelchair", "other"]
    assert tally(names) == {"leg": 1, "leg_lengths": 1, "other": 1, "score": 2, "wheelchair": 1}
