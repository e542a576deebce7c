r"""A world of objects moving on trajectories, seen by a scanner: :class:`Simulation`.

At time :math:`t` every object :math:`j` is at pose :math:`T_j(t)`; its model
gives world-frame primitives, which are concatenated with the cached
primitives of the static objects and ray-cast from the sensor pose
:math:`(x_s, y_s, \psi_s)` along the world angles :math:`\psi_s + \theta_i`.
The scanner's :class:`~perception.scan.NoiseModel` then corrupts the true ranges.

Odometry integrates the true relative motion between frames with Gaussian
noise on each increment, :math:`\delta \leftarrow \delta + N(0,
\operatorname{diag}(\sigma_t^2 |\delta_{xy}|, \sigma_t^2 |\delta_{xy}|,
\sigma_r^2 |\delta_\psi| + \sigma_t^2 |\delta_{xy}|))`, so that it drifts as
wheel odometry does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from estimation._validation import as_generator, is_finite_real
from estimation.errors import UnknownLabelError, ValidationError
from estimation.orientation import wrap_angle
from perception.scan import LaserScan, ScannerModel, lms200
from perception.simulation.geometry import Primitives, cast_rays, point_in_polygon
from perception.simulation.motion import Trajectory
from perception.simulation.objects import SceneObject

__all__ = ["WorldObject", "World", "ObjectState", "SimFrame", "Simulation"]


@dataclass(frozen=True, eq=False)
class WorldObject:
    """An object model with its id and trajectory.

    Parameters
    ----------
    id : int
        Unique, >= 0.
    model : SceneObject
    trajectory : Trajectory
    """

    id: int
    model: SceneObject
    trajectory: Trajectory

    @property
    def cls(self) -> str:
        """Class name of the model."""
        return self.model.cls

    @property
    def is_static(self) -> bool:
        """True if the object never moves and has no animated parts."""
        return len(self.trajectory.keyframes) == 1 and self.model.animate is None


@dataclass(frozen=True, eq=False)
class ObjectState:
    """Ground truth of one object at one instant, world frame.

    Parameters
    ----------
    id : int
    cls : str
    x, y, heading : float
        Pose; ``heading`` is where the object faces (psi), radians.
    vx, vy : float
        Velocity, m/s.
    footprint : ndarray, shape (k, 2)
        Labelling polygon in the world.
    """

    id: int
    cls: str
    x: float
    y: float
    heading: float
    vx: float
    vy: float
    footprint: NDArray[np.float64] = field(repr=False)


@dataclass(frozen=True, eq=False)
class SimFrame:
    """One simulated scan with its ground truth.

    Parameters
    ----------
    stamp : float
    scan : LaserScan
        In the sensor frame.
    sensor_pose : ndarray, shape (3,)
        True ``(x, y, yaw)`` of the sensor in the world.
    odom_pose : ndarray, shape (3,)
        Noisy integrated odometry of the sensor (equal to ``sensor_pose`` at the start).
    objects : tuple of ObjectState
        Every object, world frame.
    beam_owner : ndarray of int, shape (B,)
        Id of the object each beam hit (before noise), -1 for none.
    """

    stamp: float
    scan: LaserScan
    sensor_pose: NDArray[np.float64]
    odom_pose: NDArray[np.float64]
    objects: tuple[ObjectState, ...]
    beam_owner: NDArray[np.int64] = field(repr=False)

    def object(self, obj_id: int) -> ObjectState:
        """The state of the object with id ``obj_id``.

        Parameters
        ----------
        obj_id : int
            An object id.

        Returns
        -------
        ObjectState
            The first of :attr:`objects` with that id.

        Raises
        ------
        UnknownLabelError
            No object of this frame has the id.
        """
        for o in self.objects:
            if o.id == obj_id:
                return o
        raise UnknownLabelError(f"obj_id: {obj_id} is not the id of an object in this frame")

    def returns_per_object(self) -> NDArray[np.int64]:
        r"""Number of *valid* returns of each object id, shape (max id + 1,).

        :math:`n_i = |\{b : \mathrm{owner}_b = i \wedge \mathrm{valid}_b\}|`. A beam that
        hits an object beyond the scanner's ``range_max`` (or is dropped by the noise
        model) has an owner but no return, so an object the scanner cannot see counts 0.
        Ids that own no valid beam, and ids above the largest owner, read 0 (index
        with ``counts[i] if i < counts.size else 0``). The array is as long as the largest
        id that owns a beam (800 MB for an id of 10^8): :meth:`returns_of` counts only the
        ids asked for.

        Returns
        -------
        ndarray of int64, shape (max id + 1,)
            ``counts[i]`` = :math:`n_i`, up to the largest id that owns a valid return;
            empty when no beam has a valid return on an object.
        """
        owner = np.asarray(self.beam_owner)
        hit = owner[(owner >= 0) & np.asarray(self.scan.valid)]
        return np.bincount(hit).astype(np.int64) if hit.size else np.zeros(0, dtype=np.int64)

    def returns_of(self, ids: Sequence[int] | NDArray[np.int64]) -> NDArray[np.int64]:
        r"""Number of valid returns :math:`n_i` (see :meth:`returns_per_object`) of each of
        ``ids`` (K,), shape (K,); memory O(beams + K) whatever the ids' size.

        Parameters
        ----------
        ids : sequence of int or ndarray, shape (K,)
            Object ids (any shape, flattened); ids that own no valid return count 0.

        Returns
        -------
        ndarray of int64, shape (K,)
            :math:`n_i` for each id, in the order given.
        """
        owner = np.asarray(self.beam_owner)
        hit = owner[(owner >= 0) & np.asarray(self.scan.valid)]
        uniq, cnt = np.unique(hit, return_counts=True)
        want = np.asarray(ids, dtype=np.int64).reshape(-1)
        if uniq.size == 0:
            return np.zeros(want.size, dtype=np.int64)
        at = np.minimum(np.searchsorted(uniq, want), uniq.size - 1)
        return np.where(uniq[at] == want, cnt[at], 0).astype(np.int64)

    def to_sensor(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        r"""World points (n, 2) in the sensor frame: :math:`R(-\psi_s)(p - s)`.

        Parameters
        ----------
        xy : ndarray, shape (n, 2)
            Points in the world frame, metres (any shape holding pairs).

        Returns
        -------
        ndarray, shape (n, 2)
            The points relative to the true :attr:`sensor_pose` :math:`(s, \psi_s)`, sensor
            frame (x forward, y left).
        """
        x, y, yaw = self.sensor_pose
        c, s = np.cos(yaw), np.sin(yaw)
        d = np.asarray(xy, dtype=float).reshape(-1, 2) - (x, y)
        return np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))


class World:
    """Objects and a sensor trajectory.

    Parameters
    ----------
    objects : list of WorldObject
        Ids must be unique.
    sensor : Trajectory, optional
        The sensor's trajectory (default: still at the origin facing +x).

    Raises
    ------
    ValidationError
        Duplicate or negative ids.
    """

    def __init__(self, objects: list[WorldObject], sensor: Trajectory | None = None) -> None:
        ids = [o.id for o in objects]
        if len(set(ids)) != len(ids) or any(i < 0 for i in ids):
            raise ValidationError(f"objects: expected unique ids >= 0, got {sorted(ids)}")
        self.objects = list(objects)
        self.sensor = sensor if sensor is not None else Trajectory.static((0.0, 0.0, 0.0))
        static = [o.model.primitives(o.trajectory.pose(0.0), o.id) for o in objects if o.is_static]
        self._static = Primitives.concat(static)
        self._static_fp = [(o, o.model.world_footprint(o.trajectory.pose(0.0)))
                           for o in objects if o.is_static]

    def primitives(self, t: float) -> Primitives:
        """All world primitives at time ``t``.

        Parameters
        ----------
        t : float
            Time, seconds.

        Returns
        -------
        Primitives
            The cached static objects' primitives, then every moving or animated object's at
            its pose at ``t`` (as :meth:`snapshot`).
        """
        return self.snapshot(t)[1]

    def states(self, t: float) -> tuple[ObjectState, ...]:
        """Ground truth of every object at ``t``.

        Parameters
        ----------
        t : float
            Time, seconds.

        Returns
        -------
        tuple of ObjectState
            One per object, in :attr:`objects` order (as :meth:`snapshot`).
        """
        return self.snapshot(t)[0]

    def snapshot(self, t: float) -> tuple[tuple[ObjectState, ...], Primitives]:
        """Ground truth of every object and all world primitives at ``t``.

        Parameters
        ----------
        t : float
            Time, seconds.

        Returns
        -------
        states : tuple of ObjectState
            Pose, velocity and world footprint of every object, in :attr:`objects` order.
        primitives : Primitives
            The static objects' (computed once, at ``t = 0``), then the moving or animated
            objects' at their pose, time and distance travelled at ``t``.
        """
        out = []
        moving = [self._static]
        for o in self.objects:
            pose = o.trajectory.pose(t)
            vx, vy = o.trajectory.velocity(t)
            if not o.is_static:
                moving.append(o.model.primitives(pose, o.id, t, o.trajectory.distance_at(t)))
            out.append(ObjectState(o.id, o.cls, float(pose[0]), float(pose[1]), float(pose[2]),
                                   float(vx), float(vy), o.model.world_footprint(pose)))
        prims = Primitives.concat(moving) if len(moving) > 1 else self._static
        return tuple(out), prims

    def check_sensor_outside(self, t: float, states: tuple[ObjectState, ...]) -> None:
        """Raise :class:`ValidationError` if the sensor is inside a solid object's footprint.

        Parameters
        ----------
        t : float
            Time, seconds: the sensor's position is its trajectory's at ``t``.
        states : tuple of ObjectState
            The objects at ``t`` (:meth:`states`); walls, persons, walkers, tables and chairs
            are skipped, as their footprints enclose free space.

        Raises
        ------
        ValidationError
            The sensor lies inside one of the other footprints.
        """
        xy = self.sensor.pose(t)[:2]
        for s in states:
            if s.cls in ("wall", "person", "walker", "table", "chair"):
                continue  # footprints of these enclose free space the sensor may be in
            fp = np.asarray(s.footprint, dtype=float)
            # beyond the footprint's farthest corner the sensor cannot be inside it (a box 8 m long
            # reaches past any fixed radius: 3 m was assumed before)
            reach2 = float(np.max(np.sum((fp - (s.x, s.y)) ** 2, axis=1))) if fp.size else 0.0
            if (s.x - xy[0]) ** 2 + (s.y - xy[1]) ** 2 > reach2:
                continue
            if point_in_polygon(xy, s.footprint)[0]:
                raise ValidationError(
                    f"sensor pose: at t={t:.2f} s the scanner ({xy[0]:.2f}, {xy[1]:.2f}) is "
                    f"inside object {s.id} ({s.cls}); expected it outside every object"
                )


class Simulation:
    r"""Simulate scans of a :class:`World` or a scenario.

    Parameters
    ----------
    world : World or Scenario
        A scenario (see :mod:`perception.simulation.scenario`) is built into a world;
        its scanner, duration and odometry noise become the defaults.
    scanner : ScannerModel, optional
        Default: the scenario's, else :func:`~perception.scan.lms200`.
    rng : numpy.random.Generator, SeedSequence, BitGenerator or int, optional
        Source of all noise (range noise, pass-through, odometry); an int or a SeedSequence
        seeds one. None (the default) still simulates the noise, from a generator seeded by the operating system, so
        such runs differ from one another: pass a seed to repeat a run.
    odometry_noise : tuple of float, optional
        :math:`(\sigma_t, \sigma_r)` of the module docstring (any sequence or array of two
        numbers >= 0); default the scenario's, else (0.02, 0.02).

    Raises
    ------
    ValidationError
        ``scanner`` neither a model nor a preset name, ``world`` neither a World nor a
        Scenario, ``rng`` neither a Generator, an int nor None, or ``odometry_noise`` not two
        finite stds >= 0.

    Examples
    --------
    >>> from perception.simulation import Simulation, load_scenario
    >>> frames = Simulation(load_scenario("room_a"), rng=0).run(duration=1.0)
    >>> frames[0].scan.n_beams
    181
    """

    def __init__(
        self,
        world: object,
        scanner: ScannerModel | None = None,
        rng: np.random.Generator | int | None = None,
        odometry_noise: tuple[float, float] | None = None,
    ) -> None:
        from perception.scan import ScannerModel
        from perception.scan import scanner as preset
        from perception.simulation.scenario import Scenario

        if isinstance(scanner, str):  # a preset's name, as scenarios give it
            scanner = preset(scanner)
        elif scanner is not None and not isinstance(scanner, ScannerModel):
            raise ValidationError(f"scanner: expected a ScannerModel or a preset name, got {type(scanner).__name__}")
        self.duration: float | None = None
        noise = (0.02, 0.02)
        if isinstance(world, Scenario):
            self.duration = world.duration
            noise = world.odometry_noise
            scanner = scanner or preset(world.scanner)
            world = world.build()
        if not isinstance(world, World):
            raise ValidationError(
                f"world: expected a World or a Scenario, got {type(world).__name__}")
        self.world = world
        self.scanner = scanner or lms200()
        # a float or text seed raised numpy's bare TypeError; None draws a seed from the OS
        self.rng = np.random.default_rng() if rng is None else as_generator(rng)
        # `odometry_noise or noise` raised numpy's "truth value of an array is ambiguous" for an
        # array, and a bare number or text raised TypeError from len() or isfinite
        noise = noise if odometry_noise is None else odometry_noise
        if isinstance(noise, str | bytes) or not np.iterable(noise) or len(noise) != 2 \
                or not all(is_finite_real(v) and v >= 0 for v in noise):
            raise ValidationError(f"odometry_noise: expected two finite stds >= 0 (translation, rotation), "
                                  f"got {noise!r}")
        self.odometry_noise = (float(noise[0]), float(noise[1]))

    def frame(self, t: float) -> SimFrame:
        """The frame at time ``t`` (odometry equal to the true pose).

        Parameters
        ----------
        t : float
            Time, seconds; also the scan's stamp.

        Returns
        -------
        SimFrame
            The scan (ray cast, then the scanner's noise, drawn from :attr:`rng`), the true
            sensor pose, the object states and the beam owners.

        Raises
        ------
        ValidationError
            The sensor is inside an object (:meth:`World.check_sensor_outside`, or a circle
            of one in the ray cast).
        """
        return self._frame(t, None)

    def _frame(self, t: float, odom: NDArray[np.float64] | None) -> SimFrame:
        states, prims = self.world.snapshot(t)
        self.world.check_sensor_outside(t, states)
        pose = self.world.sensor.pose(t)
        ranges, owner, prim = cast_rays(pose[:2], pose[2] + self.scanner.angles, prims, self.rng,
                                        with_primitive=True)
        scan = self.scanner.make_scan(ranges, t, self.rng, surface=prim)
        return SimFrame(t, scan, pose, pose.copy() if odom is None else odom, states, owner)

    def run(
        self, duration: float | None = None, rate: float | None = None, t0: float = 0.0,
        progress: bool = False,
    ) -> list[SimFrame]:
        """Frames at :math:`t_k = t_0 + k / \\text{rate}` for :math:`t_k < t_0 + \\text{duration}`.

        Parameters
        ----------
        duration : float, optional
            Seconds; default the scenario's.
        rate : float, optional
            Scans per second; default the scanner's ``rate_hz``.
        t0 : float
            Start time.
        progress : bool
            Show a tqdm bar over frames.

        Returns
        -------
        list of SimFrame
            ``max(1, ceil(duration * rate))`` frames; the first's odometry is the true pose,
            each later one integrates the noisy relative motion of the module docstring.

        Raises
        ------
        ValidationError
            ``duration`` (also when neither given nor the scenario's) or ``rate`` not finite
            and > 0, ``t0`` not finite and >= 0, or the sensor inside an object.
        """
        from tqdm.auto import tqdm

        duration = self.duration if duration is None else duration
        # True is an int to isinstance: it ran 1 s (duration) or 1 Hz (rate) without a word
        if duration is None or isinstance(duration, bool | np.bool_) \
                or not (isinstance(duration, (int, float, np.integer, np.floating))
                                    and np.isfinite(duration) and duration > 0):
            raise ValidationError(f"duration: expected a positive finite duration in seconds, got {duration!r}")
        # t0: a time >= 0 (ROS time is unsigned, so a bag of the run could not be written)
        if isinstance(t0, bool) or not isinstance(t0, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(t0) and t0 >= 0):
            raise ValidationError(f"t0: expected a finite start time >= 0 s, got {t0!r}")
        rate = self.scanner.rate_hz if rate is None else rate
        if isinstance(rate, bool | np.bool_) \
                or not (isinstance(rate, (int, float, np.integer, np.floating)) and np.isfinite(rate) and rate > 0):
            raise ValidationError(f"rate: expected a positive finite rate in Hz, got {rate!r}")
        n = max(1, int(np.ceil(duration * rate - 1e-9)))
        frames: list[SimFrame] = []
        odom: NDArray[np.float64] | None = None
        prev: NDArray[np.float64] | None = None
        st, sr = self.odometry_noise
        for k in tqdm(range(n), disable=not progress, desc="simulate", unit="scan"):
            t = t0 + k / rate
            pose = self.world.sensor.pose(t)
            if prev is None or odom is None:
                odom = pose.copy()
            else:
                c, s = np.cos(prev[2]), np.sin(prev[2])
                d = pose[:2] - prev[:2]
                rel = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1],
                                float(wrap_angle(pose[2] - prev[2]))])
                lin = float(np.hypot(rel[0], rel[1]))
                sd = np.sqrt([st**2 * lin, st**2 * lin, sr**2 * abs(rel[2]) + st**2 * lin])
                rel = rel + sd * self.rng.standard_normal(3)
                co, so = np.cos(odom[2]), np.sin(odom[2])
                odom = np.array([odom[0] + co * rel[0] - so * rel[1],
                                 odom[1] + so * rel[0] + co * rel[1],
                                 float(wrap_angle(odom[2] + rel[2]))])
            prev = pose
            frames.append(self._frame(t, odom))
        return frames
