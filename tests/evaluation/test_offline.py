"""Offline metrics: known answers on a straight demo, and real imported demos without depth or targets."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from torch import nn

from viden import keys
from viden.camera import Intrinsics
from viden.data.normalize import Normalizer
from viden.demofile.demo import Demo
from viden.demofile.file import write_demos
from viden.evaluation.offline import ABLATIONS, ablate, held_out_demos, offline_metrics, trajectory_errors
from viden.models.io import load_policy


class StandStill(nn.Module):
    """Predicts zero motion and zero heading: its errors are the demonstrated trajectory's own size."""

    def __init__(self, context: int = 2, horizon: int = 32, size: int = 32):
        super().__init__()
        self.config = SimpleNamespace(context=context, horizon=horizon, image_size=(size, size))
        self.normalizer = Normalizer(torch.tensor([-1.0, -1.0]), torch.tensor([1.0, 1.0]), 1.0)  # 0 -> 0 m

    def predict(self, obs, num_steps=None, noise=None):
        b = obs["depth"].shape[0]
        action = torch.zeros(b, self.config.horizon, 4)
        action[..., 2] = 1.0  # cos = 1: yaw 0
        return action


def test_trajectory_errors_known_answers():
    true = torch.zeros(2, 4, 3)
    true[..., 0] = torch.arange(1.0, 5.0)
    pred = true.clone()
    pred[0, :, 1] += 1.0  # 1 m sideways everywhere
    pred[1, :, 2] = math.pi / 2  # right position, heading 90 deg off
    mask = torch.tensor([[1.0, 1, 1, 1], [1, 1, 0, 0]])
    e = trajectory_errors(pred, true, mask)
    torch.testing.assert_close(e["ade"], torch.tensor([1.0, 0.0]))
    torch.testing.assert_close(e["fde"], torch.tensor([1.0, 0.0]))
    torch.testing.assert_close(e["heading"], torch.tensor([0.0, math.pi / 2]))
    assert torch.isnan(trajectory_errors(pred, true, torch.zeros(2, 4))["ade"]).all()


def test_standing_still_on_a_straight_demo(tiny_demo_file):
    # demo_001 walks straight at 0.8 m/s (10 Hz): the first 8 label steps lie 0.08, 0.16, ..., 0.64 m ahead.
    m = offline_metrics(StandStill(), {}, [tiny_demo_file], [(0, "demo_001")], steps=8, max_windows=None)
    assert m["demos"] == 1 and m["windows"] == 60 - 8 and m["steps"] == 8
    assert m["ade"] == pytest.approx(0.08 * 4.5, abs=1e-5)
    assert m["fde"] == pytest.approx(0.64, abs=1e-5)
    assert m["heading_deg"] == pytest.approx(0.0, abs=1e-4)
    assert m["path_m"] == 0.0 and m["label_path_m"] == pytest.approx(0.64, abs=1e-5)  # 8 steps of 0.08 m


def test_held_out_demos_follow_the_training_split(tiny_demo_file):
    files, demos = held_out_demos({"data": {"path": str(tiny_demo_file), "val_fraction": 0.25, "seed": 0}})
    assert files == [tiny_demo_file] and len(demos) == 1
    assert held_out_demos({}, tiny_demo_file) == ([tiny_demo_file], None)
    with pytest.raises(ValueError, match=r"offline\.path"):
        held_out_demos({})


@pytest.mark.realdata
def test_real_turtlebot_demo_without_depth_or_targets(realdata, tiny_ckpt, tmp_path):
    from viden.data.importers.viden_folder import import_folder

    folder = realdata / "viden_turtlebot_2024-02-20" / "turtlebot_bag-2024-02-20-14-31-46-data"
    import_folder(folder, tmp_path / "real.h5", allow_missing_depth=True)
    policy, config = load_policy(tiny_ckpt)
    m = offline_metrics(policy, config, [tmp_path / "real.h5"], None, max_windows=8)
    assert m["demos"] == 1 and m["windows"] == 8
    assert all(math.isfinite(m[k]) for k in ("ade", "fde", "heading_deg"))


