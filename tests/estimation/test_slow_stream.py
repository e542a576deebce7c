"""A stream whose scans are further apart than a class's max_coast_time is told so, once."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from estimation.tracking import Detection, ObjectClass, Tracker


def _ids(tracker: Tracker, stamps: list[float]) -> list[list[int]]:
    return [tracker.step([Detection(0, [2.0, 0.0], 0.003 * np.eye(2), label="person")], t).ids.tolist()
            for t in stamps]


def test_a_1_hz_stream_of_people_warns_once_naming_max_coast_time() -> None:
    """ObjectClass.person() coasts 0.8 s; at 1 Hz every track seen one scan before is deleted by
    the rule for a silence before it can take its detection (the strict xfail of
    test_review_twelve_tracker). The tracker says so, once, with the setting to change."""
    with pytest.warns(RuntimeWarning, match=r"person: scans 1 s apart.*max_coast_time 0\.8 s") as rec:
        _ids(Tracker([ObjectClass.person()]), [0.0, 1.0, 2.0, 3.0, 4.0])
    assert len([w for w in rec if issubclass(w.category, RuntimeWarning)]) == 1


def test_the_warnings_advice_tracks_the_1_hz_person() -> None:
    """max_coast_time 1.5 s above the 1 s interval: the person is confirmed at the third scan
    (M of N, 3 of 4, by hand: hits at t = 0, 1, 2) and keeps id 1; no warning."""
    p = ObjectClass.person()
    slow = dataclasses.replace(p, policy=dataclasses.replace(p.policy, max_coast_time=1.5))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ids = _ids(Tracker([slow]), [0.0, 1.0, 2.0, 3.0, 4.0])
    assert ids == [[], [], [1], [1], [1]]


def test_a_10_hz_stream_does_not_warn() -> None:
    """Control: scans 0.1 s apart, well inside 0.8 s."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ids = _ids(Tracker([ObjectClass.person()]), [0.1 * k for k in range(6)])
    assert ids[-1] == [1]
