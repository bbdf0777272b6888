"""Suites: load from YAML, solvable for a Go2, and each level has the structure the paper describes."""

import dataclasses
import math

import numpy as np
import pytest

from viden.sim.criteria import human_in_view
from viden.sim.planning import plan_path, segment_free
from viden.sim.playable import load_scene
from viden.sim.scene import Box, Wall
from viden.sim.suites import HARD, INDOOR, indoor, is_passage, make_suite, outdoor, robustness, write_suite
from viden.sim.world import World

GO2 = 0.35


def _plan(scene, t=0.0):
    w = World(scene)
    w.step(t)
    return w, plan_path(w, np.array(scene.robot_start[:2]), w.target_xy, GO2, 0.1, 0.9 * scene.goal_radius)


def _walk_end(scene) -> float:
    tg = scene.target
    pts = np.array([tg.start, *tg.path])
    return tg.start_time + float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) / tg.speed


@pytest.fixture(scope="module")
def suites(tmp_path_factory):
    out = {}
    for name in ("easy", "moderate", "hard", "robustness", "indoor"):
        scenes = make_suite(name, seed=0)
        folder = tmp_path_factory.mktemp(name)
        paths = write_suite(scenes, folder)
        loaded = [load_scene(p) for p in paths]
        assert loaded == scenes
        out[name] = loaded
    return out


def test_sizes_and_common_constraints(suites):
    assert [len(suites[k]) for k in ("easy", "moderate", "hard", "robustness")] == [5, 5, 5, 9]
    for scenes in suites.values():
        for s in scenes:
            x0, y0, x1, y1 = s.bounds
            assert x1 - x0 <= 12.0 and y1 - y0 <= 12.0
            d = math.dist(s.robot_start[:2], s.target.start)
            assert 3.0 <= d <= 8.0, (s.name, d)
            assert 30.0 <= s.time_limit <= 45.0


@pytest.mark.parametrize("name", ["easy", "moderate", "hard", "robustness", "indoor"])
def test_every_scene_is_solvable_for_a_go2(suites, name):
    for s in suites[name]:
        times = {0.0, *(m.t + m.duration for m in s.moving_obstacles)}
        if s.target.path:
            times.add(_walk_end(s))
        for t in times:
            _, path = _plan(s, t)
            assert path is not None, (s.name, t)


def test_easy_has_no_obstacles_and_human_in_view(suites):
    for s in suites["easy"]:
        assert s.obstacles == () and s.target.path == ()
        dx, dy = np.subtract(s.target.start, s.robot_start[:2])
        assert abs(math.remainder(math.atan2(dy, dx) - s.robot_start[2], 2 * math.pi)) < math.radians(45)


def test_moderate_has_one_obstacle_blocking_the_straight_line(suites):
    for s in suites["moderate"]:
        assert len(s.obstacles) == 1
        w = World(s)
        assert not segment_free(w, np.array(s.robot_start[:2]), np.array(s.target.start), GO2, include_target=False)


def _hard_promises(s, level=HARD) -> None:
    """Every promise of the hard level (the paper's words), checked figure by figure on one scene."""
    f = level.measure(s)
    assert f["path_found"], s.name
    assert f["obstacles_near"] >= 3, (s.name, f)  # multiple obstacles within 1.5 m of the planner's path
    assert f["sharpest_turn_deg"] >= 60.0, (s.name, f)  # a sharp turn: 60 deg or more within 2 m of travel
    assert f["narrow_m"] >= 2.0, (s.name, f)  # a narrow corridor: 2 m of path with <= 1.5 m between obstacles
    assert f["human_in_view"], s.name  # the detector's rule sees the human at the first frame
    assert f["walk_m"] >= 2.0, (s.name, f)  # the human walks to a new spot 2 m or more away ...
    assert s.target.start_time <= 6.0 and _walk_end(s) < s.time_limit - 10  # ... during the trial
    assert f["longest_obstacle_m"] <= level.max_obstacle_length, (s.name, f)  # (hard: no hedge spans the arena)


SEEDS = [0, 1, *(pytest.param(k, marks=pytest.mark.slow) for k in range(2, 10))]


@pytest.mark.parametrize("seed", SEEDS)
def test_hard_keeps_the_papers_words_on_every_scene(seed):
    for s in make_suite("hard", seed=seed):
        _hard_promises(s)