def test_ablations_take_away_exactly_one_input_and_leave_the_batch_alone():
    b = 4
    obs = {
        keys.DEPTH: torch.arange(b * 3 * 2 * 5, dtype=torch.float32).reshape(b, 3, 1, 2, 5),
        keys.MEMORY_DEPTH: torch.arange(b * 2 * 5, dtype=torch.float32).reshape(b, 1, 2, 5),
        keys.TARGET: torch.ones(b, 3, 2),
        keys.TARGET_SEEN: torch.ones(b, 3),
        keys.GOAL: torch.full((b, 2), 2.0),
        keys.GOAL_MASK: torch.zeros(b),
        keys.MEMORY_TARGET: torch.ones(b, 2),
        keys.MEMORY_AGE: torch.full((b,), 3.0),
        keys.MEMORY_VALID: torch.ones(b),
    }
    before = {k: v.clone() for k, v in obs.items()}
    swapped = ablate(obs, "depth_swapped")
    assert torch.equal(swapped[keys.DEPTH][0], obs[keys.DEPTH][2])
    assert torch.equal(swapped[keys.DEPTH][3], obs[keys.DEPTH][1])
    assert torch.equal(swapped[keys.MEMORY_DEPTH][0], obs[keys.MEMORY_DEPTH][2])
    mirrored = ablate(obs, "depth_mirrored")
    assert mirrored[keys.DEPTH][0, 0, 0, 0, 0] == obs[keys.DEPTH][0, 0, 0, 0, 4]
    masked = ablate(obs, "goal_masked")
    assert (masked[keys.GOAL_MASK] == 1).all() and (masked[keys.GOAL] == 0).all()
    blind = ablate(obs, "no_targets")
    assert all((blind[k] == 0).all() for k in (keys.TARGET, keys.TARGET_SEEN, keys.MEMORY_VALID, keys.MEMORY_TARGET))
    obs[keys.TARGET] = torch.arange(b * 3 * 2, dtype=torch.float32).reshape(b, 3, 2)
    obs[keys.TARGET_SEEN] = torch.tensor([[0.0, 1, 1], [1, 0, 1], [1, 1, 0], [0, 0, 0]])
    before = {k: v.clone() for k, v in obs.items()}
    frozen = ablate(obs, "context_frozen")  # every frame is the current one, as for a robot standing still
    for k in (keys.DEPTH, keys.TARGET, keys.TARGET_SEEN):
        for i in range(3):
            assert torch.equal(frozen[k][:, i], obs[k][:, -1]), (k, i)
    expected = {
        "depth_swapped": {keys.DEPTH, keys.MEMORY_DEPTH},
        "depth_mirrored": {keys.DEPTH, keys.MEMORY_DEPTH},
        "goal_masked": {keys.GOAL, keys.GOAL_MASK},
        "no_targets": {keys.TARGET, keys.TARGET_SEEN, keys.MEMORY_VALID, keys.MEMORY_TARGET},
        "context_frozen": {keys.DEPTH, keys.TARGET, keys.TARGET_SEEN},
    }
    swapped, mirrored, masked, blind = (ablate(obs, n) for n in ABLATIONS[:4])
    for name, out in zip(ABLATIONS, (swapped, mirrored, masked, blind, frozen)):  # nothing else changes
        assert {k for k in obs if not torch.equal(out[k], obs[k])} == expected[name], name
    assert all(torch.equal(obs[k], before[k]) for k in obs)
    assert ablate(obs, None) == obs
    with pytest.raises(ValueError, match="unknown ablation 'depth'"):
        ablate(obs, "depth")
    # ViDEN-M's two memory inputs, each taken away alone
    memory = {keys.SCAN_RASTER: torch.ones(b, 1, 4, 3), keys.SEARCH: torch.full((b, 2), 5.0),
              keys.SEARCH_VALID: torch.ones(b)}  # fmt: skip
    with_memory = {**obs, **memory}
    cleared, hidden = ablate(with_memory, "raster_cleared"), ablate(with_memory, "search_hidden")
    assert (cleared[keys.SCAN_RASTER] == 0).all() and (hidden[keys.SEARCH_VALID] == 0).all()
    assert {k for k in with_memory if not torch.equal(cleared[k], with_memory[k])} == {keys.SCAN_RASTER}
    assert {k for k in with_memory if not torch.equal(hidden[k], with_memory[k])} == {keys.SEARCH, keys.SEARCH_VALID}
    assert (with_memory[keys.SCAN_RASTER] == 1).all()
    with pytest.raises(ValueError, match=r"'search_hidden' takes away \['search', 'search_valid'\].*ViDEN-M"):
        ablate(obs, "search_hidden")  # the paper's inputs have no search state to hide


