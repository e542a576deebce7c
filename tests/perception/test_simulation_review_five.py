"""Review round five of the simulator and the bag writer: each test fails without its fix."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from estimation.errors import ValidationError
from perception.io import read_scans, write_run
from perception.scan import LaserScan
from perception.simulation import Scenario, Simulation
from perception.simulation.geometry import Primitives, _cast_dense, cast_rays
from perception.simulation.objects import make_model


def test_returns_of_counts_large_ids_without_an_array_as_long_as_the_id() -> None:
    # returns_per_object() is as long as the largest id (800 MB per frame at 10^8), and the
    # bag writer kept one per frame; returns_of counts only the ids asked for.
    sc = Scenario.from_dict(dict(name="t", duration=0.3, objects=[{"cls": "wheelchair", "id": 10**8,
                                                                   "pose": [2.0, 0.0, math.pi]}]))
    f = Simulation(sc, rng=0).run()[0]
    n = f.returns_of([10**8, 7])
    owner = np.asarray(f.beam_owner)
    assert n.tolist() == [int(np.sum((owner == 10**8) & f.scan.valid)), 0] and n[0] > 3


def test_a_bad_entry_leaves_no_bag_behind(tmp_path: Path) -> None:
    scans = [LaserScan(np.full(10, 2.0), -0.5, 0.1, stamp=float(k)) for k in range(5)]
    p = tmp_path / "bad.bag"
    gt = {"/gt": [np.zeros((1, 3))] * 3 + [np.zeros((1, 2))] + [np.zeros((1, 3))]}
    with pytest.raises(Exception, match=r"ground_truth\['/gt'\]\[3\]"):
        write_run(p, scans, gt)
    assert not p.exists()  # a truncated, unindexed bag was left, and a rerun said "exists already"
    write_run(p, scans, {"/gt": [np.zeros((1, 3))] * 5})
    assert len(read_scans(p)) == 5


def test_a_negative_stamp_is_named(tmp_path: Path) -> None:
    scans = [LaserScan(np.full(10, 2.0), -0.5, 0.1, stamp=-1.0 + k) for k in range(3)]
    with pytest.raises(ValidationError, match=r"scans\[0\].stamp: expected a time >= 0 s"):
        write_run(tmp_path / "neg.bag", scans)  # struct.error before
    assert not (tmp_path / "neg.bag").exists()
    sim = Simulation(Scenario.from_dict(dict(name="t", duration=0.3)), rng=0)
    for bad in (-5.0, float("nan"), "1"):
        with pytest.raises(ValidationError, match="t0: expected a finite start time >= 0 s"):
            sim.run(t0=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(("walls", "match"), [
    ([{"points": [[0, -3], [6, -3]], "doorways": [{"at": 1, "width": "x"}]}],
     "doorways\\[0\\]: width: expected finite"),
    ([{"points": [[0, -3], [6, -3]], "doorways": [{"at": 1, "width": None}]}], "width"),
    ([{"points": [[0, -3], [6, -3], [6, 3]], "doorways": [{"at": 1, "width": 0.9, "edge": 1.7}]}],
     "edge: expected an edge index"),
    (5, "walls: expected a list of walls"),
    ([{"points": [[0, -3], [6, -3]], "doorways": 5}], "doorways: expected a list"),
])
def test_scenario_walls_of_the_wrong_kind_are_named(walls: object, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        Scenario.from_dict({"name": "t", "walls": walls})


def test_model_params_are_checked() -> None:
    with pytest.raises(ValidationError, match="params: expected a mapping of parameter names"):
        Scenario.from_dict({"name": "t", "objects": [{"cls": "box", "pose": [3, 0, 0], "params": {1: 2}}]})
    # text is no bool: "false" made a square column and "no" kept the user's legs
    with pytest.raises(ValidationError, match="square: expected true or false, got 'false'"):
        make_model("column", square="false")
    with pytest.raises(ValidationError, match="user: expected true or false"):
        make_model("wheelchair", user="no")
    for size in (-0.05, 5.0):
        with pytest.raises(ValidationError, match="leg_size"):
            make_model("table", leg_size=size)
    with pytest.raises(ValidationError, match="amplitude"):
        make_model("person", amplitude=float("nan"))
    with pytest.raises(ValidationError, match=r"objects\[0\] \(box\): box: bad parameters \['colour'\]"):
        Scenario.from_dict({"name": "t", "objects": [{"cls": "box", "pose": [3, 0, 0], "params": {"colour": 1}}]})


def test_a_sensor_inside_a_large_object_is_refused() -> None:
    # Objects more than 3 m from the sensor were skipped: a box 8 m long around it was not found.
    sc = Scenario.from_dict(dict(name="big", duration=0.3, objects=[{"cls": "box", "id": 1, "pose": [3.5, 0, 0],
                                                                     "params": {"length": 8, "width": 2}}]))
    with pytest.raises(ValidationError, match="inside object 1 \\(box\\)"):
        Simulation(sc, rng=0).run()


def test_a_fan_past_one_turn_casts_every_beam() -> None:
    w = Primitives(np.array([[2.0, -0.5, 2.0, 0.5]]), np.array([[-2.0, 0.0, 0.3]]))
    ang = -np.pi + np.linspace(0, 4 * np.pi, 721)
    fast = cast_rays((0.0, 0.0), ang, w)[0]
    dense = _cast_dense(np.zeros(2), ang, w, None)[0]
    np.testing.assert_array_equal(fast, dense)


def test_a_pause_of_nan_is_refused() -> None:
    from perception.simulation.motion import Trajectory

    with pytest.raises(ValidationError, match="pause"):
        Trajectory.from_waypoints([[0.0, 0.0], [1.0, 0.0]], speed=0.5, pause=float("nan"))
    with pytest.raises(ValidationError, match="speed"):
        Trajectory.from_waypoints([[0.0, 0.0], [1.0, 0.0]], speed=float("inf"))


def test_simulated_bags_carry_powered_wheelchairs(tmp_path: Path) -> None:
    from decision.pipeline import simulate_to_bag
    from perception.io import list_topics

    bag = simulate_to_bag(tmp_path / "run.bag", scenario="hospital_corridor", duration=0.5, seed=0, progress=False)
    assert "/ground_truth/powered_wheelchair" in list_topics(bag)


@pytest.mark.parametrize(("key", "value", "match"), [
    ("odometry_noise", [float("nan"), 0.1], "odometry_noise: expected 2 finite numbers >= 0"),
    ("odometry_noise", [-0.1, 0.1], "odometry_noise"),
    ("positions", [[float("nan"), 2.0]], "positions: expected finite"),
    ("duration", True, "duration: expected seconds"),
])
def test_scenario_scalars_are_checked_where_the_scenario_is_made(key: str, value: object, match: str) -> None:
    with pytest.raises(ValidationError, match=f"scenario 't': {match}"):
        Scenario.from_dict({"name": "t", key: value})


def test_a_wall_of_no_thickness_is_refused() -> None:
    from perception.simulation.objects import wall

    for bad in (float("nan"), -0.1, 0.0):
        with pytest.raises(ValidationError, match="thickness"):
            wall([0.0, 0.0], [1.0, 0.0], thickness=bad)
