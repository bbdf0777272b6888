"""ViDEN-M: its two memory inputs reach the network, and the runner computes them exactly as the training windows."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from viden import keys
from viden.camera import Intrinsics
from viden.data.dataset import WindowDataset
from viden.data.windows import WindowConfig
from viden.demofile.file import DemoFile
from viden.deploy.runner import PolicyRunner
from viden.deploy.selection import MonitorParams
from viden.deploy.settings import RunnerSettings
from viden.models.io import load_policy, save_policy
from viden.models.viden import ViDEN, VidenConfig
from viden.scanmemory import MemorySpec, RasterGrid, window_points

from .conftest import CONTEXT, SIZE, TINY_VIDEN

SPEC = MemorySpec(memory_s=2.0, grid=RasterGrid(ahead=4.0, behind=2.0, side=3.0, cell=0.25), search_distance=6.0)
HORIZON = 32


def _policy(normalizer=None, spec=SPEC) -> ViDEN:
    torch.manual_seed(0)
    return ViDEN(VidenConfig(**TINY_VIDEN, memory_inputs=spec, raster_channels=(8, 8, 16, 16)), normalizer)


def _with_memory(batch, seed=0) -> dict:
    g = torch.Generator().manual_seed(seed)
    b = batch[keys.DEPTH].shape[0]
    raster = (torch.rand(b, 1, *SPEC.grid.shape, generator=g) > 0.9).float()
    return {**batch, keys.SCAN_RASTER: raster, keys.SEARCH: torch.randn(b, 2, generator=g) * 3,
            keys.SEARCH_VALID: torch.tensor([1.0, 1.0, 0.0, 1.0])}  # fmt: skip


def test_the_raster_and_the_search_point_reach_the_plan_and_a_hidden_search_does_not(batch, normalizer):
    policy = _policy(normalizer).eval()
    assert policy.config.n_tokens == CONTEXT + 5  # frames, memory, goal, raster, search
    obs = _with_memory(batch)
    noise = torch.randn(4, HORIZON, 4, generator=torch.Generator().manual_seed(3))
    out = policy.predict(obs, noise=noise)
    moved = policy.predict({**obs, keys.SCAN_RASTER: obs[keys.SCAN_RASTER].flip(-1)}, noise=noise)
    assert not torch.allclose(out, moved, atol=1e-5)  # the raster is seen
    shifted = policy.predict({**obs, keys.SEARCH: obs[keys.SEARCH] + 2.0}, noise=noise)
    assert not torch.allclose(out[:2], shifted[:2], atol=1e-5)  # searching: the point is seen
    torch.testing.assert_close(out[2], shifted[2])  # not searching (search_valid 0): its value does not matter


def test_viden_m_overfits_and_round_trips_a_checkpoint(batch, normalizer, tmp_path):
    policy = _policy(normalizer).train()
    obs = _with_memory(batch)
    opt = torch.optim.AdamW(policy.parameters(), lr=3e-3)
    losses = []
    for _ in range(25):
        torch.manual_seed(1)
        loss = policy.compute_loss(obs)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0]
    cfg = {"_target_": "viden.models.viden.ViDEN",
           "config": {"_target_": "viden.models.viden.VidenConfig", **TINY_VIDEN, "memory_inputs": SPEC.to_dict(),
                      "raster_channels": [8, 8, 16, 16], "unet_kernel": 3}}  # fmt: skip
    path = save_policy(tmp_path / "m.ckpt", policy.eval(), cfg)
    back, _ = load_policy(path)
    assert back.config.memory_inputs == SPEC
    noise = torch.randn(4, HORIZON, 4, generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(back.predict(obs, noise=noise), policy.predict(obs, noise=noise))


def test_training_windows_hold_the_raster_of_the_remembered_scan_points(tiny_demo_file):
    ds = WindowDataset([tiny_demo_file], window=WindowConfig(context=CONTEXT), image_size=SIZE, memory=SPEC)
    k, t = 1, 30
    index = next(i for i in range(len(ds)) if ds.sample_ref(i) == (ds.demos[k], t))
    sample = ds[index]
    assert sample[keys.SCAN_RASTER].shape == (1, *SPEC.grid.shape)  # the shapes of viden.keys, without the batch
    assert sample[keys.SEARCH].shape == (2,) and sample[keys.SEARCH_VALID].shape == ()
    scans, _, _, _ = ds.memory_arrays(k)
    track = ds.tracks[k]
    points = window_points(scans, track.pose, track.stamp, t, SPEC.memory_s)
    assert len(points) == sum(len(scans[j]) for j in range(t - 20, t + 1))  # 2 s at 10 Hz: frames t-20 .. t
    np.testing.assert_array_equal(sample[keys.SCAN_RASTER][0].numpy(), SPEC.grid.raster(points))
    # the demo walks towards a wall facing it: the current frame's points lie on the wall, ahead across the view
    wall = np.median(scans[t][:, 0])
    assert 0.4 < wall < 9.0 and np.ptp(scans[t][:, 1]) > 0.5


def test_the_runner_computes_the_memory_inputs_of_the_training_windows_frame_for_frame(tiny_demo_file, normalizer):
    """Train / deploy parity: the demo replayed through the runner gives, at every frame that has a training window,
    the window's raster (exactly) and search state (to 1e-6)."""
    ds = WindowDataset([tiny_demo_file], window=WindowConfig(context=CONTEXT), image_size=SIZE, memory=SPEC)
    settings = RunnerSettings(context=CONTEXT, image_size=SIZE, camera=Intrinsics.zed_mini(*SIZE), camera_height=0.4,
                              memory_inputs=SPEC, timeout_ms=1e9)  # fmt: skip
    runner = PolicyRunner.from_policy(_policy(normalizer).eval(), settings, warmup=False)
    seen: list[dict] = []
    plan = runner.backend.plan
    runner.backend.plan = lambda inputs: (seen.append(inputs), plan(inputs))[1]
    with DemoFile(tiny_demo_file) as f:
        for k in (0, 1, 3):  # a straight walk, a curved one, the task-agnostic one (a search all along)
            (i, did), track = ds.demos[k], ds.tracks[k]
            depth = f.depth_frames(did, np.arange(len(track)))
            runner.reset()
            seen.clear()
            for t in range(len(track)):
                target = track.target[t] if track.seen[t] else None
                out = runner.step(depth[t], track.stamp[t], target=target, odom=track.pose[t])
                assert not out.stop, out.reason
            rows = [j for j in range(len(ds)) if ds.sample_ref(j)[0] == (i, did)]
            assert rows
            for j in rows:
                t = ds.sample_ref(j)[1]
                sample = ds[j]
                np.testing.assert_array_equal(seen[t]["scan_raster"][0], sample[keys.SCAN_RASTER].numpy())
                np.testing.assert_allclose(seen[t]["search"][0], sample[keys.SEARCH].numpy(), atol=1e-6)
                assert seen[t]["search_valid"][0] == sample[keys.SEARCH_VALID].item()
    assert sample[keys.SEARCH_VALID].item() == 1.0  # the task-agnostic demo searches


