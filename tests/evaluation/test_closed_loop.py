"""Closed-loop trials: the scorer is not rubber-stamping (straight policy), and results do not depend on workers."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from viden.evaluation.closed_loop import run_trial, run_trials
from viden.evaluation.policies import load_runner
from viden.evaluation.reference import StraightPolicy
from viden.evaluation.suites import Trial, trial_seed


def _trial(scene, run=0, model=0):
    return Trial(model, scene.level, scene, run, trial_seed(0, scene.name, run))


def test_straight_policy_plans_max_speed_straight_ahead(go2):
    out = StraightPolicy.for_robot(go2).step(np.zeros((96, 96), np.float32), 0.0)
    assert out.waypoints.shape == (16, 3) and not out.stop
    np.testing.assert_allclose(out.waypoints[:, 0], 0.1 * np.arange(1, 17), rtol=1e-6)
    np.testing.assert_array_equal(out.waypoints[:, 1:], 0.0)


def test_straight_reaches_a_human_straight_ahead(go2, scenes):
    r = run_trial(StraightPolicy.for_robot(go2), _trial(scenes.straight_ahead(distance=4.0)), go2)
    assert r.outcome == "success" and r.row()["success"] and not r.row()["collision"]
    # 3 m to the goal radius at up to max_lin after accelerating at max_lin_acc from rest, plus tracking lag.
    fastest = 3.0 / go2.max_lin + go2.max_lin / (2 * go2.max_lin_acc)
    assert fastest - 0.05 <= r.time_to_goal <= fastest + 1.0
    assert 2.95 <= r.path_length <= 3.2
    assert r.final_distance <= 1.0 and r.min_clearance == pytest.approx(4.0)  # only the fence, 4 m behind at the start
    np.testing.assert_allclose(r.trajectory[:, 1], 0.0, atol=0.02)  # a straight line (up to odometry drift)


def test_straight_collides_with_an_obstacle_in_the_way(go2, scenes):
    r = run_trial(StraightPolicy.for_robot(go2), _trial(scenes.blocked()), go2)
    assert r.outcome == "collision" and r.collided_with == "obstacle" and r.time_to_goal is None
    assert r.min_clearance <= go2.radius
    # the crate's near face is 2.7 m ahead: the footprint (0.35 m) touches it after 2.35 m, detected
    # at the next 30 Hz control step (<= 1/30 m later at 1 m/s).
    assert 2.35 <= r.path_length <= 2.35 + go2.max_lin / 30 + 1e-6


def test_straight_times_out_when_the_human_is_aside(go2, scenes):
    r = run_trial(StraightPolicy.for_robot(go2), _trial(scenes.aside(time_limit=3.0)), go2)
    assert r.outcome == "timeout" and r.frames == 30 and abs(r.time - 3.0) < 1e-6


def test_runner_stop_commands_standing_still(go2, scenes):
    class Stopper(StraightPolicy):
        def step(self, depth, stamp, **kw):
            out = super().step(depth, stamp)
            out.stop, out.reason = True, "test stop"
            return out

    r = run_trial(Stopper.for_robot(go2), _trial(scenes.straight_ahead(time_limit=1.0)), go2)
    assert r.outcome == "timeout" and r.stops == r.frames == 10 and r.path_length == 0.0


def test_tiny_viden_through_the_runner_is_deterministic_across_workers(tiny_ckpt, go2, scenes):
    runner = load_runner(str(tiny_ckpt), go2)
    assert type(runner).__name__ == "PolicyRunner" and runner.settings.image_size == (32, 32)
    todo = [scenes.straight_ahead(time_limit=1.5), scenes.blocked(time_limit=1.5)]
    trials = [_trial(s, run) for s in todo for run in range(2)]
    serial = sorted((r.row() for r in run_trials(trials, [str(tiny_ckpt)], go2, workers=1)), key=str)
    parallel = sorted((r.row() for r in run_trials(trials, [str(tiny_ckpt)], go2, workers=2)), key=str)
    assert len(serial) == 4 and all(r["frames"] == 15 or r["outcome"] != "timeout" for r in serial)
    assert serial == parallel
    a, b = (r for r in serial if r["scene"] == "ahead")
    assert a["seed"] != b["seed"] and a["path_length"] != b["path_length"]  # runs differ by their noise


def test_baselines_are_runnable_and_a_class_without_either_api_is_refused():
    from viden.evaluation.policies import check_runnable

    for target in (
        "viden.models.baselines.BCConvMLP",
        "viden.models.baselines.ViNTRelative",
        "viden.models.viden.ViDEN",
    ):
        check_runnable("m.ckpt", {"model_cfg": {"_target_": target}})
    check_runnable("straight", {})
    with pytest.raises(ValueError, match=r"viden\.data\.normalize\.Normalizer has neither"):
        check_runnable("x.ckpt", {"model_cfg": {"_target_": "viden.data.normalize.Normalizer"}})
    with pytest.raises(ValueError, match=r"x\.ckpt: viden\.model_cfg\._target_ = 'torch\.nn\.Linear' is not one"):
        check_runnable("x.ckpt", {"model_cfg": {"_target_": "torch.nn.Linear"}})  # not a viden policy: not imported


@pytest.mark.parametrize("name", ["bc_convmlp", "vint_relative"])
def test_a_baseline_drives_through_the_runner_deterministically(name, baseline_ckpts, go2, scenes):
    runner = load_runner(str(baseline_ckpts[name]), go2)
    assert runner.observes and runner.settings.image_size == (32, 32) and runner.settings.timeout_ms >= 1e6
    trial = _trial(scenes.straight_ahead(time_limit=1.0))
    a, b = run_trials([trial, trial], [str(baseline_ckpts[name])], go2)  # one torch thread, as eval runs
    assert a.frames == 10 and a.stops == 0 and a.path_length > 0  # a random regressor still moves
    assert a.row() == b.row()


def test_reactive_forward_is_the_reactive_controller_searching_ahead_of_its_heading(go2):
    from viden.evaluation.reference import is_reference, reference_policy

    assert is_reference("reactive_forward") and is_reference("reactive_farthest")
    assert reference_policy("reactive_forward", go2).controller.p.search == "ahead"
    assert reference_policy("reactive_farthest", go2).controller.p.search == "farthest"
    assert reference_policy("reactive", go2).controller.p.search == "kept"


def test_a_reactive_reference_row_takes_its_own_parameters_and_refuses_unknown_ones(go2, tmp_path):
    from tests.conftest import compose_config
    from viden.evaluation.reference import reference_policy
    from viden.evaluation.run import reference_label, runner_rows

    cfg = compose_config("eval", ["checkpoint=reactive", "reference={scan_memory_s:1.0}"], tmp_path)
    assert dict(cfg.reference) == {"scan_memory_s": 1.0}  # the documented command line composes

    p = reference_policy("reactive_forward", go2, {"scan_memory_s": 1.0}).controller.p
    assert p.scan_memory_s == 1.0 and p.search == "ahead" and p.radius == pytest.approx(go2.radius)
    with pytest.raises(ValueError, match=r"unknown parameters \['scan_memory'\]"):
        reference_policy("reactive", go2, {"scan_memory": 1.0})
    with pytest.raises(ValueError, match="'planner' has no parameters"):
        reference_policy("planner", go2, {"scan_memory_s": 1.0})
    # a reference row gets the reference options (one row), a checkpoint every runner row
    ckpts, options = runner_rows(["reactive", "a.ckpt"], None, [{}, {"candidates": 8}], {"scan_memory_s": 1.0})
    assert ckpts == ["reactive", "a.ckpt", "a.ckpt"] and options[0] == {"scan_memory_s": 1.0}
    assert options[2]["candidates"] == 8 and "scan_memory_s" not in options[1]
    assert reference_label(options[0]) == " (scan_memory_s=1.0)" and reference_label({}) == ""
    with pytest.raises(ValueError, match="no checkpoint is one"):  # would be ignored: refused instead
        runner_rows(["a.ckpt"], None, [], {"scan_memory_s": 1.0})


@pytest.mark.parametrize("name", ["reactive", "planner"])
def test_reactive_and_planner_reach_the_human_behind_the_crate(go2, scenes, name):
    """Where ``straight`` collides (the crate 2.7 m ahead), the classical row and the privileged planner go round."""
    from viden.evaluation.reference import reference_policy

    r = run_trial(reference_policy(name, go2), _trial(scenes.blocked(time_limit=20.0)), go2)
    assert r.outcome == "success" and r.min_clearance > go2.radius
    assert r.path_length > 5.0 - 1.0  # longer than the straight 4 m to the goal radius: it went round


class _NoiseRecorder(StraightPolicy):
    """Drives straight and keeps the DDIM start noise of every plan."""

    def reset(self):
        super().reset()
        self.seen = []

    def step(self, depth, stamp, noise=None, **kw):
        self.seen.append(np.array(noise))
        return super().step(depth, stamp)


@pytest.mark.parametrize("mode", ["fresh", "episode"])
def test_noise_is_drawn_per_plan_or_held_for_the_episode(go2, scenes, mode):
    policy = _NoiseRecorder.for_robot(go2)
    r = run_trial(policy, _trial(scenes.straight_ahead(time_limit=1.0)), go2, noise=mode)
    seen = np.stack(policy.seen)
    assert seen.shape == (r.frames, 32, 4) and r.frames == 10 and np.isfinite(seen).all()
    same = [np.array_equal(seen[0], s) for s in seen[1:]]
    assert all(same) if mode == "episode" else not any(same)
    again = _NoiseRecorder.for_robot(go2)
    run_trial(again, _trial(scenes.straight_ahead(time_limit=1.0)), go2, noise=mode)
    np.testing.assert_array_equal(np.stack(again.seen), seen)  # from the trial's seed alone


@pytest.mark.parametrize("mode", ["fresh", "episode"])
def test_the_first_of_k_candidates_meets_the_single_sample_runners_noise(go2, scenes, mode):
    one = _NoiseRecorder.for_robot(go2)
    run_trial(one, _trial(scenes.straight_ahead(time_limit=1.0)), go2, noise=mode)
    many = _NoiseRecorder.for_robot(go2)
    many.settings = replace(many.settings, candidates=4)
    run_trial(many, _trial(scenes.straight_ahead(time_limit=1.0)), go2, noise=mode)
    single, batch = np.stack(one.seen), np.stack(many.seen)
    assert batch.shape == (10, 4, 32, 4)
    np.testing.assert_array_equal(batch[:, 0], single)  # common random numbers: K = 4 against K = 1 is paired
    assert not np.array_equal(batch[:, 1], single) and not np.array_equal(batch[:, 1], batch[:, 2])


def test_unknown_noise_mode_is_refused(go2, scenes):
    with pytest.raises(ValueError, match="noise must be one of"):
        run_trial(StraightPolicy.for_robot(go2), _trial(scenes.straight_ahead(time_limit=1.0)), go2, noise="held")


def test_goal_only_heads_for_the_target_it_saw_and_stops_short_of_it(go2):
    from viden.evaluation.reference import GoalOnlyPolicy, is_reference

    assert is_reference("goal_only")
    policy, depth = GoalOnlyPolicy.for_robot(go2), np.zeros((96, 96), np.float32)
    ahead = policy.step(depth, 0.0).full  # nothing seen yet: straight ahead at max speed
    np.testing.assert_allclose(ahead[:, 0], 0.1 * np.arange(1, 33), rtol=1e-6)
    out = policy.step(depth, 0.1, target=np.array([0.0, 3.0]), odom=np.zeros(3)).full  # 3 m to the left
    np.testing.assert_allclose(out[:, 1], np.minimum(0.1 * np.arange(1, 33), 2.4), rtol=1e-6)
    np.testing.assert_allclose(out[:, [0]], 0.0, atol=1e-6)
    np.testing.assert_allclose(out[:, 2], np.pi / 2, rtol=1e-6)
    # lost from view after moving 1 m to the left (odometry): the remembered target is now 2 m ahead-left
    out = policy.step(depth, 0.2, odom=np.array([0.0, 1.0, 0.0])).full
    np.testing.assert_allclose(out[-1, :2], [0.0, 1.4], atol=1e-6)


def test_goal_only_reaches_a_human_in_the_open_and_collides_where_an_obstacle_is_in_the_way(go2, scenes):
    from viden.evaluation.reference import reference_policy

    assert run_trial(reference_policy("goal_only", go2), _trial(scenes.straight_ahead()), go2).outcome == "success"
    r = run_trial(reference_policy("goal_only", go2), _trial(scenes.blocked(time_limit=20.0)), go2)
    assert r.outcome == "collision" and r.collided_with == "obstacle"  # where reactive and planner go round


class _StraightPlans:
    """A backend whose every plan is straight ahead at the Go2's full speed, whatever it sees."""

    name = "straight"

    def __init__(self):
        from viden.deploy.backends import PLANNER_INPUTS

        self.planner_inputs = PLANNER_INPUTS

    def encode(self, depth, target, target_seen):
        return np.zeros((len(depth), 4), np.float32), np.zeros((len(depth), 4), np.float32)

    def plan(self, inputs):
        k, h = inputs["noise"].shape[:2]
        x = 0.1 * np.arange(1, h + 1)
        plans = np.stack([x, np.zeros(h), np.zeros(h)], axis=-1)
        return np.zeros((k, h, 4), np.float32), np.repeat(plans[None], k, axis=0).astype(np.float32)


@pytest.mark.parametrize("escape_s", [0.0, 2.0])
def test_the_monitors_way_out_turns_in_place_and_the_trial_counts_it(go2, scenes, escape_s):
    from viden.deploy.runner import PolicyRunner
    from viden.deploy.settings import RunnerSettings

    settings = RunnerSettings(monitor={"enabled": True, "escape_s": escape_s}, memory_s=6.0, timeout_ms=1e6)
    r = run_trial(PolicyRunner(_StraightPlans(), settings), _trial(scenes.blocked(time_limit=6.0)), go2)
    assert r.outcome == "timeout" and r.min_clearance > go2.radius  # the stop zone holds it before the crate
    assert r.row()["escapes"] == r.escapes
    if escape_s == 0:  # today's monitor: it stops facing the crate and stays
        assert r.escapes == 0 and r.stops > 30 and abs(r.trajectory[-1, 2]) < 0.05
    else:  # it turns away for up to 2 s of being blocked (20 frames), then drives on where it faces
        assert 0 < r.escapes <= 20 and abs(r.trajectory[-1, 2]) > 0.5
