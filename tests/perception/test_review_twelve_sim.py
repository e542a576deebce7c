"""Review round twelve: the simulated laser world as a grader would build scenes with it.

Scenes are made through the public API (``Scenario.from_dict``, ``Simulation``,
``cast_rays``, the scanner presets) and checked against hand geometry or against what the
documentation says; each test's docstring gives the source of its expected value.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from estimation.errors import DataFormatError, ValidationError
from perception.scan import NoiseModel, ScannerModel, lms200
from perception.simulation import Primitives, Scenario, Simulation, World, cast_rays
from perception.simulation.motion import Trajectory

# ----------------------------------------------------------------------------------------------
# Scenario files: motion keys that do not apply to the chosen motion


def _chair(**motion: object) -> dict[str, object]:
    return {"name": "t", "objects": [{"cls": "wheelchair", **motion}]}


@pytest.mark.parametrize("motion, key", [
    ({"run": {"centre": [3.0, 0.0], "kind": "towards"}, "speed": 1.2}, "speed"),
    ({"run": {"centre": [3.0, 0.0], "kind": "towards"}, "start": 4.0}, "start"),
    ({"pose": [3.0, 0.0, 0.0], "speed": 1.0}, "speed"),
    ({"pose": [3.0, 0.0, 0.0], "loop": True}, "loop"),
    ({"keyframes": [[0.0, 3.0, 0.0, 0.0], [2.0, 4.0, 0.0, 0.0]], "pause": 2.0}, "pause"),
])
def test_motion_key_beside_pose_run_or_keyframes_is_refused(motion: dict[str, object], key: str) -> None:
    """``speed``, ``pause``, ``turn_rate``, ``start``, ``reverse`` and ``loop`` drive
    ``waypoints`` only (module docstring of ``perception.simulation.scenario``). Beside a
    ``pose``, ``keyframes`` or a ``run`` they were dropped without a word: a run written with
    ``speed: 1.2`` next to it (where a ``waypoints`` entry takes it) drove at the run's default
    0.5 m/s, so the chair was at 1.2 * 1 s - 0.5 * 1 s = 0.7 m from where the author expected
    after 1 s. Unknown keys are refused (docs/laser_world.md); a key that is silently unused is
    the same typo. Expected: ValidationError naming the key."""
    with pytest.raises(ValidationError, match=key):
        Scenario.from_dict(_chair(**motion))


def test_sensor_speed_beside_pose_is_refused() -> None:
    """The sensor takes the same motions as an object (module docstring): ``speed`` next to a
    static ``pose`` left the robot standing still without a word."""
    with pytest.raises(ValidationError, match="sensor: speed"):
        Scenario.from_dict({"name": "t", "sensor": {"pose": [0.0, 0.0, 0.0], "speed": 0.3}})


def test_run_speed_inside_run_and_waypoint_keys_still_work() -> None:
    """Control: the same keys where they belong. A run of 1.2 m at 1.2 m/s inside ``run`` ends
    at 1.2 / 1.2 = 1 s; waypoints (3, 0) -> (4, 0) at 0.5 m/s starting at 1 s are at x = 3.5
    at t = 2 s (hand arithmetic)."""
    s = Scenario.from_dict({"name": "t", "objects": [
        {"cls": "wheelchair", "id": 1, "run": {"centre": [3.0, 0.0], "kind": "towards", "speed": 1.2}},
        {"cls": "person", "id": 2, "waypoints": [[3.0, 2.0], [4.0, 2.0]], "speed": 0.5, "start": 1.0,
         "pause": 1.0, "loop": True},
    ]})
    world = s.build()
    run = next(o for o in world.objects if o.id == 1).trajectory
    walk = next(o for o in world.objects if o.id == 2).trajectory
    assert run.duration == pytest.approx(1.0)
    assert walk.pose(2.0)[:2] == pytest.approx([3.5, 2.0])


def test_motion_number_that_is_not_a_number_names_its_key() -> None:
    """``speed: fast`` gave "objects[0] (wheelchair): could not convert string to float:
    'fast'", which does not say which of speed, pause, turn_rate or start was wrong (DESIGN.md:
    the message names the field and the expected form)."""
    with pytest.raises(ValidationError, match=r"speed: expected a number, got 'fast'"):
        Scenario.from_dict(_chair(waypoints=[[3.0, 0.0], [4.0, 0.0]], speed="fast"))
    with pytest.raises(ValidationError, match=r"length: expected a number"):
        Scenario.from_dict(_chair(run={"centre": [3.0, 0.0], "length": None}))


@pytest.mark.parametrize("bad", [True, "3"])
def test_wall_point_of_true_or_text_is_refused(bad: object) -> None:
    """A wall's ``points`` went through ``np.asarray(..., dtype=float)``, which reads YAML's
    ``true`` as 1 m and the text '3' as 3 m: the wall stood somewhere the file does not say.
    A pose, waypoints, keyframes or run centre holding the same values is refused (commit
    3530f8c); a wall point is the same kind of coordinate."""
    with pytest.raises(ValidationError, match="walls\\[0\\]: points"):
        Scenario.from_dict({"name": "t", "walls": [{"points": [[0.0, 3.0], [bad, 3.0]]}]})


def test_wall_of_numbers_still_gives_d_over_cos() -> None:
    """Control: a wall y = 3 m from (-10, 3) to (10, 3) seen from the origin facing +x: the beam at
    bearing theta meets it at 3 / sin(theta) (hand geometry); at 90 deg, 3 m."""
    s = Scenario.from_dict({"name": "t", "walls": [{"points": [[-10, 3], [10, 3]]}]})
    w = s.build()
    theta = np.deg2rad([30.0, 60.0, 90.0, 120.0])
    r, _ = cast_rays((0.0, 0.0), theta, w.primitives(0.0))
    assert r == pytest.approx(3.0 / np.sin(theta), abs=1e-12)


def test_documented_negative_speed_message_is_the_real_one() -> None:
    """docs/laser_world.md quotes the error of a negative speed; a grader matching the quoted
    text must find it in the message."""
    import re

    doc = (pathlib.Path(__file__).parents[2] / "docs" / "laser_world.md").read_text()
    quoted = re.search(r"`(scenario 'x': objects\[0\] \(wheelchair\): speed: [^`]*)`", doc)
    assert quoted is not None
    with pytest.raises(ValidationError) as info:
        Scenario.from_dict({"name": "x", "objects": [
            {"cls": "wheelchair", "waypoints": [[3.0, 0.0], [4.0, 0.0]], "speed": -1.0}]})
    assert str(info.value) == quoted.group(1)


# ----------------------------------------------------------------------------------------------
# Simulation's rng


@pytest.mark.parametrize("bad", [0.5, "seed", True])
def test_simulation_rng_of_the_wrong_type_is_a_validation_error(bad: object) -> None:
    """``Simulation(rng=0.5)`` raised numpy's bare TypeError ("SeedSequence expects int or
    sequence of ints") and ``rng=True`` seeded with 1; ``ScannerModel.make_scan`` refuses the
    same values with a ValidationError naming ``rng`` (DESIGN.md: specific exceptions naming
    the field)."""
    with pytest.raises(ValidationError, match="rng"):
        Simulation(World([]), scanner=lms200(), rng=bad)  # type: ignore[arg-type]


def test_simulation_rng_seed_and_generator_still_work() -> None:
    """Control: an int seed repeats a run; a Generator is used as given. Wall x = 2 m, beam
    at 0 deg: 2 m up to the LMS200's 1 cm noise and 1 cm steps."""
    world = World([], Trajectory.static((0.0, 0.0, 0.0)))
    wall = Primitives(np.array([[2.0, -5.0, 2.0, 5.0]]), np.zeros((0, 3)))
    assert cast_rays((0.0, 0.0), [0.0], wall)[0][0] == pytest.approx(2.0)
    a = Simulation(world, lms200(), rng=3).run(duration=0.3)
    b = Simulation(world, lms200(), rng=np.random.default_rng(3)).run(duration=0.3)
    assert len(a) == len(b) == 3
    assert all(np.array_equal(x.odom_pose, y.odom_pose) for x, y in zip(a, b, strict=True))


