"""The hard level's route classifier on hand-made trajectories, and its count over an evaluation folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from viden.cli import main
from viden.evaluation.routes import (
    FURNITURE,
    HARD_PARTS,
    INDOOR_PARTS,
    PARK,
    RoutesError,
    collision_counts,
    collisions_table,
    hard_route,
    hit_part,
    indoor_route,
    line_frame_coords,
    route_counts,
    routes_table,
    sight_counts,
    sightings,
    sights_table,
)
from viden.sim.scene import Box, Wall
from viden.sim.suites import hard, indoor

SCENE = hard(0, 1)[0]


def _world(scene, along, side) -> np.ndarray:
    """World points (N, 2) at (along, side) in the scene's start-to-human frame."""
    start, human = np.array(scene.robot_start[:2]), np.array(scene.target.start)
    u = (human - start) / np.linalg.norm(human - start)
    return start + np.outer(along, u) + np.outer(side, [-u[1], u[0]])


def test_line_frame_coords_are_the_start_to_human_frame():
    along, side = line_frame_coords(SCENE, _world(SCENE, [0.0, 1.0, 3.0], [0.0, -0.5, 2.0]))
    np.testing.assert_allclose(along, [0.0, 1.0, 3.0], atol=1e-9)
    np.testing.assert_allclose(side, [0.0, -0.5, 2.0], atol=1e-9)


def test_hard_route_of_hand_made_trajectories():
    s = np.linspace(0.0, 4.0, 41)
    assert hard_route(SCENE, _world(SCENE, s, 0.1 * np.ones_like(s))) == "corridor"
    swing = np.concatenate([np.linspace(0, 2.5, 20), 2.5 * np.ones(20)])  # out 2.5 m to the side, then on
    assert hard_route(SCENE, _world(SCENE, np.linspace(0, 4.0, 40), swing)) == "round"
    assert hard_route(SCENE, _world(SCENE, np.linspace(0, 1.8, 10), np.zeros(10))) == "entrance"
    poses = np.c_[_world(SCENE, s, np.zeros_like(s)), np.zeros(len(s))]  # (N, 3) poses are read too
    assert hard_route(SCENE, poses) == "corridor"


def _folder(tmp_path, trials):
    names = [s.name for s in hard(0, 2)]
    results = {
        "models": {"a": {}, "b": {}},
        "scenes": {"hard": {"scenes": names, "runs": 1}, "easy": {"scenes": ["easy_0"], "runs": 1}},
        "scene_seeds": {"hard": 0, "easy": 0},
        "robot": {"name": "go2", "camera_height": 0.28},
    }
    (tmp_path / "results.json").write_text(json.dumps(results))
    trials = [{"time": 0.1 * (len(t["trajectory"]) - 1), **t} for t in trials]  # 10 Hz unless a trial says
    rows = [{"journal": 1, "key": "k"}, *trials]
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return tmp_path


def test_route_counts_of_an_evaluation_folder(tmp_path, capsys):
    s = np.linspace(0.0, 4.0, 41)
    straight = _world(SCENE, s, np.zeros_like(s)).tolist()
    short = _world(SCENE, [0.0, 1.0], [0.0, 0.0]).tolist()
    trials = [
        {"model": 0, "level": "hard", "scene": "hard_0", "outcome": "collision", "trajectory": straight},
        {"model": 0, "level": "hard", "scene": "hard_0", "outcome": "timeout", "trajectory": short},
        {"model": 1, "level": "hard", "scene": "hard_0", "outcome": "collision", "trajectory": straight},
        {"model": 1, "level": "easy", "scene": "easy_0", "outcome": "success", "trajectory": straight},
    ]
    counts = route_counts(_folder(tmp_path, trials))
    assert counts["a"] == {("corridor", "collision"): 1, ("entrance", "timeout"): 1}
    assert counts["b"] == {("corridor", "collision"): 1}  # the easy trial is not counted
    table = routes_table(counts)
    assert "| a | corridor | 1 | 0 | 1 | 0 |" in table and "| a | entrance | 1 | 0 | 0 | 1 |" in table
    assert main(["routes", str(tmp_path)]) == 0
    assert "| b | corridor | 1 | 0 | 1 | 0 |" in capsys.readouterr().out