def test_a_sighting_the_progress_check_gives_up_is_given_up_by_the_search_state_too(normalizer):
    """The person seen at 3 m, then out of view: the search state holds no search while the sighting is headed
    for; on the frame the runner forgets it (no progress), the search state looks around (its own place, flag 1)."""
    settings = RunnerSettings(context=CONTEXT, image_size=SIZE, camera=Intrinsics.zed_mini(*SIZE), memory_inputs=SPEC,
                              timeout_ms=1e9)  # fmt: skip
    runner = PolicyRunner.from_policy(_policy(normalizer).eval(), settings, warmup=False)
    seen: list[dict] = []
    plan = runner.backend.plan
    runner.backend.plan = lambda inputs: (seen.append(inputs), plan(inputs))[1]
    forget = iter([False, False, True, False])
    runner._no_progress = lambda *a: next(forget)
    depth = np.full(SIZE, 5.0, np.float32)
    outs = [runner.step(depth, 0.1 * i, target=np.array([3.0, 0.0]) if i == 0 else None, odom=np.zeros(3))
            for i in range(4)]  # fmt: skip
    assert [o.forgot for o in outs] == [False, False, True, False]
    assert [float(x["search_valid"][0]) for x in seen] == [0.0, 0.0, 1.0, 1.0]
    assert not seen[2]["search"].any() and not seen[3]["search"].any()


def test_a_memory_spec_is_checked():
    with pytest.raises(ValueError, match="neither raster nor search"):
        MemorySpec(raster=False, search=False)
    with pytest.raises(ValueError, match="memory_s"):
        MemorySpec(memory_s=-1.0)


def _drive(runner: PolicyRunner, n: int = 8) -> list:
    rng = np.random.default_rng(7)
    outs = []
    for i in range(n):
        depth = rng.uniform(0.3, 9.0, SIZE).astype(np.float32)
        target = np.array([3.0 + i, -1.0]) if i in (3, 4, 7) else None  # searching, seen, remembered
        outs.append(runner.step(depth, 0.1 * i, target=target, odom=np.array([0.1 * i, 0.02 * i, 0.05 * i])))
    return outs


