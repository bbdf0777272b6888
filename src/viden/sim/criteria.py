"""What Table I's hard level promises, measured on a scene (the paper, section IV: "multiple obstacles, sharp turns,
narrow corridors, and a dynamic target that changes position during the trial").

Every figure is taken on the privileged planner's path from the robot's start to where the human stands at the
start (:func:`planner_path`: the ``planner`` reference row's footprint and goal tolerance, the path shortcut to a
taut line), and on the scene's own description of the human:

- :func:`obstacles_near`: how many of the scene's obstacles come within ``near`` metres of the path;
- :func:`sharpest_turn`: the largest change of the path's heading between two of its points at most ``within``
  metres of travel apart (degrees);
- :func:`narrow_length`: how many metres of the path have obstacles on both sides less than ``width`` apart,
  measured across the path (the arena's fence and the human do not count);
- :func:`human_in_view`: whether the detector's rule (``conf/detector/sim.yaml``, without its misses and jitter)
  sees the human from the robot's start, with a Go2's camera;
- the human's walk: how far the human's last spot lies from its first.

:class:`HardLevel` holds the thresholds and :meth:`HardLevel.measure` gives every figure of a scene at once; the
generators of ``viden.sim.suites`` keep only scenes it accepts, and the tests check the same figures.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from viden.camera import Intrinsics
from viden.geometry import wrap_angle
from viden.sim.detector import DetectorParams, SimDetector
from viden.sim.planning import plan_path, resample_path, smooth_path
from viden.sim.scene import Cylinder, Obstacle, Scene, Wall
from viden.sim.world import World

GO2_RADIUS, GO2_CAMERA_HEIGHT = 0.35, 0.28  # conf/robot/go2.yaml


def planner_path(scene: Scene, radius: float = GO2_RADIUS + 0.05, tolerance: float = 0.8) -> np.ndarray | None:
    """(N, 2) the planner's taut path from the robot's start to the human's first spot, or None.

    ``radius`` and ``tolerance`` are the ``planner`` reference row's (a Go2's radius + 5 cm; within 0.8 m).
    """
    world = World(scene)
    path = plan_path(world, np.array(scene.robot_start[:2]), world.target_xy, radius, 0.1, tolerance)
    return None if path is None else smooth_path(world, path, radius)


def obstacles_near(scene: Scene, path: np.ndarray, near: float = 1.5) -> int:
    """How many of ``scene.obstacles`` come within ``near`` m of the polyline ``path`` (N, 2), sampled every 5 cm."""
    pts = resample_path(path, 0.05)
    bare = dataclasses.replace(scene, moving_obstacles=(), fence=False)
    return sum(
        float(World(dataclasses.replace(bare, obstacles=(o,))).clearance(pts, include_target=False).min()) <= near
        for o in scene.obstacles
    )


def sharpest_turn(path: np.ndarray, within: float = 2.0, step: float = 0.05) -> float:
    """The largest heading change (degrees) between two points of ``path`` (N, 2) at most ``within`` m apart along it.

    The path is resampled every ``step`` m; the heading at a point is that of the segment leaving it.
    """
    pts = resample_path(path, step)
    if len(pts) < 3:
        return 0.0
    d = np.diff(pts, axis=0)
    keep = np.hypot(d[:, 0], d[:, 1]) > 1e-9
    heading = np.arctan2(d[keep, 1], d[keep, 0])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(d[keep, 0], d[keep, 1]))])[:-1]  # where each segment starts
    best = 0.0
    for i in range(len(heading)):
        j = np.searchsorted(s, s[i] + within + 1e-9)
        if j > i + 1:
            best = max(best, float(np.abs(wrap_angle(heading[i + 1 : j] - heading[i])).max()))
    return math.degrees(best)


def widths_across(scene: Scene, path: np.ndarray, step: float = 0.05, reach: float = 5.0) -> np.ndarray:
    """(M,) the free width across ``path`` at points every ``step`` m: the distance from the nearest obstacle on
    its left to the nearest on its right, along the path's normal (``inf`` where a side is open within ``reach``).

    The human and the arena's fence do not count (a corridor is made of obstacles).
    """
    pts = resample_path(path, step)
    if len(pts) < 2:
        return np.zeros(0)
    world = World(dataclasses.replace(scene, moving_obstacles=(), fence=False))
    if world.n_primitives == 1:  # the human alone
        return np.full(len(pts), np.inf)
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.hypot(tangent[:, :1], tangent[:, 1:]), 1e-9)
    out = np.empty(len(pts))
    for k, (p, t) in enumerate(zip(pts, tangent, strict=True)):
        dx, dy = np.array([-t[1], t[1]]), np.array([t[0], -t[0]])  # left, right normals
        r_in, r_out, _ = world.ray_hits(p, dx, dy)
        r_in, r_out = _without_human(world, r_in, r_out)
        first = np.where((r_out > 0) & (r_in < reach), np.maximum(r_in, 0.0), np.inf).min(axis=0)  # (2,)
        out[k] = first.sum()
    return out


def _without_human(world: World, r_in: np.ndarray, r_out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    keep = np.arange(len(r_in)) != len(world.circles) - 1  # the human is the last circle
    return r_in[keep], r_out[keep]


def narrow_length(scene: Scene, path: np.ndarray, width: float = 1.5, step: float = 0.05) -> float:
    """Metres of ``path`` where obstacles on both sides leave at most ``width`` m between them."""
    return float((widths_across(scene, path, step) <= width).sum() * step)


def human_in_view(scene: Scene, camera_height: float = GO2_CAMERA_HEIGHT, params: DetectorParams | None = None) -> bool:
    """Whether the detector's rule sees the human from the robot's start (a level 96 x 96 ZED Mini camera)."""
    detector = SimDetector(Intrinsics.zed_mini(96, 96), params or DetectorParams())
    return detector.sees(World(scene), np.array(scene.robot_start, dtype=np.float64), camera_height)


def walk_shift(scene: Scene) -> float:
    """How far (m) the human's last spot lies from its first."""
    tg = scene.target
    return float(math.dist(tg.path[-1], tg.start)) if tg.path else 0.0


