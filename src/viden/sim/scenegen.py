"""Building blocks of the seeded scene generators (``viden.sim.suites``, ``viden.sim.stress``).

Seed streams per family (``family_rng``: ``SeedSequence([seed, family id])``, so that no two families share a
scene), millimetre rounding (scene files stay readable), quarter-turn rotation of whole scenes about the
arena's centre, robot and human placement, park obstacles, hedge rows, human walks, and the retry loop
that keeps only scenes the privileged planner solves (``viden.sim.planning.solvable``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from viden.sim.planning import solvable
from viden.sim.scene import Box, Cylinder, Obstacle, Scene, Wall

BOUNDS = (-6.0, -6.0, 6.0, 6.0)
CHECK_RADIUS = 0.35  # Go2 footprint
# "search" keeps id 3, the stream of the hedge-search scenes that Table I's hard level drew before it followed the
# paper's words; the hard level draws from a new stream.
FAMILY_IDS = {"easy": 1, "moderate": 2, "search": 3, "robustness": 4, "outdoor": 5, "indoor": 6}
FAMILY_IDS |= {name: 7 + i for i, name in enumerate(("clutter", "trap", "narrow", "low", "hidden", "bystander"))}
FAMILY_IDS |= {"hard": 13}


def family_rng(family: str, seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), FAMILY_IDS[family]]))


def mm(x: float) -> float:
    """Rounds to millimetres: scene files stay readable."""
    return round(float(x), 3)


def rot90(scene: Scene, k: int) -> Scene:
    """The scene rotated by k quarter turns about the arena centre (the arena is square)."""
    k %= 4
    if k == 0:
        return scene
    c, s = round(math.cos(k * math.pi / 2)), round(math.sin(k * math.pi / 2))
    p = lambda xy: (mm(c * xy[0] - s * xy[1]), mm(s * xy[0] + c * xy[1]))  # noqa: E731

    def ob(o: Obstacle) -> Obstacle:
        if isinstance(o, Wall):
            return dataclasses.replace(o, start=p(o.start), end=p(o.end))
        x, y = p((o.x, o.y))
        if isinstance(o, Box):
            return dataclasses.replace(o, x=x, y=y, yaw=mm(math.remainder(o.yaw + k * math.pi / 2, 2 * math.pi)))
        return dataclasses.replace(o, x=x, y=y)

    rs = scene.robot_start
    tg = scene.target
    return dataclasses.replace(
        scene,
        robot_start=(*p(rs[:2]), mm(math.remainder(rs[2] + k * math.pi / 2, 2 * math.pi))),
        target=dataclasses.replace(tg, start=p(tg.start), path=tuple(p(q) for q in tg.path)),
        obstacles=tuple(ob(o) for o in scene.obstacles),
        pushes=tuple(dataclasses.replace(q, dx=p((q.dx, q.dy))[0], dy=p((q.dx, q.dy))[1]) for q in scene.pushes),
        moving_obstacles=tuple(
            dataclasses.replace(m, obstacle=ob(m.obstacle), velocity=p(m.velocity)) for m in scene.moving_obstacles
        ),
    )


# ---- building blocks ----------------------------------------------------------------------------------------------


def start_and_human(rng: np.random.Generator, dist: tuple[float, float], bearing_deg: float) -> tuple:
    """Robot start on the left (x in [-5, -4]) facing +x roughly, human ``dist`` away within ``bearing_deg``."""
    for _ in range(100):
        x0, y0 = rng.uniform(-5.0, -4.0), rng.uniform(-2.5, 2.5)
        yaw = rng.uniform(-0.3, 0.3)
        d, b = rng.uniform(*dist), yaw + math.radians(rng.uniform(-bearing_deg, bearing_deg))
        hx, hy = x0 + d * math.cos(b), y0 + d * math.sin(b)
        if -5.0 < hx < 5.0 and -5.0 < hy < 5.0:
            return (mm(x0), mm(y0), mm(yaw)), (mm(hx), mm(hy))
    raise RuntimeError("could not place robot and human")


def line_frame(start: tuple, human: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(start xy, unit direction to the human, its left normal, distance)."""
    s, h = np.array(start[:2], dtype=np.float64), np.array(human, dtype=np.float64)
    d = float(np.hypot(*(h - s)))
    u = (h - s) / d
    return s, u, np.array([-u[1], u[0]]), d


def park_obstacle(rng: np.random.Generator, x: float, y: float) -> Obstacle:
    """A tree, a bush or a bench at (x, y)."""
    u = rng.random()
    if u < 0.55:
        return Cylinder(mm(x), mm(y), mm(rng.uniform(0.15, 0.4)), mm(rng.uniform(3.0, 6.0)))
    if u < 0.75:
        return Cylinder(mm(x), mm(y), mm(rng.uniform(0.4, 0.7)), mm(rng.uniform(0.6, 1.2)))
    return Box(
        mm(x),
        mm(y),
        mm(rng.uniform(1.2, 1.8)),
        mm(rng.uniform(0.4, 0.6)),
        mm(rng.uniform(-math.pi, math.pi)),
        mm(rng.uniform(0.45, 0.8)),
    )