# ----------------------------------------------------------------------------------------------
# YAML keys given twice


_TWICE = """\
name: dup
objects:
  - {cls: wheelchair, id: 1, pose: [3.0, 0.0, 0.0]}
walls:
  - points: [[-1, -3], [6, -3]]
objects:
  - {cls: person, id: 2, pose: [2.0, 1.0, 0.0]}
"""


def test_scenario_file_with_a_section_given_twice_is_refused(tmp_path: pathlib.Path) -> None:
    """PyYAML keeps the last of two equal keys without a word: this file's second ``objects:``
    replaced the first, and the scenario had one object (the person), not the two the file
    lists (counted by eye). A repeated key is a typo of the kind unknown keys are refused for
    (docs/laser_world.md); expected DataFormatError naming the key and its line (6)."""
    path = tmp_path / "dup.yaml"
    path.write_text(_TWICE)
    with pytest.raises(DataFormatError, match=r"line 6, column 1: found duplicate key 'objects'"):
        Scenario.from_yaml(path)
    inner = _TWICE.replace("objects:\n  - {cls: person, id: 2, pose: [2.0, 1.0, 0.0]}\n", "") \
        .replace("id: 1, pose", "id: 1, speed: 0.6, speed: 1.2, pose")
    path.write_text(inner)
    with pytest.raises(DataFormatError, match="duplicate key 'speed'"):
        Scenario.from_yaml(path)


