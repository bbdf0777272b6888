"""Seeded scene generators: the paper's test suites (section IV) and the training / OOD distributions.

Every generator takes a seed and returns a list of :class:`Scene`; ``write_suite`` saves them as YAML.
All scenes live in a 12 x 12 m arena with the robot 3-8 m from the human, and are checked solvable by the
privileged planner for a Go2-sized footprint (radius 0.35 m). Families:

- ``outdoor``: the training distribution (a park): trees, bushes, benches, sometimes a hedge row with a
  narrow gap or corridor; random robot and human placement; any number of scenes. With ``passage_prob`` > 0 that
  share of its scenes is drawn as the hard level's kind of scene instead (a passage scene: a corridor of tall
  hedges, a low hedge across its exit, trees beyond, the human walking), as the paper's demonstrations were
  walked where its hard trials ran.
- ``easy`` / ``moderate`` / ``hard`` (Table I): drawn from the same park family with their own seed
  streams: no obstacles / one obstacle on the straight line / the paper's words, checked on every scene by
  :data:`HARD` (``viden.sim.criteria``): on the planner's path at least 3 obstacles within 1.5 m, a turn of 60
  degrees or more within 2 m, 2 m or more of corridor at most 1.5 m wide, the human in view at the start by the
  detector's rule, then walking 2 m or more to a new spot; no hedge spans the arena. The search for a human
  hidden behind a hedge row from the first frame, which this level drew before, is ``viden.sim.stress.search``.
- ``robustness`` (Table II): 3 hard scenes in low light, 3 with pushes, 3 with a crate pushed into the path.
- ``indoor``: out of distribution: the hard level's promises in a building (rooms joined by a hallway,
  furniture, the human in view through the hallway, then walking).

Each family draws from ``SeedSequence([seed, family id])``, so a test suite never repeats training scenes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from viden.sim import stress
from viden.sim.criteria import HardLevel
from viden.sim.planning import plan_path, segment_free
from viden.sim.scene import Box, MovingObstacle, Obstacle, Push, Scene, Target, Wall, save_scene
from viden.sim.scenegen import (
    CHECK_RADIUS,
    family_rng,
    hedge_row,
    line_frame,
    mm,
    obstacle_between,
    retry,
    rot90,
    scatter,
    start_and_human,
    walk_away,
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


HARD = HardLevel()
"""The hard level's promises (``viden.sim.criteria``): every scene of :func:`hard` and :func:`robustness` keeps them."""

INDOOR = dataclasses.replace(HARD, max_obstacle_length=math.inf)
"""The indoor level's: the hard level's, but a building's walls may run from side to side (rooms)."""


def _passage(s: np.ndarray, u: np.ndarray, nrm: np.ndarray, at: float, length: float, gap: float, t: float, h: float):
    """The two walls (boxes ``t`` thick, ``h`` tall) of a straight passage ``length`` m long along ``u``, beginning
    ``at`` m from ``s``, with ``gap`` m between their inner faces."""
    yaw = mm(math.atan2(u[1], u[0]))
    centres = [s + (at + length / 2) * u + side * (gap / 2 + t / 2) * nrm for side in (-1.0, 1.0)]
    return [Box(mm(c[0]), mm(c[1]), mm(length), mm(t), yaw, mm(h)) for c in centres]


def _across(s: np.ndarray, u: np.ndarray, nrm: np.ndarray, at: float, off: float, length: float, t: float, h: float):
    """A box ``length`` m long across ``u`` (``t`` thick, ``h`` tall) whose near face lies ``at`` m from ``s``,
    shifted ``off`` m sideways."""
    c = s + (at + t / 2) * u + off * nrm
    return Box(mm(c[0]), mm(c[1]), mm(length), mm(t), mm(math.atan2(nrm[1], nrm[0])), mm(h))


def _walk(rng: np.random.Generator, human: tuple, obstacles: list[Obstacle], s, u, beyond: float, bound: float = 5.2):
    """The human's walk: 1-2 legs to a spot at least 2 m away, staying ``beyond`` m along ``u`` from ``s``, inside
    the arena and 0.6 m clear of every obstacle."""
    world = World(Scene("walk", (0.0, 0.0, 0.0), Target(human), tuple(obstacles), fence=False))

    def allowed(p: np.ndarray) -> bool:
        inside = abs(p[0]) < bound and abs(p[1]) < bound and float(np.dot(p - s, u)) >= beyond
        return inside and world.clearance(p, include_target=False) > 0.6

    return walk_away(rng, human, allowed, HARD.min_walk, int(rng.integers(1, 3)))