def scatter(rng, n: int, keep_clear: list[tuple[float, float, float]], region=(-5.5, -5.5, 5.5, 5.5)) -> list:
    """Up to ``n`` park obstacles, each at least the given distance from each (x, y, d) and 1.2 m apart."""
    out: list[Obstacle] = []
    spots = list(keep_clear)
    for _ in range(n * 20):
        if len(out) == n:
            break
        x, y = rng.uniform(region[0], region[2]), rng.uniform(region[1], region[3])
        if all(math.hypot(x - a, y - b) >= d for a, b, d in spots):
            out.append(park_obstacle(rng, x, y))
            spots.append((x, y, 1.6))
    return out


def hedge_row(rng, x: float, gap_y: float, gap: float, corridor: float) -> list[Obstacle]:
    """A hedge across the arena at ``x`` with a ``gap``-wide opening at ``gap_y``, walled ``corridor`` m deep."""
    w, h = mm(rng.uniform(0.3, 0.5)), mm(rng.uniform(1.0, 1.3))
    lo, hi = gap_y - gap / 2, gap_y + gap / 2
    x = mm(x)
    out: list[Obstacle] = [
        Box(x, mm((lo - 6.0) / 2), w, mm(lo + 6.0), 0.0, h),
        Box(x, mm((hi + 6.0) / 2), w, mm(6.0 - hi), 0.0, h),
    ]
    if corridor > 0:
        cx = mm(x + corridor / 2)
        out += [Box(cx, mm(lo - 0.1), mm(corridor), 0.2, 0.0, h), Box(cx, mm(hi + 0.1), mm(corridor), 0.2, 0.0, h)]
    return out


def human_walk(rng, start: tuple[float, float], x_min: float) -> tuple[tuple[tuple[float, float], ...], float, float]:
    """A walk of 1-2 legs (1.5-3 m each) staying right of ``x_min``; returns path, speed, start time."""
    path, here = [], start
    for _ in range(int(rng.integers(1, 3))):
        for _ in range(50):
            a, d = rng.uniform(-math.pi, math.pi), rng.uniform(1.5, 3.0)
            nxt = (here[0] + d * math.cos(a), here[1] + d * math.sin(a))
            if x_min < nxt[0] < 5.2 and -5.2 < nxt[1] < 5.2:
                path.append((mm(nxt[0]), mm(nxt[1])))
                here = nxt
                break
    return tuple(path), mm(rng.uniform(0.5, 0.9)), mm(rng.uniform(3.0, 10.0))


def walk_away(
    rng: np.random.Generator,
    start: tuple[float, float],
    allowed: Callable[[np.ndarray], bool],
    min_shift: float,
    legs: int = 2,
) -> tuple[tuple[float, float], ...]:
    """A walk of ``legs`` straight legs (1.5-3 m each) through points that ``allowed`` accepts, ending at least
    ``min_shift`` m from ``start``; () when none was found in 50 tries."""
    for _ in range(50):
        here, path = np.array(start, dtype=np.float64), []
        for _ in range(legs):
            a, d = rng.uniform(-math.pi, math.pi), rng.uniform(1.5, 3.0)
            nxt = here + d * np.array([math.cos(a), math.sin(a)])
            if not all(allowed(here + f * (nxt - here)) for f in np.linspace(0.1, 1.0, 10)):
                break
            path.append((mm(nxt[0]), mm(nxt[1])))
            here = nxt
        if len(path) == legs and math.dist(path[-1], start) >= min_shift:
            return tuple(path)
    return ()


def retry(make: Callable[[np.random.Generator], Scene | None], rng: np.random.Generator) -> Scene:
    for _ in range(200):
        scene = make(rng)
        if scene is not None and solvable(scene):
            return scene
    raise RuntimeError("scene generator failed 200 times; its constraints are too tight")


def obstacle_between(rng, start, human) -> Obstacle:
    """A tree, a bench across the way or a crate on the straight line from ``start`` to ``human``."""
    f, off = rng.uniform(0.4, 0.6), rng.uniform(-0.2, 0.2)
    dx, dy = human[0] - start[0], human[1] - start[1]
    d = math.hypot(dx, dy)
    x, y = start[0] + f * dx - off * dy / d, start[1] + f * dy + off * dx / d
    u = rng.random()
    if u < 0.4:
        return Cylinder(mm(x), mm(y), mm(rng.uniform(0.3, 0.5)), mm(rng.uniform(3.0, 6.0)))
    if u < 0.7:
        return Box(mm(x), mm(y), mm(rng.uniform(1.2, 2.0)), 0.5, mm(math.atan2(dy, dx) + math.pi / 2), 0.6)
    return Box(mm(x), mm(y), mm(rng.uniform(0.8, 1.2)), mm(rng.uniform(0.8, 1.2)), mm(rng.uniform(0, 1.5)), 1.0)
