"""The world model: typed scene (entities, roles, geometry, live poses, platform) and robot state.

Coordinates: metres; +x right of the robot, +y away from the robot, +z up; the robot base at the
origin on the table top.
"""

from stepstl.world.scene import (
    COORDINATES, RESERVED_NAMES, ROLES, Entity, Geometry, Label, Platform, Pose, Role, Scene,
)
from stepstl.world.state import RobotState

__all__ = [
    "COORDINATES", "RESERVED_NAMES", "ROLES", "Entity", "Geometry", "Label", "Platform", "Pose",
    "Role", "Scene", "RobotState", "tabletop_scene",
]


def tabletop_scene() -> Scene:
    """The seed paper's tabletop (cubes, pink mug, bowls, plate, stove, tray), from package data."""
    from importlib import resources

    with resources.as_file(resources.files("stepstl.world").joinpath("scenes/tabletop.yaml")) as p:
        return Scene.load(p)