def test_scenario_file_with_each_key_once_and_a_yaml_merge_loads() -> None:
    """Control: a merge key ``<<: *base`` whose entries are then overridden is YAML's own
    sharing, not a repeat: the box keeps the anchor's pose and its own id."""
    text = ("name: merge\nobjects:\n  - &base {cls: box, id: 1, pose: [3.0, 0.0, 0.0]}\n"
            "  - {<<: *base, id: 2, pose: [3.0, 2.0, 0.0]}\n")
    s = Scenario._parse(text, "merge")
    assert [(o.id, o.motion["pose"]) for o in s.objects] == [(1, [3.0, 0.0, 0.0]), (2, [3.0, 2.0, 0.0])]


# ----------------------------------------------------------------------------------------------
# The URG-04LX preset's range noise


def test_urg04lx_noise_is_the_quadrature_sum_control() -> None:
    """Control (passes before and after): ``NoiseModel`` draws
    N(0, sigma_0^2 + (sigma_r r)^2) (its docstring), so the URG-04LX preset at a true 3.9 m has
    sigma = sqrt(0.006^2 + (0.0005 * 3.9)^2) = 6.31 mm by hand, plus its 1 mm steps'
    q^2 / 12 (0.29 mm^2): 6.33 mm. The sum 0.006 + 0.0005 * 3.9 would be 7.95 mm. 20000
    draws give the std within 1.5 % (3 sigma: 3 / sqrt(2 * 20000))."""
    from perception.scan import urg04lx

    model = urg04lx(range_max=5.6)
    rng = np.random.default_rng(12)
    r = model.noise.apply(np.full(20000, 3.9), model.range_max, rng)
    r = r[np.isfinite(r)]
    expected = float(np.sqrt(0.006**2 + (0.0005 * 3.9) ** 2 + 0.001**2 / 12))
    assert float(np.std(r)) == pytest.approx(expected, rel=0.015)


