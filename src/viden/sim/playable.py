"""Whether a scene can be played: what a scene file is checked for beyond its fields.

A scene whose robot or human starts inside an obstacle, outside the arena, or with no way to the human
would be scored as a policy failure at t = 0. :func:`check_playable` (run by :func:`load_scene`)
refuses such a scene with a :class:`~viden.sim.scene.SceneError` naming the file, the field and the value:

- the robot's start, the human's start and every point of the human's walk lie inside ``bounds``;
- the robot's footprint (``radius``) is clear of every obstacle and the fence at t = 0, and the human's centre
  is outside them (:func:`check_starts`, also run by the evaluation with the evaluated robot's radius);
- the privileged planner reaches the human from the start for that footprint, at the start and after all
  motion (``viden.sim.planning.solvable``).

Scene files do not name a robot, so loading checks the smallest footprint of ``conf/robot``
(:data:`MIN_RADIUS`): a scene that no robot can play is refused, one that only a small robot can play loads.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from viden.sim.planning import solvable
from viden.sim.scene import Scene, SceneError, read_scene
from viden.sim.world import World

MIN_RADIUS = 0.1  # metres: below every robot of conf/robot (the TurtleBot3's 0.105 m)


def _blocker(scene: Scene, xy: np.ndarray, radius: float) -> str:
    """The field of the solid within ``radius`` of ``xy`` at t = 0 (for the error message)."""
    alone = dataclasses.replace(scene, obstacles=(), moving_obstacles=(), pushes=(), fence=False)
    solids = [(f"obstacles[{i}]", o) for i, o in enumerate(scene.obstacles)]
    solids += [
        (f"disturbances.moving_obstacles[{i}].obstacle", m.obstacle) for i, m in enumerate(scene.moving_obstacles)
    ]
    for field, o in solids:
        if World(dataclasses.replace(alone, obstacles=(o,))).clearance(xy, include_target=False) <= radius:
            return field
    return "the fence"


def check_starts(scene: Scene, source: str, radius: float = MIN_RADIUS) -> None:
    """Raises :class:`SceneError` unless the starts and the walk lie inside the bounds and clear of solids.

    Args:
        scene: the scene.
        source: the file (or suite level) it comes from, named in the error.
        radius: the robot's footprint radius (m).
    """
    xmin, ymin, xmax, ymax = scene.bounds
    points = [("robot_start", scene.robot_start[:2]), ("target.start", scene.target.start)]
    points += [(f"target.path[{i}]", p) for i, p in enumerate(scene.target.path)]
    for field, p in points:
        if not (xmin < p[0] < xmax and ymin < p[1] < ymax):
            raise SceneError(
                f"scene {source}: {field} {[float(v) for v in p]} is outside bounds {list(scene.bounds)}, "
                "expected inside the arena"
            )
    world = World(scene)
    for field, xy, r, what in (
        ("robot_start", np.array(scene.robot_start[:2]), radius, f"a robot of radius {radius:g} m"),
        ("target.start", np.array(scene.target.start), 0.0, "the human's centre"),  # touching a wall is fine
    ):
        if world.clearance(xy, include_target=False) <= r:
            raise SceneError(
                f"scene {source}: {field} {xy.tolist()} puts {what} inside {_blocker(scene, xy, r)}, "
                "expected a start clear of every obstacle"
            )


def check_playable(scene: Scene, source: str, radius: float = MIN_RADIUS) -> None:
    """:func:`check_starts`, and a path to the human for a footprint of ``radius``; raises :class:`SceneError`."""
    check_starts(scene, source, radius)
    if not solvable(scene, radius):
        raise SceneError(
            f"scene {source}: no path from robot_start {list(scene.robot_start[:2])} to the human at "
            f"{list(scene.target.start)} for a robot of radius {radius:g} m (at the start or after the "
            "scene's motion), expected a reachable human"
        )


def load_scene(path: str | Path) -> Scene:
    """Reads a scene file (``viden.sim.scene.read_scene``) and checks that it can be played (:func:`check_playable`).

    Raises:
        SceneError: naming the file, the field and the value (a syntax error: the file, line and column).
    """
    scene = read_scene(path)
    check_playable(scene, Path(path).name)
    return scene
