"""A map-free depth-camera controller: head for the target around what the camera shows, or move on and search.

What it uses is what the policy has at run time: the current depth frame, the detected target (body frame)
when there is one, and the pose estimate (odometry) to carry recent obstacle points and the last seen target
along. No map of the scene. Per frame:

1. **Scan**: the depth frame's obstacle points (``viden.scan.depth_scan``: 0.05-1.5 m above the floor, the
   nearest per image column), kept in the odometry frame for ``scan_memory_s``: what is or was recently in view.
2. **Goal**: the target seen now, else the last seen target's position for ``target_memory_s``, else a
   *search point*: ``search_distance`` ahead of where the episode started, along its start heading (a robot is
   started facing its target, roughly), or on from where the target was lost. Searching walks there around
   obstacles (looking behind what hid the target), then looks around, turning on the spot for ``look_s``,
   and sets the next search point ahead along its heading; the same on arrival at a remembered target.
   ``search`` says how the search point is chosen: ``kept`` (as above), or anew every frame from what the
   walker has now, with no memory of where the search began: ``ahead`` (along the current heading) or
   ``farthest`` (along the bearing of the current depth frame that is free farthest).
3. **Way**: a shortest route on a local raster around the walker (``grid_*``), where the remembered points
   inflated by ``radius + margin`` are blocked, cells near them cost more (``room``) and everything unseen is
   free; to the goal, or to the reachable
   cell nearest it. A gap or the end of a wall is taken once it has been seen; with no route at ``margin`` a
   tighter one is tried (a narrow gap). The heading is the bearing of the route's point ``carrot`` metres on.
4. **Speed**: slower near obstacles (the nearest remembered point within ``slow_distance`` of the footprint),
   turning (on the spot when the way ahead is more than 110 degrees off), and on the final approach; standing
   still, facing the target, within ``stop_distance`` of it.
5. **Plan**: ``horizon`` waypoints (x, y, yaw) in the body frame, one per frame, at that speed along the
   route, the yaw turning towards the way ahead at up to ``max_yaw_rate``.

It is the demonstrator's operator (``viden.demos.operator``, realisable: it reacts only to what its own
camera sees and saw) and the classical row of the evaluation (``viden.evaluation.reference``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.ndimage import distance_transform_edt, minimum_filter1d
from scipy.sparse.csgraph import dijkstra

from viden.camera import Intrinsics
from viden.detection import occluder_sighting
from viden.geometry import to_body, to_world, wrap_angle
from viden.scan import depth_scan
from viden.scanmemory import ScanMemory, SearchState
from viden.sim.planning import GridGraph

_BODY = 0.5  # scan points this near the target (m) are the person's body, not obstacles
_COS_STILL = math.cos(math.radians(110.0))  # a way ahead more than 110 deg off: the walker turns on the spot
_FAR = 8.0  # m: a depth column with nothing nearer is this far (the ``farthest`` search's cap)
SEARCHES = ("kept", "ahead", "farthest")
"""How a search point is chosen (``ReactiveParams.search``)."""


@dataclass(frozen=True)
class ReactiveParams:
    """The controller's parameters (m, s, rad unless said).

    Attributes:
        radius: footprint radius.
        margin: clearance kept beyond the footprint; tight_margin: the clearance accepted when no route exists
            with ``margin`` (a gap of 1.0 m for a 0.7 m robot).
        detour: 0 (off), or the ratio above which the route at ``margin`` counts as a detour: when it is longer than
            ``detour`` times the route at ``tight_margin`` plus 1 m, and the tight one ends as near the goal (within
            0.1 m), the tight one is taken (a seen gap, say a doorway, over the way round a wall whose end is out of
            view, and so free). With it on, the tight route is planned every frame (two shortest-path searches).
        max_speed: cruise speed (m/s); max_yaw_rate: the plan's yaw rate limit (rad/s).
        carrot: the route point the heading aims at (m along the route).
        room, roominess: a route cell less than ``room`` beyond the margin from an obstacle costs up to
            ``1 + roominess`` times more, so that routes keep away from obstacles where there is room.
        slow_distance: within this distance of the footprint, obstacles slow the walker (to 40 % at contact).
        stop_distance: the walk ends this close to the target (m, from the camera to the person's front, which is
            what box + depth measure).
        search_distance: how far ahead a search point lies (m); look_s: how long the walker turns on the spot to
            look around at a search point (0: it never turns on the spot to look, it walks on to the next one).
        search: how the search point is chosen. "kept" (the operator's way): set ``search_distance`` ahead when
            the search begins and kept until reached. "ahead": set ``search_distance`` ahead of the current
            heading every frame. "farthest": set every frame ``search_distance`` along the bearing of the current
            depth frame whose column range, the minimum over ``search_window`` rad around it and capped at 8 m,
            is the largest (less 0.5 m per rad off straight ahead, so that ties go straight on). "ahead" and
            "farthest" keep no memory of where the search began: a policy that sees only its last frames can
            imitate them.
        scan_memory_s: how long obstacle points are remembered; target_memory_s: the last seen target.
        target_gate_m: beyond the operator of the demos (0, off): a sighting more than this nearer than the last
            accepted one, and farther from it than a person walks meanwhile, is taken for something in front of the
            person and ignored (``viden.detection.occluder_sighting``, the rule of ``runner.target_gate_m``).
        min_height, max_height: the band above the floor that is an obstacle.
        grid_ahead, grid_behind, grid_side, grid_res: the local raster (m ahead, behind, to each side; cell).
        horizon: waypoints planned; dt: their spacing (s).
    """

    radius: float = 0.35
    margin: float = 0.15
    tight_margin: float = 0.04
    detour: float = 0.0
    max_speed: float = 1.0
    max_yaw_rate: float = 1.5
    carrot: float = 1.0
    room: float = 0.6
    roominess: float = 2.0
    slow_distance: float = 0.3
    stop_distance: float = 0.5
    search_distance: float = 6.0
    look_s: float = 4.0
    search: str = "kept"
    search_window: float = 0.19
    scan_memory_s: float = 6.0
    target_memory_s: float = 10.0
    target_gate_m: float = 0.0
    min_height: float = 0.05
    max_height: float = 1.5
    grid_ahead: float = 7.0
    grid_behind: float = 2.0
    grid_side: float = 5.0
    grid_res: float = 0.1
    horizon: int = 32
    dt: float = 0.1

    def __post_init__(self) -> None:
        if self.search not in SEARCHES:
            raise ValueError(f"ReactiveParams.search must be one of {SEARCHES}, got {self.search!r}")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "search":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"ReactiveParams.{f.name} must be a finite number >= 0, got {v!r}")
        for name in ("radius", "max_speed", "dt", "grid_res", "carrot"):
            if getattr(self, name) <= 0:
                raise ValueError(f"ReactiveParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.horizon < 1:
            raise ValueError(f"ReactiveParams.horizon must be >= 1, got {self.horizon!r}")


@dataclass
class ReactivePlan:
    """One frame's decision.

    Attributes:
        waypoints: (horizon, 3) (x, y, yaw) in the body frame, one per ``dt``.
        speed: m/s of the plan; heading: the chosen heading (rad, body frame).
        mode: "target" (the target seen now), "memory" (the last seen target), "search" (none),
            "look" (turning on the spot at a search point), "blocked" (no way: turning on the spot) or "arrived".
        goal: (2,) the goal in the body frame.
        route: (N, 2) the local route in the body frame (empty when blocked or arrived).
    """

    waypoints: np.ndarray
    speed: float
    heading: float
    mode: str
    goal: np.ndarray
    route: np.ndarray


class ReactiveController:
    """The controller (see the module docstring); one instance per episode (``reset`` between).

    Args:
        params: its parameters.
        intrinsics: the depth camera (the frames' resolution).
        camera_height: the camera's height above the floor (m); camera_pitch: its downward tilt (rad).
    """

    def __init__(
        self, params: ReactiveParams, intrinsics: Intrinsics, camera_height: float, camera_pitch: float = 0.0
    ) -> None:
        self.p, self.intrinsics = params, intrinsics
        self.camera_height, self.camera_pitch = float(camera_height), float(camera_pitch)
        res = params.grid_res
        self._xs = np.arange(-params.grid_behind, params.grid_ahead, res) + res / 2  # (nx,) cell centres
        self._ys = np.arange(-params.grid_side, params.grid_side, res) + res / 2  # (ny,)
        self._start = (int(np.argmin(np.abs(self._ys))), int(np.argmin(np.abs(self._xs))))  # the walker's cell
        self._cx, self._cy = np.meshgrid(self._xs, self._ys)  # (ny, nx) cell centres
        self._graph = GridGraph(self._cx.shape)
        self.reset()

    def reset(self) -> None:
        """Forgets the remembered points, the target and the course."""
        self._memory = ScanMemory(self.p.scan_memory_s)  # the obstacle points of the last scan_memory_s
        p = self.p
        self._goals = SearchState(
            p.search_distance, p.look_s, p.target_memory_s, p.stop_distance, kept=p.search == "kept"
        )
        self._frame = np.zeros((0, 2))  # this frame's own scan points (body frame)
        self._route: np.ndarray | None = None  # the last route (odometry frame), kept while still good
        self._route_mode = ""
        self._side = 0.0  # the side (+1 left) kept around the obstacle being passed
        self.speed = 0.0
        self._sighting: tuple[np.ndarray, float] | None = None  # the last accepted sighting (odometry frame), stamp

    # ---- perception and goal ----

    def _points(self, depth: np.ndarray, stamp: float, pose: np.ndarray) -> np.ndarray:
        """All remembered obstacle points in the current body frame (this frame's included)."""
        pts = depth_scan(
            depth, self.intrinsics, self.camera_height, self.camera_pitch, self.p.min_height, self.p.max_height
        )
        self._frame = pts
        return self._memory.add(stamp, pts, pose)

    def _goal(self, target: np.ndarray | None, stamp: float, pose: np.ndarray) -> tuple[np.ndarray, str]:
        return self._goals.goal(stamp, pose, target, None if self.p.search == "kept" else self._search_offset)

    def _search_offset(self) -> np.ndarray:
        """Where a new search point lies in the body frame: ``search_distance`` straight ahead, or for the
        ``farthest`` search along the freest bearing of this frame's scan (see ``ReactiveParams.search``)."""
        p, k = self.p, self.intrinsics
        bearing = 0.0
        if p.search == "farthest":
            col = np.arange(k.width) + 0.5
            far = np.full(k.width, _FAR)
            pts = self._frame
            if len(pts):  # the scan's points back to their image columns (a point on the optical axis is cx)
                j = np.clip(np.floor(k.cx - pts[:, 1] / np.maximum(pts[:, 0], 1e-6) * k.fx), 0, k.width - 1)
                np.minimum.at(far, j.astype(int), np.minimum(np.hypot(pts[:, 0], pts[:, 1]), _FAR))
            window = max(1, round(p.search_window * k.fx)) | 1  # odd, in columns
            far = minimum_filter1d(far, window, mode="nearest")
            bearings = np.arctan2(k.cx - col, k.fx)
            bearing = float(bearings[int(np.argmax(far - 0.5 * np.abs(bearings)))])
        return p.search_distance * np.array([math.cos(bearing), math.sin(bearing)])

    # ---- the way ----

    def route(
        self,
        points: np.ndarray,
        goal: np.ndarray,
        margin: float,
        previous: np.ndarray | None = None,
        side: float = 0.0,
    ) -> tuple[np.ndarray, float] | None:
        """The local route towards ``goal`` and how far from the goal it ends, or None when enclosed.

        Cells within ``radius + margin`` of a point are blocked, all others (unseen ones too) are free; the route
        ends at the goal's cell or, when that is blocked or unreachable, at the reachable cell nearest it. A
        ``previous`` route (body frame) that is still free and ends about as near the goal is kept instead, and
        with ``side`` (+1 left, -1 right) the other half of the raster is closed beyond 0.3 m: the walker does not
        hesitate between two ways around an obstacle.

        Returns:
            ((N, 2) route in the body frame from the walker, metres from its end to the goal), or None.
        """
        p, res = self.p, self.p.grid_res
        ny, nx = self._cx.shape
        occ = np.zeros((ny, nx), dtype=bool)
        if len(points):
            j, i, inside = self._cells(points)
            occ[i[inside], j[inside]] = True
        clearance = distance_transform_edt(~occ) * res if occ.any() else np.full((ny, nx), np.inf)
        free = clearance > p.radius + margin
        # where there is room, keep away: up to (1 + roominess) x the cost within ``room`` beyond the margin
        penalty = p.roominess * np.clip(1.0 - (clearance - p.radius - p.margin) / p.room, 0.0, 1.0)
        if side:
            free &= side * self._cy > -0.3
        si, sj = self._start
        free[si, sj] = True  # the walker's own cell
        graph, limit = self._graph.csr(free, penalty), GridGraph.BLOCKED / 2
        dist, pred = dijkstra(graph, directed=True, indices=si * nx + sj, return_predecessors=True, limit=limit)
        reach = np.isfinite(dist)
        if reach.sum() <= 1:
            return None
        gx = float(np.clip(goal[0], self._xs[0], self._xs[-1]))
        gy = float(np.clip(goal[1], self._ys[0], self._ys[-1]))
        gap = np.hypot(self._cx - gx, self._cy - gy).ravel()
        node = int(np.argmin(np.where(reach, gap + 1e-3 * dist, np.inf)))
        end_gap = float(np.hypot(goal[0] - self._cx.flat[node], goal[1] - self._cy.flat[node]))
        cells = [node]
        while pred[node] >= 0:
            node = int(pred[node])
            cells.append(node)
        ii, jj = np.unravel_index(np.array(cells[::-1]), (ny, nx))
        route = np.stack([self._xs[jj], self._ys[ii]], axis=1)
        route[0] = 0.0
        kept = self._still_good(previous, free, goal, end_gap, float(dist[cells[0]]) * res)
        return kept if kept is not None else (route, end_gap)

    def _best_route(
        self, points: np.ndarray, goal: np.ndarray, previous: np.ndarray | None, side: float
    ) -> tuple[np.ndarray, float] | None:
        """The route at the full margin, or at the tight one when that gets nearer the goal (a narrow gap) or,
        with ``detour``, when the full one is a detour against it (a doorway instead of the way round its wall)."""
        p = self.p
        found = self.route(points, goal, p.margin, previous, side)
        if found is None or found[1] > 0.5 or p.detour > 0:
            tight = self.route(points, goal, p.tight_margin, previous, side)
            if tight is not None and (found is None or tight[1] < found[1] - 0.5 or self._detour(found, tight)):
                found = tight
        return found

    def _detour(self, found: tuple[np.ndarray, float], tight: tuple[np.ndarray, float]) -> bool:
        """Whether the route at the full margin is a detour against the tight one (``ReactiveParams.detour``)."""
        if self.p.detour <= 0 or tight[1] > found[1] + 0.1:
            return False
        return _length(found[0]) > self.p.detour * _length(tight[0]) + 1.0

    def _cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Column and row indices of body-frame points in the local raster, and which lie inside it."""
        j = np.floor((xy[:, 0] + self.p.grid_behind) / self.p.grid_res).astype(int)
        i = np.floor((xy[:, 1] + self.p.grid_side) / self.p.grid_res).astype(int)
        ny, nx = self._cx.shape
        return j, i, (i >= 0) & (i < ny) & (j >= 0) & (j < nx)

    def _still_good(
        self, previous: np.ndarray | None, free: np.ndarray, goal: np.ndarray, end_gap: float, length: float
    ) -> tuple[np.ndarray, float] | None:
        """The rest of the previous route from the walker, if it is near, still free and about as good."""
        if previous is None or len(previous) < 3:
            return None
        k = int(np.argmin(np.hypot(previous[:, 0], previous[:, 1])))
        rest = previous[k:].copy()
        if float(np.hypot(*rest[0])) > 0.3 or len(rest) < 3:
            return None
        j, i, inside = self._cells(rest[1:])
        if not inside.all() or not free[i, j].all():
            return None
        old_gap = float(np.hypot(*(goal - rest[-1])))
        old_length = _length(rest)
        if old_gap > end_gap + 0.5 or old_length > 1.3 * length + 1.0:
            return None
        rest[0] = 0.0
        return rest, old_gap

    # ---- one frame ----

    def step(
        self, depth: np.ndarray, stamp: float, target: np.ndarray | None, pose: np.ndarray | None = None
    ) -> ReactivePlan:
        """Plans from one frame.

        Args:
            depth: (H, W) z-depth in metres (0 = invalid) at the controller's intrinsics.
            stamp: the frame's time (s).
            target: (2,) the target detected now, body frame, or None.
            pose: (3,) pose estimate (odometry) now; None = no motion is known (nothing is carried along).

        Returns:
            The :class:`ReactivePlan`.
        """
        p = self.p
        pose = np.zeros(3) if pose is None else np.asarray(pose, dtype=np.float64)
        points = self._points(depth, stamp, pose)
        if target is not None and p.target_gate_m > 0:
            target = np.asarray(target, dtype=np.float64)
            if self._sighting is not None and occluder_sighting(
                to_body(pose, self._sighting[0]), stamp - self._sighting[1], target, p.target_gate_m
            ):
                target = None  # the tree in front of the person, not the person
            else:
                self._sighting = (to_world(pose, target), float(stamp))
        goal, mode = self._goal(target, stamp, pose)
        if mode == "look":
            return self._plan(math.pi / 2, 0.0, "look", goal, np.zeros((0, 2)))
        dist = float(np.hypot(*goal))
        if mode != "search" and dist <= p.stop_distance:
            return self._plan(math.atan2(goal[1], goal[0]), 0.0, "arrived", goal, np.zeros((0, 2)))
        if mode != "search" and len(points):  # the target's own body is where to go, not in the way
            points = points[np.hypot(points[:, 0] - goal[0], points[:, 1] - goal[1]) > _BODY]
        previous = to_body(pose, self._route) if self._route is not None and mode == self._route_mode else None
        found = self._best_route(points, goal, previous, 0.0)
        turn = _initial_turn(found[0]) if found is not None else 0.0
        if mode == "target":
            self._side = 0.0  # the target in view decides the way
        elif self._side and turn * self._side < -math.radians(25):  # it would switch sides: keep to the chosen one
            kept = self._best_route(points, goal, previous, self._side)
            if kept is not None and _length(kept[0]) >= 1.0:  # still a way on
                found, turn = kept, _initial_turn(kept[0])
        if abs(turn) > math.radians(25) and mode != "target":
            self._side = math.copysign(1.0, turn) if not self._side else self._side
        elif abs(turn) < math.radians(10):
            self._side = 0.0  # the way ahead is open: no side to keep
        if found is None or len(found[0]) < 2:  # enclosed: turn on the spot, towards the goal
            self._route = None
            return self._plan(math.copysign(math.pi / 2, goal[1]), 0.0, "blocked", goal, np.zeros((0, 2)))
        self._route, self._route_mode = to_world(pose, found[0]), mode
        route = _smooth(found[0])
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))])
        aim = np.array([np.interp(min(p.carrot, s[-1]), s, route[:, k]) for k in (0, 1)])
        heading = math.atan2(aim[1], aim[0])
        clear = float(np.hypot(points[:, 0], points[:, 1]).min()) - p.radius if len(points) else math.inf
        speed = p.max_speed * float(np.clip((clear - 0.02) / p.slow_distance, 0.4, 1.0))  # slow near obstacles
        # turning: slower the more the way ahead is off the heading, on the spot when it is behind
        turning = (math.cos(heading) - _COS_STILL) / (1.0 - _COS_STILL)
        speed *= float(np.clip(turning, 0.25, 1.0)) if turning > 0 else 0.0
        travel = float(s[-1])
        if mode != "search":
            speed = min(speed, p.max_speed * float(np.clip((dist - p.stop_distance) / 1.2, 0.15, 1.0)))
            travel = min(travel, dist - p.stop_distance)
        return self._plan(heading, speed, mode, goal, route, travel)

    def _plan(
        self,
        heading: float,
        speed: float,
        mode: str,
        goal: np.ndarray,
        route: np.ndarray,
        travel: float = 0.0,
    ) -> ReactivePlan:
        """Waypoints at ``speed`` along ``route`` (at most ``travel`` metres), the yaw turning (rate-limited)
        towards the way ahead, or towards ``heading`` where the walker stands."""
        p = self.p
        self.speed = speed
        wp = np.zeros((p.horizon, 3))
        if len(route) >= 2:
            s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))])
            along = lambda d: np.array([np.interp(d, s, route[:, k]) for k in (0, 1)])  # noqa: E731
        yaw, done = 0.0, 0.0
        for i in range(p.horizon):
            done = min(done + speed * p.dt, max(travel, 0.0))
            if speed > 0 and len(route) >= 2:
                xy = along(done)
                ahead = along(min(done + 0.3, s[-1])) - xy
                want = math.atan2(ahead[1], ahead[0]) if np.hypot(*ahead) > 0.05 else heading
            else:
                xy, want = (wp[i - 1, :2] if i else np.zeros(2)), heading
            yaw += float(np.clip(wrap_angle(want - yaw), -p.max_yaw_rate * p.dt, p.max_yaw_rate * p.dt))
            wp[i] = (xy[0], xy[1], yaw)
        return ReactivePlan(wp, speed, heading, mode, goal, route)


def _length(route: np.ndarray) -> float:
    """A body-frame route's length (m)."""
    return float(np.hypot(*np.diff(route, axis=0).T).sum()) if len(route) > 1 else 0.0


def _initial_turn(route: np.ndarray) -> float:
    """The bearing (rad) of a body-frame route's point 1 m on (0 when shorter than 0.3 m)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))])
    if s[-1] < 0.3:
        return 0.0
    x, y = (np.interp(min(1.0, s[-1]), s, route[:, k]) for k in (0, 1))
    return math.atan2(y, x)


def _smooth(route: np.ndarray) -> np.ndarray:
    """A grid route's staircase averaged over 5 points (the start kept): (N, 2) -> (N, 2)."""
    if len(route) < 5:
        return route
    k = np.ones(5) / 5.0
    padded = np.concatenate([np.repeat(route[:1], 2, 0), route, np.repeat(route[-1:], 2, 0)])
    out = np.stack([np.convolve(padded[:, c], k, mode="valid") for c in (0, 1)], axis=1)
    out[0] = route[0]
    return out