def test_route_counts_refuses_a_folder_it_cannot_read(tmp_path, capsys):
    with pytest.raises(RoutesError, match=r"results\.json: not found"):
        route_counts(tmp_path)
    _folder(tmp_path, [])
    results = json.loads((tmp_path / "results.json").read_text())
    results["scenes"]["hard"]["scenes"] = ["hard_0", "corner_1"]  # a suite of its own scenes
    (tmp_path / "results.json").write_text(json.dumps(results))
    with pytest.raises(RoutesError, match=r"are not viden\.sim\.suites\.hard\(seed=0, n=2\)"):
        route_counts(tmp_path)
    del results["scenes"]["hard"]
    (tmp_path / "results.json").write_text(json.dumps(results))
    assert main(["routes", str(tmp_path)]) == 2
    assert "the evaluation has no hard or indoor level" in capsys.readouterr().err


def _centre(o) -> np.ndarray:
    return np.array([o.x, o.y])


def test_hard_parts_are_the_obstacles_the_generator_draws_first():
    for scene in hard(0, 5):
        tall, low = scene.obstacles[:4], scene.obstacles[4]
        assert all(isinstance(o, Box) and o.height >= 1.0 for o in tall)  # corridor walls and wings: tall hedges
        assert isinstance(low, Box) and low.height <= 0.6  # the low hedge the person shows above
        along, _ = line_frame_coords(scene, np.array([_centre(o) for o in scene.obstacles[:5]]))
        assert along[4] > max(along[:4])  # beyond the corridor's exit
        for i, o in enumerate(scene.obstacles):
            assert hit_part(scene, _centre(o)) == (HARD_PARTS[i] if i < 5 else PARK)


def test_collision_counts_name_what_each_collision_hit(tmp_path, capsys):
    low = _centre(SCENE.obstacles[4])
    s = np.linspace(0.0, 1.0, 11)
    to_low = np.vstack([_world(SCENE, 4 * s, 2.0 * np.sin(np.pi * s)), low]).tolist()  # round a wing, into the hedge
    straight = _world(SCENE, 4 * s, np.zeros_like(s)).tolist()
    trials = [
        {"model": 0, "level": "hard", "scene": "hard_0", "outcome": "collision", "collided_with": "obstacle",
         "trajectory": to_low},
        {"model": 0, "level": "hard", "scene": "hard_0", "outcome": "collision", "collided_with": "fence",
         "trajectory": straight},
        {"model": 0, "level": "hard", "scene": "hard_0", "outcome": "timeout", "trajectory": straight},
    ]  # fmt: skip
    counts = collision_counts(_folder(tmp_path, trials))
    assert counts == {"a": {("round", "low hedge"): 1, ("corridor", "fence"): 1}, "b": {}}
    assert collisions_table(counts).splitlines()[2:] == [
        "| a | corridor | fence | 1 |",
        "| a | round | low hedge | 1 |",
    ]
    assert main(["routes", str(tmp_path)]) == 0
    assert "| a | round | low hedge | 1 |" in capsys.readouterr().out