def _hard_scene(rng: np.random.Generator, name: str, level: str = "hard") -> Scene | None:
    """A hard scene as the paper words it, drawn in the arena's frame, then turned by a random quarter turn.

    The human stands 6.5-8 m ahead, seen through a 1.1-1.4 m wide, 2-3 m long corridor of tall hedges whose
    entrance is flanked by hedge wings (1.5-3 m each side, no hedge spans the arena); 0.9-1.3 m beyond its exit a
    low hedge (0.45-0.6 m: the human shows above it) lies across the way, wider than the corridor: the way turns
    sharply out of the corridor round one end of it. 2-4 trees stand beyond; the human walks 2 m or more to a new
    spot after 2-6 s, and may pass behind one of them.
    """
    k = int(rng.integers(4))
    start, human = start_and_human(rng, (6.5, 8.0), 20.0)
    s, u, nrm, d = line_frame(start, human)
    entry, length, gap = rng.uniform(1.2, 2.0), rng.uniform(2.0, 3.0), rng.uniform(1.1, 1.4)
    t, h = rng.uniform(0.3, 0.45), rng.uniform(1.0, 1.4)
    obstacles: list[Obstacle] = _passage(s, u, nrm, entry, length, gap, t, h)
    for side in (-1.0, 1.0):  # the wings, across the way at the corridor's entrance
        wing = rng.uniform(1.5, 3.0)
        obstacles.append(_across(s, u, nrm, entry, side * (gap / 2 + t + wing / 2), wing, t, h))
    near, thick = entry + length + rng.uniform(0.9, 1.3), rng.uniform(0.45, 0.6)
    span = gap + 2 * t + rng.uniform(0.6, 1.2)
    obstacles.append(_across(s, u, nrm, near, rng.uniform(-0.25, 0.25), span, thick, rng.uniform(0.45, 0.6)))
    far = near + thick
    if d - far < 1.3:
        return None
    clear = [(start[0], start[1], 1.3), (human[0], human[1], 1.2)]
    clear += [(*(s + a * u), 1.2 + span / 2 * (a > near - 0.5)) for a in np.arange(entry - 0.6, far + 0.6, 0.3)]
    obstacles += scatter(rng, int(rng.integers(2, 5)), clear)
    walk = _walk(rng, human, obstacles, s, u, far + 0.8)
    if not walk:
        return None
    target = Target(human, walk, mm(rng.uniform(0.5, 0.9)), mm(rng.uniform(2.0, 6.0)))
    scene = rot90(Scene(name, start, target, tuple(obstacles), level=level, time_limit=45.0), k)
    return scene if HARD.accepts(scene) else None


def hard(seed: int = 0, n: int = 5) -> list[Scene]:
    """Several obstacles, a sharp turn, a narrow corridor, and a human in view who walks to a new spot."""
    rng = family_rng("hard", seed)
    return [retry(lambda g, i=i: _hard_scene(g, f"hard_{i}"), rng) for i in range(n)]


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
    """Table II: 3 hard scenes (:func:`hard`'s kind) in low light, 3 with pushes on the robot, 3 with a crate pushed
    into the path."""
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
    return out


OUTDOOR_HEDGE_PROB = 0.35
"""How often :func:`outdoor` draws a hedge row (where the human is at least 4 m beyond the start along x)."""

PASSAGE_PREFIX = "passage_"
"""The name of every passage scene :func:`outdoor` draws begins with this (:func:`is_passage`)."""


def is_passage(scene: Scene) -> bool:
    """Whether ``scene`` is one of :func:`outdoor`'s passage scenes (the hard level's kind, drawn for training)."""
    return scene.name.startswith(PASSAGE_PREFIX)


def outdoor(
    seed: int = 0, n: int = 100, hedge_prob: float = OUTDOOR_HEDGE_PROB, passage_prob: float = 0.0
) -> list[Scene]:
    """The training distribution: park scenes with 0-10 obstacles, sometimes a hedge row with a narrow gap,
    and in half of the others an obstacle across the direct way to the human (as in the moderate level).

    ``hedge_prob``: the chance of a hedge row, drawn where the human is at least 4 m beyond the start along x
    (about half of the scenes), so that the default 0.35 gives a hedge in about 18 % of the scenes.
    ``passage_prob``: the share of scenes drawn as passage scenes instead, the hard level's kind
    (:func:`_hard_scene`, named ``passage_<seed>_<i>``, level "outdoor"); they come from this family's seed stream,
    so they are never the hard level's own scenes. With the default 0 the park's scenes are exactly those drawn
    without the option.
    """
    if not 0.0 <= hedge_prob <= 1.0:
        raise ValueError(f"outdoor hedge_prob must be in [0, 1], got {hedge_prob!r}")
    if not 0.0 <= passage_prob <= 1.0:
        raise ValueError(f"outdoor passage_prob must be in [0, 1], got {passage_prob!r}")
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

    def draw(i: int) -> Scene:
        if passage_prob > 0 and rng.random() < passage_prob:  # no draw at 0: the park's stream is unchanged
            return retry(lambda g: _hard_scene(g, f"{PASSAGE_PREFIX}{seed}_{i}", "outdoor"), rng)
        return rot90(retry(lambda g: make(g, i), rng), int(rng.integers(4)))

    return [draw(i) for i in range(n)]


