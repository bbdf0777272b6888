"""Context buffer, detection memory and goal of the runner: known answers and agreement with training."""

from __future__ import annotations

import numpy as np
import pytest

from viden.deploy.context import ContextBuffer, DetectionMemory, Frame, MemoryInputs, deploy_goal


def frame(stamp: float) -> Frame:
    return Frame(stamp, np.full((1, 2, 2), stamp, np.float32), np.zeros(2, np.float32), False)


def stamps_of(frames: list[Frame]) -> list[float]:
    return [round(f.stamp, 6) for f in frames]


def test_regular_frames_match_training_context_indices():
    from viden.data.windows import context_indices

    buf = ContextBuffer([0.8, 0.6, 0.4, 0.2, 0.0], tolerance=0.05)  # C = 4, spacing 2 at 10 Hz
    for t in range(15):
        buf.add(frame(t * 0.1))
        want = context_indices(t, np.full(4, 2)) * 0.1
        assert stamps_of(buf.select(t * 0.1)) == pytest.approx(list(want))


def test_irregular_and_dropped_frames_pick_the_nearest_stamp():
    buf = ContextBuffer([0.4, 0.2, 0.0])
    for s in (0.0, 0.09, 0.23, 0.31, 0.52):  # 0.4 and 0.1-ish missing, jittered arrival
        buf.add(frame(s))
    # wanted 0.12, 0.32, 0.52 -> nearest 0.09, 0.31, 0.52
    assert stamps_of(buf.select(0.52)) == [0.09, 0.31, 0.52]


def test_early_steps_repeat_the_oldest_frame():
    buf = ContextBuffer([0.4, 0.2, 0.0])
    buf.add(frame(1.0))
    assert stamps_of(buf.select(1.0)) == [1.0, 1.0, 1.0]
    buf.add(frame(1.1))
    assert stamps_of(buf.select(1.1)) == [1.0, 1.0, 1.1]


def test_buffer_forgets_old_frames_and_refuses_old_stamps():
    buf = ContextBuffer([0.2, 0.0], tolerance=0.05)
    for t in range(20):
        buf.add(frame(t * 0.1))
    assert len(buf.frames) <= 4
    with pytest.raises(ValueError, match="not after"):
        buf.add(frame(0.5))
    buf.add(frame(30.0))  # after a long gap the old history is useless
    assert stamps_of(buf.select(30.0)) == [30.0, 30.0]


def test_memory_moves_the_target_into_the_current_body_frame():
    mem = DetectionMemory(max_age=5.0)
    assert mem.query(0.0, None).valid == 0.0
    seen = Frame(1.0, np.ones((1, 2, 2), np.float32), np.array([3.0, 0.0], np.float32), True)
    mem.update(seen, odom=np.array([0.0, 0.0, 0.0]))
    # moved 1 m forward and turned left by 90 degrees: the target (3, 0) is now 2 m to the right
    m = mem.query(1.5, np.array([1.0, 0.0, np.pi / 2]))
    assert m.valid == 1.0 and m.age == pytest.approx(0.5)
    np.testing.assert_allclose(m.target, [0.0, -2.0], atol=1e-6)
    assert m.frame is seen
    assert mem.query(6.1, None).valid == 0.0  # older than max_age
    assert mem.query(6.1, None).frame is None and not mem.query(6.1, None).target.any()


def test_memory_without_odometry_keeps_the_body_frame_target():
    mem = DetectionMemory(max_age=None)
    mem.update(Frame(0.0, np.zeros((1, 2, 2), np.float32), np.array([2.0, 1.0], np.float32), True), odom=None)
    np.testing.assert_allclose(mem.query(100.0, np.array([5.0, 5.0, 1.0])).target, [2.0, 1.0])


