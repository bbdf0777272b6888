"""The stress suite: seeded scene families that a map-free reactive controller does not ace (beyond the paper).

Table I's levels are the paper's protocol; when a simple controller reaches 100 % on them they cannot show that
a learned policy is better than one. These levels pick situations a depth-camera policy finds hard, each
solvable by the privileged planner for a Go2 footprint (radius 0.35 m, checked by ``solvable``):

- ``clutter``: 14-20 trees, bushes and crates between robot and human, 1.0-1.25 m apart centre to centre.
- ``trap``: a U-shaped hedge pocket opening towards the robot on the straight line, the human hidden behind its
  base: the way in is a dead end that needs memory to leave.
- ``narrow``: a hedge row across the arena whose only gap is 0.9-1.1 m wide (for a 0.7 m robot), off the straight
  line; low enough (0.8-0.9 m) for the human's head and shoulders to show above it.
- ``low``: low planters and curbs (0.12-0.25 m) across the way: a few pixel rows of the depth image until close.
- ``hidden``: the human starts in view, then walks behind a tall wall and comes out on its other side.
- ``bystander``: another person (a person-sized obstacle, which the detector does not report: it tracks its
  target, as a re-identifying tracker does) stands or walks near the way.
- ``search``: a hedge row across the arena with one gap or corridor off the straight line and the human hidden
  behind it from the first frame, walking: a search along the hedge (Table I's hard level before it followed the
  paper's words; the same scenes).

Each family draws from its own seed stream (``viden.sim.scenegen.family_rng``), disjoint from Table I's and from
the training scenes'.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from viden.sim.scene import Box, Cylinder, MovingObstacle, Obstacle, Scene, Target, Wall
from viden.sim.scenegen import (
    family_rng,
    hedge_row,
    human_walk,
    line_frame,
    mm,
    retry,
    rot90,
    scatter,
    start_and_human,
)
from viden.sim.world import World

PERSON = (0.25, 1.7)  # radius, height of a person (the simulator's human)


def _clear_of(scene: Scene, points: list[np.ndarray], clearance: float) -> bool:
    w = World(scene)
    return all(w.clearance(np.asarray(p), include_target=False) > clearance for p in points)


def clutter(seed: int = 0, n: int = 5) -> list[Scene]:
    """Dense clutter between robot and human (static human 6-8.5 m away)."""
    rng = family_rng("clutter", seed)

    def make(rng: np.random.Generator, i: int) -> Scene | None:
        start, human = start_and_human(rng, (6.0, 8.5), 15.0)
        s, u, nrm, d = line_frame(start, human)
        obstacles: list[Obstacle] = []
        spacing = rng.uniform(1.0, 1.25)
        spots = [(start[0], start[1], 1.3), (human[0], human[1], 1.4)]
        for _ in range(400):
            if len(obstacles) >= int(rng.integers(14, 21)):
                break
            p = s + rng.uniform(1.3, d - 1.0) * u + rng.uniform(-2.5, 2.5) * nrm
            if not (-5.6 < p[0] < 5.6 and -5.6 < p[1] < 5.6):
                continue
            if all(math.hypot(p[0] - a, p[1] - b) >= r for a, b, r in spots):
                if rng.random() < 0.7:  # trees and bushes mostly; some crates
                    obstacles.append(
                        Cylinder(mm(p[0]), mm(p[1]), mm(rng.uniform(0.15, 0.4)), mm(rng.uniform(1.0, 5.0)))
                    )
                else:
                    side = mm(rng.uniform(0.4, 0.7))
                    obstacles.append(
                        Box(mm(p[0]), mm(p[1]), side, side, mm(rng.uniform(0, 1.5)), mm(rng.uniform(0.5, 1.0)))
                    )
                spots.append((p[0], p[1], spacing))
        if len(obstacles) < 14:
            return None
        return Scene(f"clutter_{i}", start, Target(human), tuple(obstacles), level="clutter", time_limit=40.0)

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def trap(seed: int = 0, n: int = 5) -> list[Scene]:
    """A U-shaped hedge pocket on the straight line, opening towards the robot; the human behind its base."""
    rng = family_rng("trap", seed)

    def make(rng: np.random.Generator, i: int) -> Scene | None:
        start, human = start_and_human(rng, (6.5, 8.5), 10.0)
        s, u, nrm, d = line_frame(start, human)
        width, depth, height = rng.uniform(2.2, 3.0), rng.uniform(1.8, 2.5), rng.uniform(1.1, 1.4)
        base = s + (d - rng.uniform(1.3, 1.8)) * u  # the pocket's closed end, the human 1.3-1.8 m behind it
        a, b = base + width / 2 * nrm, base - width / 2 * nrm
        walls = [
            Wall(tuple(map(mm, a)), tuple(map(mm, b)), 0.3, mm(height)),
            Wall(tuple(map(mm, a)), tuple(map(mm, a - depth * u)), 0.3, mm(height)),
            Wall(tuple(map(mm, b)), tuple(map(mm, b - depth * u)), 0.3, mm(height)),
        ]
        mouth = base - depth * u
        if float(np.dot(mouth - s, u)) < 1.5:  # the pocket's mouth must lie ahead of the start
            return None
        trees = scatter(rng, int(rng.integers(0, 3)), [(*s, 1.5), (*human, 1.3), (*base, 2.5), (*mouth, 2.0)])
        scene = Scene(f"trap_{i}", start, Target(human), tuple(walls + trees), level="trap", time_limit=45.0)
        return scene if _clear_of(scene, [np.array(human)], 0.9) else None

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def narrow(seed: int = 0, n: int = 5) -> list[Scene]:
    """A low hedge across the arena whose only gap (0.9-1.1 m) lies 0.5-2.5 m off the straight line."""
    rng = family_rng("narrow", seed)

    def make(rng: np.random.Generator, i: int) -> Scene | None:
        start, human = start_and_human(rng, (5.5, 8.0), 15.0)
        x = rng.uniform(start[0] + 2.0, human[0] - 1.8)
        line_y = start[1] + (human[1] - start[1]) * (x - start[0]) / (human[0] - start[0])
        gap_y = float(np.clip(line_y + rng.choice([-1, 1]) * rng.uniform(0.5, 2.5), -4.5, 4.5))
        gap, w, h = rng.uniform(0.9, 1.1), mm(rng.uniform(0.3, 0.45)), mm(rng.uniform(0.8, 0.9))
        lo, hi = gap_y - gap / 2, gap_y + gap / 2
        hedge: list[Obstacle] = [
            Box(mm(x), mm((lo - 6.0) / 2), w, mm(lo + 6.0), 0.0, h),
            Box(mm(x), mm((hi + 6.0) / 2), w, mm(6.0 - hi), 0.0, h),
        ]
        clear = [(start[0], start[1], 1.3), (human[0], human[1], 1.3), (x, gap_y, 2.0)]
        clear += [(x, y, 1.1) for y in np.linspace(-6, 6, 25)]
        trees = scatter(rng, int(rng.integers(1, 4)), clear)
        return Scene(f"narrow_{i}", start, Target(human), tuple(hedge + trees), level="narrow", time_limit=40.0)

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def low(seed: int = 0, n: int = 5) -> list[Scene]:
    """Low planters and curbs (0.12-0.25 m tall) across the way, with 1.2-1.6 m gaps between them."""
    rng = family_rng("low", seed)

    def make(rng: np.random.Generator, i: int) -> Scene | None:
        start, human = start_and_human(rng, (5.5, 8.0), 15.0)
        s, u, nrm, d = line_frame(start, human)
        obstacles: list[Obstacle] = []
        rows = [(0.35, 0.45), (0.62, 0.75)][: int(rng.integers(1, 3))]  # one or two rows across the way
        for lo, hi in rows:
            centre = s + rng.uniform(lo, hi) * d * u
            pos = -4.5 + rng.uniform(-1.0, 1.0)  # where along the row the first planter starts
            while pos < 4.5:
                length = rng.uniform(1.2, 2.5)
                mid = centre + (pos + length / 2) * nrm
                yaw = math.atan2(nrm[1], nrm[0])
                obstacles.append(Box(mm(mid[0]), mm(mid[1]), mm(length), mm(rng.uniform(0.3, 0.6)), mm(yaw),
                                     mm(rng.uniform(0.12, 0.25))))  # fmt: skip
                pos += length + rng.uniform(1.2, 1.6)
        scene = Scene(f"low_{i}", start, Target(human), tuple(obstacles), level="low", time_limit=40.0)
        return scene if _clear_of(scene, [s, np.array(human)], 0.9) else None

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def hidden(seed: int = 0, n: int = 5) -> list[Scene]:
    """The human starts in view, walks behind a tall wall beside the way after 2-5 s and comes out beyond it."""
    rng = family_rng("hidden", seed)

    def make(rng: np.random.Generator, i: int) -> Scene | None:
        start, human = start_and_human(rng, (6.0, 8.0), 10.0)
        s, u, nrm, d = line_frame(start, human)
        side = float(rng.choice([-1.0, 1.0]))
        width = rng.uniform(2.5, 3.5)
        centre = s + (d - rng.uniform(1.6, 2.2)) * u + side * rng.uniform(1.6, 2.2) * nrm  # beside the line of sight
        a, b = centre - width / 2 * nrm, centre + width / 2 * nrm
        wall = Wall(tuple(map(mm, a)), tuple(map(mm, b)), 0.25, 2.0)
        behind = centre + 1.0 * u  # behind the wall, then out beyond its far end
        beyond = centre + 1.0 * u + side * (width / 2 + 1.2) * nrm
        path = (tuple(map(mm, behind)), tuple(map(mm, beyond)))
        if not all(-5.3 < q < 5.3 for p in path for q in p):
            return None
        target = Target(human, path, mm(rng.uniform(0.5, 0.8)), mm(rng.uniform(2.0, 5.0)))
        trees = scatter(rng, int(rng.integers(0, 3)), [(*s, 1.5), (*human, 1.3), (*centre, 3.0), (*beyond, 1.5)])
        scene = Scene(f"hidden_{i}", start, target, (wall, *trees), level="hidden", time_limit=40.0)
        return scene if _clear_of(scene, [np.array(human), behind, beyond], 0.6) else None

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def bystander(seed: int = 0, n: int = 5) -> list[Scene]:
    """Another person near the way (standing, or walking across it), nearer than the target; a few trees."""
    rng = family_rng("bystander", seed)

    def make(rng: np.random.Generator, i: int) -> Scene | None:
        start, human = start_and_human(rng, (5.5, 8.0), 15.0)
        s, u, nrm, d = line_frame(start, human)
        p = s + rng.uniform(0.35, 0.6) * d * u + rng.uniform(-1.0, 1.0) * nrm
        other = Cylinder(mm(p[0]), mm(p[1]), *PERSON)
        moving: tuple[MovingObstacle, ...] = ()
        obstacles: tuple[Obstacle, ...] = (other,)
        if rng.random() < 0.5:  # walking across the way instead
            side = float(rng.choice([-1.0, 1.0]))
            q = p + side * 2.5 * nrm
            speed = rng.uniform(0.4, 0.7)
            other = Cylinder(mm(q[0]), mm(q[1]), *PERSON)
            moving = (
                MovingObstacle(other, mm(rng.uniform(0.5, 3.0)), tuple(map(mm, -side * speed * nrm)), mm(5.0 / speed)),
            )
            obstacles = ()
        trees = scatter(rng, int(rng.integers(1, 4)), [(*s, 1.5), (*human, 1.3), (*p, 2.0)])
        scene = Scene(f"bystander_{i}", start, Target(human), obstacles + tuple(trees), level="bystander",
                      time_limit=35.0, moving_obstacles=moving)  # fmt: skip
        return scene if _clear_of(scene, [s, np.array(human)], 0.9) else None

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def _search_scene(rng: np.random.Generator, name: str) -> Scene | None:
    """A hedge row across the arena crossed only through a 1.0-1.4 m gap or corridor 1.5-3 m off the straight line,
    2-5 trees, and a human beyond it who walks: hidden from the start, found by searching along the hedge."""
    start, human = start_and_human(rng, (5.0, 8.0), 25.0)
    fence_x = rng.uniform(-1.8, -0.2)
    if human[0] < fence_x + 2.0:
        return None
    line_y = start[1] + (human[1] - start[1]) * (fence_x - start[0]) / (human[0] - start[0])
    gap_y = float(np.clip(line_y + rng.choice([-1, 1]) * rng.uniform(1.5, 3.0), -4.5, 4.5))
    if abs(gap_y - line_y) < 1.2:
        return None
    gap, corridor = rng.uniform(1.0, 1.4), rng.choice([0.0, rng.uniform(1.5, 2.5)])
    hedge = hedge_row(rng, fence_x, gap_y, gap, float(corridor))
    clear = [
        (start[0], start[1], 1.3),
        (human[0], human[1], 1.5),
        (fence_x, gap_y, 2.0),
        (fence_x + corridor, gap_y, 2.0),
    ]
    clear += [(fence_x, y, 1.2) for y in np.linspace(-6, 6, 25)]
    trees = scatter(rng, int(rng.integers(2, 6)), clear)
    path, speed, t0 = human_walk(rng, human, fence_x + corridor + 1.5)
    if not path:
        return None
    return Scene(name, start, Target(human, path, speed, t0), tuple(hedge + trees), level="search", time_limit=40.0)


def search(seed: int = 0, n: int = 5) -> list[Scene]:
    """The search for a human hidden behind a hedge row from the first frame (:func:`_search_scene`).

    These are the scenes Table I's hard level drew before it followed the paper's words (same seed stream, same
    draws), and they keep their names (``hard_<i>``): a trial's noise is drawn from its scene's name, so rows
    measured on that level are this level's rows, trial for trial.
    """
    rng = family_rng("search", seed)
    return [rot90(retry(lambda g, i=i: _search_scene(g, f"hard_{i}"), rng), int(rng.integers(4))) for i in range(n)]


GENERATORS: dict[str, Callable[..., list[Scene]]] = {
    "clutter": clutter,
    "trap": trap,
    "narrow": narrow,
    "low": low,
    "hidden": hidden,
    "bystander": bystander,
    "search": search,
}


def stress(seed: int = 0, n: int = 5) -> list[Scene]:
    """Every stress level's ``n`` scenes, level by level."""
    return [scene for make in GENERATORS.values() for scene in make(seed, n)]
