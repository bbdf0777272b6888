"""Known-answer tests of the intermediate goal and the memory (in-memory arrays)."""

import numpy as np
import pytest

from viden.data.goals import goal_source_frame, intermediate_goal, sample_goal_time
from viden.data.memory import find_memory
from viden.data.track import DemoTrack
from viden.data.windows import WindowConfig, make_window
from viden.geometry import place_goal, to_body, to_world


def walk_to(target_world, T=60, step=0.1, visible=None, task="target"):
    """Walks along world x at ``step`` m per frame; the target at world ``target_world`` (static, or (T, 2))."""
    pose = np.stack([np.arange(T) * step, np.zeros(T), np.zeros(T)], -1)
    tw = np.broadcast_to(np.asarray(target_world, float), (T, 2))
    target = to_body(pose, tw)
    vis = np.ones(T, bool) if visible is None else visible
    return DemoTrack(pose, np.where(vis[:, None], target, np.nan), vis, np.arange(T) / 10.0, task)


def test_goal_time_is_uniform_in_horizon_to_end():
    rng = np.random.default_rng(0)
    draws = np.array([sample_goal_time(3, 100, 32, rng) for _ in range(2000)])
    assert draws.min() == 35 and draws.max() == 99
    assert sample_goal_time(80, 100, 32, rng) == 99  # t + h past the end -> last frame
    assert sample_goal_time(67, 100, 32, rng) == 99  # t + h == T - 1


def test_static_target_training_goal_equals_deployment_goal():
    """Training (target at t*, through the poses) and deployment (place_goal of the detection now) agree."""
    track = walk_to((12.0, 1.5))
    cfg = WindowConfig(goal_lambda=2.5)
    rng = np.random.default_rng(1)
    for t in (0, 7, 20, 40):
        w = make_window(track, t, cfg, rng)
        assert w.goal_mask == 0.0
        np.testing.assert_allclose(w.goal, place_goal(track.target[t], 2.5), atol=1e-5)
        assert np.linalg.norm(w.goal) == pytest.approx(2.5, abs=1e-5)


def test_goal_lies_on_the_demonstrated_path_towards_a_static_target():
    track = walk_to((20.0, 0.0))  # straight ahead, the path is world y = 0, x in [0, 5.9]
    w = make_window(track, 10, WindowConfig(goal_lambda=2.5), np.random.default_rng(0))
    g_world = to_world(track.pose[10], w.goal.astype(float))
    np.testing.assert_allclose(g_world, [1.0 + 2.5, 0.0], atol=1e-5)
    near = np.linalg.norm(track.pose[:, :2] - g_world, axis=-1).min()
    assert near < 0.051  # on the walked path (frames 0.1 m apart)


def test_moving_target_goal_is_its_position_at_t_star_in_the_body_frame_at_t():
    T = 60
    tw = np.stack([8.0 + 0.05 * np.arange(T), np.linspace(-1, 1, T)], -1)  # target walks away and sideways
    track = walk_to(tw, T)
    goal, _ = intermediate_goal(track, 5, 45, lam=100.0)
    np.testing.assert_allclose(goal, to_body(track.pose[5], tw[45]), atol=1e-5)
    goal, _ = intermediate_goal(track, 5, 45, lam=2.5)
    np.testing.assert_allclose(goal, place_goal(to_body(track.pose[5], tw[45]), 2.5), atol=1e-5)


def test_goal_uses_nearest_seen_frame_at_or_after_t():
    seen = np.zeros(20, bool)
    seen[[2, 6, 9, 15]] = True
    idx = np.flatnonzero(seen)
    assert goal_source_frame(idx, 5, 11) == 9  # 9 and 15: 9 is nearer to 11
    assert goal_source_frame(idx, 5, 13) == 15
    assert goal_source_frame(idx, 5, 12) == 15  # a tie goes to the later frame
    assert goal_source_frame(idx, 5, 9) == 9  # seen at t*
    assert goal_source_frame(idx, 7, 7) == 9  # 6 is before t
    assert goal_source_frame(idx, 5, 19) == 15
    assert goal_source_frame(idx, 16, 19) == -1  # never seen at or after t