def test_memory_matches_the_training_rule():
    """Frame by frame, the runner's memory equals ``viden.data.memory.find_memory`` on the same demo."""
    from viden.data.memory import find_memory
    from viden.data.track import DemoTrack
    from viden.geometry import to_body

    rng = np.random.default_rng(3)
    n = 80
    yaw = np.cumsum(rng.normal(0, 0.05, n))
    pose = np.stack([np.cumsum(0.08 * np.cos(yaw)), np.cumsum(0.08 * np.sin(yaw)), yaw], -1)
    target = to_body(pose, np.array([[6.0, 1.0]]))
    visible = rng.random(n) < 0.3
    stamp = np.cumsum(rng.uniform(0.07, 0.13, n))
    track = DemoTrack(pose, np.where(visible[:, None], target, np.nan), visible, stamp)
    mem = DetectionMemory(max_age=1.0)
    for t in range(n):
        if visible[t]:
            mem.update(Frame(stamp[t], np.full((1, 2, 2), t, np.float32), target[t], True), pose[t])
        got, want = mem.query(stamp[t], pose[t]), find_memory(track, t, 1.0)
        assert got.valid == want.valid
        assert got.age == pytest.approx(float(want.age), abs=1e-6)  # training stores float32
        np.testing.assert_allclose(got.target, want.target, atol=1e-5)
        if want.valid:
            assert got.frame.depth[0, 0, 0] == want.index


def test_gated_memory_matches_the_gated_training_rule():
    """With ``target_gate_m``, a walk towards a person at (6, 1) whose box sometimes locates a tree 2.5 m ahead:
    the runner's memory (gated online) equals ``find_memory`` on the track gated the same way, frame by frame,
    and neither remembers a tree."""
    from viden.data.memory import find_memory
    from viden.data.track import DemoTrack
    from viden.geometry import to_body

    rng = np.random.default_rng(5)
    n = 40  # the tree stays more than 1 m nearer than the person
    pose = np.stack([np.arange(n) * 0.05, np.zeros(n), np.zeros(n)], -1)  # 0.5 m/s along x at 10 Hz
    person = to_body(pose, np.array([[6.0, 1.0]]))
    tree = np.tile([2.5, 0.4], (n, 1))  # an occluder 2.5 m ahead of every frame
    visible = rng.random(n) < 0.7
    occluded = visible & (rng.random(n) < 0.4)
    occluded[np.flatnonzero(visible)[0]] = False  # the first sighting is the person
    target = np.where(occluded[:, None], tree, person)
    stamp = np.arange(n) * 0.1
    track = DemoTrack(pose, np.where(visible[:, None], target, np.nan), visible, stamp, target_gate_m=1.0)
    assert track.seen.tolist() == (visible & ~occluded).tolist()
    mem = DetectionMemory(max_age=10.0, gate_m=1.0)
    for t in range(n):
        if visible[t]:
            assert mem.occluded(target[t], stamp[t], pose[t]) == occluded[t]
            if not occluded[t]:
                mem.update(Frame(stamp[t], np.full((1, 2, 2), t, np.float32), target[t], True), pose[t])
        got, want = mem.query(stamp[t], pose[t]), find_memory(track, t, 10.0)
        assert got.valid == want.valid == float(t >= np.flatnonzero(visible)[0])
        np.testing.assert_allclose(got.target, want.target, atol=1e-5)
        if got.valid:
            np.testing.assert_allclose(got.target, person[t], atol=1e-5)  # the person, never the tree


def test_memory_without_a_gate_remembers_the_occluder():
    mem = DetectionMemory(max_age=10.0)
    mem.update(Frame(0.0, np.zeros((1, 2, 2), np.float32), np.array([6.0, 0.0], np.float32), True), None)
    assert not mem.occluded(np.array([2.5, 0.0]), 0.1, None)


def test_goal_from_target_then_memory_then_masked():
    no_mem = MemoryInputs(None, np.zeros(2, np.float32), 0.0, 0.0)
    goal, mask = deploy_goal(np.array([6.0, 8.0]), no_mem, 2.5)  # |s| = 10 -> 2.5 m along it
    np.testing.assert_allclose(goal, [1.5, 2.0], atol=1e-6)
    assert mask == 0.0
    goal, mask = deploy_goal(np.array([1.0, -1.0]), no_mem, 2.5)  # nearer than lambda: the target itself
    np.testing.assert_allclose(goal, [1.0, -1.0])
    mem = MemoryInputs(frame(0.0), np.array([0.0, 4.0], np.float32), 0.3, 1.0)
    goal, mask = deploy_goal(None, mem, 2.5)
    np.testing.assert_allclose(goal, [0.0, 2.5])
    assert mask == 0.0
    goal, mask = deploy_goal(None, no_mem, 2.5)
    assert mask == 1.0 and not goal.any()
