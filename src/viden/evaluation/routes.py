"""Which way the hard level's trials went (through the corridor, round the hedge wings, or neither), and the
indoor level's (through the hallway, into it, or neither).

Every hard scene (``viden.sim.suites._hard_scene``) is drawn along the line from the robot's start to the human's
start: a corridor of tall hedges centred on that line, entered 1.2-2.0 m along it, 2.0-3.0 m long and 1.1-1.4 m
wide, its entrance flanked by hedge wings reaching 1.5-3 m further out on each side, and a low hedge across the way
beyond its exit. A robot can go through the corridor and turn round the low hedge (the way the scene's criteria
measure on the privileged planner's path), or walk round the wings. In the line's frame (``along`` the line,
``side`` off it) a trajectory

- went through the ``corridor`` when it was within :data:`CORRIDOR_HALF` of the line somewhere between
  :data:`CORRIDOR_SPAN` metres along it (inside every corridor the level draws);
- went ``round`` otherwise, when it got more than :data:`ROUND_SIDE` off the line (beyond the corridor's walls,
  at most 0.7 + 0.45 m out);
- is an ``entrance`` trial when it did neither (it ended before or in the corridor's mouth).

An indoor scene (``viden.sim.suites._indoor_scene``, ``suite=generalization``) is drawn along the same line: the
only way from the robot's room to the human's is a hallway 1.1-1.4 m wide, entered 1.2-2.2 m along the line and
2.0-2.8 m long, with a piece of furniture across the way beyond it. A trajectory went ``through`` the hallway when
it was within :data:`CORRIDOR_HALF` of the line somewhere between :data:`HALLWAY_SPAN` metres along it (inside
every hallway) and later got :data:`HALLWAY_OUT` metres along (past every hallway's exit); ``hallway`` when it got
in but not out; ``entrance`` when it never got in.

``viden routes <eval run folder>`` counts a finished evaluation's hard and indoor trials by route and outcome, per
model, from its ``results.json`` and ``trials.jsonl`` (the scenes are drawn again from the recorded scene seed), and
the collisions by what they hit: a corridor wall, a wing, the low hedge or a park obstacle; a hallway wall, a
dividing or outer wall, the furniture across the way or other furniture (the part nearest to where the trial ended,
:func:`hit_part`), or the fence; and the trials that failed by when the person was last in view (:func:`sight_counts`:
never, in the first :data:`LOST_EARLY_S` seconds, later, or in the last second), with the median distance walked
after that: a robot that lost the person early and walked on is searching, not held.
"""

from __future__ import annotations

import dataclasses
import json
from collections import Counter
from pathlib import Path

import numpy as np

from viden.evaluation.journal import JOURNAL
from viden.sim.scene import Scene
from viden.sim.scenegen import line_frame

ROUTES = ("corridor", "round", "entrance")
CORRIDOR_SPAN = (2.4, 3.0)
"""m along the start-to-human line: inside every corridor of the level (it begins by 2.0 m and ends after 3.2 m)."""
CORRIDOR_HALF = 0.7
"""m off the line: the widest corridor's half-width."""
ROUND_SIDE = 1.5
"""m off the line: outside the corridor's walls on either side."""
INDOOR_ROUTES = ("through", "hallway", "entrance")
HALLWAY_SPAN = (2.2, 3.2)
"""m along the start-to-human line: inside every hallway of the indoor level (it begins by 2.2 m, ends after 3.2 m)."""
HALLWAY_OUT = 5.0
"""m along the line: past every hallway's exit (it ends by 2.2 + 2.8 m)."""


class RoutesError(ValueError):
    """An evaluation folder whose hard trials cannot be classified (named, with what is missing)."""


