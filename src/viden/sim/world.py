"""The simulated world of a scene: a flat floor with vertical obstacles and the human, advanced in time.

All solids are vertical extrusions of circles (cylinders, the human) and oriented rectangles (boxes, walls),
held as flat numpy arrays so that distance queries, the occupancy raster and the depth camera's ray casts
are vectorised. The human is always the last circle. A fenced scene's fence is the last four boxes: a
``FENCE_HEIGHT`` fence whose inner faces lie on the arena's bounds (the edge of a park). ``step(t)`` moves
the moving obstacles and the human to their positions at absolute time ``t`` (idempotent; any order of times is fine).
"""

from __future__ import annotations

import math

import numpy as np

from viden.sim.scene import Box, Cylinder, Obstacle, Scene, Wall
from viden.sim.shapes import box_ray, box_sdf, circle_ray, circle_sdf

FENCE_HEIGHT = 1.0  # m
FENCE_THICKNESS = 0.2  # m


_CELLS_X_SOLIDS = 1 << 22  # cell-solid distances one block of :meth:`World.occupancy` computes at once


def fence_boxes(bounds: tuple[float, float, float, float]) -> list[tuple[float, ...]]:
    """The four fence boxes (x, y, half_length, half_width, cos, sin, height) whose inner faces are ``bounds``."""
    x0, y0, x1, y1 = bounds
    t, h = FENCE_THICKNESS / 2, FENCE_HEIGHT
    cx, cy, hx, hy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2 + 2 * t, (y1 - y0) / 2 + 2 * t
    return [
        (cx, y0 - t, hx, t, 1.0, 0.0, h),
        (cx, y1 + t, hx, t, 1.0, 0.0, h),
        (x0 - t, cy, t, hy, 1.0, 0.0, h),
        (x1 + t, cy, t, hy, 1.0, 0.0, h),
    ]


def _box_params(o: Box | Wall) -> tuple[float, float, float, float, float, float]:
    """(cx, cy, half_length, half_width, yaw, height) of a box or a wall (a wall is a thin box)."""
    if isinstance(o, Box):
        return o.x, o.y, o.length / 2, o.width / 2, o.yaw, o.height
    (x0, y0), (x1, y1) = o.start, o.end
    length = math.hypot(x1 - x0, y1 - y0)
    return (x0 + x1) / 2, (y0 + y1) / 2, length / 2, o.thickness / 2, math.atan2(y1 - y0, x1 - x0), o.height