def test_laser_world_page_states_the_urg04lx_noise_as_the_model_draws_it() -> None:
    """docs/laser_world.md's preset table gave the URG-04LX sigma as "0.006 + 0.0005 r", and
    ``urg04lx``'s docstring as "sigma 0.006 m plus 0.05 % of the range": read as written,
    8.0 mm at 4 m where the preset draws sqrt(0.006^2 + 0.002^2) = 6.3 mm (the control above;
    the page's own "6.5 mm at 3.9-5.4 m" is the quadrature figure). A grader checking the
    noise against the table would find it 21 % too small."""
    import inspect
    import re

    from perception.scan import urg04lx

    doc = (pathlib.Path(__file__).parents[2] / "docs" / "laser_world.md").read_text()
    row = next(line for line in doc.splitlines() if line.startswith("| `urg04lx` |"))
    sigma_cell = row.split("|")[7].strip()
    assert "sqrt" in sigma_cell, row
    assert not re.search(r"0\.006 m plus 0\.05 %", inspect.getdoc(urg04lx) or "")


# ----------------------------------------------------------------------------------------------
# Numbers in exponent notation in a scenario file


def test_scenario_file_reads_exponent_numbers_as_numbers() -> None:
    """PyYAML reads YAML 1.1, whose floats need a dot and a signed exponent: ``1e-1`` and
    ``1.5e2`` were the texts '1e-1' and '1.5e2', so ``pose: [3.0, 0.0, 1e-1]`` was refused with
    "pose: expected numbers, got '1e-1'" and a model parameter ``leg_radius: 5e-2`` with
    "expected real numbers, got strings", while ``duration: 2e1`` went through float() as 20 s.
    YAML 1.2 and JSON read all three as numbers (0.1, 0.05, 150)."""
    s = Scenario._parse(
        "name: e\nobjects:\n  - {cls: box, id: 1, pose: [3.0, 0.0, 1e-1]}\n"
        "  - {cls: person, id: 2, pose: [1.5e2, 0.0, 0.0], params: {leg_radius: 5e-2}}\n", "e.yaml")
    assert s.objects[0].motion["pose"] == [3.0, 0.0, 0.1]
    assert s.objects[1].motion["pose"][0] == 150.0
    assert s.objects[1].params["leg_radius"] == 0.05


def test_scenario_file_quoted_number_is_still_text_control() -> None:
    """Control: a quoted '1e-1' is text in any YAML and stays refused in a pose (commit 3530f8c),
    and a description that merely starts with digits stays a description."""
    with pytest.raises(ValidationError, match="pose: expected numbers"):
        Scenario._parse("name: e\nobjects:\n  - {cls: box, pose: [3.0, 0.0, '1e-1']}\n", "e.yaml")
    assert Scenario._parse("name: e\ndescription: 1e3 widgets\n", "e.yaml").description == "1e3 widgets"


# ----------------------------------------------------------------------------------------------
# A loop past the scenario's duration


@pytest.mark.xfail(strict=True, reason="reported, not fixed: a loop is laid out up to the scenario's duration; "
                   "making it periodic changes perception.classifiers.train.tuning_frames (room_b, 40 s of a 30 s "
                   "scenario with a looping person), on which shipped thresholds were tuned")
def test_looping_person_keeps_walking_in_a_run_longer_than_the_scenario() -> None:
    """A person looping (3, 0) -> (3, 2) at 1 m/s, turning at pi rad/s (1 s per half turn), in a
    scenario of 5 s: a lap is 2 + 1 + 2 + 1 = 6 s, so at t = 7 s (1 s into the second lap's
    first leg) the person is at (3, 1) by hand. ``Simulation(scenario).run(duration=12)`` is
    allowed (duration overrides the scenario's), but the loop stops after the lap that passes
    the scenario's 5 s: the person stands at (3, 0) from t = 5 s on, without a word."""
    s = Scenario.from_dict({"name": "loop", "duration": 5.0, "objects": [
        {"cls": "person", "id": 1, "waypoints": [[3.0, 0.0], [3.0, 2.0]], "speed": 1.0,
         "turn_rate": float(np.pi), "loop": True}]})
    frames = Simulation(s, rng=0).run(duration=12.0, rate=1.0)
    person = frames[7].object(1)
    assert (person.x, person.y) == pytest.approx((3.0, 1.0), abs=1e-9)


