"""Beyond the paper: pick one of K sampled plans by clearance, and a collision monitor on the commands.

A diffusion policy gives a distribution of plans. With ``candidates = K > 1`` the runner draws K noise
samples, runs them through the planner as one batch and :func:`select` keeps one; the paper runs a single
sample (K = 1, the default, which skips all of this). No learning is involved:

- **Obstacle points.** The current depth frame becomes a robot-frame scan (``viden.scan.depth_scan``: per
  image column the nearest point between ``min_height`` and ``max_height`` above the floor). With
  ``runner.memory_s`` > 0 the scans of the last ``memory_s`` seconds are kept too, moved into the current body
  frame by odometry (``viden.scanmemory.ScanMemory``, the same memory ViDEN-M's obstacle raster is made of), so
  that a wall that has left the 90-degree view still counts. Points within ``target_clearance`` of the target
  (the person's own body) are dropped, or the approach itself would be refused.
- **Rejection.** A candidate whose executed path (the polyline from the robot through its executed
  waypoints) passes within ``radius + margin`` of a point is rejected.
- **Preference.** Among the rest the one whose last executed waypoint is nearest the intermediate goal wins;
  with the goal masked (no target, no memory), the one nearest the mean end point of all candidates (the
  policy's "typical" plan). With ``prefer="policy"`` the goal plays no part in it: the one whose end point is
  nearest, in sum, to all K candidates' end points wins (the medoid: a plan of the mode most samples fall in),
  so that selection only vetoes, and a policy that goes round an obstacle is not steered into the way nearest
  the goal. With ``prefer="sample"`` the first candidate (the plan a single-sample runner draws from the same
  noise stream) wins unless it is rejected, and the medoid of the others otherwise: the paper's runner with a
  veto. With a goal, a candidate on the other side of the previous choice (the sign of
  its mean lateral offset from the line to the goal) pays ``hysteresis`` metres, so consecutive plans keep to
  one side instead of hopping between the modes of the distribution. With the goal masked there is no line to
  keep a side of: the side would be the turn's, and holding it circles the robot (round a person hidden behind
  a pole, out of view all the while), so no candidate pays.
- **All rejected:** the runner stops, with the reason. With ``commit_steps`` > 0 (off by default) the candidate
  with the most clearance is still driven when its first ``commit_steps`` waypoints (what the robot executes
  before the next plans: 5 = 0.5 s at 10 Hz) keep the bare radius to every point: the margin becomes a
  preference and the footprint the limit, so that a robot stopped next to an obstacle can move on.

The **collision monitor** (nav2 ``collision_monitor`` semantics) is applied last, to whatever trajectory is
about to be executed, on the same points: a polygon ``stop`` zone around the footprint and a larger
``slowdown`` zone, each triggered by at least ``min_points`` points inside it; the stop zone stops the robot,
the slow-down zone re-times the trajectory to ``slowdown_ratio`` of its speed (the same path, each waypoint
``ratio`` as far along it). Zones are rectangles in the body frame given by how far they reach beyond the
footprint ahead, behind and to each side, or explicit polygons.

**A way out of a stop** (``monitor.escape_s`` > 0): when every candidate is rejected or the stop zone is
triggered, the runner first turns the robot in place toward the most open bearing of the points it holds
(:func:`open_bearing`: the free distance along each bearing, ties to the one nearest the goal) for up to
``escape_s`` seconds of being blocked, and only then reports the stop. A turn in place cannot bring a round
footprint nearer anything, and the turned camera shows the policy another view.

**A remembered goal the robot makes no progress toward** (``monitor.progress_s`` > 0): the last detection of a
person who walked out of view stays the goal for ``memory_max_age`` seconds. Where the person was last seen can be
the end of the wall they walked behind: the policy slows down as it arrives there, the monitor slows it again, and
it stands before a goal it cannot reach while the person walks on. When the robot, steering for a remembered spot
within ``progress_near`` of it, has not got ``progress_m`` from where it stood for ``progress_s`` seconds (nav2's
progress checker: its default asks for 0.5 m in 10 s), the runner forgets the detection and the policy searches,
as it does once the memory expires. A remembered spot further on is not checked: a robot slowed in a corridor on
the way to a person beyond it still makes for them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from viden.errors import ConfigError
from viden.geometry import wrap_angle
from viden.scan import depth_scan, path_clearance, without_target

PREFERENCES = ("goal", "policy", "sample")
"""``SelectionParams.prefer``: the candidate nearest the goal, the medoid of the candidates, or the first candidate
unless it is rejected (then the medoid of the rest)."""


def _check(name: str, values: dict[str, bool], obj) -> None:
    bad = [k for k, ok in values.items() if not ok]
    if bad:
        raise ConfigError(f"{name}: invalid {', '.join(f'{k}={getattr(obj, k)!r}' for k in bad)}")


@dataclass(frozen=True)
class SelectionParams:
    """How a plan is chosen among K candidates (metres, frames).

    Attributes:
        margin: clearance beyond the robot's radius that a candidate's executed path must keep to every point.
        min_height, max_height: the band above the floor whose depth points are obstacles.
        target_clearance: points this close to the target are its body, not obstacles.
        hysteresis: metres of goal distance a candidate on the other side of the previous choice pays (with a
            goal only).
        commit_steps: when every candidate is rejected, the waypoints of the clearest one that must keep the bare
            radius for it to be driven anyway (0: stop; the default).
        prefer: which of the candidates that clear the points wins: "goal" (the default: the one ending nearest
            the goal), "policy" (the medoid of the K end points, whatever the goal) or "sample" (the first
            candidate, the single-sample runner's plan, unless it is rejected; then the medoid of the others).
    """

    margin: float = 0.1
    min_height: float = 0.05
    max_height: float = 1.5
    target_clearance: float = 0.6
    hysteresis: float = 0.3
    commit_steps: int = 0
    prefer: str = "goal"

    def __post_init__(self):
        _check(
            "runner.selection",
            {
                "margin": math.isfinite(self.margin) and self.margin >= 0,
                "min_height": math.isfinite(self.min_height),
                "max_height": math.isfinite(self.max_height) and self.max_height > self.min_height,
                "target_clearance": math.isfinite(self.target_clearance) and self.target_clearance >= 0,
                "hysteresis": math.isfinite(self.hysteresis) and self.hysteresis >= 0,
                "commit_steps": isinstance(self.commit_steps, int)
                and not isinstance(self.commit_steps, bool)
                and self.commit_steps >= 0,
                "prefer": self.prefer in PREFERENCES,
            },
            self,
        )


@dataclass(frozen=True)
class Zone:
    """A monitor zone: the footprint's bounding square grown ahead, behind and to each side, or a polygon.

    Attributes:
        ahead, behind, side: metres the rectangle reaches beyond the footprint radius (x forward, y left).
        polygon: explicit (N >= 3) vertices (x, y) in the body frame; replaces the rectangle when given.
    """

    ahead: float
    behind: float
    side: float
    polygon: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self):
        if self.polygon is not None:
            poly = tuple((float(x), float(y)) for x, y in self.polygon)
            if len(poly) < 3 or not np.isfinite(poly).all():
                raise ConfigError(f"monitor zone: polygon needs >= 3 finite (x, y) vertices, got {self.polygon!r}")
            object.__setattr__(self, "polygon", poly)
        _check(
            "monitor zone",
            {k: math.isfinite(getattr(self, k)) and getattr(self, k) >= 0 for k in ("ahead", "behind", "side")},
            self,
        )

    def vertices(self, radius: float) -> np.ndarray:
        """(N, 2) polygon vertices for a footprint of ``radius``, counter-clockwise for the rectangle."""
        if self.polygon is not None:
            return np.asarray(self.polygon, np.float64)
        a, b, s = radius + self.ahead, radius + self.behind, radius + self.side
        return np.array([[a, -s], [a, s], [-b, s], [-b, -s]], np.float64)

    def count(self, points: np.ndarray, radius: float) -> int:
        """How many of the (N, 2) body-frame points lie inside the zone."""
        return int(points_in_polygon(points, self.vertices(radius)).sum())


@dataclass(frozen=True)
class MonitorParams:
    """The collision monitor (nav2 ``collision_monitor``): stop and slow-down zones on the depth points.

    Attributes:
        enabled: apply the monitor (off by default: the paper has none).
        stop: the stop zone (default: 0.15 m beyond the footprint ahead, the footprint itself behind and aside).
        slowdown: the slow-down zone (default: 0.6 m ahead, 0.1 m to each side beyond the footprint).
        min_points: points inside a zone that trigger it (fewer are noise).
        slowdown_ratio: the speed factor inside the slow-down zone, in (0, 1].
        escape_s: seconds of being blocked (every candidate rejected, or the stop zone triggered) during which
            the robot turns in place toward the most open bearing before the stop is reported (0: stop at once).
        escape_reach: metres along a bearing beyond which it counts as open (:func:`open_bearing`).
        progress_s, progress_m: the progress check on a remembered goal (nav2's ``progress_checker``): while the
            goal comes from the last detection (the person out of view) and that spot is within ``progress_near``
            metres, the robot must get ``progress_m`` metres away (by odometry) from where it stood within
            ``progress_s`` seconds, or the detection is forgotten before ``memory_max_age`` and the policy searches
            with the goal masked (0: no check).
        progress_near: metres from the robot within which a remembered spot is checked: where the policy slows
            to arrive. A robot crawling through a corridor toward a person further on is not checked.
        search_progress_s: the same check on a ViDEN-M's search point, wherever it lies: while the search state
            searches, the robot must get ``progress_m`` metres from where it stood within this many seconds, or
            the point is given up (``viden.scanmemory.SearchState.give_up``: look around, then a new point ahead;
            0: no check, the operator's rule keeps a point until it is reached).
    """

    enabled: bool = False
    stop: Zone = field(default_factory=lambda: Zone(ahead=0.15, behind=0.0, side=0.0))
    slowdown: Zone = field(default_factory=lambda: Zone(ahead=0.6, behind=0.0, side=0.1))
    min_points: int = 3
    slowdown_ratio: float = 0.5
    escape_s: float = 0.0
    escape_reach: float = 2.0
    progress_s: float = 0.0
    progress_m: float = 0.5
    progress_near: float = 1.5
    search_progress_s: float = 0.0

    def __post_init__(self):
        for name in ("stop", "slowdown"):
            zone = getattr(self, name)
            if isinstance(zone, dict):
                object.__setattr__(self, name, Zone(**zone))
        _check(
            "runner.monitor",
            {
                "enabled": isinstance(self.enabled, bool),
                "min_points": isinstance(self.min_points, int) and self.min_points >= 1,
                "slowdown_ratio": math.isfinite(self.slowdown_ratio) and 0 < self.slowdown_ratio <= 1,
                "escape_s": math.isfinite(self.escape_s) and self.escape_s >= 0,
                "escape_reach": math.isfinite(self.escape_reach) and self.escape_reach > 0,
                "progress_s": math.isfinite(self.progress_s) and self.progress_s >= 0,
                "progress_m": math.isfinite(self.progress_m) and self.progress_m > 0,
                "progress_near": math.isfinite(self.progress_near) and self.progress_near > 0,
                "search_progress_s": math.isfinite(self.search_progress_s) and self.search_progress_s >= 0,
            },
            self,
        )


def params_from_dict(cls, d: dict[str, Any] | Any, where: str):
    """``cls(**d)`` for a dict (unknown keys named), ``d`` itself for an instance, defaults for None."""
    if d is None:
        return cls()
    if isinstance(d, cls):
        return d
    if not isinstance(d, dict):
        raise ConfigError(f"{where}: expected a mapping of {cls.__name__} fields, got {d!r}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; known: {sorted(known)}")
    return cls(**d)


def to_plain(params) -> dict[str, Any]:
    """A dataclass of this module as plain YAML / JSON values (tuples as lists)."""

    def plain(v):
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    return plain(asdict(params))


# ---- geometry ------------------------------------------------------------------------------------------------------


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(N,) bool: which (N, 2) points lie inside the (M, 2) polygon (even-odd rule; the boundary may go either way)."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    v = np.asarray(polygon, np.float64)
    x, y = p[:, :1], p[:, 1:]
    x0, y0 = v[:, 0], v[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return ((crosses & (x < at)).sum(axis=1) % 2) == 1


def retime(waypoints: np.ndarray, ratio: float) -> np.ndarray:
    """The same path at ``ratio`` of the speed: waypoint k moves to where the plan was at step ``(k + 1) ratio``.

    Args:
        waypoints: (n, 3) (x, y, yaw) from the origin, one per frame.
        ratio: speed factor in (0, 1].

    Returns:
        (n, 3) float32 (the yaw interpolated on the unwrapped angle).
    """
    wp = np.asarray(waypoints, np.float64)
    full = np.concatenate([np.zeros((1, 3)), wp])
    full[:, 2] = np.unwrap(full[:, 2])
    t = ratio * np.arange(1, len(wp) + 1)
    idx = np.arange(len(full))
    out = np.stack([np.interp(t, idx, full[:, j]) for j in range(3)], axis=-1)
    out[:, 2] = (out[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return out.astype(np.float32)


# ---- the obstacle points ------------------------------------------------------------------------------------------


def obstacle_points(
    depth_m: np.ndarray,
    camera,
    camera_height: float,
    camera_pitch: float,
    params: SelectionParams,
    target: np.ndarray | None = None,
) -> np.ndarray:
    """(N, 2) body-frame obstacle points of one depth frame (metres at the camera's resolution), the target's body
    (points within ``params.target_clearance`` of ``target``) removed."""
    pts = depth_scan(depth_m, camera, camera_height, camera_pitch, params.min_height, params.max_height)
    return without_target(pts, target, params.target_clearance)


# ---- choosing -----------------------------------------------------------------------------------------------------


@dataclass
class Choice:
    """The outcome of :func:`select`.

    Attributes:
        index: the chosen candidate, or None when every one was rejected.
        rejected: (K,) bool, a candidate's executed path comes too close to a point.
        clearance: (K,) metres from each executed path to the nearest point, exact up to radius + margin (beyond
            it, the nearest of the points within that distance of the paths' bounding box; inf without any).
        side: the chosen candidate's side (+1 left, -1 right, 0 on the line) for the next call's hysteresis.
        fallback: every candidate was rejected and ``index`` is the clearest one, driven because its first
            ``commit_steps`` waypoints keep the bare radius.
    """

    index: int | None
    rejected: np.ndarray
    clearance: np.ndarray
    side: int
    fallback: bool = False


def near_paths(paths: np.ndarray, points: np.ndarray, reach: float) -> np.ndarray:
    """The (M, 2) points within ``reach`` of the bounding box of the (K, n, 2) paths and the origin: the only ones
    that can come within ``reach`` of a path, so that clearance checks against remembered points (thousands, most of
    them behind the robot) cost what the points near the way ahead cost."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    flat = np.concatenate([np.asarray(paths, np.float64).reshape(-1, 2), np.zeros((1, 2))])
    low, high = flat.min(axis=0) - reach, flat.max(axis=0) + reach
    return pts[((pts >= low) & (pts <= high)).all(axis=1)]


def sides(paths: np.ndarray, goal: np.ndarray | None) -> np.ndarray:
    """(K,) +1 / -1 / 0: the sign of each path's mean lateral offset from the line to the goal (forward for a goal at
    the robot). All 0 with the goal masked: there is no line, and the side of a turn is no side to keep."""
    paths = np.asarray(paths, np.float64)
    if goal is None:
        return np.zeros(len(paths), int)
    g = np.array([1.0, 0.0]) if not np.hypot(*goal[:2]) > 1e-6 else np.asarray(goal[:2], np.float64)
    g = g / np.hypot(*g)
    lateral = (g[0] * paths[..., 1] - g[1] * paths[..., 0]).mean(axis=-1)
    return np.where(np.abs(lateral) < 0.05, 0, np.sign(lateral)).astype(int)


def select(
    paths: np.ndarray,
    points: np.ndarray,
    goal: np.ndarray | None,
    radius: float,
    params: SelectionParams,
    previous_side: int = 0,
) -> Choice:
    """Chooses one of K candidate paths.

    Args:
        paths: (K, n, 2) executed body-frame positions of each candidate.
        points: (N, 2) obstacle points.
        goal: (2,) the intermediate goal, or None when it is masked.
        radius: the robot's footprint radius (m).
        params: margin and hysteresis.
        previous_side: the side of the previous choice (0 = none).

    Returns:
        A :class:`Choice`: ``index`` None when every candidate is rejected and even the clearest one's first
        ``commit_steps`` waypoints come within ``radius`` of a point.
    """
    paths = np.asarray(paths, np.float64)
    clearance = path_clearance(paths, near_paths(paths, points, radius + params.margin))
    rejected = clearance < radius + params.margin
    ends = paths[:, -1]
    if params.prefer in ("policy", "sample"):
        cost = np.linalg.norm(ends[:, None] - ends[None], axis=-1).sum(axis=1)  # to every end point, its own too
        if params.prefer == "sample":
            cost[0] = -np.inf  # the single-sample runner's own plan, whenever it clears the points
    else:
        aim = np.asarray(goal, np.float64)[:2] if goal is not None else ends.mean(axis=0)
        cost = np.hypot(*(ends - aim).T)
    side = sides(paths, goal)
    if previous_side and params.prefer == "goal":  # the medoid keeps to its mode without a side to hold
        cost = cost + params.hysteresis * ((side != previous_side) & (side != 0))
    if rejected.all():
        best = int(np.argmax(clearance))
        if params.commit_steps and path_clearance(paths[best : best + 1, : params.commit_steps], points)[0] >= radius:
            return Choice(best, rejected, clearance, int(side[best]) or previous_side, fallback=True)
        return Choice(None, rejected, clearance, 0)
    index = int(np.argmin(np.where(rejected, np.inf, cost)))
    return Choice(index, rejected, clearance, int(side[index]) or previous_side)


def monitor(
    waypoints: np.ndarray, points: np.ndarray, radius: float, params: MonitorParams
) -> tuple[np.ndarray, str | None, float]:
    """Applies the collision monitor to the trajectory about to be executed (``radius``: the footprint's).

    Returns:
        (waypoints, stop reason or None, speed factor): the stop zone's reason stops the robot; the slow-down
        zone returns the re-timed trajectory and ``slowdown_ratio``; otherwise the input and 1.0.
    """
    n_stop = params.stop.count(points, radius)
    if n_stop >= params.min_points:
        return waypoints, f"monitor: {n_stop} depth points in the stop zone (min_points {params.min_points})", 0.0
    if params.slowdown.count(points, radius) >= params.min_points:
        return retime(waypoints, params.slowdown_ratio), None, params.slowdown_ratio
    return waypoints, None, 1.0


# ---- the way out of a stop ----------------------------------------------------------------------------------------


def open_bearing(
    points: np.ndarray, clearance: float, goal: np.ndarray | None, reach: float = 2.0, bins: int = 36
) -> tuple[float, float]:
    """The most open bearing around the robot: where a body of half-width ``clearance`` travels furthest.

    For each of ``bins`` bearings (every 10 degrees by default, from straight behind) the free distance is how
    far along it the nearest point within ``clearance`` of the ray lies (``reach`` when none is nearer). The
    largest free distance wins; among equals, the bearing nearest the goal's (straight ahead without a goal).

    Args:
        points: (N, 2) body-frame obstacle points (the current scan and the remembered ones).
        clearance: the footprint radius plus the margin (m).
        goal: (2,) body-frame goal, or None.
        reach: free distance beyond which a bearing counts as fully open (m).
        bins: bearings tried.

    Returns:
        (bearing in rad in [-pi, pi), its free distance in m).
    """
    theta = -math.pi + 2 * math.pi * np.arange(bins) / bins
    u = np.stack([np.cos(theta), np.sin(theta)])  # (2, B)
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    along, lateral = pts @ u, np.abs(pts[:, :1] * u[1] - pts[:, 1:] * u[0])  # (N, B) each
    blocking = (along > 0) & (lateral < clearance)
    free = np.minimum(np.where(blocking, along, np.inf).min(axis=0, initial=np.inf), reach)
    aim = 0.0 if goal is None or not np.hypot(*goal[:2]) > 1e-6 else math.atan2(goal[1], goal[0])
    off = np.abs(wrap_angle(theta - aim))
    best = np.flatnonzero(free >= free.max() - 1e-9)
    j = int(best[np.argmin(off[best])])
    return float(theta[j]), float(free[j])


def turn_in_place(bearing: float, n: int, max_turn: float) -> np.ndarray:
    """(n, 3) float32 waypoints that stay at the origin and turn toward ``bearing`` by at most ``max_turn`` rad a
    step (then hold it)."""
    k = np.arange(1, n + 1)
    yaw = np.sign(bearing) * np.minimum(k * max_turn, abs(bearing))
    return np.stack([np.zeros(n), np.zeros(n), yaw], axis=-1).astype(np.float32)