class World:
    """Geometry and time of one scene.

    Attributes:
        scene: the scene it was built from.
        t: the current time (s).
        bounds: (xmin, ymin, xmax, ymax) of the arena.
        circles: (Nc, 4) x, y, radius, height; the last row is the human.
        boxes: (Nb, 7) x, y, half_length, half_width, cos(yaw), sin(yaw), height; the fence's last.
        n_fence: how many of the boxes are the fence (4 or 0).
    """

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.bounds = scene.bounds
        circles, boxes, moving = [], [], []
        shapes: list[tuple[Obstacle, tuple[float, float, float, float] | None]] = [(o, None) for o in scene.obstacles]
        shapes += [(m.obstacle, (m.t, m.duration, *m.velocity)) for m in scene.moving_obstacles]
        for o, motion in shapes:
            if isinstance(o, Cylinder):
                circles.append((o.x, o.y, o.radius, o.height))
                index = ("c", len(circles) - 1)
            else:
                cx, cy, hl, hw, yaw, h = _box_params(o)
                boxes.append((cx, cy, hl, hw, math.cos(yaw), math.sin(yaw), h))
                index = ("b", len(boxes) - 1)
            if motion is not None:
                moving.append((*index, *motion))
        self.n_fence = 4 if scene.fence else 0
        if scene.fence:
            boxes += fence_boxes(scene.bounds)
        tg = scene.target
        circles.append((*tg.start, tg.radius, tg.height))
        self._circles0 = np.array(circles, dtype=np.float64).reshape(-1, 4)
        self._boxes0 = np.array(boxes, dtype=np.float64).reshape(-1, 7)
        self.circles = self._circles0.copy()
        self.boxes = self._boxes0.copy()
        self._moving = moving
        self._target_path = np.array([tg.start, *tg.path], dtype=np.float64)
        seg = np.linalg.norm(np.diff(self._target_path, axis=0), axis=1)
        self._target_s = np.concatenate([[0.0], np.cumsum(seg)])
        self.t = 0.0
        self.step(0.0)

    @property
    def n_primitives(self) -> int:
        """Number of solids (circles, human included, then boxes)."""
        return len(self.circles) + len(self.boxes)

    @property
    def target_xy(self) -> np.ndarray:
        """(2,) the human's centre now."""
        return self.circles[-1, :2].copy()

    def target_at(self, t: float) -> np.ndarray:
        """(2,) the human's centre at time ``t``: it walks its path at constant speed after ``start_time``."""
        tg = self.scene.target
        s = tg.speed * max(0.0, t - tg.start_time)
        if len(self._target_path) == 1 or s <= 0.0:
            return self._target_path[0].copy()
        return np.array([np.interp(s, self._target_s, self._target_path[:, k]) for k in (0, 1)])

    def step(self, t: float) -> None:
        """Moves the moving obstacles and the human to their positions at absolute time ``t`` (s)."""
        self.t = float(t)
        for kind, i, t0, duration, vx, vy in self._moving:
            dt = min(max(self.t - t0, 0.0), duration)
            arr, arr0 = (self.circles, self._circles0) if kind == "c" else (self.boxes, self._boxes0)
            arr[i, 0], arr[i, 1] = arr0[i, 0] + vx * dt, arr0[i, 1] + vy * dt
        self.circles[-1, :2] = self.target_at(self.t)

    # ---- distance queries -------------------------------------------------------------------------------------

    def clearance(self, xy: np.ndarray, include_target: bool = True, include_fence: bool = True) -> float | np.ndarray:
        """Signed distance from points to the nearest solid surface (negative inside); ``inf`` if none.

        Args:
            xy: (..., 2) points in the world.
            include_target: whether the human's body counts as an obstacle.
            include_fence: whether the arena's fence (if any) counts.

        Returns:
            (...) distances, or a float for a single (2,) point.
        """
        xy = np.asarray(xy, dtype=np.float64)
        px, py = xy[..., 0][..., None], xy[..., 1][..., None]
        c = self.circles if include_target else self.circles[:-1]
        b = self.boxes if include_fence else self.boxes[: len(self.boxes) - self.n_fence]
        d = np.full(xy.shape[:-1], np.inf)
        if len(c):
            d = np.minimum(d, circle_sdf(px, py, c[:, 0], c[:, 1], c[:, 2]).min(-1))
        if len(b):
            d = np.minimum(d, box_sdf(px, py, b[:, 0], b[:, 1], b[:, 2], b[:, 3], b[:, 4], b[:, 5]).min(-1))
        return float(d) if d.ndim == 0 else d

    def fence_clearance(self, xy: np.ndarray) -> float | np.ndarray:
        """Signed distance (..., 2) -> (...) from points to the fence (``inf`` without one)."""
        xy = np.asarray(xy, dtype=np.float64)
        if not self.n_fence:
            return float("inf") if xy.ndim == 1 else np.full(xy.shape[:-1], np.inf)
        b = self.boxes[len(self.boxes) - self.n_fence :]
        px, py = xy[..., 0][..., None], xy[..., 1][..., None]
        d = box_sdf(px, py, b[:, 0], b[:, 1], b[:, 2], b[:, 3], b[:, 4], b[:, 5]).min(-1)
        return float(d) if d.ndim == 0 else d

    def collides(self, xy: np.ndarray, radius: float, include_target: bool = True) -> bool | np.ndarray:
        """Whether a circular footprint of ``radius`` at ``xy`` (..., 2) touches a solid (clearance <= radius)."""
        d = self.clearance(xy, include_target)
        return bool(d <= radius) if isinstance(d, float) else d <= radius

    def occupancy(
        self,
        resolution: float = 0.1,
        inflate: float = 0.0,
        include_target: bool = True,
        bounds: tuple[float, float, float, float] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """An occupancy raster for planners: a cell is occupied when its centre's clearance is <= ``inflate``.

        Args:
            resolution: cell size (m).
            inflate: inflation radius (m), e.g. the robot's footprint radius.
            include_target: whether the human occupies cells.
            bounds: (xmin, ymin, xmax, ymax); the scene's bounds by default.

        Returns:
            (grid, origin): grid (ny, nx) bool, ``grid[i, j]`` is the cell whose centre is
            ``origin + ((j + 0.5) * resolution, (i + 0.5) * resolution)``; origin (2,) the lower-left corner.
        """
        x0, y0, x1, y1 = bounds or self.bounds
        nx, ny = max(1, round((x1 - x0) / resolution)), max(1, round((y1 - y0) / resolution))
        xs = x0 + (np.arange(nx) + 0.5) * resolution
        ys = y0 + (np.arange(ny) + 0.5) * resolution
        pts = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny, nx, 2)
        grid = np.empty((ny, nx), bool)
        rows = max(1, _CELLS_X_SOLIDS // (nx * (len(self.circles) + len(self.boxes) + 1)))  # bounded memory
        for i in range(0, ny, rows):
            grid[i : i + rows] = self.clearance(pts[i : i + rows], include_target) <= inflate
        return grid, np.array([x0, y0])

    # ---- ray casting ------------------------------------------------------------------------------------------

    def ray_hits(self, origin: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, ...]:
        """Entry and exit ranges of 2-D rays through every solid (circles, human included, then boxes).

        Args:
            origin: (2,) ray origin in the world.
            dx, dy: (*R) unit ray directions in the world.

        Returns:
            (r_in, r_out, top): r_in, r_out (P, *R) ranges (``inf`` = miss); top (P,) solid heights.
        """
        ox, oy = float(origin[0]), float(origin[1])
        extra = (None,) * np.ndim(dx)
        c, b = self.circles, self.boxes
        ci, co = circle_ray(ox, oy, dx, dy, *(c[(slice(None), k, *extra)] for k in range(3)))
        if not len(b):
            return ci, co, c[:, 3]
        bi, bo = box_ray(ox, oy, dx, dy, *(b[(slice(None), k, *extra)] for k in range(6)))
        return np.concatenate([ci, bi]), np.concatenate([co, bo]), np.concatenate([c[:, 3], b[:, 6]])

    def occluded(self, eye: np.ndarray, eye_z: float, point: np.ndarray, point_z: float) -> bool:
        """Whether an obstacle (not the human) blocks the 3-D line of sight from ``eye`` to ``point``.

        Args:
            eye, point: (2,) floor-plan positions; eye_z, point_z: their heights (m).
        """
        return bool(self.sight_blocked(eye, eye_z, np.asarray(point)[None], np.array([point_z]))[0])

    def sight_blocked(self, eye: np.ndarray, eye_z: float, points: np.ndarray, points_z: np.ndarray) -> np.ndarray:
        """Whether an obstacle (not the human) blocks each 3-D line of sight from ``eye`` to ``points``.

        Args:
            eye: (2,) floor-plan position of the eye; eye_z: its height (m).
            points: (N, 2) floor-plan positions; points_z: (N,) their heights (m).

        Returns:
            (N,) bool.
        """
        eye = np.asarray(eye, dtype=np.float64)
        delta = np.asarray(points, dtype=np.float64).reshape(-1, 2) - eye
        dist = np.hypot(delta[:, 0], delta[:, 1])  # (N,)
        safe = np.maximum(dist, 1e-9)
        r_in, r_out, top = self.ray_hits(eye, delta[:, 0] / safe, delta[:, 1] / safe)  # (P, N), (P, N), (P,)
        keep = np.arange(len(top)) != len(self.circles) - 1  # skip the human
        r_in, r_out, top = r_in[keep], r_out[keep], top[keep, None]
        slope = (np.asarray(points_z, dtype=np.float64) - eye_z) / safe  # (N,)
        hit = r_in < dist
        r_end = np.minimum(r_out, dist)
        # the sight line is under the top somewhere in [r_in, r_end] iff it is at one of the ends (it is straight)
        with np.errstate(invalid="ignore"):
            under = np.minimum(eye_z + slope * r_in, eye_z + slope * r_end) <= top
        return np.any(hit & under, axis=0) & (dist >= 1e-9)
