"""Scenes as data: the dataclasses of a simulator scene and its hand-writable YAML file format.

A scene file looks like this (every field but ``name``, ``robot_start`` and ``target.start`` has a default)::

    name: hard_0
    level: hard                     # easy | moderate | hard | robustness | outdoor | indoor | free text
    environment: outdoor
    bounds: [-6, -6, 6, 6]          # xmin, ymin, xmax, ymax of the arena (planner raster, plots)
    fence: true                     # the bounds are a 1 m fence: an obstacle, seen in depth (false = open)
    time_limit: 40.0                # seconds (at most 600)
    goal_radius: 1.0                # success: robot centre within this distance of the human's centre
    lighting: normal                # normal | low
    robot_start: [-5.0, 0.0, 0.0]   # x, y, yaw
    target:                         # the human: a cylinder
      start: [3.0, 1.0]
      path: [[3.0, -1.0]]           # waypoints walked after start_time at speed (m/s); [] = static
      speed: 0.8
      start_time: 5.0
      radius: 0.25
      height: 1.7
    obstacles:
      - {type: cylinder, x: 0.0, y: 0.0, radius: 0.3, height: 3.0}
      - {type: box, x: 1.0, y: 2.0, length: 1.5, width: 0.5, yaw: 0.3, height: 0.45}
      - {type: wall, start: [0, 3], end: [4, 3], thickness: 0.1, height: 2.0}
    disturbances:
      pushes: [{t: 3.0, dx: 0.3, dy: 0.0, duration: 0.2}]   # world-frame displacement of the robot
      moving_obstacles:                                      # an obstacle pushed into the path
        - {obstacle: {type: box, x: 0, y: 2, length: 0.6, width: 0.6, height: 0.8},
           t: 4.0, velocity: [0.0, -0.5], duration: 2.0}

Loading validates every field (``time_limit`` at most :data:`MAX_TIME_LIMIT`) and that the scene can be played
(``viden.sim.playable``: starts inside the arena and clear of obstacles, the human reachable), and raises
:class:`SceneError` naming the file, field and value.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

from viden.trusted import UntrustedConfigError, check_size

LIGHTING = ("normal", "low")
MAX_TIME_LIMIT = 600.0  # seconds: 6000 camera frames; Table I's scenes last 30-40 s
MAX_ARENA_SIDE = 100.0  # metres: the planner's 0.1 m raster of the arena then has at most 1000 x 1000 cells
MAX_OBSTACLES = 1000  # the generated scenes have a few dozen


class SceneError(ValueError):
    """A scene file or dict is invalid; the message names the file, the field and the value."""


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder (tree, pole, bin), centred at (x, y)."""

    x: float
    y: float
    radius: float
    height: float = 1.0


@dataclass(frozen=True)
class Box:
    """A vertical oriented box (bench, table, crate); ``length`` along its own x axis, rotated by ``yaw``."""

    x: float
    y: float
    length: float
    width: float
    yaw: float = 0.0
    height: float = 1.0


@dataclass(frozen=True)
class Wall:
    """A wall segment from ``start`` to ``end`` with a thickness (a thin box)."""

    start: tuple[float, float]
    end: tuple[float, float]
    thickness: float = 0.1
    height: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", tuple(float(v) for v in self.start))
        object.__setattr__(self, "end", tuple(float(v) for v in self.end))


Obstacle = Cylinder | Box | Wall
_OBSTACLE_TYPES: dict[str, type] = {"cylinder": Cylinder, "box": Box, "wall": Wall}


@dataclass(frozen=True)
class Target:
    """The human: a cylinder that stands at ``start`` and walks ``path`` at ``speed`` after ``start_time``."""

    start: tuple[float, float]
    path: tuple[tuple[float, float], ...] = ()
    speed: float = 1.0
    start_time: float = 0.0
    radius: float = 0.25
    height: float = 1.7

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", tuple(float(v) for v in self.start))
        object.__setattr__(self, "path", tuple(tuple(float(v) for v in p) for p in self.path))


@dataclass(frozen=True)
class Push:
    """A physical perturbation: the robot is displaced by (dx, dy) metres (world frame) over ``duration`` s."""

    t: float
    dx: float
    dy: float
    duration: float = 0.2


