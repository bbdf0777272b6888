"""The hand-held demonstrator: a person walking a depth camera through a simulated scene (paper II-A, IV-A).

The person knows the scene (privileged): the simulator's global planner (``viden.sim.planning``: optimal
grid search on the inflated occupancy raster, then shortcut smoothing) gives the route, the corners of which
are rounded like a walker's (kept only where the clearance stays). Along it the person walks like a person:

- a per-demo cruise speed, slower in turns (lateral-acceleration limit) and when not yet facing the way,
  bounded acceleration and deceleration, coming to rest at the end (``viden.demos.walking``);
- the camera looks ahead along the route (a look-ahead point ``lookahead`` metres on), turned part of the
  way towards the human (``watch_human``, at most ``watch_max_deg``: the operator keeps the target in view, so
  the camera faces an obstacle while the walk bends around it) and fully towards it within ``face_distance``,
  with a lag and a yaw-rate limit, plus smooth hand jitter in yaw; most walks start facing the human
  (``face_human_prob``);
- the camera is held 0.3-0.5 m above the floor with a slow variation;
- task-centric walks head for the human and stop ``stop_distance`` from it (0.8-1.0 m), facing it, replanning
  every ``replan_period`` seconds while the human walks, or at once when it moved more than ``replan_move``;
- task-agnostic walks wander through 2-3 random reachable goal points; the caller removes the human.

A walk is the ground truth (:class:`Walk`); recording frames from it is :mod:`viden.demos.synth`'s job.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from viden.demos.walking import SmoothNoise, arc_length, path_speed_limits, point_at, speed_profile
from viden.geometry import wrap_angle
from viden.sim.planning import path_length, plan_path, resample_path, smooth_path
from viden.sim.world import World

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WalkerParams:
    """How the demonstrator walks (units: m, s, rad; ranges are sampled once per demo).

    Attributes:
        cruise_range: per-demo cruise speed (m/s).
        accel, decel: acceleration / deceleration limits (m/s^2).
        lateral_accel: lateral acceleration accepted in turns (m/s^2).
        min_turn_speed: slowest speed through sharp turns (m/s).
        lookahead: distance of the heading's look-ahead point along the route (m).
        face_distance: within this distance of the human the camera turns towards it (m).
        stop_distance_range: per-demo distance from the human's centre at which the walk ends (m).
        yaw_tau: heading lag (s); max_yaw_rate: heading rate limit (rad/s).
        yaw_jitter_deg, yaw_jitter_tau: hand jitter in yaw (std in degrees, correlation time in s).
        height_range: camera height bounds (m); height_var, height_tau: its slow variation (std m, s).
        replan_period: replanning period while the human moves (s); replan_move: immediate replanning (m).
        plan_radii: footprint inflations the planner tries in turn (m): the widest berth that admits a route,
            as a person keeps ~0.6 m from a tree but squeezes through a 1 m gap (all above the carrier's ~0.2 m).
        corner_clearance: least clearance kept when rounding the route's corners (m).
        dwell: time held still at the end (s).
        duration_range: desired demo durations (s), used to choose how far from the goal a walk starts.
        via_max_angle_deg: a detour's via point lies within this angle of the direction to the human.
        face_human_prob: probability that a walk to the human starts facing the human (as an operator who has
            just spotted the target, and as the robot starts its trials) instead of along the route; facing the
            human, a blocked direct way starts with the obstacle ahead and a turn around it.
        start_yaw_std_deg: noise on the start heading (std, degrees).
        watch_human: share of the angle between the way ahead and the human by which the heading turns towards
            the human while walking (0 = look along the route; the operator keeps the target in view).
        watch_max_deg: the most the watching turns the heading off the way ahead (degrees). Watching more
            (0.5 / 45 deg) taught the quick ViDEN sideways plans that orbit the human
            (docs/findings/demonstrator-heading.md).
        max_time: a walk that has not ended by then fails (s).
    """

    cruise_range: tuple[float, float] = (0.8, 1.2)
    accel: float = 0.7
    decel: float = 0.8
    lateral_accel: float = 0.4
    min_turn_speed: float = 0.3
    lookahead: float = 0.8
    face_distance: float = 2.0
    stop_distance_range: tuple[float, float] = (0.8, 0.95)
    yaw_tau: float = 0.3
    max_yaw_rate: float = math.radians(120.0)
    yaw_jitter_deg: float = 2.0
    yaw_jitter_tau: float = 0.5
    height_range: tuple[float, float] = (0.3, 0.5)
    height_var: float = 0.02
    height_tau: float = 3.0
    replan_period: float = 1.0
    replan_move: float = 0.3
    plan_radii: tuple[float, ...] = (0.6, 0.4)
    corner_clearance: float = 0.5
    dwell: float = 0.5
    duration_range: tuple[float, float] = (8.0, 20.0)
    via_max_angle_deg: float = 35.0
    face_human_prob: float = 0.75
    start_yaw_std_deg: float = 15.0
    watch_human: float = 0.25
    watch_max_deg: float = 20.0
    max_time: float = 90.0

    def __post_init__(self) -> None:
        for name in ("face_human_prob", "watch_human"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"WalkerParams.{name} must be in [0, 1], got {getattr(self, name)}")
        if not 0.0 <= self.watch_max_deg <= 90.0:
            raise ValueError(f"WalkerParams.watch_max_deg must be in [0, 90] degrees, got {self.watch_max_deg}")
        if self.start_yaw_std_deg < 0:
            raise ValueError(f"WalkerParams.start_yaw_std_deg must be >= 0, got {self.start_yaw_std_deg}")


@dataclass
class Walk:
    """The ground truth of one demonstration walk, one row per camera frame.

    Attributes:
        stamp: (T,) seconds from 0.
        pose: (T, 3) true camera pose (x, y, yaw) in the world, hand jitter included.
        height: (T,) camera height above the floor (m).
        human: (T, 2) the human's centre in the world; NaN for task-agnostic walks.
        task: "target" or "explore".
        routes: the planned routes, (N_i, 2) each, in the order they were walked (for plots).
        cruise: the walk's cruise speed (m/s).
        frames: the frames the walker sensed while walking (``viden.demos.operator``: "depth" (T, H, W),
            "target" (T, 2) NaN where unseen, "bbox" (T, 4)), or None when they are rendered afterwards.
    """

    stamp: np.ndarray
    pose: np.ndarray
    height: np.ndarray
    human: np.ndarray
    task: str
    routes: list[np.ndarray] = field(default_factory=list)
    cruise: float = 0.0
    frames: dict[str, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self.stamp)


def round_corners(world: World, path: np.ndarray, clearance: float, iterations: int = 2) -> np.ndarray:
    """Chaikin corner cutting of a route, kept only if every point keeps ``clearance`` (endpoints fixed)."""
    out = np.asarray(path, dtype=np.float64)
    for _ in range(iterations):
        if len(out) < 3:
            break
        q = 0.75 * out[:-1] + 0.25 * out[1:]
        r = 0.25 * out[:-1] + 0.75 * out[1:]
        cut = np.concatenate([out[:1], np.stack([q, r], 1).reshape(-1, 2)[1:-1], out[-1:]])
        dense = resample_path(cut, 0.05)
        if np.all(world.clearance(dense) > clearance):
            out = cut
    return out


class _Route:
    """A route being walked: its points every 5 cm, arc length and speed profile."""

    def __init__(self, points: np.ndarray, cruise: float, v_start: float, p: WalkerParams) -> None:
        self.points = resample_path(points, 0.05)
        self.s = arc_length(self.points)
        self.length = float(self.s[-1])
        limits = path_speed_limits(self.points, cruise, p.lateral_accel, p.min_turn_speed)
        self.v = speed_profile(self.s, limits, v_start, p.accel, p.decel) if len(self.s) > 1 else np.zeros(1)

    def speed_at(self, s: float) -> float:
        return float(np.interp(s, self.s, self.v))


class Demonstrator:
    """Walks task-centric and task-agnostic demonstrations in a world.

    Args:
        params: walking parameters.
        rate_hz: camera frame rate; the walk is integrated at the frame period.
    """

    def __init__(self, params: WalkerParams | None = None, rate_hz: float = 10.0) -> None:
        self.p = params or WalkerParams()
        self.dt = 1.0 / rate_hz

    # ---- routes -----------------------------------------------------------------------------------------------

    def plan(
        self, world: World, start: np.ndarray, goal: np.ndarray, tolerance: float = 0.0, include_target: bool = True
    ) -> np.ndarray | None:
        """A walkable route: planned, smoothed and corner-rounded; None when the goal is unreachable.

        Routes to the human plan with ``include_target=False``: they end ``tolerance`` (the stop distance,
        0.8-0.95 m) from its centre, outside its body, and a wide berth around it would make the goal region
        unreachable.
        """
        p = self.p
        for radius in p.plan_radii:
            raw = plan_path(world, start, goal, radius, goal_tolerance=tolerance, include_target=include_target)
            if raw is not None:
                smooth = smooth_path(world, raw, radius, include_target=include_target)
                return round_corners(world, smooth, min(p.corner_clearance, radius))
        return None

    def free_points(self, world: World, rng: np.random.Generator, n: int, clearance: float = 0.5) -> np.ndarray:
        """Up to ``n`` random points of the arena (0.5 m inside its bounds) with ``clearance`` to every solid."""
        x0, y0, x1, y1 = world.bounds
        pts = rng.uniform([x0 + 0.5, y0 + 0.5], [x1 - 0.5, y1 - 0.5], (8 * n, 2))
        return pts[world.clearance(pts) > clearance][:n]

    def choose_start(
        self, world: World, rng: np.random.Generator, want: float, n_candidates: int = 6
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """A start pose whose route to the human is closest to ``want`` metres long (at least 3 m away).

        Returns:
            (pose (3,), route (N, 2)) or None when no candidate reaches the human.
        """
        p = self.p
        human = world.target_xy
        cands = self.free_points(world, rng, 4 * n_candidates)
        cands = cands[np.hypot(*(cands - human).T) > 3.0][:n_candidates]
        best, best_err = None, np.inf
        for c in cands:
            route = self.plan(world, c, human, p.stop_distance_range[1], include_target=False)
            if route is not None and abs(path_length(route) - want) < best_err:
                best, best_err = (c, route), abs(path_length(route) - want)
        if best is None:
            return None
        c, route = best
        ahead = point_at(route, arc_length(route), p.lookahead)
        return self.start_facing(c, human if rng.random() < p.face_human_prob else ahead, rng), route

    def start_facing(self, xy: np.ndarray, point: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(3,) start pose at ``xy`` heading for ``point``, with ``start_yaw_std_deg`` of heading noise."""
        yaw = math.atan2(point[1] - xy[1], point[0] - xy[0]) + rng.normal(0.0, math.radians(self.p.start_yaw_std_deg))
        return np.array([xy[0], xy[1], wrap_angle(yaw)])

    def choose_via(
        self, world: World, rng: np.random.Generator, start: np.ndarray, want: float, n_candidates: int = 6
    ) -> np.ndarray | None:
        """A via point that makes the walk start -> via -> human about ``want`` metres long, or None.

        The arena may be too small for the desired duration on a direct route; the demonstrator then takes a
        detour through another part of the scene, as a person exploring on the way would, while still heading
        roughly towards the human (the via point within ``via_max_angle_deg`` of the human's direction).
        """
        human = world.target_xy
        pts = self.free_points(world, rng, 8 * n_candidates)
        euclid = np.hypot(*(pts - start[:2]).T) + np.hypot(*(pts - human).T)
        to_h, to_v = human - start[:2], pts - start[:2]
        cos = (to_v @ to_h) / np.maximum(np.hypot(*to_v.T) * np.hypot(*to_h), 1e-9)
        ok = (euclid > 0.6 * want) & (euclid < 1.2 * want) & (np.hypot(*(pts - human).T) > 2.0)
        pts = pts[ok & (cos > math.cos(math.radians(self.p.via_max_angle_deg)))][:n_candidates]
        best, best_err = None, np.inf
        for v in pts:
            a = self.plan(world, start[:2], v)
            if a is None or np.hypot(*(resample_path(a, 0.1) - human).T).min() < 1.5:
                continue  # unreachable, or passing by the human before coming back to it
            b = self.plan(world, v, human, self.p.stop_distance_range[1], include_target=False)
            if b is not None and abs(path_length(a) + path_length(b) - want) < best_err:
                best, best_err = v, abs(path_length(a) + path_length(b) - want)
        return best

    # ---- walks ------------------------------------------------------------------------------------------------

    def walk_to_target(self, world: World, rng: np.random.Generator, start: np.ndarray | None = None) -> Walk | None:
        """A task-centric walk from a start pose to ``stop_distance`` of the (possibly walking) human.

        Args:
            world: the world (its human walks its path as ``world.step(t)`` is called).
            rng: the walk's random generator.
            start: (3,) start pose; by default one chosen by :meth:`choose_start`.

        Returns:
            The walk, or None when the human cannot be reached or the walk does not end in time.
        """
        p = self.p
        world.step(0.0)
        cruise = float(rng.uniform(*p.cruise_range))
        stop = float(rng.uniform(*p.stop_distance_range))
        want = rng.uniform(*p.duration_range) * cruise * 0.8
        via = None
        if start is None:
            chosen = self.choose_start(world, rng, want)
            if chosen is None:
                return None
            start, route = chosen
            if path_length(route) < 0.7 * want:
                via = self.choose_via(world, rng, start, want)
        return self._walk(world, rng, np.asarray(start, dtype=np.float64), cruise, stop, legs=None, via=via)

    def wander(
        self, world: World, rng: np.random.Generator, start: np.ndarray | None = None, n_legs: int | None = None
    ) -> Walk | None:
        """A task-agnostic walk through 2-3 random reachable goal points (the world should hold no human).

        Returns:
            The walk, or None when no route could be found.
        """
        p = self.p
        world.step(0.0)
        cruise = float(rng.uniform(*p.cruise_range))
        n_legs = int(rng.integers(2, 4)) if n_legs is None else n_legs
        if start is None:
            pts = self.free_points(world, rng, 1)
            if not len(pts):
                return None
            start = np.array([*pts[0], rng.uniform(-math.pi, math.pi)])
        start = np.asarray(start, dtype=np.float64)
        want = rng.uniform(*p.duration_range) * cruise * 0.8
        legs, here, heading = [], start[:2], start[2]
        for _ in range(n_legs):
            best, best_score = None, -np.inf
            for g in self.free_points(world, rng, 8):
                d = g - here
                if np.hypot(*d) < 2.5:
                    continue
                route = self.plan(world, here, g, include_target=False)
                if route is None:
                    continue
                turn = abs(wrap_angle(math.atan2(*(route[min(1, len(route) - 1)] - here)[::-1]) - heading))
                score = -abs(path_length(route) - want / n_legs) - 2.0 * max(0.0, turn - math.radians(90))
                if score > best_score:
                    best, best_score = route, score
            if best is None:
                break
            legs.append(best)
            here = best[-1]
            heading = math.atan2(*(best[-1] - best[-2])[::-1])
        if not legs:
            return None
        return self._walk(world, rng, start, cruise, stop=0.0, legs=legs)

    def _walk(
        self,
        world: World,
        rng: np.random.Generator,
        start: np.ndarray,
        cruise: float,
        stop: float,
        legs: list[np.ndarray] | None,
        via: np.ndarray | None = None,
    ) -> Walk | None:
        """The walking loop shared by both kinds of walk (``legs`` None = towards the human, replanning)."""
        p, dt = self.p, self.dt
        task = "explore" if legs is not None else "target"
        yaw_noise = SmoothNoise(math.radians(p.yaw_jitter_deg), p.yaw_jitter_tau, dt, rng)
        h_noise = SmoothNoise(p.height_var, p.height_tau, dt, rng)
        lo, hi = p.height_range
        h0 = float(rng.uniform(lo + 2 * p.height_var, hi - 2 * p.height_var))
        pos, yaw, v = start[:2].copy(), float(start[2]), 0.0
        if legs is not None:
            route_pts = round_corners(
                world, np.concatenate([legs[0], *[leg[1:] for leg in legs[1:]]]), p.corner_clearance
            )
            routes = list(legs)
        else:
            first = self.plan(world, pos, via) if via is not None else None
            route_pts = self.plan(world, pos if first is None else via, world.target_xy, stop, include_target=False)
            if route_pts is None:
                return None
            routes = [route_pts] if first is None else [first, route_pts]
            if first is not None:
                route_pts = round_corners(world, np.concatenate([first, route_pts[1:]]), p.corner_clearance)
        route = _Route(route_pts, cruise, 0.0, p)
        planned_for, t_plan, s = world.target_xy.copy(), 0.0, 0.0
        rows, dwell = [], 0.0
        for k in range(int(p.max_time / dt) + 1):
            t = k * dt
            world.step(t)
            human = world.target_xy if legs is None else None
            if human is not None:
                moved = float(np.hypot(*(human - planned_for)))
                short = s >= route.length - 1e-3 and np.hypot(*(human - pos)) > stop + 0.05
                if moved > p.replan_move or short or (moved > 0.02 and t - t_plan >= p.replan_period):
                    new = self.plan(world, pos, human, stop, include_target=False)
                    if new is not None:
                        route, s = _Route(new, cruise, v, p), 0.0
                        routes.append(new)
                    planned_for, t_plan = human.copy(), t
            rows.append(
                (
                    t,
                    pos[0],
                    pos[1],
                    wrap_angle(yaw + yaw_noise.step()),
                    float(np.clip(h0 + h_noise.step(), lo, hi)),
                    *(human if human is not None else (np.nan, np.nan)),
                )
            )
            at_end = s >= route.length - 1e-3 and v < 0.05
            still = True
            if human is not None:
                still = np.hypot(*(world.target_at(t + 1.0) - human)) < 1e-3
                facing = abs(wrap_angle(math.atan2(*(human - pos)[::-1]) - yaw)) < math.radians(10.0)
                at_end = at_end and still and facing and np.hypot(*(human - pos)) <= stop + 0.05
            dwell = dwell + dt if at_end else 0.0
            if dwell >= p.dwell:
                break
            # heading: look ahead along the route, turned part of the way towards the human (watching), and
            # fully towards it near the end
            ahead = point_at(route.points, route.s, s + p.lookahead) - pos
            want = math.atan2(ahead[1], ahead[0]) if np.hypot(*ahead) > 0.1 else yaw
            if human is not None:
                d = float(np.hypot(*(human - pos)))
                off = wrap_angle(math.atan2(*(human - pos)[::-1]) - want)  # the human, seen from the way ahead
                limit = math.radians(p.watch_max_deg)
                watch = float(np.clip(p.watch_human * off, -limit, limit))
                w = float(np.clip((p.face_distance - d) / max(p.face_distance - stop, 1e-6), 0.0, 1.0))
                want = want + watch + w * (off - watch)
            err = wrap_angle(want - yaw)
            yaw = wrap_angle(yaw + float(np.clip(err / p.yaw_tau, -p.max_yaw_rate, p.max_yaw_rate)) * dt)
            # speed: the profile a little ahead, slower while not facing the way, bounded accel
            v_want = route.speed_at(s + 0.1) * max(0.2, math.cos(min(abs(err), math.pi / 2)))
            if s < route.length - 1e-3:
                v_want = max(v_want, 0.1)
            v = float(np.clip(v_want, max(0.0, v - p.decel * dt), v + p.accel * dt))
            if human is not None and not still and np.hypot(*(human - pos)) < 0.6:
                v = 0.0  # a walking human came too close: wait (routes keep clear of a standing one)
            s = min(s + v * dt, route.length)
            if s >= route.length:
                v = min(v, 0.04)
            pos = point_at(route.points, route.s, s)
        else:
            log.debug("walk did not end within %.0f s", p.max_time)
            if legs is None:
                return None
        a = np.array(rows, dtype=np.float64)
        return Walk(
            stamp=a[:, 0], pose=a[:, 1:4], height=a[:, 4], human=a[:, 5:7], task=task, routes=routes, cruise=cruise
        )