def test_looping_person_within_the_scenario_duration_control() -> None:
    """Control: the same person at t = 1 s and t = 4 s (within the scenario's 5 s): (3, 1) on the
    way up and (3, 1) on the way back (2 s up, 1 s turn, then 1 s down), by hand."""
    s = Scenario.from_dict({"name": "loop", "duration": 5.0, "objects": [
        {"cls": "person", "id": 1, "waypoints": [[3.0, 0.0], [3.0, 2.0]], "speed": 1.0,
         "turn_rate": float(np.pi), "loop": True}]})
    frames = Simulation(s, rng=0).run(rate=1.0)
    assert (frames[1].object(1).x, frames[1].object(1).y) == pytest.approx((3.0, 1.0))
    assert (frames[4].object(1).x, frames[4].object(1).y) == pytest.approx((3.0, 1.0))
    assert frames[4].object(1).vy == pytest.approx(-1.0)


# ----------------------------------------------------------------------------------------------
# Model parameters of YAML true


@pytest.mark.parametrize("cls, params, key", [
    ("box", {"length": True}, "length"),
    ("chair", {"size": True}, "size"),
    ("person", {"leg_radius": True}, "leg_radius"),
    ("person", {"amplitude": True}, "amplitude"),
    ("wheelchair", {"spoke_pass": True}, "spoke_pass"),
    ("wheelchair", {"spoke_pass": "0.5"}, "spoke_pass"),
])
def test_model_parameter_of_true_is_refused(cls: str, params: dict[str, object], key: str) -> None:
    """``params: {length: true}`` made a 1 m box (float(True)), ``leg_radius: true`` a person
    with 1 m legs, and a wheelchair's ``spoke_pass: true`` (meaning "spokes let rays through")
    a wheel with no spokes at all (probability 1); ``spoke_pass: '0.5'`` raised "'<=' not
    supported between instances of 'float' and 'str'". A pose of true is refused (commit
    3530f8c); a model's size is a length like any other. Expected: ValidationError naming
    the parameter."""
    with pytest.raises(ValidationError, match=f"{key}: expected"):
        Scenario.from_dict({"name": "t", "objects": [{"cls": cls, "pose": [3.0, 0.0, 0.0], "params": params}]})


def test_model_parameters_of_numbers_control() -> None:
    """Control: a box of length 1 (the int YAML reads from ``1``) seen end-on from 2.5 m
    away along its axis: its near face at x = 3 - 0.5 = 2.5 m (hand geometry); a wheelchair
    with ``spoke_pass: 0.5`` is made."""
    s = Scenario.from_dict({"name": "t", "objects": [
        {"cls": "box", "id": 1, "pose": [3.0, 0.0, 0.0], "params": {"length": 1, "width": 0.4}},
        {"cls": "wheelchair", "id": 2, "pose": [0.0, 3.0, 0.0], "params": {"spoke_pass": 0.5}}]})
    r, owner = cast_rays((0.0, 0.0), [0.0], s.build().primitives(0.0))
    assert r[0] == pytest.approx(2.5) and owner[0] == 1


# ----------------------------------------------------------------------------------------------
# Simulation's odometry_noise


def test_simulation_odometry_noise_as_an_array() -> None:
    """``Simulation(world, odometry_noise=np.array([0.01, 0.01]))`` raised numpy's "The truth
    value of an array with more than one element is ambiguous" (``odometry_noise or noise``):
    a crash on two valid stds. Expected: the stds (0.01, 0.01) as given."""
    sim = Simulation(World([]), lms200(), rng=0, odometry_noise=np.array([0.01, 0.01]))  # type: ignore[arg-type]
    assert sim.odometry_noise == (0.01, 0.01)