def test_indoor_routes_and_parts_follow_the_generator():
    for scene in indoor(0, 5):
        s = np.linspace(0.0, 1.0, 31)
        assert indoor_route(scene, _world(scene, 6.0 * s, np.zeros_like(s))) == "through"
        assert indoor_route(scene, _world(scene, 3.0 * s, np.zeros_like(s))) == "hallway"
        assert indoor_route(scene, _world(scene, 1.1 * s, np.zeros_like(s))) == "entrance"
        # along the dividing wall, 1 m off the line, never in the hallway: no route through it
        assert indoor_route(scene, _world(scene, 2.7 * np.ones_like(s), 1.0 + 2.0 * s)) == "entrance"
        # back out of the hallway and along again: "through" needs the far side after being inside
        assert indoor_route(scene, _world(scene, np.r_[6.0 * s[:5], 2.5 * s], np.zeros(36))) == "hallway"
        walls, hallway, across = scene.obstacles[:4], scene.obstacles[4:6], scene.obstacles[8]
        assert all(isinstance(o, Wall) for o in (*walls, *scene.obstacles[6:8]))
        assert all(isinstance(o, Box) and o.height == 2.5 for o in hallway)
        along, side = line_frame_coords(scene, np.array([_centre(o) for o in (*hallway, across)]))
        assert along[2] > max(along[:2]) and abs(side[2]) < 0.3  # across the way beyond the exit
        for i, o in enumerate(scene.obstacles):
            if isinstance(o, Box):
                assert hit_part(scene, _centre(o)) == (INDOOR_PARTS[i] if i < len(INDOOR_PARTS) else FURNITURE)


def test_routes_prints_the_indoor_level(tmp_path, capsys):
    scenes = indoor(0, 1)
    s = np.linspace(0.0, 1.0, 31)
    results = {"models": {"a": {}}, "scenes": {"indoor": {"scenes": ["indoor_0"], "runs": 1}},
               "scene_seeds": {"indoor": 0}, "robot": {"name": "go2", "camera_height": 0.28}}  # fmt: skip
    (tmp_path / "results.json").write_text(json.dumps(results))
    hit = [*_world(scenes[0], 2.7 * s, np.zeros_like(s)).tolist(), _centre(scenes[0].obstacles[4]).tolist()]
    rows = [{"journal": 1, "key": "k"},
            {"model": 0, "level": "indoor", "scene": "indoor_0", "outcome": "collision", "collided_with": "obstacle",
             "trajectory": hit}]  # fmt: skip
    (tmp_path / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert route_counts(tmp_path, "indoor") == {"a": {("hallway", "collision"): 1}}
    assert main(["routes", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert (
        out.startswith("indoor:")
        and "| a | hallway | 1 | 0 | 1 | 0 |" in out
        and "| a | hallway | hallway | 1 |" in out
    )


def test_sightings_follow_the_detector_rule_and_failed_trials_are_counted_by_when_the_person_was_last_seen(
    tmp_path, capsys
):
    """At the start of hard_0 the person stands 7.4 m ahead, in view through the corridor: seen while the robot
    faces them, not once it faces away. A timeout that faced them for 1 s then turned away lost them early and walked
    on 2 m; one that always faced away never saw them; a success is not counted."""
    start, human = np.array(SCENE.robot_start[:2]), np.array(SCENE.target.start)
    yaw = float(np.arctan2(*(human - start)[::-1]))
    facing, away = [[*start, yaw]] * 10, [[*start, yaw + np.pi]] * 10
    assert sightings(SCENE, np.array(facing + away), 0.28, 0.1).tolist() == [True] * 10 + [False] * 10
    back = _world(SCENE, np.linspace(0.0, -2.0, 11), np.zeros(11))  # walks 2 m straight back, facing away
    lost = facing + [[*p, yaw + np.pi] for p in back]
    trials = [
        {"model": 0, "level": "hard", "scene": "hard_0", "outcome": "timeout", "time": 2.0, "trajectory": lost},
        {"model": 0, "level": "hard", "scene": "hard_0", "outcome": "timeout", "time": 1.9, "trajectory": away * 2},
        {"model": 0, "level": "hard", "scene": "hard_0", "outcome": "success", "time": 0.9, "trajectory": facing},
    ]
    folder = _folder(tmp_path, trials)
    c = sight_counts(folder)["a"]
    assert c["counts"] == {("timeout", "early"): 1, ("timeout", "never"): 1}
    np.testing.assert_allclose(c["walked"][("timeout", "early")], [2.0], atol=1e-9)
    assert "| a | timeout | early | 1 | 2.0 |" in sights_table(sight_counts(folder))
    assert main(["routes", str(folder)]) == 0
    assert "| a | timeout | never | 1 |" in capsys.readouterr().out