def line_frame_coords(scene: Scene, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(along, side) of world points (N, 2) in the frame of the line from ``scene``'s robot start to its human's
    start (side positive to the left)."""
    start, u, left, _ = line_frame(scene.robot_start, scene.target.start)  # the frame the generator draws in
    rel = np.asarray(xy, np.float64).reshape(-1, 2) - start
    return rel @ u, rel @ left


def hard_route(scene: Scene, trajectory: np.ndarray) -> str:
    """The route (one of :data:`ROUTES`) of a trajectory (N, 2 or 3: world poses) in a hard scene."""
    along, side = line_frame_coords(scene, np.asarray(trajectory, np.float64)[:, :2])
    inside = (along >= CORRIDOR_SPAN[0]) & (along <= CORRIDOR_SPAN[1])
    if inside.any() and float(np.abs(side[inside]).min()) < CORRIDOR_HALF:
        return "corridor"
    return "round" if float(np.abs(side).max()) > ROUND_SIDE else "entrance"


def indoor_route(scene: Scene, trajectory: np.ndarray) -> str:
    """The route (one of :data:`INDOOR_ROUTES`) of a trajectory (N, 2 or 3: world poses) in an indoor scene."""
    along, side = line_frame_coords(scene, np.asarray(trajectory, np.float64)[:, :2])
    inside = (along >= HALLWAY_SPAN[0]) & (along <= HALLWAY_SPAN[1]) & (np.abs(side) < CORRIDOR_HALF)
    if not inside.any():
        return "entrance"
    return "through" if bool((along[int(np.argmax(inside)) :] >= HALLWAY_OUT).any()) else "hallway"


LEVELS = {"hard": hard_route, "indoor": indoor_route}
"""The levels whose trials have routes, and each one's classifier."""
ALL_ROUTES = ("corridor", "round", "through", "hallway", "entrance")


def _level_trials(folder: str | Path, level: str = "hard"):
    """The trials of ``level`` ("hard" or "indoor") of the evaluation in ``folder``: the model labels and
    (model label, scene, journal row) each."""
    from viden.sim.suites import make_suite

    if level not in LEVELS:
        raise RoutesError(f"routes: no route classifier for level {level!r}; known: {sorted(LEVELS)}")
    folder = Path(folder)
    results_path, journal_path = folder / "results.json", folder / JOURNAL
    for p in (results_path, journal_path):
        if not p.is_file():
            raise RoutesError(f"{p}: not found (give the run folder of a finished eval.py run)")
    results = json.loads(results_path.read_text(encoding="utf-8"))
    levels = results.get("scenes", {})
    if level not in levels:
        raise RoutesError(f"{results_path}: the evaluation has no {level} level (levels: {sorted(levels)})")
    names = list(levels[level]["scenes"])
    seed = int(results["scene_seeds"][level])
    scenes = {s.name: s for s in make_suite(level, seed, len(names))}
    if sorted(scenes) != sorted(names):
        raise RoutesError(
            f"{results_path}: its {level} scenes {names} are not viden.sim.suites.{level}(seed={seed}, n={len(names)})"
        )
    labels = list(results["models"])
    trials = []
    with journal_path.open(encoding="utf-8") as f:
        for line in f:
            row = json.loads(line)
            if row.get("level") == level and "trajectory" in row:
                trials.append((labels[int(row["model"])], scenes[row["scene"]], row))
    return labels, trials


def levels_with_routes(folder: str | Path) -> list[str]:
    """The levels of the evaluation in ``folder`` that :func:`route_counts` classifies (of :data:`LEVELS`)."""
    results_path = Path(folder) / "results.json"
    if not results_path.is_file():
        raise RoutesError(f"{results_path}: not found (give the run folder of a finished eval.py run)")
    levels = json.loads(results_path.read_text(encoding="utf-8")).get("scenes", {})
    return [level for level in LEVELS if level in levels]


def route_counts(folder: str | Path, level: str = "hard") -> dict[str, Counter]:
    """Per model label, the ``level`` trials of the evaluation in ``folder`` counted by ``(route, outcome)``."""
    labels, trials = _level_trials(folder, level)
    counts: dict[str, Counter] = {label: Counter() for label in labels}
    for label, scene, row in trials:
        counts[label][(LEVELS[level](scene, np.asarray(row["trajectory"])), row["outcome"])] += 1
    return counts


HARD_PARTS = ("corridor", "corridor", "wing", "wing", "low hedge")
"""The first obstacles of a hard scene, in the order ``viden.sim.suites._hard_scene`` draws them (the corridor's two
walls, the two wings, the low hedge beyond the exit); the ones after them are park obstacles (trees, bushes,
benches: :data:`PARK`)."""
PARK = "tree/bush/bench"
INDOOR_PARTS = ("outer wall",) * 4 + ("hallway",) * 2 + ("dividing wall",) * 2 + ("furniture across the way",)
"""The first obstacles of an indoor scene, in the order ``viden.sim.suites._indoor_scene`` draws them (the
building's four walls, the hallway's two, the dividing wall each side of it, the piece across the way beyond it);
the ones after them are other furniture (:data:`FURNITURE`)."""
FURNITURE = "other furniture"


def hit_part(scene: Scene, xy: np.ndarray) -> str:
    """Which part of a hard scene (:data:`HARD_PARTS`, or :data:`PARK`) or an indoor one (:data:`INDOOR_PARTS`, or
    :data:`FURNITURE`) lies nearest to the world point ``xy`` (2,): where a trial that collided with an obstacle
    ended."""
    from viden.sim.world import World

    gaps = [
        World(dataclasses.replace(scene, obstacles=(o,))).clearance(np.asarray(xy, np.float64)[:2], False, False)
        for o in scene.obstacles
    ]
    i = int(np.argmin(gaps))
    parts, rest = (INDOOR_PARTS, FURNITURE) if scene.environment == "indoor" else (HARD_PARTS, PARK)
    return parts[i] if i < len(parts) else rest


def collision_counts(folder: str | Path, level: str = "hard") -> dict[str, Counter]:
    """Per model label, the ``level`` trials of the evaluation in ``folder`` that ended in a collision, counted by
    ``(route, what was hit)``: a part of the scene (:func:`hit_part`), or what the trial says it hit otherwise
    (the fence, the person)."""
    labels, trials = _level_trials(folder, level)
    counts: dict[str, Counter] = {label: Counter() for label in labels}
    for label, scene, row in trials:
        if row["outcome"] != "collision":
            continue
        trajectory = np.asarray(row["trajectory"])
        hit = row.get("collided_with") or "obstacle"
        part = hit_part(scene, trajectory[-1]) if hit == "obstacle" else str(hit)
        counts[label][(LEVELS[level](scene, trajectory), part)] += 1
    return counts


def routes_table(counts: dict[str, Counter]) -> str:
    """A Markdown table of :func:`route_counts`: per model and route, the trials and their outcomes."""
    lines = ["| model | route | trials | success | collision | timeout |", "| --- | --- | --- | --- | --- | --- |"]
    for label, c in counts.items():
        for route in ALL_ROUTES:
            n = [c[(route, o)] for o in ("success", "collision", "timeout")]
            if sum(n):
                lines.append(f"| {label} | {route} | {sum(n)} | {n[0]} | {n[1]} | {n[2]} |")
    return "\n".join(lines)


def collisions_table(counts: dict[str, Counter]) -> str:
    """A Markdown table of :func:`collision_counts`: per model and route, the collisions by what was hit."""
    lines = ["| model | route | hit | collisions |", "| --- | --- | --- | --- |"]
    for label, c in counts.items():
        for (route, part), n in sorted(c.items(), key=lambda kv: (ALL_ROUTES.index(kv[0][0]), -kv[1], kv[0][1])):
            lines.append(f"| {label} | {route} | {part} | {n} |")
    return "\n".join(lines)


SIGHTS = ("never", "early", "later", "at the end")
"""When a failed trial last had the person in view: never, within :data:`LOST_EARLY_S` of the start, later, or within
the last second."""
LOST_EARLY_S = 5.0


def sightings(scene: Scene, trajectory: np.ndarray, camera_height: float, dt: float, detector=None) -> np.ndarray:
    """(N,) bool: whether the simulator's detector rule (``viden.sim.detector.SimDetector.sees``: range, view and
    occlusion, misses aside) has the person in view from each pose of a trajectory (N, 3: world x, y, yaw), the
    i-th at ``i * dt`` seconds, the person where their walk has them then."""
    from viden.camera import Intrinsics
    from viden.sim.detector import SimDetector
    from viden.sim.world import World

    world, rule = World(scene), SimDetector(Intrinsics.zed_mini(), detector)
    out = np.zeros(len(trajectory), bool)
    for i, pose in enumerate(np.asarray(trajectory, np.float64)):
        world.step(i * dt)
        out[i] = rule.sees(world, pose, camera_height)
    return out


def sight_counts(folder: str | Path, level: str = "hard") -> dict[str, dict[str, Counter | dict]]:
    """Per model label, the ``level`` trials of the evaluation in ``folder`` that failed, counted by ``(outcome, when
    the person was last in view)`` (:data:`SIGHTS`), and per such pair the metres walked after that moment (lists).
    Trajectories recorded without headings (N, 2) are not counted."""
    from viden.sim.detector import DetectorParams

    labels, trials = _level_trials(folder, level)
    results = json.loads((Path(folder) / "results.json").read_text(encoding="utf-8"))
    if "camera_height" not in (results.get("robot") or {}):
        raise RoutesError(f"{Path(folder) / 'results.json'}: no robot.camera_height (give a finished eval.py run)")
    camera_height = float(results["robot"]["camera_height"])
    detector = DetectorParams.from_dict(results.get("detector"))
    out: dict[str, dict] = {label: {"counts": Counter(), "walked": {}} for label in labels}
    for label, scene, row in trials:
        if row["outcome"] == "success":
            continue
        trajectory = np.asarray(row["trajectory"], np.float64)
        if trajectory.ndim != 2 or trajectory.shape[1] < 3:
            continue  # positions without headings: what the camera faced is unknown
        if "time" not in row:
            raise RoutesError(f"{Path(folder) / JOURNAL}: trial {row.get('scene')}/{row.get('run')} has no 'time'")
        dt = float(row["time"]) / max(len(trajectory) - 1, 1)
        seen = np.nonzero(sightings(scene, trajectory, camera_height, dt, detector))[0]
        end = (len(trajectory) - 1) * dt
        last = None if not len(seen) else seen[-1] * dt
        when = _when(last, end)
        tail = trajectory[(0 if not len(seen) else seen[-1]) :, :2]
        walked = float(np.linalg.norm(np.diff(tail, axis=0), axis=1).sum())
        key = (row["outcome"], when)
        out[label]["counts"][key] += 1
        out[label]["walked"].setdefault(key, []).append(walked)
    return out


def _when(last: float | None, end: float) -> str:
    """:data:`SIGHTS` of a trial that ended at ``end`` s and last had the person in view at ``last`` s (None: never)."""
    if last is None:
        return "never"
    if last >= end - 1.0:
        return "at the end"
    return "early" if last <= LOST_EARLY_S else "later"


def sights_table(counts: dict[str, dict]) -> str:
    """A Markdown table of :func:`sight_counts`: per model, outcome and when the person was last in view, the trials
    and the median metres walked after it."""
    lines = ["| model | outcome | person last in view | trials | walked after (median m) |"]
    lines.append("| --- | --- | --- | --- | --- |")
    for label, c in counts.items():
        for (outcome, when), n in sorted(c["counts"].items(), key=lambda kv: (kv[0][0], SIGHTS.index(kv[0][1]))):
            lines.append(
                f"| {label} | {outcome} | {when} | {n} | {float(np.median(c['walked'][(outcome, when)])):.1f} |"
            )
    return "\n".join(lines)
