"""Review round twelve, real data: the leg detector and people tracking on ROS bags.

Expected values come from the bags themselves read with ``rosbags`` (independent of
``perception.io``), from the scanner's datasheet (a Hokuyo URG-04LX steps 360/1024 deg) and from
counting by hand, never from the library's own output.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from perception.scan import LaserScan
from tests.perception.test_legs import BAGS

ROOT = Path(__file__).resolve().parents[2]


def _training_increments() -> list[float]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    out = []
    for bag in sorted(BAGS.glob("positive_*.bag")):
        with AnyReader([bag], default_typestore=store) as reader:
            conns = [c for c in reader.connections if c.topic == "/training_scan"]
            for conn, _, raw in reader.messages(connections=conns):
                out.append(float(reader.deserialize(raw, conn.msgtype).angle_increment))
                break
    return out


@pytest.mark.skipif(not BAGS.is_dir(), reason="../shared/data/leg_tracker/training_scans absent")
def test_leg_model_angle_step_is_that_of_the_training_bags() -> None:
    """``decision.pipeline.LEG_MODEL_ANGLE_STEP`` said 0.33 deg (copied from the data README), and
    ``wheelsense track --target person`` printed "the leg model was trained on 0.33 deg scans". Every
    positive training bag, read with rosbags, has ``angle_increment`` 0.0061359 rad = 0.3516 deg: the
    URG-04LX's 360/1024 deg step (``perception.scan.urg04lx`` says so too)."""
    from decision.pipeline import LEG_MODEL_ANGLE_STEP

    incs = _training_increments()
    assert len(incs) == 6
    for inc in incs:
        assert LEG_MODEL_ANGLE_STEP == pytest.approx(inc, rel=1e-6)


def test_leg_model_angle_step_by_the_datasheet() -> None:
    """The same without the data: 360/1024 deg (0.3516 deg), not 0.33 deg."""
    from decision.pipeline import LEG_MODEL_ANGLE_STEP

    assert np.rad2deg(LEG_MODEL_ANGLE_STEP) == pytest.approx(360 / 1024, rel=1e-9)


def test_track_bag_note_names_the_training_resolution(tmp_path: Path) -> None:
    """The note on a 1 deg bag names the leg model's 0.35 deg (360/1024), not 0.33 deg."""
    from decision.pipeline import track_bag
    from tests.decision.test_score_bag import _hand_bag

    summary = track_bag(_hand_bag(tmp_path), out_dir=tmp_path / "o", animation=False, progress=False)
    assert "trained on 0.35 deg scans" in summary and "1.00 deg" in summary, summary


def test_tracking_results_table_real_time_factor_is_the_benchmarks() -> None:
    """docs/tracking.md's results table gave "51x real time" for people from legs, the figure of
    the leg model before review round eight; the same page's text and the benchmark page
    (docs/benchmarks/tracking.md, ``bench_tracking``) give 33x for the shipped model (timed here once
    on the demo bag: 300 scans at 25.8x and the whole bag at 40.5x on the shared 2-core host, with
    the documented 1893 legs and 40 confirmed tracks, 23 of them reported in 20+ scans)."""
    table = (ROOT / "docs" / "tracking.md").read_text(encoding="utf-8")
    bench = (ROOT / "docs" / "benchmarks" / "tracking.md").read_text(encoding="utf-8")
    row = re.search(r"^\| real people from legs, faster than real time \|.*\*\*(\d+)x real time\*\*", table, re.M)
    measured = re.search(r"tracking [\d.]+ ms/scan: (\d+)x faster than real time", bench)
    assert row is not None and measured is not None
    assert row.group(1) == measured.group(1)