def test_goal_masked_when_never_seen_after_t_or_explore_demo():
    vis = np.zeros(60, bool)
    vis[:10] = True
    track = walk_to((8.0, 0.0), visible=vis)
    goal, mask = intermediate_goal(track, 20, 55, 2.5)
    assert mask == 1.0 and np.all(goal == 0.0)
    explore = walk_to((8.0, 0.0), task="explore")
    w = make_window(explore, 3, WindowConfig(), np.random.default_rng(0))
    assert w.goal_mask == 1.0 and np.all(w.goal == 0.0)


def test_memory_picks_the_last_seen_frame_and_its_age():
    vis = np.zeros(60, bool)
    vis[:10] = True
    track = walk_to((8.0, 2.0), visible=vis)
    mem = find_memory(track, 15, max_age=10.0)
    assert mem.index == 9 and mem.valid == 1.0
    assert mem.age == pytest.approx(0.6)
    np.testing.assert_allclose(mem.target, to_body(track.pose[15], np.array([8.0, 2.0])), atol=1e-5)
    assert mem.target.dtype == np.float32


def test_memory_is_the_current_frame_when_seen_now():
    track = walk_to((8.0, 2.0))
    mem = find_memory(track, 12, max_age=10.0)
    assert mem.index == 12 and mem.age == 0.0 and mem.valid == 1.0
    np.testing.assert_allclose(mem.target, track.target[12], atol=1e-5)


def test_no_memory_before_the_first_detection_or_when_too_old():
    vis = np.zeros(60, bool)
    vis[[20]] = True
    track = walk_to((8.0, 2.0), visible=vis)
    for t, max_age in ((10, 10.0), (59, 3.0)):
        mem = find_memory(track, t, max_age)
        assert mem.index == -1 and mem.valid == 0.0 and mem.age == 0.0 and np.all(mem.target == 0)
    assert find_memory(track, 59, None).index == 20  # no age limit
    w = make_window(track, 10, WindowConfig(), np.random.default_rng(0))
    assert w.memory_idx == -1 and w.memory_valid == 0.0


def test_occluder_sighting_known_answers():
    from viden.detection import PERSON_SPEED, occluder_sighting

    person = np.array([6.0, 0.0])
    assert occluder_sighting(person, 0.1, np.array([2.5, 0.0]), 1.0)  # 3.5 m nearer, 3.5 m off in 0.1 s
    assert not occluder_sighting(person, 0.1, np.array([5.5, 0.3]), 1.0)  # the person, a step nearer
    assert not occluder_sighting(person, 0.1, np.array([2.5, 0.0]), 0.0)  # no gate
    assert not occluder_sighting(np.array([2.5, 0.0]), 0.1, person, 1.0)  # farther is never an occluder
    # 3.5 m off is within a walk of 1 + 1.5 * age m once age > 5 / 3 s: a person who came nearer meanwhile
    age = (3.5 - 1.0) / PERSON_SPEED
    assert occluder_sighting(person, age - 0.05, np.array([2.5, 0.0]), 1.0)
    assert not occluder_sighting(person, age + 0.05, np.array([2.5, 0.0]), 1.0)


def test_gated_track_drops_the_occluder_from_memory_and_goal_sources():
    """The walker sees the person at world (6, 0) from frame 0; frames 10-12 locate a tree 2 m ahead of it."""
    T = 30
    pose = np.stack([np.arange(T) * 0.1, np.zeros(T), np.zeros(T)], -1)
    target = to_body(pose, np.array([[6.0, 0.0]]))
    target[10:13] = [2.0, 0.0]
    vis = np.zeros(T, bool)
    vis[[0, 5, 10, 11, 12, 20]] = True
    args = (pose, np.where(vis[:, None], target, np.nan), vis, np.arange(T) / 10.0)
    plain, gated = DemoTrack(*args), DemoTrack(*args, target_gate_m=1.0)
    assert plain.seen_idx.tolist() == [0, 5, 10, 11, 12, 20]
    assert gated.seen_idx.tolist() == [0, 5, 20]
    np.testing.assert_allclose(find_memory(plain, 12, 10.0).target, [2.0, 0.0], atol=1e-6)  # the tree
    np.testing.assert_allclose(find_memory(gated, 12, 10.0).target, [6.0 - 1.2, 0.0], atol=1e-6)  # the person
    for bad in (-1.0, float("nan"), None, "1"):
        with pytest.raises(ValueError, match=r"data\.target_gate_m\) must be a finite number >= 0 metres, got"):
            WindowConfig(target_gate_m=bad)
