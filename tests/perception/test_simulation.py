"""Ray casting against hand geometry, object models, motion, scenarios and the simulator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.errors import (
    DataFormatError,
    NonFiniteError,
    TimeOrderError,
    UnknownLabelError,
    ValidationError,
)
from estimation.orientation import relative_orientation
from perception.scan import lms200
from perception.simulation import (
    Primitives,
    Scenario,
    Simulation,
    Trajectory,
    World,
    WorldObject,
    cast_rays,
    list_scenarios,
    load_scenario,
    make_model,
    single_dof_run,
)
from perception.simulation.geometry import check_polygon, point_in_polygon
from perception.simulation.objects import manual_wheelchair

NO_CIRC = np.zeros((0, 3))
NO_SEG = np.zeros((0, 4))


def test_wall_at_two_metres_gives_two_over_cos() -> None:
    world = Primitives(np.array([[2.0, -50.0, 2.0, 50.0]]), NO_CIRC)
    theta = np.deg2rad(np.arange(-80, 81, 1.0))
    r, owner = cast_rays((0.0, 0.0), theta, world)
    # o + t (cos, sin) meets x = 2 at t = 2 / cos(theta).
    np.testing.assert_allclose(r, 2.0 / np.cos(theta), rtol=1e-12)
    np.testing.assert_array_equal(owner, -1)
    # Beams pointing away from the wall (|theta| > 90 deg) see nothing.
    r, _ = cast_rays((0.0, 0.0), np.deg2rad([100.0, 180.0, -135.0]), world)
    assert np.all(np.isinf(r))


def test_circle_entry_points() -> None:
    world = Primitives(NO_SEG, np.array([[3.0, 0.0, 0.5]]), circ_owner=np.array([7]))
    # theta = 0: entry at 3 - 0.5 = 2.5.
    # sin(theta) = 0.1: t = 3 cos(theta) - sqrt(0.5^2 - (3 sin(theta))^2)
    #                     = 3 sqrt(0.99) - sqrt(0.25 - 0.09) = 2.984962 - 0.4 = 2.584962.
    # sin(theta) = 0.2 > 0.5 / 3: the beam passes the circle.
    theta = np.array([0.0, np.arcsin(0.1), np.arcsin(0.2)])
    r, owner = cast_rays((0.0, 0.0), theta, world)
    assert r[0] == pytest.approx(2.5, abs=1e-12)
    assert r[1] == pytest.approx(3 * np.sqrt(0.99) - 0.4, abs=1e-12)
    assert np.isinf(r[2])
    np.testing.assert_array_equal(owner, [7, 7, -1])


def test_nearest_primitive_wins_and_segment_ends_are_respected() -> None:
    world = Primitives(np.array([[4.0, -1.0, 4.0, 1.0]]), np.array([[2.0, 0.0, 0.2]]),
                       seg_owner=np.array([1]), circ_owner=np.array([2]))
    # theta = 0 hits the circle first at 1.8; atan(0.5/4) hits the wall at 4/cos;
    # atan(1.5/4) misses the wall's end at y = 1.
    t1 = np.arctan2(0.5, 4.0)
    r, owner = cast_rays((0.0, 0.0), np.array([0.0, t1, np.arctan2(1.5, 4.0)]), world)
    assert r[0] == pytest.approx(1.8)
    assert r[1] == pytest.approx(4.0 / np.cos(t1))
    assert np.isinf(r[2])
    np.testing.assert_array_equal(owner, [2, 1, -1])


def test_pass_through_probability() -> None:
    seg = np.array([[2.0, -5.0, 2.0, 5.0]])
    theta = np.zeros(20_000)
    r, _ = cast_rays((0, 0), theta, Primitives(seg, NO_CIRC, seg_pass=np.array([1.0])),
                     np.random.default_rng(0))
    assert np.all(np.isinf(r))
    r, _ = cast_rays((0, 0), theta, Primitives(seg, NO_CIRC, seg_pass=np.array([0.3])),
                     np.random.default_rng(0))
    # Binomial(20000, 0.3): mean 6000, sd sqrt(20000 * 0.3 * 0.7) = 64.8.
    assert abs(np.count_nonzero(np.isinf(r)) - 6000) < 4 * 64.8
    # Without a generator every primitive is solid.
    r, _ = cast_rays((0, 0), theta[:5], Primitives(seg, NO_CIRC, seg_pass=np.array([0.3])))
    np.testing.assert_allclose(r, 2.0)


def _oracle(o: np.ndarray, theta: float, segs: np.ndarray, circs: np.ndarray) -> float:
    """One beam at a time: solve [d, -e] [t, u]^T = p - o, and the circle quadratic by np.roots."""
    d = np.array([np.cos(theta), np.sin(theta)])
    best = np.inf
    for x1, y1, x2, y2 in segs:
        e = np.array([x2 - x1, y2 - y1])
        a = np.column_stack((d, -e))
        if abs(np.linalg.det(a)) < 1e-12:
            continue
        t, u = np.linalg.solve(a, np.array([x1, y1]) - o)
        if t > 1e-9 and 0 <= u <= 1:
            best = min(best, t)
    for cx, cy, rad in circs:
        w = o - np.array([cx, cy])
        roots = np.roots([1.0, 2 * d @ w, w @ w - rad * rad])
        for t in roots[np.isreal(roots)].real:
            if t > 1e-9:
                best = min(best, t)
    return best


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_vectorised_cast_matches_a_per_beam_oracle(seed: int) -> None:
    rng = np.random.default_rng(seed)
    segs = rng.uniform(-6, 6, (6, 4))
    circs = np.column_stack((rng.uniform(-6, 6, (4, 2)), rng.uniform(0.05, 0.6, 4)))
    circs = circs[np.hypot(circs[:, 0], circs[:, 1]) > circs[:, 2] + 0.01]
    theta = rng.uniform(-np.pi, np.pi, 25)
    r, _ = cast_rays((0.0, 0.0), theta, Primitives(segs, circs))
    want = np.array([_oracle(np.zeros(2), t, segs, circs) for t in theta])
    np.testing.assert_allclose(r, want, rtol=1e-9, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([181, 361, 1440]))
def test_evenly_spaced_beams_match_the_oracle(seed: int, n: int) -> None:
    # Evenly spaced beams take the angular-interval path of cast_rays; it must agree with the
    # per-beam oracle, including beams on either side of the first beam and full circles.
    rng = np.random.default_rng(seed)
    segs = rng.uniform(-6, 6, (8, 4))
    circs = np.column_stack((rng.uniform(-6, 6, (6, 2)), rng.uniform(0.05, 0.6, 6)))
    circs = circs[np.hypot(circs[:, 0], circs[:, 1]) > circs[:, 2] + 0.01]
    inc = (2 * np.pi / n) * rng.choice([1.0, -1.0, 0.5])
    theta = rng.uniform(-np.pi, np.pi) + inc * np.arange(n)
    r, _ = cast_rays((0.0, 0.0), theta, Primitives(segs, circs))
    pick = rng.choice(n, 40, replace=False)
    want = np.array([_oracle(np.zeros(2), theta[i], segs, circs) for i in pick])
    np.testing.assert_allclose(r[pick], want, rtol=1e-9, atol=1e-9)


def test_scanner_inside_a_circle_is_refused() -> None:
    with pytest.raises(ValidationError, match="inside circle 0 of object 5"):
        cast_rays((3.0, 0.1), [0.0], Primitives(NO_SEG, np.array([[3.0, 0.0, 0.5]]),
                                                circ_owner=np.array([5])))


def test_degenerate_shapes_are_refused() -> None:
    with pytest.raises(ValidationError, match=r"segments\[0\]: degenerate"):
        Primitives(np.array([[1.0, 1.0, 1.0, 1.0]]), NO_CIRC)
    with pytest.raises(ValidationError, match=r"circles\[0\]: expected a radius > 0"):
        Primitives(NO_SEG, np.array([[1.0, 1.0, 0.0]]))
    with pytest.raises(NonFiniteError, match="segments"):
        Primitives(np.array([[0.0, np.nan, 1.0, 1.0]]), NO_CIRC)
    with pytest.raises(ValidationError, match="degenerate polygon"):
        check_polygon([[0, 0], [1, 1], [2, 2]])
    with pytest.raises(ValidationError, match="radius"):
        make_model("column", radius=-0.2)
    with pytest.raises(ValidationError, match="zero length"):
        make_model("wall", start=[1, 1], end=[1, 1])
    with pytest.raises(UnknownLabelError, match="sofa"):
        make_model("sofa")
    with pytest.raises(ValidationError, match="bad parameters"):
        make_model("box", colour="red")


def test_point_in_polygon_unit_square() -> None:
    sq = [[0, 0], [1, 0], [1, 1], [0, 1]]
    got = point_in_polygon([[0.5, 0.5], [1.5, 0.5], [-0.1, 0.9], [0.99, 0.01]], sq)
    np.testing.assert_array_equal(got, [True, False, False, True])


def test_wheel_chord_from_the_scan_height() -> None:
    m = manual_wheelchair(user=False)
    # R = 0.305, h = 0.20: half-chord sqrt(0.305^2 - 0.105^2) = sqrt(0.082) = 0.28636 m;
    # inner (R - 0.035 = 0.27): sqrt(0.27^2 - 0.105^2) = sqrt(0.061875) = 0.24875 m.
    c_out, c_in = np.sqrt(0.082), np.sqrt(0.061875)
    spokes = m.shape.segments[m.shape.seg_pass > 0]
    np.testing.assert_allclose(spokes[0], [-0.2 - c_in, -0.29, -0.2 + c_in, -0.29], atol=1e-12)
    tyres = m.shape.circles[np.isclose(np.abs(m.shape.circles[:, 1]), 0.29)]
    np.testing.assert_allclose(np.sort(tyres[:, 0]),
                               np.sort(np.tile([-0.2 - (c_in + c_out) / 2,
                                                -0.2 + (c_in + c_out) / 2], 2)), atol=1e-12)
    with pytest.raises(ValidationError, match="below the wheel top"):
        manual_wheelchair(height=0.7)


def test_side_view_of_a_wheel_lets_rays_through_the_spokes() -> None:
    # Chair at the origin facing +x; the sensor 3 m to its left looks along -y at the axle x = -0.2.
    def hit(spoke_pass: float) -> float:
        w = World([WorldObject(0, manual_wheelchair(user=False, spoke_pass=spoke_pass),
                               Trajectory.static((0, 0, 0)))])
        prims = w.primitives(0.0)
        r, _ = cast_rays((-0.2, 3.0), [-np.pi / 2], prims, np.random.default_rng(0))
        return float(r[0])

    # Solid spokes: the near wheel plane at y = +0.29 is 3 - 0.29 = 2.71 m away.
    assert hit(0.0) == pytest.approx(2.71)
    # Spokes fully open: the ray crosses both wheels and nothing else lies on x = -0.2.
    assert np.isinf(hit(1.0))


def test_waypoint_trajectory_by_hand() -> None:
    tr = Trajectory.from_waypoints([[0, 0], [2, 0], [2, 2]], speed=1.0, pause=1.0,
                                   turn_rate=np.pi / 2)
    # 2 m at 1 m/s: t = 2; pause to t = 3; turn 90 deg at 90 deg/s: t = 4; 2 m more: t = 6.
    np.testing.assert_allclose(tr.pose(1.0), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(tr.pose(3.5), [2, 0, np.pi / 4], atol=1e-12)
    np.testing.assert_allclose(tr.pose(5.0), [2, 1, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(tr.pose(99.0), [2, 2, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(tr.velocity(5.0), [0, 1], atol=1e-12)
    np.testing.assert_allclose(tr.velocity(2.5), [0, 0], atol=1e-12)
    assert tr.distance_at(5.0) == pytest.approx(3.0)
    with pytest.raises(TimeOrderError):
        Trajectory(np.array([[1.0, 0, 0, 0], [0.5, 1, 0, 0]]))
    with pytest.raises(ValidationError, match="speed"):
        Trajectory.from_waypoints([[0, 0], [1, 0]], speed=-1.0)


@pytest.mark.parametrize(("kind", "alpha_deg"), [("towards", 0.0), ("away", 180.0),
                                                  ("diagonal_right", 45.0),
                                                  ("across_left", -90.0)])
def test_single_dof_run_shows_its_orientation(kind: str, alpha_deg: float) -> None:
    tr = single_dof_run((3.0, 1.0), kind, length=0.4)
    x, y, psi = tr.pose(tr.duration / 2)
    assert (x, y) == pytest.approx((3.0, 1.0))
    a = float(relative_orientation(psi, (x, y)))
    assert np.rad2deg(np.angle(np.exp(1j * (a - np.deg2rad(alpha_deg))))) == pytest.approx(
        0.0, abs=1e-9)


def test_static_wall_room_scan_is_two_over_cos_plus_noise() -> None:
    world = World([WorldObject(0, make_model("wall", start=[2, -10], end=[2, 10]),
                               Trajectory.static((0, 0, 0)))])
    f = Simulation(world, lms200(), rng=0).frame(0.0)
    th = f.scan.angles
    ahead = np.abs(th) < np.deg2rad(70)
    err = f.scan.ranges[ahead] - 2 / np.cos(th[ahead])
    # sigma 0.01 m and 0.01 m steps: every error is within 5 sigma + one step (0.06 m).
    assert np.all(np.abs(err) < 0.06)
    np.testing.assert_array_equal(f.beam_owner[ahead], 0)


def test_simulation_run_counts_and_determinism() -> None:
    sc = load_scenario("room_a")
    a = Simulation(sc, rng=3).run(duration=2.0)
    b = Simulation(sc, rng=3).run(duration=2.0)
    # 2 s at 9 Hz: t = 0, 1/9, ..., 17/9 -> 18 frames.
    assert len(a) == 18
    assert a[1].stamp == pytest.approx(1 / 9)
    for fa, fb in zip(a, b, strict=True):
        np.testing.assert_array_equal(fa.scan.ranges, fb.scan.ranges)
    # A still sensor has exact odometry.
    np.testing.assert_array_equal(a[-1].odom_pose, a[-1].sensor_pose)


def test_moving_sensor_odometry_drifts_but_stays_near() -> None:
    sc = load_scenario("hospital_corridor")
    frames = Simulation(sc, rng=1).run(duration=20.0)
    err = np.hypot(*(frames[-1].odom_pose[:2] - frames[-1].sensor_pose[:2]))
    # 0.25 m/s for 20 s = 5 m; sd per axis 0.02 * sqrt(5) = 0.045 m: allow 5 sd.
    assert 0 < err < 5 * 0.045 * np.sqrt(2)
    wc = [o for o in frames[50].objects if o.cls == "wheelchair"]
    assert len(wc) >= 4 and any(np.hypot(o.vx, o.vy) > 0.1 for o in wc)


def test_shipped_scenarios_load() -> None:
    names = list_scenarios()
    assert {"room_a", "room_b", "hospital_corridor"} <= set(names)
    for n in names:
        sc = load_scenario(n)
        assert sc.name == n
    assert len(load_scenario("room_a").positions) == 14
    assert len(load_scenario("room_b").positions) == 14
    with pytest.raises(UnknownLabelError, match="no_such_room"):
        load_scenario("no_such_room")


def test_corridor_runs_its_minute() -> None:
    # 60 s at 9 Hz = 540 frames (its speed is measured in benchmarks/bench_raycast.py).
    frames = Simulation(load_scenario("hospital_corridor"), rng=0).run()
    assert len(frames) == 540
    assert frames[-1].stamp == pytest.approx(539 / 9)


def _yaml(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


def test_malformed_scenarios(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="not valid YAML") as err:
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [\n"))
    assert "\n" not in str(err.value)  # one line, as every CLI error (the parser's message had four)
    with pytest.raises(DataFormatError, match="not valid YAML at line 2, column 2: expected ','"):
        Scenario.from_yaml(_yaml(tmp_path, "a: [1, 2\nb: 3"))
    with pytest.raises(DataFormatError, match="cannot read"):
        Scenario.from_yaml(tmp_path / "missing.yaml")
    with pytest.raises(ValidationError, match="unknown keys \\['colour'\\]"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\ncolour: red\n"))
    with pytest.raises(ValidationError, match="name: expected a non-empty string"):
        Scenario.from_yaml(_yaml(tmp_path, "duration: 3\n"))
    with pytest.raises(UnknownLabelError, match=r"objects\[0\]: cls: 'sofa'"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [{cls: sofa, pose: [1, 1, 0]}]\n"))
    with pytest.raises(ValidationError, match=r"objects\[0\] \(wheelchair\).*speed"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [{cls: wheelchair, "
                                           "waypoints: [[1, 1], [2, 2]], speed: -1}]\n"))
    with pytest.raises(ValidationError, match="exactly one of pose, waypoints, run"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [{cls: box}]\n"))
    with pytest.raises(ValidationError, match=r"walls\[0\].*outside edge 0"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nwalls: [{points: [[0, 0], [2, 0]], "
                                           "doorways: [{edge: 0, at: 1.9, width: 0.9}]}]\n"))
    with pytest.raises(ValidationError, match="id 3 is used twice"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [{cls: box, id: 3, pose: [1,1,0]},"
                                           " {cls: bin, id: 3, pose: [2,2,0]}]\n"))
    with pytest.raises(ValidationError, match="scanner"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nscanner: lms999\n"))


def test_scanner_inside_an_object_is_refused(tmp_path: Path) -> None:
    sc = Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [{cls: box, pose: [0.1, 0, 0], "
                                            "params: {length: 1.0, width: 1.0}}]\n"))
    with pytest.raises(ValidationError, match=r"inside object 1000 \(box\)"):
        Simulation(sc, rng=0).run(duration=0.5)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_casting_is_invariant_to_moving_world_and_sensor_together(seed: int) -> None:
    # A rigid motion (rotation phi, translation s) of the primitives, the origin and the beam
    # directions (angles + phi) leaves every range unchanged.
    rng = np.random.default_rng(seed)
    segs = rng.uniform(-5, 5, (6, 4))
    circs = np.column_stack((rng.uniform(-5, 5, (5, 2)), rng.uniform(0.05, 0.5, 5)))
    circs = circs[np.hypot(circs[:, 0], circs[:, 1]) > circs[:, 2] + 0.01]
    theta = -np.pi / 2 + np.deg2rad(0.5) * np.arange(361)
    r0, _ = cast_rays((0.0, 0.0), theta, Primitives(segs, circs))
    phi, shift = rng.uniform(-np.pi, np.pi), rng.uniform(-3, 3, 2)
    c, s = np.cos(phi), np.sin(phi)

    def move(p: np.ndarray) -> np.ndarray:
        return np.column_stack((c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1])) + shift

    moved = Primitives(np.hstack((move(segs[:, :2]), move(segs[:, 2:]))),
                       np.column_stack((move(circs[:, :2]), circs[:, 2])))
    r1, _ = cast_rays(shift, theta + phi, moved)
    np.testing.assert_allclose(r1, r0, rtol=1e-9, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=2, max_size=5,
                unique=True),
       st.floats(0.1, 2.0), st.floats(0.0, 2.0))
def test_waypoint_motion_never_exceeds_its_speed(pts: list[tuple[float, float]], speed: float,
                                                 pause: float) -> None:
    p = np.array(pts)
    if np.any(np.hypot(*np.diff(p, axis=0).T) < 1e-3):
        return
    tr = Trajectory.from_waypoints(p, speed, pause=pause)
    ts = np.linspace(0.0, tr.duration, 200)
    v = np.array([np.hypot(*tr.velocity(t)) for t in ts])
    assert np.all(v <= speed * (1 + 1e-9))
    np.testing.assert_allclose(tr.pose(tr.duration)[:2], p[-1], atol=1e-9)
    xy = np.array([tr.pose(t)[:2] for t in ts])
    step = np.hypot(*np.diff(xy, axis=0).T)
    assert np.all(step <= speed * np.diff(ts) * (1 + 1e-9) + 1e-12)


def test_the_documented_scenario_example_is_valid() -> None:
    import textwrap

    import perception.simulation.scenario as mod

    doc = mod.__doc__ or ""
    block = doc.split("looks like this (every key but ``name`` is optional)::")[1]
    text = textwrap.dedent(block.split("\n\nAn object's motion")[0])
    sc = Scenario._parse(text, "docstring")
    assert sc.name == "room_a" and len(sc.objects) == 4 and len(sc.positions) == 2
    frames = Simulation(sc, rng=0).run(duration=1.0)
    assert {o.cls for o in frames[0].objects} >= {"table", "wheelchair", "person", "wall"}


def test_returns_per_object_counts_valid_returns_only() -> None:
    # Wall 0 at x = 2 m for y in [0.5, 10] (left); wall 1 at x = 12 m for y in [-10, -0.5]
    # (right), beyond the LMS200's 8 m range. Wall 0 returns where tan(theta) >= 0.25
    # (theta >= 14.04 deg) and 2 / cos(theta) <= 8 (theta <= 75.52 deg): the 1-deg beams
    # 15, 16, ..., 75 deg, i.e. 61 returns. Wall 1 owns beams but returns nothing.
    world = World([
        WorldObject(0, make_model("wall", start=[2, 0.5], end=[2, 10]), Trajectory.static((0, 0, 0))),
        WorldObject(1, make_model("wall", start=[12, -10], end=[12, -0.5]), Trajectory.static((0, 0, 0))),
    ])
    f = Simulation(world, lms200(), rng=0).frame(0.0)
    assert np.count_nonzero(f.beam_owner == 1) > 0
    counts = f.returns_per_object()
    assert counts.size == 1 or counts[1] == 0
    assert counts[0] == 61


def test_scenario_keyframes_replay_a_recorded_trajectory(tmp_path: Path) -> None:
    # keyframes (t, x, y, psi): linear in between, held after the last one
    sc = Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [{cls: wheelchair, id: 7, "
                                            "keyframes: [[0, 2, 0, 0], [1, 3, 1, 1.0], [2, 3, 2, 1.5]]}]\n"))
    sim = Simulation(sc, rng=0)
    o = sim.frame(0.5).object(7)
    assert (o.x, o.y, o.heading) == pytest.approx((2.5, 0.5, 0.5))
    o = sim.frame(3.0).object(7)
    assert (o.x, o.y, o.heading) == pytest.approx((3.0, 2.0, 1.5))
    with pytest.raises(ValidationError, match=r"objects\[0\].*strictly increasing"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [{cls: box, keyframes: [[0, 1, 1, 0], [0, 2, 2, 0]]}]\n"))
    with pytest.raises(ValidationError, match="exactly one of"):
        Scenario.from_yaml(_yaml(tmp_path, "name: x\nobjects: [{cls: box, pose: [1, 1, 0], "
                                           "keyframes: [[0, 1, 1, 0]]}]\n"))


_BAD_SCENARIOS = {
    # a looping walk with an endless duration used to hang in validation
    "infinite duration": (dict(duration=float("inf"), objects=[{"cls": "person", "waypoints": [[3, 0], [3, 2]],
                                                                 "loop": True}]), "duration"),
    "a typo in a run": (dict(objects=[{"cls": "wheelchair", "run": {"centre": [2, 0], "knd": "away"}}]), "knd"),
    "an unknown wall key": (dict(walls=[{"points": [[1, 1], [2, 2]], "height": 2}]), "height"),
    "an unknown doorway key": (dict(walls=[{"points": [[1, -2], [1, 2]],
                                            "doorways": [{"edge": 0, "at": 1, "width": 0.9, "foo": 1}]}]), "doorways"),
    "a negative doorway": (dict(walls=[{"points": [[1, -2], [1, 2]], "doorways": [{"at": 1, "width": -0.9}]}]),
                           "width"),
    "3D wall points": (dict(walls=[{"points": [[1, 1, 0], [2, 2, 0]]}]), "points"),
    "an object key on the sensor": (dict(sensor={"pose": [0, 0, 0], "cls": "box"}), "cls"),
    "loop as a string": (dict(objects=[{"cls": "person", "waypoints": [[3, 0], [3, 2]], "loop": "false"}]), "loop"),
    "reverse as a string": (dict(objects=[{"cls": "person", "waypoints": [[3, 0], [3, 2]], "reverse": "no"}]),
                            "reverse"),
    "a negative run length": (dict(objects=[{"cls": "wheelchair", "run": {"centre": [2, 0], "length": -1.0}}]),
                              "length"),
}


@pytest.mark.parametrize("case", sorted(_BAD_SCENARIOS))
def test_scenario_mistakes_are_named_not_ignored(case: str) -> None:
    from perception.simulation import Scenario

    spec, field = _BAD_SCENARIOS[case]
    with pytest.raises(ValidationError, match=field):
        Scenario.from_dict({"name": "x", **spec}).build()


def test_a_run_needs_a_finite_duration_and_rate() -> None:
    from perception.simulation import Scenario, Simulation
    from perception.simulation.motion import Trajectory

    sim = Simulation(Scenario.from_dict({"name": "x", "objects": [{"cls": "box", "pose": [2, 0, 0]}]}), rng=0)
    for kw, field in ((dict(duration=1.0, rate=float("inf")), "rate"), (dict(duration=float("inf")), "duration")):
        with pytest.raises(ValidationError, match=field):
            sim.run(**kw)
    with pytest.raises(ValidationError, match="duration"):
        Trajectory.from_waypoints([[0, 0], [1, 0]], 1.0, loop=True, duration=float("nan"))


def test_simulation_and_scanner_settings_are_checked() -> None:
    from perception.scan import NoiseModel, ScannerModel
    from perception.simulation import Scenario, Simulation

    sc = Scenario.from_dict({"name": "x", "objects": [{"cls": "box", "pose": [2, 0, 0]}]})
    named = Simulation(sc, scanner="urg04lx", rng=0)  # a preset's name, as a scenario gives it
    assert named.scanner.n_beams == 682
    for kw, field in ((dict(scanner=5), "scanner"), (dict(odometry_noise=(float("nan"), 0.02)), "odometry_noise"),
                      (dict(odometry_noise=(-1.0, -1.0)), "odometry_noise"),
                      (dict(odometry_noise=(0.1, 0.1, 0.1)), "odometry_noise")):
        with pytest.raises(ValidationError, match=field):
            Simulation(sc, rng=0, **kw)  # type: ignore[arg-type]
    for bad in (2.7, float("nan"), "181", True):
        with pytest.raises(ValidationError, match="n_beams"):
            ScannerModel("s", 0.0, 0.01, bad, 0.0, 5.0, 10.0, NoiseModel())  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="rate_hz"):
        ScannerModel("s", 0.0, 0.01, 10, 0.0, 5.0, float("inf"), NoiseModel())
    # auto ids avoid the ids the scenario names; ids are integers
    two = Scenario.from_dict({"name": "x", "objects": [{"cls": "box", "id": 1001, "pose": [2, 1, 0]},
                                                       {"cls": "box", "pose": [3, 1, 0]}]})
    assert len({o.id for o in two.objects}) == 2
    for bad_id in ("a", 1.7, True):
        with pytest.raises(ValidationError, match="id"):
            Scenario.from_dict({"name": "x", "objects": [{"cls": "box", "id": bad_id, "pose": [2, 1, 0]}]})
