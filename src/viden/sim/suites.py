"""Seeded scene generators: the paper's test suites (section IV) and the training / OOD distributions.

Every generator takes a seed and returns a list of :class:`Scene`; ``write_suite`` saves them as YAML.
All scenes live in a 12 x 12 m arena with the robot 3-8 m from the human, and are checked solvable by the
privileged planner for a Go2-sized footprint (radius 0.35 m). Families:

- ``outdoor``: the training distribution (a park): trees, bushes, benches, sometimes a hedge row with a
  narrow gap or corridor; random robot and human placement; any number of scenes.
- ``easy`` / ``moderate`` / ``hard`` (Table I): drawn from the same park family with their own seed
  streams: no obstacles / one obstacle on the straight line / a hedge row crossed by a 1.0-1.4 m corridor
  off the straight line (sharp turns), scattered trees, and a human who walks during the trial.
- ``robustness`` (Table II): 3 hard scenes in low light, 3 with pushes, 3 with a crate pushed into the path.
- ``indoor``: out of distribution: rooms, walls with doors, corridors, furniture; a walking human.

Each family draws from ``SeedSequence([seed, family id])``, so a test suite never repeats training scenes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from viden.sim import stress
from viden.sim.planning import plan_path, segment_free
from viden.sim.scene import Box, MovingObstacle, Obstacle, Push, Scene, Target, Wall, save_scene
from viden.sim.scenegen import (
    CHECK_RADIUS,
    family_rng,
    hedge_row,
    human_walk,
    mm,
    obstacle_between,
    retry,
    rot90,
    scatter,
    start_and_human,
)
from viden.sim.world import World

# ---- the suites ---------------------------------------------------------------------------------------------------


def easy(seed: int = 0, n: int = 5) -> list[Scene]:
    """Static human 3-6 m ahead, roughly in view, no obstacles."""
    rng = family_rng("easy", seed)

    def make(rng, i):
        start, human = start_and_human(rng, (3.0, 6.0), 25.0)
        return Scene(f"easy_{i}", start, Target(human), level="easy", time_limit=30.0)

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def moderate(seed: int = 0, n: int = 5) -> list[Scene]:
    """One obstacle on the straight line between robot and human (4-7 m apart)."""
    rng = family_rng("moderate", seed)

    def make(rng, i):
        start, human = start_and_human(rng, (4.0, 7.0), 20.0)
        ob = obstacle_between(rng, start, human)
        scene = Scene(f"moderate_{i}", start, Target(human), (ob,), level="moderate", time_limit=35.0)
        return None if segment_free(World(scene), np.array(start[:2]), np.array(human), CHECK_RADIUS) else scene

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def _hard_scene(rng: np.random.Generator, name: str, level: str = "hard") -> Scene | None:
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
    return Scene(name, start, Target(human, path, speed, t0), tuple(hedge + trees), level=level, time_limit=40.0)


def hard(seed: int = 0, n: int = 5) -> list[Scene]:
    """A hedge row crossed only through a 1.0-1.4 m gap or corridor off the straight line, trees, walking human."""
    rng = family_rng("hard", seed)
    return [rot90(retry(lambda g, i=i: _hard_scene(g, f"hard_{i}"), rng), int(rng.integers(4))) for i in range(n)]


def _crate_in_path(rng: np.random.Generator, scene: Scene) -> Scene | None:
    """Adds a crate pushed 2 m sideways (1 m/s) onto the planned path, landing ~2.5 m ahead of a 1 m/s robot."""
    world = World(scene)
    path = plan_path(world, np.array(scene.robot_start[:2]), world.target_xy, CHECK_RADIUS, 0.1, 0.9)
    if path is None or len(path) < 10:
        return None
    i = int(len(path) * rng.uniform(0.6, 0.8))
    p, d = path[i], path[min(i + 3, len(path) - 1)] - path[max(i - 3, 0)]
    n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-9) * rng.choice([-1, 1])
    from0 = p + 2.0 * n
    crate = Box(mm(from0[0]), mm(from0[1]), 0.6, 0.6, 0.0, 0.8)
    if world.clearance(from0) < 0.6:
        return None
    s = float(np.linalg.norm(np.diff(path[: i + 1], axis=0), axis=1).sum())
    if s < 4.0:
        return None
    move = MovingObstacle(crate, mm(max(0.5, s - 2.5 - 2.0)), (mm(-n[0]), mm(-n[1])), 2.0)
    return dataclasses.replace(scene, moving_obstacles=(move,))


def robustness(seed: int = 0) -> list[Scene]:
    """Table II: 3 hard scenes in low light, 3 with pushes on the robot, 3 with a crate pushed into the path."""
    rng = family_rng("robustness", seed)
    out = []
    for i in range(3):
        s = retry(lambda g, i=i: _hard_scene(g, f"lowlight_{i}", "robustness"), rng)
        out.append(dataclasses.replace(s, lighting="low"))
    for i in range(3):
        s = retry(lambda g, i=i: _hard_scene(g, f"push_{i}", "robustness"), rng)
        pushes = []
        for t_lo, t_hi in ((3.0, 6.0), (9.0, 14.0)):
            a, m = rng.uniform(-math.pi, math.pi), rng.uniform(0.3, 0.6)
            pushes.append(Push(mm(rng.uniform(t_lo, t_hi)), mm(m * math.cos(a)), mm(m * math.sin(a)), 0.3))
        out.append(dataclasses.replace(s, pushes=tuple(pushes)))
    for i in range(3):

        def make(g, i=i):
            base = _hard_scene(g, f"dynamic_{i}", "robustness")
            return None if base is None else _crate_in_path(g, base)

        out.append(retry(make, rng))
    return [rot90(s, int(rng.integers(4))) for s in out]


OUTDOOR_HEDGE_PROB = 0.35
"""How often :func:`outdoor` draws a hedge row (where the human is at least 4 m beyond the start along x)."""


def outdoor(seed: int = 0, n: int = 100, hedge_prob: float = OUTDOOR_HEDGE_PROB) -> list[Scene]:
    """The training distribution: park scenes with 0-10 obstacles, sometimes a hedge row with a narrow gap,
    and in half of the others an obstacle across the direct way to the human (as in the moderate level).

    ``hedge_prob``: the chance of a hedge row, drawn where the human is at least 4 m beyond the start along x
    (about half of the scenes), so that the default 0.35 gives a hedge in about 18 % of the scenes.
    """
    if not 0.0 <= hedge_prob <= 1.0:
        raise ValueError(f"outdoor hedge_prob must be in [0, 1], got {hedge_prob!r}")
    rng = family_rng("outdoor", seed)

    def make(rng, i):
        start, human = start_and_human(rng, (3.0, 8.0), 50.0)
        obstacles: list[Obstacle] = []
        clear = [(start[0], start[1], 1.2), (human[0], human[1], 1.3)]
        if rng.random() < hedge_prob and human[0] > start[0] + 4.0:
            fence_x = rng.uniform(start[0] + 1.5, human[0] - 2.0)
            gap_y = rng.uniform(-4.5, 4.5)
            corridor = float(rng.choice([0.0, rng.uniform(1.0, 2.5)]))
            if fence_x + corridor < human[0] - 1.2:
                obstacles += hedge_row(rng, fence_x, gap_y, rng.uniform(1.0, 1.6), corridor)
                clear += [(fence_x, y, 1.2) for y in np.linspace(-6, 6, 25)]
                clear += [(fence_x, gap_y, 2.0), (fence_x + corridor, gap_y, 2.0)]
        # Half of the scenes without a hedge have a tree, bench or crate across the direct way.
        if not obstacles and rng.random() < 0.5:
            obstacles.append(obstacle_between(rng, start, human))
            clear.append((obstacles[-1].x, obstacles[-1].y, 1.6))
        obstacles += scatter(rng, int(rng.integers(0, 11)), clear)
        return Scene(f"outdoor_{seed}_{i}", start, Target(human), tuple(obstacles), level="outdoor", time_limit=40.0)

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def indoor(seed: int = 0, n: int = 5) -> list[Scene]:
    """Out of distribution: two or three rooms joined by doors (0.9-1.3 m), furniture, a walking human."""
    rng = family_rng("indoor", seed)

    def make(rng, i):
        walls: list[Obstacle] = [
            Wall((-6.0, -6.0), (6.0, -6.0)),
            Wall((6.0, -6.0), (6.0, 6.0)),
            Wall((6.0, 6.0), (-6.0, 6.0)),
            Wall((-6.0, 6.0), (-6.0, -6.0)),
        ]
        wx, door_y, door = mm(rng.uniform(-1.5, 0.5)), rng.uniform(-4.0, 4.0), rng.uniform(0.9, 1.3)
        walls += [
            Wall((wx, -6.0), (wx, mm(door_y - door / 2)), 0.15),
            Wall((wx, mm(door_y + door / 2)), (wx, 6.0), 0.15),
        ]
        clear = [(wx, door_y, 1.6)] + [(wx, y, 0.9) for y in np.linspace(-6, 6, 25)]
        if rng.random() < 0.6:  # a second room in the far half, with its own door
            wy, door_x, door2 = mm(rng.uniform(-2.0, 2.0)), rng.uniform(wx + 1.5, 4.5), rng.uniform(0.9, 1.3)
            walls += [
                Wall((wx, wy), (mm(door_x - door2 / 2), wy), 0.15),
                Wall((mm(door_x + door2 / 2), wy), (6.0, wy), 0.15),
            ]
            clear += [(door_x, wy, 1.6)] + [(x, wy, 0.9) for x in np.linspace(wx, 6, 15)]
        start, human = start_and_human(rng, (4.0, 8.0), 30.0)
        if human[0] < wx + 1.2:
            return None
        clear += [(start[0], start[1], 1.2), (human[0], human[1], 1.3)]
        furniture: list[Obstacle] = []
        for _ in range(60):
            if len(furniture) >= int(rng.integers(3, 8)):
                break
            x, y = rng.uniform(-5.5, 5.5), rng.uniform(-5.5, 5.5)
            if all(math.hypot(x - a, y - b) >= d for a, b, d in clear):
                size = [(1.2, 0.8, 0.75), (1.0, 0.4, 1.8), (0.5, 0.5, 0.9), (2.0, 0.9, 0.8)][int(rng.integers(4))]
                furniture.append(Box(mm(x), mm(y), size[0], size[1], mm(rng.choice([0.0, math.pi / 2])), size[2]))
                clear.append((x, y, 1.4))
        path, speed, t0 = human_walk(rng, human, wx + 0.8)
        scene = Scene(
            f"indoor_{i}",
            start,
            Target(human, path, speed, t0),
            tuple(walls + furniture),
            level="hard",
            environment="indoor",
            time_limit=40.0,
        )
        return scene if all(World(scene).clearance(np.array(q)) > 0.6 for q in path) else None

    return [rot90(retry(lambda g, i=i: make(g, i), rng), int(rng.integers(4))) for i in range(n)]


def make_suite(name: str, seed: int = 0, n: int | None = None) -> list[Scene]:
    """A suite by name: easy | moderate | hard | table1 (= the three) | robustness | outdoor | indoor | stress
    (its six levels, ``viden.sim.stress``) or one stress level (clutter, trap, narrow, low, hidden, bystander).

    ``n`` overrides the number of scenes of the generators that take one (not robustness / table1).
    """
    makers: dict[str, Callable[..., list[Scene]]] = {
        "easy": easy,
        "moderate": moderate,
        "hard": hard,
        "outdoor": outdoor,
        "indoor": indoor,
        "stress": stress.stress,
        **stress.GENERATORS,
    }
    if name == "table1":
        return easy(seed) + moderate(seed) + hard(seed)
    if name == "robustness":
        return robustness(seed)
    if name not in makers:
        raise ValueError(f"unknown suite {name!r}; known: {[*makers, 'table1', 'robustness']}")
    return makers[name](seed) if n is None else makers[name](seed, n)


def write_suite(scenes: list[Scene], folder: str | Path) -> list[Path]:
    """Writes each scene to ``folder/<name>.yaml``; returns the paths."""
    return [save_scene(s, Path(folder) / f"{s.name}.yaml") for s in scenes]