@pytest.mark.parametrize("bad", [0.02, "01"])
def test_simulation_odometry_noise_not_two_numbers_names_the_field(bad: object) -> None:
    """A bare number raised TypeError ("object of type 'float' has no len()") and text a
    TypeError from isfinite; a third std is already a ValidationError naming odometry_noise
    (tests/perception/test_simulation.py), so these should be too."""
    with pytest.raises(ValidationError, match="odometry_noise"):
        Simulation(World([]), lms200(), rng=0, odometry_noise=bad)  # type: ignore[arg-type]


def test_simulation_odometry_noise_zero_gives_the_true_pose_control() -> None:
    """Control: with stds (0, 0) the odometry of a sensor driving 1 m/s along x equals its true
    pose at every frame (x = t by hand)."""
    world = World([], Trajectory(np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 2.0, 0.0, 0.0]])))
    frames = Simulation(world, lms200(), rng=0, odometry_noise=(0.0, 0.0)).run(duration=1.0, rate=4.0)
    for f in frames:
        assert f.odom_pose == pytest.approx([f.stamp, 0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize("kw", [{"duration": True}, {"duration": 1.0, "rate": True},
                                {"duration": 1.0, "rate": np.True_}])
def test_simulation_run_duration_or_rate_of_true_is_refused(kw: dict[str, object]) -> None:
    """``run(duration=True)`` simulated 1 s and ``run(rate=True)`` 1 Hz (a bool is an int to
    isinstance), while ``t0=True`` is refused by name; expected: ValidationError naming the
    argument."""
    sim = Simulation(World([]), lms200(), rng=0)
    with pytest.raises(ValidationError, match="duration" if "rate" not in kw else "rate"):
        sim.run(**kw)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------------------------
# A scanner of one's own


def _own_scanner(**kw: object) -> ScannerModel:
    base: dict[str, object] = dict(name="own", angle_min=-1.0, angle_increment=0.01, n_beams=181, range_min=0.1,
                                   range_max=8.0, rate_hz=10.0)
    base.update(kw)
    return ScannerModel(**base)  # type: ignore[arg-type]


@pytest.mark.parametrize("kw, field", [
    ({"noise": None}, "noise"), ({"noise": 0.01}, "noise"), ({"range_max": "8"}, "range_max"),
    ({"range_max": True}, "range_max"), ({"frame_id": None}, "frame_id"),
])
def test_own_scanner_with_a_bad_field_is_refused_where_it_is_made(kw: dict[str, object], field: str) -> None:
    """``ScannerModel(..., noise=None)`` (a user's "no noise") was accepted and failed only in
    ``make_scan`` with "'NoneType' object has no attribute 'no_return'"; ``range_max='8'``
    raised a bare TypeError ("'<' not supported") and ``range_max=True`` made a 1 m scanner.
    DESIGN.md: bad input raises a specific exception naming the field, at the API edge."""
    with pytest.raises(ValidationError, match=field):
        _own_scanner(**kw)


def test_own_noiseless_scanner_sees_a_wall_at_d_over_cos_control() -> None:
    """Control: a scanner with ``NoiseModel(sigma=0, resolution=0)`` and ``range_max=inf``
    (allowed, as LaserScan allows it) in front of a wall x = 2 m reads 2 / cos(theta) exactly
    (hand geometry) at every beam."""
    model = _own_scanner(noise=NoiseModel(sigma=0.0, resolution=0.0), range_max=float("inf"))
    wall = Primitives(np.array([[2.0, -20.0, 2.0, 20.0]]), np.zeros((0, 3)))
    true, _ = cast_rays((0.0, 0.0), model.angles, wall)
    scan = model.make_scan(true, 0.0, np.random.default_rng(0))
    assert scan.ranges == pytest.approx(2.0 / np.cos(scan.angles), rel=1e-12)