@dataclass(frozen=True)
class HardLevel:
    """The hard level's promises as thresholds (the defaults are the level's definition).

    Attributes:
        min_obstacles: least number of obstacles within ``near`` m of the planner's path.
        turn_deg, turn_within: a heading change of at least ``turn_deg`` within ``turn_within`` m of travel.
        corridor_width, corridor_length: at least ``corridor_length`` m of path with at most ``corridor_width`` m
            between the obstacles on its two sides.
        min_walk: the human's last spot at least this far (m) from its first.
        max_obstacle_length: no obstacle longer than this (m): no hedge spans the 12 m arena.
    """

    min_obstacles: int = 3
    near: float = 1.5
    turn_deg: float = 60.0
    turn_within: float = 2.0
    corridor_width: float = 1.5
    corridor_length: float = 2.0
    min_walk: float = 2.0
    max_obstacle_length: float = 6.0

    def measure(self, scene: Scene) -> dict[str, float | bool | int]:
        """Every figure of the level for ``scene`` (``path_found`` False: the other path figures are 0)."""
        path = planner_path(scene)
        found = path is not None and len(path) >= 2
        return {
            "path_found": found,
            "obstacles_near": obstacles_near(scene, path, self.near) if found else 0,
            "sharpest_turn_deg": round(sharpest_turn(path, self.turn_within), 1) if found else 0.0,
            "narrow_m": round(narrow_length(scene, path, self.corridor_width), 2) if found else 0.0,
            "human_in_view": human_in_view(scene),
            "walk_m": round(walk_shift(scene), 2),
            "longest_obstacle_m": round(max((_length(o) for o in scene.obstacles), default=0.0), 2),
        }

    def failures(self, figures: dict[str, float | bool | int]) -> list[str]:
        """The promises that the figures of :meth:`measure` break (empty: the scene is a hard scene)."""
        checks = {
            "a planner path": figures["path_found"],
            f">= {self.min_obstacles} obstacles within {self.near} m": figures["obstacles_near"] >= self.min_obstacles,
            f"a turn >= {self.turn_deg} deg within {self.turn_within} m": figures["sharpest_turn_deg"] >= self.turn_deg,
            f">= {self.corridor_length} m of corridor <= {self.corridor_width} m": figures["narrow_m"]
            >= self.corridor_length,
            "the human in view at the start": figures["human_in_view"],
            f"a walk >= {self.min_walk} m": figures["walk_m"] >= self.min_walk,
            f"no obstacle > {self.max_obstacle_length} m": figures["longest_obstacle_m"] <= self.max_obstacle_length,
        }
        return [name for name, ok in checks.items() if not ok]

    def accepts(self, scene: Scene) -> bool:
        """Whether ``scene`` keeps every promise of the level."""
        return not self.failures(self.measure(scene))


def _length(o: Obstacle) -> float:
    """The longest horizontal extent (m) of an obstacle."""
    if isinstance(o, Wall):
        return float(math.dist(o.start, o.end))
    if isinstance(o, Cylinder):
        return 2.0 * float(o.radius)
    return float(max(o.length, o.width))