@dataclass(frozen=True)
class MovingObstacle:
    """An obstacle that starts moving at time ``t`` with ``velocity`` (m/s, world) for ``duration`` s."""

    obstacle: Obstacle
    t: float
    velocity: tuple[float, float]
    duration: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", tuple(float(v) for v in self.velocity))


@dataclass(frozen=True)
class Scene:
    """One simulator scene: arena, static and moving obstacles, robot start, human, conditions.

    With ``fence`` the arena's ``bounds`` are a fence (``viden.sim.world.FENCE_HEIGHT`` tall, its inner face on
    the bounds): an obstacle like any other, seen by the depth camera and the planner, and a collision when hit.
    """

    name: str
    robot_start: tuple[float, float, float]
    target: Target
    obstacles: tuple[Obstacle, ...] = ()
    level: str = "custom"
    environment: str = "outdoor"
    bounds: tuple[float, float, float, float] = (-6.0, -6.0, 6.0, 6.0)
    fence: bool = True
    time_limit: float = 40.0
    goal_radius: float = 1.0
    lighting: str = "normal"
    pushes: tuple[Push, ...] = ()
    moving_obstacles: tuple[MovingObstacle, ...] = ()

    def __post_init__(self) -> None:  # lists from Python callers become tuples, so scenes compare equal
        for name in ("obstacles", "pushes", "moving_obstacles"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(self, "robot_start", tuple(float(v) for v in self.robot_start))
        object.__setattr__(self, "bounds", tuple(float(v) for v in self.bounds))

    def to_dict(self) -> dict[str, Any]:
        """A plain dict in the YAML file layout (``type`` tags on obstacles, disturbances grouped)."""
        d = {
            "name": self.name,
            "level": self.level,
            "environment": self.environment,
            "bounds": list(self.bounds),
            "fence": self.fence,
            "time_limit": self.time_limit,
            "goal_radius": self.goal_radius,
            "lighting": self.lighting,
            "robot_start": list(self.robot_start),
            "target": _plain(asdict(self.target)),
            "obstacles": [_obstacle_dict(o) for o in self.obstacles],
        }
        if self.pushes or self.moving_obstacles:
            d["disturbances"] = {
                "pushes": [_plain(asdict(p)) for p in self.pushes],
                "moving_obstacles": [
                    {
                        "obstacle": _obstacle_dict(m.obstacle),
                        "t": m.t,
                        "velocity": list(m.velocity),
                        "duration": m.duration,
                    }
                    for m in self.moving_obstacles
                ],
            }
        return d

    @classmethod
    def from_dict(cls, d: Any, source: str = "<dict>") -> Scene:
        """Builds and validates a scene from the YAML layout; ``source`` names the file in errors."""
        return _SceneReader(source).scene(d)


def _plain(x: Any) -> Any:
    """Tuples to lists, recursively, for YAML."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return x


def _obstacle_dict(o: Obstacle) -> dict[str, Any]:
    tag = next(k for k, t in _OBSTACLE_TYPES.items() if isinstance(o, t))
    return {"type": tag, **_plain(asdict(o))}


def read_scene(path: str | Path) -> Scene:
    """Reads a scene YAML file and validates its fields (``viden.sim.playable.load_scene`` also checks that it
    can be played).

    Raises:
        SceneError: naming the file, the field and the value (a syntax error: the file, line and column).
    """
    path = Path(path)
    try:
        with open(path) as f:  # an open file: PyYAML's marks then name it
            data = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"scene {path}: cannot read it ({e})") from e
    except yaml.YAMLError as e:
        raise SceneError(f"scene {path.name}: not valid YAML: {e}") from e
    try:
        check_size(data, f"scene {path}")  # YAML aliases can make a small file hold a huge document
    except UntrustedConfigError as e:
        raise SceneError(str(e)) from e
    return _SceneReader(path.name).scene(data)


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Writes a scene as YAML (readable by :func:`read_scene`, round-trips exactly); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(scene.to_dict(), sort_keys=False, default_flow_style=None))
    return path


_REQUIRED = object()


class _SceneReader:
    """Validating reader of the scene layout; every error names the source, the field path and the value."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, msg: str, value: Any) -> SceneError:
        return SceneError(f"scene {self.source}: {where} {msg}, got {value!r}")

    def mapping(self, d: Any, where: str, allowed: set[str]) -> dict:
        if not isinstance(d, dict):
            raise self.fail(where or "the document", "must be a mapping", d)
        unknown = sorted(set(d) - allowed)
        if unknown:
            raise self.fail(
                f"{where}.{unknown[0]}" if where else unknown[0],
                f"is not a known field (known: {sorted(allowed)})",
                d[unknown[0]],
            )
        return d

    def num(self, d: dict, key: str, where: str, default: Any = _REQUIRED, low: str | None = None) -> float:
        name = f"{where}.{key}" if where else key
        if key not in d:
            if default is _REQUIRED:
                raise SceneError(f"scene {self.source}: {name} is required")
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(name, "must be a finite number", v)
        if low == ">0" and not v > 0:
            raise self.fail(name, "must be > 0", v)
        if low == ">=0" and not v >= 0:
            raise self.fail(name, "must be >= 0", v)
        return float(v)

    def time_limit(self, d: dict) -> float:
        t = self.num(d, "time_limit", "", 40.0, ">0")
        if t > MAX_TIME_LIMIT:
            raise self.fail(
                "time_limit", f"must be at most {MAX_TIME_LIMIT:g} s (an episode must end)", d["time_limit"]
            )
        return t

    def vec(self, v: Any, name: str, n: int) -> tuple[float, ...]:
        ok = isinstance(v, (list, tuple)) and len(v) == n
        ok = ok and all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in v)
        if not ok:
            raise self.fail(name, f"must be a list of {n} finite numbers", v)
        return tuple(float(x) for x in v)

    def obstacle(self, d: Any, where: str) -> Obstacle:
        if not isinstance(d, dict) or d.get("type") not in _OBSTACLE_TYPES:
            got = d.get("type") if isinstance(d, dict) else d
            raise self.fail(f"{where}.type", f"must be one of {sorted(_OBSTACLE_TYPES)}", got)
        kind = d["type"]
        if kind == "wall":
            self.mapping(d, where, {"type", "start", "end", "thickness", "height"})
            for key in ("start", "end"):
                if key not in d:
                    raise SceneError(f"scene {self.source}: {where}.{key} is required")
            start, end = self.vec(d["start"], f"{where}.start", 2), self.vec(d["end"], f"{where}.end", 2)
            if start == end:
                raise self.fail(f"{where}.end", "must differ from start", list(end))
            return Wall(start, end, self.num(d, "thickness", where, 0.1, ">0"), self.num(d, "height", where, 2.0, ">0"))
        if kind == "cylinder":
            self.mapping(d, where, {"type", "x", "y", "radius", "height"})
            return Cylinder(
                self.num(d, "x", where),
                self.num(d, "y", where),
                self.num(d, "radius", where, low=">0"),
                self.num(d, "height", where, 1.0, ">0"),
            )
        self.mapping(d, where, {"type", "x", "y", "length", "width", "yaw", "height"})
        return Box(
            self.num(d, "x", where),
            self.num(d, "y", where),
            self.num(d, "length", where, low=">0"),
            self.num(d, "width", where, low=">0"),
            self.num(d, "yaw", where, 0.0),
            self.num(d, "height", where, 1.0, ">0"),
        )

    def target(self, d: Any) -> Target:
        w = "target"
        self.mapping(d, w, {"start", "path", "speed", "start_time", "radius", "height"})
        if "start" not in d:
            raise SceneError(f"scene {self.source}: target.start is required")
        path = d.get("path") or []
        if not isinstance(path, (list, tuple)):
            raise self.fail("target.path", "must be a list of [x, y] waypoints", path)
        return Target(
            self.vec(d["start"], "target.start", 2),
            tuple(self.vec(p, f"target.path[{i}]", 2) for i, p in enumerate(path)),
            self.num(d, "speed", w, 1.0, ">0"),
            self.num(d, "start_time", w, 0.0, ">=0"),
            self.num(d, "radius", w, 0.25, ">0"),
            self.num(d, "height", w, 1.7, ">0"),
        )

    def disturbances(self, d: Any) -> tuple[tuple[Push, ...], tuple[MovingObstacle, ...]]:
        w = "disturbances"
        self.mapping(d, w, {"pushes", "moving_obstacles"})
        pushes = []
        for i, p in enumerate(d.get("pushes") or []):
            pw = f"{w}.pushes[{i}]"
            self.mapping(p, pw, {"t", "dx", "dy", "duration"})
            pushes.append(
                Push(
                    self.num(p, "t", pw, low=">=0"),
                    self.num(p, "dx", pw),
                    self.num(p, "dy", pw),
                    self.num(p, "duration", pw, 0.2, ">0"),
                )
            )
        moving = []
        for i, m in enumerate(d.get("moving_obstacles") or []):
            mw = f"{w}.moving_obstacles[{i}]"
            self.mapping(m, mw, {"obstacle", "t", "velocity", "duration"})
            if "obstacle" not in m or "velocity" not in m:
                raise SceneError(f"scene {self.source}: {mw} needs obstacle and velocity")
            moving.append(
                MovingObstacle(
                    self.obstacle(m["obstacle"], f"{mw}.obstacle"),
                    self.num(m, "t", mw, low=">=0"),
                    self.vec(m["velocity"], f"{mw}.velocity", 2),
                    self.num(m, "duration", mw, low=">0"),
                )
            )
        return tuple(pushes), tuple(moving)

    def scene(self, d: Any) -> Scene:
        keys = {
            "name",
            "level",
            "environment",
            "bounds",
            "fence",
            "time_limit",
            "goal_radius",
            "lighting",
            "robot_start",
            "target",
            "obstacles",
            "disturbances",
        }
        self.mapping(d, "", keys)
        for key in ("name", "robot_start", "target"):
            if key not in d:
                raise SceneError(f"scene {self.source}: {key} is required")
        strings = {
            k: d.get(k, dflt)
            for k, dflt in (("name", None), ("level", "custom"), ("environment", "outdoor"), ("lighting", "normal"))
        }
        for k, v in strings.items():
            if not isinstance(v, str) or not v:
                raise self.fail(k, "must be a non-empty string", v)
        if strings["lighting"] not in LIGHTING:
            raise self.fail("lighting", f"must be one of {list(LIGHTING)}", strings["lighting"])
        bounds = self.vec(d.get("bounds", [-6.0, -6.0, 6.0, 6.0]), "bounds", 4)
        if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
            raise self.fail("bounds", "must be [xmin, ymin, xmax, ymax] with min < max", list(bounds))
        if max(bounds[2] - bounds[0], bounds[3] - bounds[1]) > MAX_ARENA_SIDE:
            raise self.fail(
                "bounds", f"must span at most {MAX_ARENA_SIDE:g} m a side (Table I's arenas: 12 m)", list(bounds)
            )
        fence = d.get("fence", True)
        if not isinstance(fence, bool):
            raise self.fail("fence", "must be true or false", fence)
        obstacles = d.get("obstacles") or []
        if not isinstance(obstacles, (list, tuple)):
            raise self.fail("obstacles", "must be a list", obstacles)
        if len(obstacles) > MAX_OBSTACLES:
            raise self.fail("obstacles", f"must hold at most {MAX_OBSTACLES} obstacles", len(obstacles))
        pushes, moving = self.disturbances(d["disturbances"]) if d.get("disturbances") else ((), ())
        return Scene(
            name=strings["name"],
            robot_start=self.vec(d["robot_start"], "robot_start", 3),
            target=self.target(d["target"]),
            obstacles=tuple(self.obstacle(o, f"obstacles[{i}]") for i, o in enumerate(obstacles)),
            level=strings["level"],
            environment=strings["environment"],
            bounds=bounds,
            fence=fence,
            time_limit=self.time_limit(d),
            goal_radius=self.num(d, "goal_radius", "", 1.0, ">0"),
            lighting=strings["lighting"],
            pushes=pushes,
            moving_obstacles=moving,
        )
