"""Scenarios as data: YAML files validated into frozen dataclasses.

A scenario file looks like this (every key but ``name`` is optional)::

    name: room_a
    description: A 7 x 6 m lab, like the paper's first room.
    duration: 20.0          # seconds
    scanner: lms200         # a preset of perception.scan.PRESETS
    odometry_noise: [0.02, 0.02]
    sensor: {pose: [0.0, 0.0, 0.0]}          # or a moving trajectory, see below
    walls:
      - points: [[-1, -3], [6, -3], [6, 3], [-1, 3], [-1, -3]]
        doorways: [{edge: 1, at: 2.0, width: 0.9}]
    objects:
      - {cls: table, pose: [4.0, 2.0, 0.3], params: {length: 1.2}}
      - {cls: wheelchair, waypoints: [[3, -1], [1, -1]], speed: 0.6, pause: 2.0}
      - {cls: wheelchair, run: {centre: [2.5, 0.5], kind: across_left}}
      - {cls: person, waypoints: [[5, 2], [5, -2]], speed: 1.2, loop: true}
    positions: [[1.5, 0.0], [2.5, -1.0]]   # the room's wheelchair run positions (the paper's 14)

An object's motion is one of ``pose: [x, y, psi]`` (static),
``waypoints`` (+ ``speed``, ``pause``, ``turn_rate``, ``start``, ``reverse``,
``loop``, which only ``waypoints`` take; see
:meth:`~perception.simulation.motion.Trajectory.from_waypoints`; a ``loop`` is laid out up
to the scenario's ``duration``: a longer ``Simulation.run(duration=...)`` sees the object
stand at the end of its last lap)
``run`` (a single-DOF run, :func:`~perception.simulation.motion.single_dof_run`) or
``keyframes: [[t, x, y, psi], ...]`` (a recorded trajectory replayed, interpolated as in
:class:`~perception.simulation.motion.Trajectory`).
The sensor takes any of them too (``pose``, ``waypoints``, ``run`` or ``keyframes``). Every error names the
scenario, the entry and the expected form.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from estimation._validation import is_finite_real
from estimation.errors import DataFormatError, UnknownLabelError, ValidationError, WheelsenseError
from perception.scan import PRESETS
from perception.simulation.motion import Trajectory, single_dof_run
from perception.simulation.objects import CLASSES, make_model, walls
from perception.simulation.objects import _flag as _real_bool
from perception.simulation.world import World, WorldObject

__all__ = ["Scenario", "ObjectSpec", "WallSpec", "load_scenario", "list_scenarios", "chair_room"]

_MOTION_KEYS = {"pose", "waypoints", "keyframes", "speed", "pause", "turn_rate", "start", "reverse", "loop",
                "run"}
_WAYPOINT_KEYS = {"waypoints", "speed", "pause", "turn_rate", "start", "reverse", "loop"}
_OBJECT_KEYS = _MOTION_KEYS | {"cls", "id", "params"}
_TOP_KEYS = {"name", "description", "duration", "scanner", "odometry_noise", "sensor", "walls",
             "objects", "positions"}


_RUN_KEYS = {"centre", "kind", "length", "speed", "start"}
_WALL_KEYS = {"points", "doorways"}
_DOORWAY_KEYS = {"edge", "at", "width"}


def _flag(spec: dict[str, Any], key: str) -> bool:
    """A yes/no setting: a real bool (YAML's true/false), not a string such as "false"."""
    return _real_bool(key, spec.get(key, False))


def _number(spec: dict[str, Any], key: str, default: float) -> float:
    """A number setting of a motion (``speed``, ``pause``, ...): YAML's true/false is refused (``float(True)``
    made ``speed: true`` 1 m/s without a word), anything else goes through ``float``; what it refuses
    (``speed: fast``, ``pause: null``) is a ValidationError naming the key."""
    value = spec.get(key, default)
    if isinstance(value, bool | np.bool_):
        raise ValidationError(f"{key}: expected a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):  # float's own message ("could not convert string to float") named no key
        raise ValidationError(f"{key}: expected a number, got {value!r}") from None


def _pair(value: Any, key: str) -> tuple[float, ...]:
    """The numbers of a list setting (``odometry_noise``, a ``positions`` entry): a string was read
    character by character (``'12'`` gave ``(1.0, 2.0)``) and true as 1."""
    if isinstance(value, str | bytes | dict) or not np.iterable(value) \
            or any(isinstance(v, bool | np.bool_) for v in value):
        raise ValidationError(f"{key}: expected a list of numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _numbers_only(value: Any, key: str) -> None:
    """Refuse a bool or a string anywhere in the (nested) list of a pose, waypoints, keyframes or
    run centre: ``float(True)`` put an object at x = 1 m and ``'1'`` was read as 1 without a word
    (a ``pose`` of strings was refused, a keyframe's was not)."""
    if isinstance(value, bool | np.bool_ | str | bytes):
        raise ValidationError(f"{key}: expected numbers, got {value!r}")
    if isinstance(value, list | tuple):
        for v in value:
            _numbers_only(v, key)


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.safe_load``'s loader, refusing a key given twice in one mapping, and reading
    ``1e-3`` as a number.

    PyYAML keeps the last of two equal keys without a word: a second ``objects:`` section
    replaced the first (its wheelchairs vanished), a second ``speed:`` the first speed. And it
    reads YAML 1.1, whose floats need a dot: ``1e-3`` was the text '1e-3', refused in a pose
    ("expected numbers, got '1e-1'") or a model parameter; YAML 1.2 (and JSON) read it as
    0.001, as this loader does.
    """

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":  # '<<: *base' may be overridden
                    continue
                key = self.construct_object(key_node, deep=deep)
                try:
                    dup = key in seen
                except TypeError:  # unhashable: the base class names it
                    continue
                if dup:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark,
                        f"found duplicate key {key!r}; expected each key once", key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep)


_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _trajectory(spec: dict[str, Any], where: str, duration: float,
                sensor_xy: tuple[float, float] = (0.0, 0.0), extra_keys: frozenset[str] = frozenset()) -> Trajectory:
    unknown = set(spec) - _MOTION_KEYS - extra_keys
    if unknown:
        raise ValidationError(f"{where}: unknown keys {sorted(unknown)}; expected some of "
                              f"{sorted(_MOTION_KEYS)}")
    kinds = [k for k in ("pose", "waypoints", "run", "keyframes") if k in spec]
    if len(kinds) != 1:
        raise ValidationError(f"{where}: expected exactly one of pose, waypoints, run, keyframes; "
                              f"got {kinds or 'none'}")
    # speed, pause, ... drive waypoints only: next to a pose, keyframes or a run they were dropped
    # without a word (a run's speed: 1.2 beside it gave the default 0.5 m/s)
    idle = sorted(set(spec) & (_WAYPOINT_KEYS - {"waypoints"})) if kinds[0] != "waypoints" else []
    if idle:
        inside = "; a run takes length, speed and start inside run: {...}" if kinds[0] == "run" else ""
        raise ValidationError(f"{where}: {', '.join(idle)}: only with waypoints, not with {kinds[0]}{inside}")
    try:
        for key in ("pose", "waypoints", "keyframes"):
            if key in spec:
                _numbers_only(spec[key], key)
        if "pose" in spec:
            return Trajectory.static(spec["pose"])
        if "keyframes" in spec:
            return Trajectory(np.asarray(spec["keyframes"], dtype=float))
        if "waypoints" in spec:
            return Trajectory.from_waypoints(
                spec["waypoints"], _number(spec, "speed", 0.8),
                pause=_number(spec, "pause", 0.0), turn_rate=_number(spec, "turn_rate", 1.5),
                start=_number(spec, "start", 0.0), reverse=_flag(spec, "reverse"),
                loop=_flag(spec, "loop"), duration=duration)
        if not isinstance(spec["run"], dict):
            raise ValidationError(f"run: expected a mapping with {sorted(_RUN_KEYS)}, got {spec['run']!r}")
        run = dict(spec["run"])
        unknown = set(run) - _RUN_KEYS
        if unknown:
            raise ValidationError(f"run: unknown keys {sorted(unknown)}; expected some of {sorted(_RUN_KEYS)}")
        if "centre" not in run:
            raise ValidationError("run: expected a 'centre' [x, y]")
        _numbers_only(run["centre"], "run: centre")
        return single_dof_run(run["centre"], run.get("kind", "towards"),
                              _number(run, "length", 1.2), _number(run, "speed", 0.5),
                              sensor_xy, _number(run, "start", 0.0))
    except (WheelsenseError, KeyError, TypeError, ValueError) as exc:
        raise ValidationError(f"{where}: {exc}") from exc


@dataclass(frozen=True)
class WallSpec:
    """A wall polyline with doorway gaps (see :func:`~perception.simulation.objects.walls`).

    Attributes
    ----------
    points : tuple of (float, float)
        Polyline vertices ``(x, y)``, metres, world frame.
    doorways : tuple of dict
        ``{"edge": i, "at": s, "width": w}`` gaps, as :func:`~perception.simulation.objects.walls`
        takes them.
    """

    points: tuple[tuple[float, float], ...]
    doorways: tuple[dict[str, float], ...] = ()


@dataclass(frozen=True)
class ObjectSpec:
    """One object of a scenario: class, model parameters and motion (the raw mapping).

    Attributes
    ----------
    cls : str
        One of :data:`~perception.simulation.objects.CLASSES`.
    id : int
        Object id, unique in the scenario.
    params : dict
        Keyword arguments of the model (:func:`~perception.simulation.objects.make_model`).
    motion : dict
        The motion keys of the entry (``pose``, ``waypoints`` with ``speed`` etc., ``run`` or
        ``keyframes``; see the module docstring).
    """

    cls: str
    id: int
    params: dict[str, Any] = field(default_factory=dict)
    motion: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Parameters
    ----------
    name, description : str
    duration : float
        Default simulation length, seconds.
    scanner : str
        Name of a scanner preset.
    odometry_noise : tuple of float
        ``(sigma_t, sigma_r)``, see :mod:`perception.simulation.world`.
    sensor : dict
        Sensor motion (``pose``, ``waypoints``, ``run`` or ``keyframes``, as an object's).
    walls : tuple of WallSpec
    objects : tuple of ObjectSpec
    positions : tuple of (x, y)
        Wheelchair run positions of the room (used by dataset generation).
    """

    name: str
    description: str = ""
    duration: float = 10.0
    scanner: str = "lms200"
    odometry_noise: tuple[float, float] = (0.02, 0.02)
    sensor: dict[str, Any] = field(default_factory=lambda: {"pose": [0.0, 0.0, 0.0]})
    walls: tuple[WallSpec, ...] = ()
    objects: tuple[ObjectSpec, ...] = ()
    positions: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        # Building once validates every entry, so a bad scenario fails where it is made.
        self.build()

    def _err(self, msg: str) -> ValidationError:
        return ValidationError(f"scenario {self.name!r}: {msg}")

    def build(self) -> World:
        """The :class:`~perception.simulation.world.World` of this scenario.

        Returns
        -------
        World
            The wall pieces (static, ids following the largest object id) and the objects,
            each on its trajectory, and the sensor's trajectory. A ``run`` is laid out
            relative to the sensor's position at ``t = 0``.

        Raises
        ------
        ValidationError
            Naming the scenario and the entry at fault.
        """
        if not (self.duration > 0 and np.isfinite(self.duration)):
            raise self._err(f"duration: expected a positive finite number of seconds, got "
                            f"{self.duration}")
        if self.scanner not in PRESETS:
            raise self._err(f"scanner: {self.scanner!r} is not one of {sorted(PRESETS)}")
        sensor = _trajectory(self.sensor, f"scenario {self.name!r}: sensor", self.duration)
        sxy = (float(sensor.pose(0.0)[0]), float(sensor.pose(0.0)[1]))
        objs: list[WorldObject] = []
        next_id = max([o.id for o in self.objects], default=-1) + 1
        for i, w in enumerate(self.walls):
            try:
                pieces = walls(np.asarray(w.points, dtype=float), list(w.doorways))
            except (WheelsenseError, ValueError, TypeError, KeyError) as exc:
                raise self._err(f"walls[{i}]: {exc}") from exc
            for piece in pieces:
                objs.append(WorldObject(next_id, piece, Trajectory.static((0.0, 0.0, 0.0))))
                next_id += 1
        for i, o in enumerate(self.objects):
            where = f"scenario {self.name!r}: objects[{i}] ({o.cls})"
            try:
                model = make_model(o.cls, **o.params)
            except WheelsenseError as exc:
                raise ValidationError(f"{where}: {exc}") from exc
            except TypeError as exc:  # a parameter the model does not take
                raise ValidationError(f"{where}: params: {exc}") from exc
            objs.append(WorldObject(o.id, model, _trajectory(o.motion, where, self.duration, sxy)))
        try:
            return World(objs, sensor)
        except ValidationError as exc:
            raise self._err(str(exc)) from exc

    @staticmethod
    def from_dict(data: Any, source: str = "<dict>") -> Scenario:
        """Validate a mapping (as read from YAML) into a :class:`Scenario`.

        Parameters
        ----------
        data : dict
            The scenario mapping (the module docstring's form); anything else is refused.
        source : str, default "<dict>"
            Where it came from, for the messages of errors found before the name is known.

        Returns
        -------
        Scenario
            Validated and built once. Objects without an ``id`` get ``1000 + index`` (or,
            if taken, that plus a multiple of the number of objects).

        Raises
        ------
        ValidationError
            Unknown keys, wrong types or values, naming ``source`` and the entry.
        UnknownLabelError
            An object ``cls`` that is not a model class.
        """
        if not isinstance(data, dict):
            raise ValidationError(f"{source}: expected a mapping at the top, got "
                                  f"{type(data).__name__}")
        name = data.get("name")
        if not isinstance(name, str) or not name:
            raise ValidationError(f"{source}: name: expected a non-empty string")
        unknown = set(data) - _TOP_KEYS
        if unknown:
            raise ValidationError(f"scenario {name!r}: unknown keys {sorted(unknown)}; "
                                  f"expected some of {sorted(_TOP_KEYS)}")
        objects = []
        ids: set[int] = set()
        raw_objects = data.get("objects") or []
        if not isinstance(raw_objects, list):
            raise ValidationError(f"scenario {name!r}: objects: expected a list")
        # Objects without an id get 1000 + their index, or the next id no object names.
        named = {o.get("id") for o in raw_objects if isinstance(o, dict) and "id" in o}
        for i, o in enumerate(raw_objects):
            where = f"scenario {name!r}: objects[{i}]"
            if not isinstance(o, dict):
                raise ValidationError(f"{where}: expected a mapping, got {type(o).__name__}")
            unknown = set(o) - _OBJECT_KEYS
            if unknown:
                raise ValidationError(f"{where}: unknown keys {sorted(unknown)}")
            cls = o.get("cls")
            if cls not in CLASSES:
                raise UnknownLabelError(f"{where}: cls: {cls!r} is not one of {CLASSES}")
            if "id" in o:
                oid = o["id"]
                if isinstance(oid, bool) or not isinstance(oid, int) or not 0 <= oid < 2**31:
                    raise ValidationError(f"{where}: id: expected an integer in [0, 2^31), got {oid!r}")
            else:
                oid = 1000 + i
                while oid in named or oid in ids:
                    oid += len(raw_objects)
            if oid in ids:
                raise ValidationError(f"{where}: id {oid} is used twice")
            ids.add(oid)
            params = o.get("params") or {}
            if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
                raise ValidationError(f"{where}: params: expected a mapping of parameter names, got {params!r}")
            motion = {k: v for k, v in o.items() if k in _MOTION_KEYS}
            objects.append(ObjectSpec(cls, oid, dict(params), motion))
        wall_specs = []
        raw_walls = data.get("walls") or []
        if not isinstance(raw_walls, list | tuple):
            raise ValidationError(f"scenario {name!r}: walls: expected a list of walls, got {raw_walls!r}")
        for i, w in enumerate(raw_walls):
            where = f"scenario {name!r}: walls[{i}]"
            if not isinstance(w, dict) or "points" not in w:
                raise ValidationError(f"{where}: expected a mapping with 'points'")
            unknown = set(w) - _WALL_KEYS
            if unknown:
                raise ValidationError(f"{where}: unknown keys {sorted(unknown)}; expected some of {sorted(_WALL_KEYS)}")
            # true (1 m) and '3' (3 m) were read as numbers by asarray, as a pose's were
            _numbers_only(w["points"], f"{where}: points")
            try:
                pts = np.asarray(w["points"], dtype=float)
            except (TypeError, ValueError) as exc:
                raise ValidationError(f"{where}: points: expected [[x, y], ...], got {w['points']!r}") from exc
            if pts.ndim != 2 or pts.shape[1] != 2:
                raise ValidationError(f"{where}: points: expected [[x, y], ...] (2D), got shape {pts.shape}")
            doors = w.get("doorways") or []
            if not isinstance(doors, list | tuple):
                raise ValidationError(f"{where}: doorways: expected a list of doorways, got {doors!r}")
            for j, d in enumerate(doors):
                if not isinstance(d, dict) or not {"at", "width"} <= set(d) or set(d) - _DOORWAY_KEYS:
                    raise ValidationError(f"{where}: doorways[{j}]: expected a mapping with 'at' and 'width' "
                                          f"(and 'edge'), got {d!r}")
                for key in ("at", "width", "edge"):
                    v = d.get(key, 0)
                    # text ("wide") and None raised from float(); a fractional edge was truncated
                    if not is_finite_real(v) or (key == "edge" and (not float(v).is_integer() or v < 0)):
                        what = "an edge index >= 0" if key == "edge" else "finite metres"
                        raise ValidationError(f"{where}: doorways[{j}]: {key}: expected {what}, got {v!r}")
                if not float(d["width"]) > 0:
                    raise ValidationError(f"{where}: doorways[{j}]: width: expected > 0 m, got {d['width']}")
            wall_specs.append(WallSpec(tuple((float(p[0]), float(p[1])) for p in pts),
                                       tuple(dict(d) for d in doors)))
        try:
            noise = _pair(data.get("odometry_noise", (0.02, 0.02)), "odometry_noise")
            raw_positions = data.get("positions") or []
            if isinstance(raw_positions, str | bytes | dict) or not np.iterable(raw_positions):
                raise ValidationError(f"positions: expected a list of [x, y] pairs, got {raw_positions!r}")
            positions = tuple(_pair(p, f"positions[{i}]") for i, p in enumerate(raw_positions))
            duration = float(data.get("duration", 10.0))
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"scenario {name!r}: {exc}") from exc
        if len(noise) != 2 or any(len(p) != 2 for p in positions):
            raise ValidationError(f"scenario {name!r}: odometry_noise: expected 2 numbers and "
                                  f"positions: expected [x, y] pairs")
        # checked here, with the scenario's name (NaN or negative noise failed in Simulation, unnamed)
        if not all(np.isfinite(v) and v >= 0 for v in noise):
            raise ValidationError(f"scenario {name!r}: odometry_noise: expected 2 finite numbers >= 0, got {noise}")
        if not all(np.isfinite(v) for p in positions for v in p):
            raise ValidationError(f"scenario {name!r}: positions: expected finite [x, y] pairs, got {positions}")
        if isinstance(data.get("duration"), bool):  # true would be 1 s
            raise ValidationError(f"scenario {name!r}: duration: expected seconds, got {data['duration']!r}")
        sensor = data.get("sensor") or {"pose": [0.0, 0.0, 0.0]}
        if not isinstance(sensor, dict):
            raise ValidationError(f"scenario {name!r}: sensor: expected a mapping")
        return Scenario(
            name=name, description=str(data.get("description", "")), duration=duration,
            scanner=str(data.get("scanner", "lms200")),
            odometry_noise=(noise[0], noise[1]), sensor=dict(sensor),
            walls=tuple(wall_specs), objects=tuple(objects),
            positions=positions,  # type: ignore[arg-type]
        )

    @staticmethod
    def from_yaml(path: str | Path) -> Scenario:
        """Read and validate a scenario file.

        Parameters
        ----------
        path : str or Path
            A YAML scenario file.

        Returns
        -------
        Scenario
            As :meth:`from_dict`, with ``path`` as the source.

        Raises
        ------
        DataFormatError
            Missing file or invalid YAML.
        ValidationError
            Invalid content (see :meth:`from_dict`).
        """
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")  # YAML is UTF-8; the locale's encoding read it otherwise
        except OSError as exc:
            raise DataFormatError(f"path: cannot read scenario file {p}: {exc}") from exc
        except UnicodeDecodeError as exc:  # a Latin-1 file raised a bare UnicodeDecodeError
            raise DataFormatError(f"path: scenario file {p} is not UTF-8 text (byte {exc.object[exc.start]:#04x} "
                                  f"at offset {exc.start}); expected a UTF-8 YAML file") from exc
        return Scenario._parse(text, str(p))

    @staticmethod
    def _parse(text: str, source: str) -> Scenario:
        try:
            data = yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader: no Python objects
        except yaml.YAMLError as exc:
            # one line (the parser's message spans several, with a caret under the column)
            where = getattr(exc, "problem_mark", None)
            at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
            what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise DataFormatError(f"{source}: not valid YAML{at}: {what}") from exc
        return Scenario.from_dict(data, source)

    def with_objects(self, extra: list[ObjectSpec], name: str | None = None) -> Scenario:
        """A copy with ``extra`` objects added (ids must not clash).

        Parameters
        ----------
        extra : list of ObjectSpec
            Objects appended after the scenario's own.
        name : str, optional
            Name of the copy; default this scenario's.

        Returns
        -------
        Scenario
            A new, validated scenario with every other field unchanged.

        Raises
        ------
        ValidationError
            A clashing id or a bad object (the copy is built once).
        """
        return Scenario(name or self.name, self.description, self.duration, self.scanner,
                        self.odometry_noise, self.sensor, self.walls,
                        self.objects + tuple(extra), self.positions)


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``perception/scenarios/``.

    Returns
    -------
    list of str
        The ``*.yaml`` file names without the suffix, sorted.
    """
    root = resources.files("perception") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def load_scenario(name: str) -> Scenario:
    """A shipped scenario by name (``room_a``, ``room_b``, ``hospital_corridor``, ...).

    Parameters
    ----------
    name : str
        One of :func:`list_scenarios`.

    Returns
    -------
    Scenario
        Parsed and validated as :meth:`Scenario.from_yaml` does.

    Raises
    ------
    UnknownLabelError
        No such scenario.
    """
    names = list_scenarios()
    if name not in names:
        raise UnknownLabelError(f"scenario: {name!r} is not one of {names}")
    f = resources.files("perception") / "scenarios" / f"{name}.yaml"
    return Scenario._parse(f.read_text(), f"scenarios/{name}.yaml")


def chair_room(seed: int, moving: bool = False) -> Scenario:
    r"""A paper room with wheelchairs at the paper's chair positions (the tracker's and the
    centre offsets' test scenes).

    ``room_a`` for even seeds, ``room_b`` for odd ones, with their props and without their own
    chairs and people. At the paper's chair positions (at least 1.6 m apart, 0.1 m jitter):
    three still wheelchairs, each turned to one of the six relative orientations of
    :data:`~perception.simulation.motion.RUN_KINDS` (uniformly, 8 deg spread, as the
    datasets' still chairs: heading
    :math:`\psi = \operatorname{atan2}(-y, -x) + \kappa + \epsilon` with :math:`\kappa`
    the class's angle in ``RUN_KINDS`` and :math:`\epsilon \sim N(0, 8^\circ)`), for 3 s;
    or, with ``moving``, one wheelchair on a random run of the paper's kinds (0.3-0.8 m/s,
    0.8-1.6 m long, stopping 1 m short of the sensor), for 6 s.

    Parameters
    ----------
    seed : int
        Chooses the room, the positions and the orientations (or the run).
    moving : bool
        One moving chair instead of three still ones.

    Returns
    -------
    Scenario
        Ready for :class:`~perception.simulation.world.Simulation`.
    """
    from perception.simulation.motion import RUN_KINDS

    rng = np.random.default_rng(seed)
    room = load_scenario("room_a" if seed % 2 == 0 else "room_b")
    base = [o for o in room.objects if o.cls not in ("wheelchair", "person")]
    pos = np.asarray(room.positions, dtype=float)
    chosen: list[int] = []
    for i in rng.permutation(len(pos)):
        if all(np.hypot(*(pos[i] - pos[j])) >= 1.6 for j in chosen):
            chosen.append(int(i))
        if len(chosen) == (1 if moving else 3):
            break
    extra = []
    for k, i in enumerate(chosen):
        c = pos[i] + rng.normal(0.0, 0.1, 2)
        if moving:
            speed = float(rng.uniform(0.3, 0.8))
            length = min(float(rng.uniform(0.8, 1.6)), 2.0 * max(float(np.hypot(*c)) - 1.0, 0.1))
            motion: dict[str, object] = {"run": {"centre": c.tolist(), "kind": str(rng.choice(list(RUN_KINDS))),
                                                 "length": length, "speed": speed}}
        else:
            # turned to one of the six classes, as the datasets' still chairs (8 deg spread)
            kind = str(rng.choice(["towards", "away", "diagonal_left", "diagonal_right", "across_left",
                                   "across_right"]))
            psi = float(np.arctan2(-c[1], -c[0]) + np.deg2rad(RUN_KINDS[kind] + rng.normal(0.0, 8.0)))
            motion = {"pose": [float(c[0]), float(c[1]), psi]}
        extra.append(ObjectSpec("wheelchair", 100 + k, {}, motion))
    return Scenario(room.name, room.description, 6.0 if moving else 3.0, room.scanner, room.odometry_noise,
                    room.sensor, room.walls, tuple(base) + tuple(extra), room.positions)
