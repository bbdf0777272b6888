"""The stress suite: every scene solvable by the privileged planner, and each level has the structure it names."""

import math

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.evaluation.suites import load_suite
from viden.sim.detector import SimDetector
from viden.sim.planning import solvable
from viden.sim.playable import load_scene
from viden.sim.scene import Box, Cylinder, Wall
from viden.sim.stress import GENERATORS, PERSON
from viden.sim.suites import make_suite, write_suite
from viden.sim.world import World


@pytest.fixture(scope="module")
def stress():
    return {name: make(seed=0, n=5) for name, make in GENERATORS.items()}


def test_the_suite_config_has_seven_levels_of_five_scenes_that_round_trip(stress, tmp_path):
    suite = load_suite("stress")
    assert [lv.name for lv in suite.levels] == list(GENERATORS) and all(lv.runs == 5 for lv in suite.levels)
    assert [lv.scenes for lv in suite.levels] == list(stress.values())
    scenes = [s for level in stress.values() for s in level]
    assert [load_scene(p) for p in write_suite(scenes, tmp_path)] == scenes
    assert make_suite("stress") == scenes and make_suite("trap", seed=1) != stress["trap"]


@pytest.mark.parametrize("level", list(GENERATORS))
def test_every_stress_scene_is_solvable_by_the_privileged_planner(stress, level):
    for s in stress[level]:
        assert s.fence and solvable(s), s.name


def test_each_level_has_what_it_names(stress):
    k = Intrinsics.zed_mini()
    for s in stress["clutter"]:
        assert len(s.obstacles) >= 14
    for s in stress["trap"]:
        assert sum(isinstance(o, Wall) for o in s.obstacles) == 3
        start, human = np.array(s.robot_start[:2]), np.array(s.target.start)
        mid = (start + human) / 2
        assert World(s).clearance(mid, include_target=False) < 2.0  # the pocket lies on the way
    for s in stress["narrow"]:
        hedge = [o for o in s.obstacles if isinstance(o, Box) and 0.8 < o.height <= 0.9]  # (benches: <= 0.8 m)
        assert len(hedge) == 2  # the two halves of the row, 0.9-1.1 m apart
        along = [o.y if abs(math.cos(o.yaw)) > 0.5 else o.x for o in hedge]  # the row's axis (scenes are rotated)
        ends = sorted([(c - o.width / 2, c + o.width / 2) for c, o in zip(along, hedge)])
        assert 0.9 <= ends[1][0] - ends[0][1] <= 1.1 + 1e-3
    for s in stress["low"]:
        assert s.obstacles and all(o.height <= 0.25 for o in s.obstacles)
        # nothing low hides the standing human at the start
        assert SimDetector(k).visible_fraction(World(s), np.array(s.robot_start), 0.28) == 1.0
    for s in stress["hidden"]:
        assert s.target.path and any(isinstance(o, Wall) and o.height >= 2.0 for o in s.obstacles)
    for s in stress["bystander"]:
        people = [o for o in s.obstacles if isinstance(o, Cylinder) and (o.radius, o.height) == PERSON]
        people += [m.obstacle for m in s.moving_obstacles]
        assert len(people) == 1
        d = math.dist(s.robot_start[:2], s.target.start)
        other = people[0]
        assert math.dist(s.robot_start[:2], (other.x, other.y)) < d  # nearer than the target


def test_search_is_the_former_hard_level_scene_for_scene():
    # robot start and human of each scene as Table I's hard level drew them with seed 0 before it followed the
    # paper's words: rows measured there are this level's rows
    former = [
        ((4.105, -1.802, 3.035), (-1.61, -0.143)),
        ((-4.2, 1.444, 0.125), (2.344, 0.43)),
        ((4.086, 0.766, 2.919), (-1.33, 3.03)),
        ((-4.489, 1.663, -0.261), (2.294, 1.189)),
        ((-0.399, -4.329, 1.311), (1.884, 1.506)),
    ]
    scenes = GENERATORS["search"](seed=0, n=5)
    assert [(s.robot_start, s.target.start) for s in scenes] == former
    assert [len(s.obstacles) for s in scenes] == [6, 7, 6, 5, 4]
    # the former names: a trial's noise is drawn from its scene's name, so the former rows carry over trial for trial
    assert [s.name for s in scenes] == [f"hard_{i}" for i in range(5)] and {s.level for s in scenes} == {"search"}