@pytest.mark.slow
def test_onnx_openvino_torchscript_and_eager_viden_m_agree_and_the_artifact_records_its_memory(normalizer, tmp_path):
    from viden.deploy.artifact import read_manifest
    from viden.deploy.export import export_artifact

    settings = RunnerSettings(context=CONTEXT, image_size=SIZE, camera=Intrinsics.zed_mini(*SIZE), memory_inputs=SPEC,
                              timeout_ms=1e6)  # fmt: skip
    policy = _policy(normalizer).eval()
    folder = export_artifact(policy, settings, tmp_path / "a", ("onnx", "torchscript", "openvino"), optimize=False)
    manifest = read_manifest(folder)
    assert manifest["settings"]["memory_inputs"] == SPEC.to_dict()
    assert list(manifest["inputs"]["planner"])[-3:] == ["scan_raster", "search", "search_valid"]
    assert manifest["inputs"]["planner"]["scan_raster"] == [1, 1, *SPEC.grid.shape]
    eager = _drive(PolicyRunner.from_policy(policy, settings, seed=3))
    assert [o.reason for o in eager] == ["ok"] * len(eager)
    for backend in ("onnx", "openvino", "torchscript"):
        outs = _drive(PolicyRunner.from_artifact(folder, backend, seed=3))
        diff = max(float(np.abs(a.action - b.action).max()) for a, b in zip(outs, eager))
        assert diff <= 1e-4, (backend, diff)
    # a runner.yaml that lost its memory_inputs is refused by the runner: its planner needs them
    bare = {**manifest, "settings": {**manifest["settings"], "memory_inputs": None}}
    from viden.deploy.settings import RunnerSettings as RS

    with pytest.raises(ValueError, match="memory inputs"):
        PolicyRunner.from_policy(policy, RS.from_dict({**bare["settings"], "camera": settings.camera.to_dict()}))


@pytest.mark.parametrize(("check", "moving"), [(0.0, False), (1.0, True), (1.0, False)])
def test_a_search_point_the_robot_makes_no_progress_toward_is_given_up(normalizer, check, moving):
    """Nothing ever seen: the search point is 6 m ahead. With ``monitor.search_progress_s=1`` a robot standing still
    gives it up after 1 s (a look around: its own place, flag 1); one walking on 0.2 m a frame keeps it, as does
    a runner without the check."""
    settings = RunnerSettings(context=CONTEXT, image_size=SIZE, camera=Intrinsics.zed_mini(*SIZE), memory_inputs=SPEC,
                              timeout_ms=1e9, monitor=MonitorParams(enabled=True, search_progress_s=check))  # fmt: skip
    runner = PolicyRunner.from_policy(_policy(normalizer).eval(), settings, warmup=False)
    seen: list[dict] = []
    plan = runner.backend.plan
    runner.backend.plan = lambda inputs: (seen.append(inputs), plan(inputs))[1]
    depth = np.full(SIZE, 5.0, np.float32)
    for i in range(15):
        odom = np.array([0.2 * i if moving else 0.0, 0.0, 0.0])
        runner.step(depth, 0.1 * i, target=None, odom=odom)
    gave_up = [not x["search"].any() for x in seen]
    assert all(float(x["search_valid"][0]) == 1.0 for x in seen)
    if check and not moving:  # counted from frame 1 (the first after a frame that searched), given up 1 s on
        assert gave_up == [False] * 11 + [True] * 4
    else:
        assert not any(gave_up)


@pytest.mark.parametrize("hidden", [("scan_raster",), ("search",)])
def test_a_hidden_memory_input_reaches_the_policy_hidden_and_is_still_kept(normalizer, hidden):
    """``hide_inputs``: the closed-loop input ablation. The policy gets an empty raster or no search point, every
    frame, while the runner keeps computing both (the same state as a runner that shows them)."""
    from viden.deploy.settings import runner_label

    kw = dict(context=CONTEXT, image_size=SIZE, camera=Intrinsics.zed_mini(*SIZE), memory_inputs=SPEC, timeout_ms=1e9)
    shown, hiding = (PolicyRunner.from_policy(_policy(normalizer).eval(), RunnerSettings(**kw, hide_inputs=h),
                                              warmup=False) for h in ((), hidden))  # fmt: skip
    seen: dict[int, list[dict]] = {0: [], 1: []}
    for i, runner in enumerate((shown, hiding)):
        plan = runner.backend.plan
        runner.backend.plan = lambda inputs, plan=plan, i=i: (seen[i].append(inputs), plan(inputs))[1]
        _drive(runner)
    assert any(x["scan_raster"].any() for x in seen[0]) and any(x["search_valid"][0] for x in seen[0])
    for a, b in zip(seen[0], seen[1], strict=True):
        if hidden == ("scan_raster",):
            assert not b["scan_raster"].any() and np.array_equal(a["search"], b["search"])
        else:
            assert float(b["search_valid"][0]) == 0.0 and not b["search"].any()
            assert np.array_equal(a["scan_raster"], b["scan_raster"])
    kept = [sum(len(q) for _, _, q in r.obstacles._scans) for r in (shown, hiding)]
    assert kept[0] == kept[1] > 0  # still kept: only the policy is blind
    assert runner_label({"hide_inputs": list(hidden)}) == f" + {hidden[0]} hidden"
    assert RunnerSettings.from_dict(hiding.settings.to_dict()).hide_inputs == hidden  # an artifact records it
    with pytest.raises(ValueError, match=r"hide_inputs has \['goal'\]"):
        RunnerSettings(**kw, hide_inputs=("goal",))
    paper = dict(kw, memory_inputs=None)
    with pytest.raises(ValueError, match=r"the policy has no \['search'\] input"):
        PolicyRunner.from_policy(
            _policy(normalizer, spec=None).eval(), RunnerSettings(**paper, hide_inputs=("search",))
        )