@pytest.mark.parametrize("seed", SEEDS)
def test_robustness_scenes_are_hard_scenes(seed):
    for s in robustness(seed):  # the promises hold before the disturbance: the crate is still aside at the start
        _hard_promises(dataclasses.replace(s, moving_obstacles=()))


@pytest.mark.parametrize("seed", SEEDS)
def test_indoor_keeps_the_hard_levels_words_in_a_building(seed):
    for s in indoor(seed):
        _hard_promises(s, INDOOR)


def test_hard_no_longer_hides_the_human_the_search_level_does():
    assert all(human_in_view(s) for s in make_suite("hard", seed=0))
    assert not any(human_in_view(s) for s in make_suite("search", seed=0))


def test_robustness_conditions(suites):
    scenes = suites["robustness"]
    assert [s.lighting for s in scenes[:3]] == ["low"] * 3
    assert all(len(s.pushes) >= 1 for s in scenes[3:6]) and all(not s.pushes for s in scenes[6:])
    for s in scenes[6:]:
        (m,) = s.moving_obstacles
        _, path = _plan(dataclasses.replace(s, moving_obstacles=()))  # the crate, once pushed in, lands near the
        w = World(s)  # route planned without it
        w.step(m.t + m.duration)
        crate = w.boxes[len(w.boxes) - w.n_fence - 1, :2]  # the last box before the fence
        assert crate.tolist() != list((m.obstacle.x, m.obstacle.y))
        assert np.min(np.hypot(*(path - crate).T)) < 0.5


def test_indoor_is_walled_and_out_of_distribution(suites):
    for s in suites["indoor"]:
        assert s.environment == "indoor" and sum(isinstance(o, Wall) for o in s.obstacles) >= 6  # 4 outside, 2 dividing
    assert all(not isinstance(o, Wall) for s in outdoor(seed=0, n=10) for o in s.obstacles)


def _hedges(scene) -> int:
    """Hedge-row boxes of a scene: 1.0-1.3 m high and longer than the 2.5 m that other boxes never reach."""
    return sum(isinstance(o, Box) and max(o.length, o.width) > 2.5 and o.height >= 1.0 for o in scene.obstacles)


def test_hedge_prob_sets_how_many_outdoor_scenes_have_a_hedge_row():
    counts = {p: sum(_hedges(s) > 0 for s in outdoor(seed=0, n=40, hedge_prob=p)) for p in (0.0, 0.35, 1.0)}
    assert counts[0.0] == 0
    assert 0 < counts[0.35] < counts[1.0] < 40  # only where the human is 4 m beyond the start along x
    assert outdoor(seed=0, n=5) == outdoor(seed=0, n=5, hedge_prob=0.35)  # the default
    with pytest.raises(ValueError, match="hedge_prob must be in"):
        outdoor(seed=0, n=1, hedge_prob=1.5)


def test_passage_prob_draws_that_share_of_outdoor_scenes_as_the_hard_levels_kind():
    assert outdoor(seed=2, n=6) == outdoor(seed=2, n=6, passage_prob=0.0)  # the park's stream is unchanged
    passages = outdoor(seed=2, n=4, passage_prob=1.0)
    assert [s.name for s in passages] == [f"passage_2_{i}" for i in range(4)]
    assert all(is_passage(s) and s.level == "outdoor" and HARD.accepts(s) for s in passages)
    assert not any(is_passage(s) for s in outdoor(seed=2, n=6))
    hard_scenes = {(s.robot_start, s.target.start) for s in make_suite("hard", seed=0)}
    assert not hard_scenes & {(s.robot_start, s.target.start) for s in passages}
    with pytest.raises(ValueError, match="passage_prob must be in"):
        outdoor(seed=0, n=1, passage_prob=-0.1)


def test_seeding():
    assert make_suite("hard", seed=3) == make_suite("hard", seed=3)
    assert make_suite("hard", seed=3) != make_suite("hard", seed=4)
    train = {(s.robot_start, s.target.start) for s in outdoor(seed=0, n=30)}
    test = {(s.robot_start, s.target.start) for s in make_suite("table1", seed=0)}
    assert not train & test
    with pytest.raises(ValueError, match="unknown suite"):
        make_suite("impossible")
