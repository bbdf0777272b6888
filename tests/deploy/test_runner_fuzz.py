"""The runner under hostile inputs: every output is a stop with a reason, or a plan within the robot's limits."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.deploy.conftest import tiny_policy, wall_depth
from viden.data.normalize import Normalizer
from viden.deploy.runner import PolicyRunner, RunnerOutput
from viden.deploy.settings import settings_from_config
from viden.sim.robots import get_robot

ROBOTS = ("go2", "turtlebot3", "handheld")


def runner_for(name: str) -> PolicyRunner:
    """A tiny ViDEN whose normaliser was fitted on fast, wildly turning demos: its raw plans break every limit."""
    policy = tiny_policy()
    policy.set_normalizer(Normalizer(torch.tensor([-0.6, -0.6]), torch.tensor([0.6, 0.6]), 0.3))
    settings = settings_from_config({}, policy.config, get_robot(name), timeout_ms=1e9)
    return PolicyRunner.from_policy(policy, settings, seed=1)


def assert_valid(out: RunnerOutput, runner: PolicyRunner) -> None:
    """A stop with a reason and zero waypoints, or a finite plan within the linear, angular and lateral limits."""
    s = runner.settings
    assert isinstance(out, RunnerOutput) and out.full.shape == (s.horizon, 3) and out.waypoints.shape == (s.execute, 3)
    if out.stop:
        assert isinstance(out.reason, str) and out.reason and out.reason != "ok"
        assert not out.full.any() and not out.waypoints.any()
        return
    assert out.reason == "ok" and np.isfinite(out.full).all()
    np.testing.assert_array_equal(out.waypoints, out.full[: s.execute])
    poses = np.vstack([np.zeros(3), out.full.astype(np.float64)])
    d = np.diff(poses[:, :2], axis=0)
    turn = (np.diff(poses[:, 2]) + np.pi) % (2 * np.pi) - np.pi
    assert np.hypot(d[:, 0], d[:, 1]).max() <= s.beta + 1e-5  # linear: max_lin / rate
    assert np.abs(turn).max() <= s.max_ang * s.frame_dt + 1e-5  # angular: max_ang / rate
    if not s.holonomic:  # lateral: along the mean heading of each step, never sideways or backwards
        mid = poses[:-1, 2] + turn / 2
        assert np.abs(-d[:, 0] * np.sin(mid) + d[:, 1] * np.cos(mid)).max() <= 1e-5
        assert (d[:, 0] * np.cos(mid) + d[:, 1] * np.sin(mid)).min() >= -1e-6


def pick(rng: np.random.Generator, options: list):
    """One of ``options`` (of any types)."""
    return options[rng.integers(len(options))]


def hostile_frames(rng: np.random.Generator, n: int):
    """``n`` step() keyword sets: mostly good frames, with random, NaN, integer, huge and out-of-order inputs."""
    t = 0.0
    for _ in range(n):
        t += 0.1
        h, w = rng.integers(4, 48, 2)
        kw = {"depth": rng.uniform(0.0, 12.0, (h, w)).astype(np.float32), "stamp": t}
        kw["target"] = rng.normal(0, 3, 2) if rng.random() < 0.5 else None
        kw["odom"] = rng.normal(0, 5, 3) if rng.random() < 0.7 else None
        if rng.random() < 0.3:
            kw["box"], kw["target"] = np.sort(rng.uniform(-10, 60, 4).reshape(2, 2), 0).T.reshape(-1), None
            kw["rgb_size"] = tuple(int(v) for v in rng.integers(16, 2000, 2)) if rng.random() < 0.5 else None
        bad = rng.integers(0, 24)
        if bad == 0:
            kw["depth"][rng.integers(h), rng.integers(w)] = np.nan
        elif bad == 1:
            kw["depth"] = (kw["depth"] * 1000).astype(np.uint16)  # millimetres
        elif bad == 2:
            kw["depth"] = rng.integers(0, 10, (h, w))  # int64
        elif bad == 3:
            kw["depth"] = np.full((h, w), "far")
        elif bad == 4:
            kw["depth"] = np.full((h, w), 1e300)  # beyond float32
        elif bad == 5:
            kw["depth"] = np.full((h, w), 3e38, np.float32)  # huge but finite
        elif bad == 6:
            kw["depth"] = kw["depth"][None]  # 3-D
        elif bad == 7:
            kw["stamp"] = t - rng.uniform(0.05, 3.0)  # out of order
        elif bad == 8:
            kw["stamp"] = 1e12  # one far-future stamp
        elif bad == 9:
            kw["stamp"] = pick(rng, [np.nan, np.inf, "soon", None])
        elif bad == 10:
            kw["target"] = pick(rng, [np.array([np.nan, 1.0]), np.array([1e30, -1e30]), np.zeros(3), ["a", "b"]])
        elif bad == 11:
            kw["odom"] = pick(rng, [np.array([1e300, 0.0, 0.0]), np.array([0.0, np.inf, 0.0]), "here"])
        elif bad == 12:
            kw["box"], kw["rgb_size"] = pick(rng, [np.array([1e30, 1e30, -1e30, 1e31]), np.full(4, np.nan)]), (0, 0)
        elif bad == 13:
            kw["box"], kw["rgb_size"] = np.array([0.0, 0.0, 5e9, 5e9]), ("W", "H")
        elif bad == 14:
            kw["now"] = t + pick(rng, [-5.0, 5.0, 0.01])
        elif bad == 15:
            kw["noise"] = pick(rng, [np.full((32, 4), np.nan), np.zeros((3, 4)), "noise"])
        yield kw


@pytest.mark.parametrize("name", ROBOTS)
def test_every_output_is_a_stop_with_a_reason_or_a_plan_within_the_robots_limits(name):
    runner = runner_for(name)
    rng = np.random.default_rng(ROBOTS.index(name))
    outs = []
    for kw in hostile_frames(rng, 150):
        outs.append(runner.step(**kw))
        assert_valid(outs[-1], runner)
    plans = sum(not o.stop for o in outs)
    assert 40 < plans < 150  # both kinds were exercised
    reasons = {o.reason.split(":")[0].split(" ")[0] for o in outs if o.stop}
    assert {"depth", "non-finite", "frame", "stale"} <= reasons


def test_one_far_future_stamp_does_not_block_the_frames_after_it():
    runner = runner_for("go2")
    assert not runner.step(wall_depth(3.0), 1.0).stop
    assert not runner.step(wall_depth(3.0), 1e12).stop  # a glitch, planned on (no clock to compare with)
    out = runner.step(wall_depth(3.0), 1.1)
    assert out.stop and out.reason.endswith("the clock jumped back: context and memory reset")
    assert not runner.step(wall_depth(3.0), 1.2).stop  # before: every frame stopped until reset()
    assert runner.step(wall_depth(3.0), 1e12, now=1.3).reason.startswith("frame from the future")


def test_millimetre_depth_stops_instead_of_being_read_as_metres():
    out = runner_for("go2").step((wall_depth(3.0) * 1000).astype(np.uint16), 0.0)
    assert (
        out.stop and out.reason == "depth has dtype uint16, expected float metres (integer millimetres: divide by 1000)"
    )


def test_a_now_or_clock_that_gives_no_number_stops_instead_of_turning_the_staleness_check_off():
    runner = runner_for("go2")
    for now, reason in (
        ("abc", "now must be a number of seconds, got 'abc'"),
        (float("nan"), "non-finite now nan (the clock): the frame's age is unknown"),
        (float("inf"), "non-finite now inf (the clock): the frame's age is unknown"),
        ([1.0], "now must be a number of seconds, got [1.0]"),
    ):
        out = runner.step(wall_depth(3.0), 1.0, now=now)
        assert_valid(out, runner)
        assert out.stop and out.reason == reason
    runner.clock = lambda: float("nan")  # before: NaN - stamp > max_age is False, so every frame passed as fresh
    assert runner.step(wall_depth(3.0), 1.0).reason == "non-finite now nan (the clock): the frame's age is unknown"
    runner.clock = lambda: 11.0
    assert runner.step(wall_depth(3.0), 1.0).reason.startswith("stale frame: 10.000 s old")

    def broken():
        raise OSError("no time source")

    runner.clock = broken
    out = runner.step(wall_depth(3.0), 1.0)
    assert out.stop and out.reason == "clock failed (OSError: no time source): the frame's age is unknown"


def test_step_never_raises_a_failure_of_its_backend_stops(monkeypatch):
    runner = runner_for("go2")

    def fail(inputs):
        raise RuntimeError("the accelerator went away")

    monkeypatch.setattr(runner.backend, "plan", fail)
    out = runner.step(wall_depth(3.0), 1.0)
    assert_valid(out, runner)
    assert out.stop and out.reason == "error: RuntimeError: the accelerator went away"