class Recorder(StandStill):
    """StandStill with ViDEN-M's memory inputs in its config: records the observations it is given."""

    def __init__(self, spec):
        super().__init__()
        self.config.memory_inputs, self.seen = spec, []

    def predict(self, obs, num_steps=None, noise=None):
        self.seen.append(obs)
        return super().predict(obs, num_steps, noise)


def test_a_viden_m_is_scored_with_the_memory_inputs_of_its_training_windows(tiny_demo_file):
    from viden.data.dataset import WindowDataset
    from viden.data.windows import WindowConfig
    from viden.scanmemory import MemorySpec, RasterGrid

    spec = MemorySpec(memory_s=2.0, grid=RasterGrid(ahead=4.0, behind=2.0, side=3.0, cell=0.25))
    policy = Recorder(spec)
    m = offline_metrics(policy, {}, [tiny_demo_file], None, steps=8, max_windows=None, batch_size=16)
    ds = WindowDataset([tiny_demo_file], window=WindowConfig(context=2, horizon=32, min_future=8),
                       image_size=(32, 32), deterministic=True, memory=spec)  # fmt: skip
    assert m["windows"] == len(ds)
    seen = {k: torch.cat([o[k] for o in policy.seen]) for k in keys.MEMORY_KEYS}
    for i in (0, len(ds) // 2, len(ds) - 1):  # the raster and the search state of the training window, exactly
        sample = ds[i]
        for k in keys.MEMORY_KEYS:
            assert torch.equal(seen[k][i], sample[k]), (i, k)
    assert seen[keys.SCAN_RASTER].sum() > 0  # the demos walk towards walls: points are remembered
    # windows in search and their ADE: standing still, a window's ADE is its label's mean distance
    searching = seen[keys.SEARCH_VALID] > 0.5
    assert m["searching"] == int(searching.sum()) > 0
    labels = torch.stack([ds[i][keys.WAYPOINTS][:8, :2] for i in range(len(ds))])
    masks = torch.stack([ds[i][keys.WAYPOINTS_MASK][:8] for i in range(len(ds))])
    ade = (labels.norm(dim=-1) * masks).sum(-1) / masks.sum(-1)
    assert m["ade_searching"] == pytest.approx(float(ade[searching].mean()), abs=1e-5)
    assert m["ade"] == pytest.approx(float(ade.mean()), abs=1e-5)
    hidden = offline_metrics(Recorder(spec), {}, [tiny_demo_file], None, steps=8, max_windows=None,
                             ablation="search_hidden")  # fmt: skip
    assert hidden["searching"] == m["searching"]  # the windows in search are the real inputs' windows
    # the paper's inputs: no memory keys, no search scores
    assert "searching" not in offline_metrics(StandStill(), {}, [tiny_demo_file], None, steps=8)


def test_a_straight_label_leaves_no_room_for_the_mirror(tiny_demo_file):
    """Standing 0.3 m to the left of a straight walk: the plan mirrored stands 0.3 m to the right, as far from the
    label, so the ceiling of ``depth_mirrored`` is the real ADE itself: mean over k = 1..8 of hypot(0.08 k, 0.3)."""

    class StandAside(StandStill):
        def predict(self, obs, num_steps=None, noise=None):
            action = super().predict(obs)
            action[..., 0, 1] = 0.3  # per-step displacements: one 0.3 m step aside, then none
            return action

    m = offline_metrics(StandAside(), {}, [tiny_demo_file], [(0, "demo_001")], steps=8, max_windows=None)
    expected = float(np.mean(np.hypot(0.08 * np.arange(1, 9), 0.3)))
    assert m["ade"] == pytest.approx(expected, abs=1e-5)
    assert m["ade_plan_mirrored"] == pytest.approx(expected, abs=1e-5)
    assert "ade_plan_mirrored" not in offline_metrics(StandAside(), {}, [tiny_demo_file], [(0, "demo_001")],
                                                      steps=8, ablation="goal_masked")  # fmt: skip


def test_a_label_that_drifts_left_is_farther_from_the_mirrored_plan(tmp_path):
    """A walk drifting left at 0.06 m per frame both ways (yaw 0): label step k is (0.06 k, 0.06 k). Standing 0.3 m to
    the left scores mean hypot(0.06 k, 0.06 k - 0.3); the plan mirrored, 0.3 m to the right, mean
    hypot(0.06 k, 0.06 k + 0.3) over k = 1..8."""
    T = 30
    pose = np.stack([0.06 * np.arange(T), 0.06 * np.arange(T), np.zeros(T)], -1)
    drift = Demo("drift", np.full((T, 32, 32), 3.0, np.float32), pose, np.full((T, 2), np.nan, np.float32),
                 np.zeros(T, bool), np.arange(T) / 10.0)  # fmt: skip
    write_demos(tmp_path / "drift.h5", [drift], Intrinsics.zed_mini(32, 32), 10.0, "test")

    class StandAside(StandStill):
        def predict(self, obs, num_steps=None, noise=None):
            action = super().predict(obs)
            action[..., 0, 1] = 0.3
            return action

    m = offline_metrics(StandAside(), {}, [tmp_path / "drift.h5"], None, steps=8, max_windows=None)
    k = 0.06 * np.arange(1, 9)
    assert m["ade"] == pytest.approx(float(np.mean(np.hypot(k, k - 0.3))), abs=1e-5)
    assert m["ade_plan_mirrored"] == pytest.approx(float(np.mean(np.hypot(k, k + 0.3))), abs=1e-5)


def test_a_person_remembered_beside_the_walker_is_one_out_of_view_60_to_120_degrees_off_and_1_m_on():
    from viden.evaluation.offline import remembered_beside

    targets = [(0.0, 2.0), (-1.0, 2.0), (2.0, 0.0), (-2.0, 1.0), (0.5, 0.5), (0.0, -3.0), (0.0, 2.0), (0.0, 2.0)]
    batch = {
        keys.MEMORY_TARGET: torch.tensor(targets),
        keys.MEMORY_AGE: torch.tensor([0.5, 0.5, 0.5, 0.5, 0.5, 3.0, 0.0, 0.5]),
        keys.MEMORY_VALID: torch.tensor([1.0, 1, 1, 1, 1, 1, 1, 0]),
    }
    # 90 deg; 116.6 deg; ahead; 153 deg; 0.71 m away; 90 deg to the right; seen now (age 0); no memory
    assert remembered_beside(batch).tolist() == [True, True, False, False, False, True, False, False]


def test_the_windows_with_a_person_remembered_beside_the_walker_are_scored_apart(tmp_path):
    """A walk along x at 0.1 m per frame past a person at (3, 1.5), seen on frames 0-9 only. The person lies 60-120
    degrees off the heading while 3 - 0.1 t is within 1.5 / tan 60 = 0.866 m of 0: frames 22-38, 17 windows.
    Standing still, their ADE is their labels' mean distance (0.1 m a step: 0.45 m over 8 steps) and their plans
    go nowhere."""
    T = 60
    pose = np.stack([np.arange(T) * 0.1, np.zeros(T), np.zeros(T)], -1)
    seen = np.arange(T) < 10
    target = np.where(seen[:, None], np.stack([3.0 - pose[:, 0], np.full(T, 1.5)], -1), np.nan).astype(np.float32)
    depth = np.full((T, 32, 32), 5.0, np.float32)
    path = tmp_path / "past.h5"
    write_demos(path, [Demo("past", depth, pose, target, seen, np.arange(T) / 10.0)], Intrinsics.zed_mini(32, 32),
                10.0, "test")  # fmt: skip
    m = offline_metrics(StandStill(), {}, [path], None, steps=8, max_windows=None, batch_size=16)
    assert m["beside"] == 17
    assert m["ade_beside"] == pytest.approx(0.45, abs=1e-5)
    assert m["path_beside_m"] == 0.0 and m["label_path_beside_m"] == pytest.approx(0.8, abs=1e-5)