def _indoor_scene(rng: np.random.Generator, name: str) -> Scene | None:
    """Two rooms of a building, the robot in one and the human, in view, in the other: the only way between them is
    a 1.1-1.4 m wide, 2-2.8 m long hallway through the dividing wall, and a sofa, table or shelf stands across the
    way 0.9-1.3 m beyond it; 2-5 more pieces of furniture; the human walks 2 m or more after 2-6 s."""
    k = int(rng.integers(4))
    start, human = start_and_human(rng, (6.0, 8.0), 12.0)
    s, u, nrm, d = line_frame(start, human)
    entry, length, gap = rng.uniform(1.2, 2.2), rng.uniform(2.0, 2.8), rng.uniform(1.1, 1.4)
    corners = [(-6.0, -6.0), (6.0, -6.0), (6.0, 6.0), (-6.0, 6.0)]
    walls: list[Obstacle] = [Wall(corners[i], corners[(i + 1) % 4], 0.15, 2.5) for i in range(4)]
    walls += _passage(s, u, nrm, entry, length, gap, 0.15, 2.5)
    for side in (-1.0, 1.0):  # the dividing wall, from the hallway's walls out to the building's
        a = s + entry * u + side * (gap / 2 + 0.15) * nrm
        reach = min(t for t in (_to_edge(a[0], side * nrm[0]), _to_edge(a[1], side * nrm[1])) if t > 0)
        b = a + side * reach * nrm
        walls.append(Wall((mm(a[0]), mm(a[1])), (mm(b[0]), mm(b[1])), 0.15, 2.5))
    near = entry + length + rng.uniform(0.9, 1.3)
    size = [(gap + 1.0, 0.9, 0.45), (gap + 0.9, 0.8, 0.75), (gap + 0.8, 0.45, 0.75)][int(rng.integers(3))]
    furniture: list[Obstacle] = [_across(s, u, nrm, near, rng.uniform(-0.25, 0.25), size[0] + rng.uniform(0, 0.4),
                                         size[1], size[2])]  # fmt: skip
    far = near + size[1]
    if d - far < 1.3:
        return None
    clear = [(start[0], start[1], 1.2), (human[0], human[1], 1.2)]
    clear += [(*(s + a * u), 1.4 + size[0] / 2 * (a > near - 0.5)) for a in np.arange(entry - 0.8, far + 0.6, 0.3)]
    for _ in range(60):
        if len(furniture) >= 1 + int(rng.integers(2, 6)):
            break
        x, y = rng.uniform(-5.4, 5.4), rng.uniform(-5.4, 5.4)
        if all(math.hypot(x - a, y - b) >= r for a, b, r in clear):
            f = [(1.2, 0.8, 0.75), (1.0, 0.4, 1.8), (0.5, 0.5, 0.9), (2.0, 0.9, 0.8)][int(rng.integers(4))]
            furniture.append(Box(mm(x), mm(y), f[0], f[1], mm(rng.choice([0.0, math.pi / 2])), f[2]))
            clear.append((x, y, 1.4))
    obstacles = walls + furniture
    walk = _walk(rng, human, obstacles, s, u, far + 0.8, 5.4)
    if not walk:
        return None
    target = Target(human, walk, mm(rng.uniform(0.5, 0.9)), mm(rng.uniform(2.0, 6.0)))
    scene = Scene(name, start, target, tuple(obstacles), level="hard", environment="indoor", time_limit=45.0)
    scene = rot90(scene, k)
    return scene if INDOOR.accepts(scene) else None


def _to_edge(x: float, v: float, edge: float = 6.0) -> float:
    """How far (m) from ``x`` moving at ``v`` per metre the building's wall at +-``edge`` lies (inf if never)."""
    if abs(v) < 1e-9:
        return math.inf
    return ((edge if v > 0 else -edge) - x) / v


def indoor(seed: int = 0, n: int = 5) -> list[Scene]:
    """Out of distribution: the hard level's promises in a building (:func:`_indoor_scene`): rooms joined by a
    hallway, furniture, a walking human in view at the start."""
    rng = family_rng("indoor", seed)
    return [retry(lambda g, i=i: _indoor_scene(g, f"indoor_{i}"), rng) for i in range(n)]


def make_suite(name: str, seed: int = 0, n: int | None = None) -> list[Scene]:
    """A suite by name: easy | moderate | hard | table1 (= the three) | robustness | outdoor | indoor | stress
    (its seven levels, ``viden.sim.stress``) or one stress level (clutter, trap, narrow, low, hidden, bystander,
    search).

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
