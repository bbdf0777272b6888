"""Deploy runner latency: paper-size ViDEN (96x96 depth, C = 4, h = 32, 5 DDIM steps), batch 1, 2 CPU threads.

Side by side in one run, each ``PolicyRunner.step`` on the same random frames with a visible target:

- ``deploy.eager_p50/p95/p99_ms``: eager PyTorch re-encoding all C + 1 context frames every step (naive baseline);
- ``deploy.eager_cached_p50_ms``: eager PyTorch with cached frame features;
- ``deploy.runner_p50/p95/p99_ms``: the exported ONNX artifact in ONNX Runtime (cached features, the
  runner's defaults: 2 intra-op threads that spin while they wait for work);
- ``deploy.runner_nospin_p50_ms``: the same with sleeping worker threads (``spin=False``);
- ``deploy.runner_pinned_p50_ms``: the exported runner pinned to CPUs 0 and 1 (``cpus=[0, 1]``: the stepping
  thread on one, ORT's worker on the other);
- ``deploy.runner_paced_p50_ms``: the exported runner with its steps started every 100 ms (a 10 Hz camera)
  instead of back to back: threads asleep and caches cooled between steps, as on a robot;
- ``deploy.torchscript_p50_ms``: the exported TorchScript graphs (cached features);
- ``deploy.onnx_encoder_ms`` / ``deploy.onnx_planner_ms``: the two ONNX graphs alone (where the time goes);
- ``deploy.runner_1thread_p50_ms``: the ONNX runner with one intra-op thread (on a busy 2-core machine it can win);
- ``deploy.eager_1thread_p50_ms`` / ``deploy.speedup_1thread_x``: the naive eager baseline and the
  ONNX runner both on one thread (torch's OpenMP threads suffer most when other processes share the cores);
- ``deploy.speedup_x``: eager_p50 / runner_p50;
- ``deploy.runner_k8_p50_ms`` / ``deploy.runner_k8_ratio_x``: the ONNX runner with candidate selection, K = 8
  plans in one planner batch plus the clearance check (``runner.candidates=8``), and its ratio to K = 1
  (``runner_p50``) in the same interleaved rounds.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import replace

import numpy as np
import torch

from viden.data.normalize import Normalizer
from viden.deploy.export import bench_runner, export_artifact, latency_stats
from viden.deploy.runner import PolicyRunner
from viden.deploy.settings import settings_from_config
from viden.models.viden import ViDEN, VidenConfig
from viden.sim.robots import RobotSpec

THREADS = 2
STEPS = 60
ROUNDS = 6


def _graph_ms(runner: PolicyRunner, steps: int = STEPS) -> tuple[float, float]:
    """Median ms of the encoder and the planner graph alone, on the inputs of a real step."""
    s = runner.settings
    x = np.random.default_rng(0).uniform(0, 1, (1, 1, *s.image_size)).astype(np.float32)
    runner.reset()
    runner.step(x[0, 0] * s.max_depth, 0.0, target=np.array([3.0, 0.5]))  # a memory exists
    ctx = runner.buffer.select(0.0)
    mem, noise = runner.memory.query(0.0, None), np.zeros((s.candidates, s.horizon, 4), np.float32)
    inputs = runner._inputs(ctx[-1], ctx, mem, np.array([2.5, 0.4], np.float32), 0.0, noise)
    enc, plan = [], []
    for _ in range(steps):
        t0 = time.perf_counter()
        runner.backend.encode(x, np.array([[3.0, 0.5]], np.float32), np.ones(1, np.float32))
        t1 = time.perf_counter()
        runner.backend.plan(inputs)
        enc.append(t1 - t0)
        plan.append(time.perf_counter() - t1)
    return float(np.median(enc) * 1e3), float(np.median(plan) * 1e3)


def run() -> dict[str, float]:
    torch.set_num_threads(THREADS)
    torch.manual_seed(0)
    policy = ViDEN(VidenConfig(), Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15)).eval()
    robot = RobotSpec("go2", radius=0.35, max_lin=1.0, max_ang=1.5, holonomic=True, camera_height=0.28)
    settings = settings_from_config({}, policy.config, robot, timeout_ms=1e6)
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        export_artifact(policy, settings, tmp)
        k8 = export_artifact(policy, replace(settings, candidates=8), os.path.join(tmp, "k8"), formats=("onnx",))
        onnx = PolicyRunner.from_artifact(tmp, "onnx", THREADS, settings={"timeout_ms": 1e6})
        runners = {
            "eager": PolicyRunner.from_policy(policy, settings, cache_features=False),
            "eager_cached": PolicyRunner.from_policy(policy, settings),
            "runner": onnx,
            "torchscript": PolicyRunner.from_artifact(tmp, "torchscript", THREADS, settings={"timeout_ms": 1e6}),
            "runner_nospin": PolicyRunner.from_artifact(tmp, "onnx", THREADS, False, settings={"timeout_ms": 1e6}),
            "runner_1thread": PolicyRunner.from_artifact(tmp, "onnx", 1, settings={"timeout_ms": 1e6}),
            "runner_k8": PolicyRunner.from_artifact(k8, "onnx", THREADS, settings={"timeout_ms": 1e6}),
        }
        samples: dict[str, list[float]] = {name: [] for name in runners}
        for _ in range(ROUNDS):  # interleaved, so that a machine that slows down mid-run slows every runner
            for name, runner in runners.items():
                time.sleep(0.3)  # the previous runner's worker threads (torch's OpenMP, ORT's) go idle
                samples[name] += bench_runner(runner, steps=STEPS // ROUNDS, raw=True)
        for name, lat in samples.items():
            stats = latency_stats(lat)
            figures[f"deploy.{name}_p50_ms"] = stats["p50_ms"]
            if name in ("eager", "runner"):
                figures[f"deploy.{name}_p95_ms"] = stats["p95_ms"]
                figures[f"deploy.{name}_p99_ms"] = stats["p99_ms"]
        figures["deploy.onnx_encoder_ms"], figures["deploy.onnx_planner_ms"] = _graph_ms(onnx)
        paced = bench_runner(onnx, steps=40, warmup=3, period_s=0.1)  # a 10 Hz camera's pace
        figures["deploy.runner_paced_p50_ms"] = paced["p50_ms"]
        allowed = os.sched_getaffinity(0)
        if len(allowed) >= THREADS:  # last: pinning changes this thread's affinity (restored below)
            cpus = sorted(allowed)[:THREADS]
            pinned = PolicyRunner.from_artifact(tmp, "onnx", THREADS, settings={"timeout_ms": 1e6}, cpus=cpus)
            figures["deploy.runner_pinned_p50_ms"] = bench_runner(pinned, steps=STEPS)["p50_ms"]
            os.sched_setaffinity(0, allowed)
        torch.set_num_threads(1)
        naive = PolicyRunner.from_policy(policy, settings, cache_features=False)
        figures["deploy.eager_1thread_p50_ms"] = bench_runner(naive, steps=STEPS // 2)["p50_ms"]
        torch.set_num_threads(THREADS)
    figures["deploy.speedup_x"] = figures["deploy.eager_p50_ms"] / figures["deploy.runner_p50_ms"]
    f = figures
    f["deploy.speedup_1thread_x"] = f["deploy.eager_1thread_p50_ms"] / f["deploy.runner_1thread_p50_ms"]
    f["deploy.runner_k8_ratio_x"] = f["deploy.runner_k8_p50_ms"] / f["deploy.runner_p50_ms"]
    return figures


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
