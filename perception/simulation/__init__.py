"""A 2D laser world: primitives, vectorised ray casting, object models, motion, scenarios.

Quick start::

    from perception.simulation import Simulation, load_scenario
    frames = Simulation(load_scenario("hospital_corridor"), rng=0).run()
    f = frames[0]
    f.scan, f.sensor_pose, f.objects[0].cls, f.objects[0].heading

See ``docs/laser_world.md``.
"""

from perception.simulation.geometry import Primitives, cast_rays, point_in_polygon
from perception.simulation.motion import RUN_KINDS, Trajectory, single_dof_run
from perception.simulation.objects import CLASSES, MODELS, SceneObject, make_model
from perception.simulation.scenario import (
    ObjectSpec,
    Scenario,
    WallSpec,
    chair_room,
    list_scenarios,
    load_scenario,
)
from perception.simulation.world import ObjectState, SimFrame, Simulation, World, WorldObject

__all__ = [
    "Primitives",
    "cast_rays",
    "point_in_polygon",
    "Trajectory",
    "single_dof_run",
    "RUN_KINDS",
    "CLASSES",
    "MODELS",
    "SceneObject",
    "make_model",
    "Scenario",
    "ObjectSpec",
    "WallSpec",
    "load_scenario",
    "chair_room",
    "list_scenarios",
    "World",
    "WorldObject",
    "ObjectState",
    "SimFrame",
    "Simulation",
]
