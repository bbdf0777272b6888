"""Deploy runner latency: paper-size ViDEN (96x96 depth, C = 4, h = 32, 5 DDIM steps), batch 1, 2 CPU threads.

Side by side in one run, each ``PolicyRunner.step`` on the same random frames with a visible target:

- ``deploy.eager_p50/p95/p99_ms``: eager PyTorch re-encoding all C + 1 context frames every step (naive baseline);
- ``deploy.eager_cached_p50_ms``: eager PyTorch with cached frame features;
- ``deploy.runner_p50/p95/p99_ms``: the exported ONNX artifact in ONNX Runtime (cached features, the
  runner's defaults: 2 intra-op threads that spin while they wait for work);
- ``deploy.runner_nospin_p50_ms``: the same with sleeping worker threads (``spin=False``);
- ``deploy.runner_optbasic_p50_ms`` / ``deploy.runner_parallel_p50_ms``: ONNX Runtime's own options on the planner
  session: the "basic" graph optimisation level instead of "all", and ``ExecutionMode.ORT_PARALLEL`` (2 inter-op
  threads) instead of sequential;
- ``deploy.runner_pinned_p50_ms``: the exported runner pinned to CPUs 0 and 1 (``cpus=[0, 1]``: the stepping
  thread on one, ORT's worker on the other);
- ``deploy.runner_paced_p50_ms``: the exported runner with its steps started every 100 ms (a 10 Hz camera)
  instead of back to back: threads asleep and caches cooled between steps, as on a robot;
- ``deploy.torchscript_p50_ms``: the exported TorchScript graphs (cached features);
- ``deploy.openvino_p50/p95/p99_ms`` / ``deploy.openvino_bf16_p50/p95/p99_ms``: the same artifact's ONNX graphs in
  OpenVINO's CPU plugin (``backend="openvino"``, 2 threads), fp32 and with the bf16 inference precision hint
  (the bf16 figures only on a CPU whose plugin runs bfloat16: AVX-512 or AMX);
- ``deploy.openvino_1thread_p50_ms``: OpenVINO fp32 on one thread (what an evaluation worker runs);
- ``deploy.onnx_encoder_ms`` / ``deploy.onnx_planner_ms``, ``deploy.openvino_encoder_ms`` /
  ``deploy.openvino_planner_ms``: the two graphs alone (where the time goes);
- ``deploy.runner_1thread_p50_ms``: the ONNX runner with one intra-op thread (on a busy 2-core machine it can win);
- ``deploy.eager_1thread_p50_ms`` / ``deploy.speedup_1thread_x`` / ``deploy.openvino_speedup_1thread_x``: the naive
  eager baseline on one thread and its ratio to the ONNX and OpenVINO runners on one thread (torch's OpenMP
  threads suffer most when other processes share the cores);
- ``deploy.speedup_x``: eager_p50 / runner_p50; ``deploy.openvino_speedup_x``, ``deploy.openvino_bf16_speedup_x``:
  eager_p50 / their p50;
- ``deploy.runner_k8_p50_ms`` / ``deploy.runner_k8_ratio_x``: the ONNX runner with candidate selection, K = 8
  plans in one planner batch plus the clearance check (``runner.candidates=8``), and its ratio to K = 1
  (``runner_p50``) in the same interleaved rounds; ``deploy.openvino_k8_p50_ms`` / ``deploy.openvino_k8_ratio_x``
  the same in OpenVINO (ratio to ``openvino_p50``);
- ``deploy.<runner|openvino|openvino_bf16>_action_diff`` / ``_plan_diff_m``: the largest difference from eager
  PyTorch over 10 steps with the same frames and noise, of the normalised actions and of the (clipped) waypoints
  in metres (random weights: a trained policy's figures are in ``docs/findings/backends.md``).

The whole run took 12 minutes on the busy 2-core machine, most of it the two ONNX exports (K = 1 and 8): ``quick()``
(``python benchmarks/run.py deploy --quick``) exports without onnxscript's graph optimiser (half the export time;
the ONNX planner is then about 10 % slower) and runs 2 rounds instead of 6: a check, not figures to quote.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import replace

import numpy as np
import torch

from viden.data.normalize import Normalizer
from viden.deploy.backends import OnnxBackend
from viden.deploy.export import bench_runner, export_artifact, latency_stats
from viden.deploy.runner import PolicyRunner
from viden.deploy.settings import settings_from_config
from viden.models.viden import ViDEN, VidenConfig
from viden.sim.robots import RobotSpec

THREADS = 2
STEPS = 60
ROUNDS = 6
SLOW_OK = {"timeout_ms": 1e6}  # measure, do not stop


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


def _differences(runner: PolicyRunner, eager: PolicyRunner, steps: int = 10) -> tuple[float, float]:
    """Largest |runner - eager| of the normalised actions and of the waypoints (m) over ``steps`` steps fed the same
    frames, targets and (seeded) noise."""
    s = runner.settings
    rng = np.random.default_rng(1)
    action = plan = 0.0
    for r in (runner, eager):
        r.reset()
    for i in range(steps):
        depth = rng.uniform(0.5, s.max_depth, s.image_size).astype(np.float32)
        target = np.array([3.0, 0.5 - 0.1 * i]) if i % 3 else None  # every third frame from the memory
        odom = np.array([0.1 * i, 0.0, 0.0])
        a, b = (r.step(depth, i * s.frame_dt, target=target, odom=odom) for r in (runner, eager))
        action = max(action, float(np.abs(a.action - b.action).max()))
        plan = max(plan, float(np.abs(a.full - b.full).max()))
    return action, plan


def run(quick: bool = False) -> dict[str, float]:
    torch.set_num_threads(THREADS)
    torch.manual_seed(0)
    policy = ViDEN(VidenConfig(), Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15)).eval()
    robot = RobotSpec("go2", radius=0.35, max_lin=1.0, max_ang=1.5, holonomic=True, camera_height=0.28)
    settings = settings_from_config({}, policy.config, robot, timeout_ms=1e6)
    rounds = 2 if quick else ROUNDS
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        export_artifact(policy, settings, tmp, ("onnx", "torchscript", "openvino"), optimize=not quick)
        k8 = export_artifact(
            policy, replace(settings, candidates=8), os.path.join(tmp, "k8"), ("onnx", "openvino"), optimize=not quick
        )
        onnx = PolicyRunner.from_artifact(tmp, "onnx", THREADS, settings=SLOW_OK)
        openvino = PolicyRunner.from_artifact(tmp, "openvino", THREADS, settings=SLOW_OK)
        graphs = os.path.join(tmp, "encoder.onnx"), os.path.join(tmp, "planner.onnx")
        runners = {
            "eager": PolicyRunner.from_policy(policy, settings, cache_features=False),
            "eager_cached": PolicyRunner.from_policy(policy, settings),
            "runner": onnx,
            "torchscript": PolicyRunner.from_artifact(tmp, "torchscript", THREADS, settings=SLOW_OK),
            "runner_nospin": PolicyRunner.from_artifact(tmp, "onnx", THREADS, False, settings=SLOW_OK),
            "runner_1thread": PolicyRunner.from_artifact(tmp, "onnx", 1, settings=SLOW_OK),
            "runner_optbasic": PolicyRunner(OnnxBackend(*graphs, THREADS, optimization="basic"), onnx.settings),
            "runner_parallel": PolicyRunner(OnnxBackend(*graphs, THREADS, parallel=True), onnx.settings),
            "runner_k8": PolicyRunner.from_artifact(k8, "onnx", THREADS, settings=SLOW_OK),
            "openvino": openvino,
            "openvino_1thread": PolicyRunner.from_artifact(tmp, "openvino", 1, settings=SLOW_OK),
            "openvino_k8": PolicyRunner.from_artifact(k8, "openvino", THREADS, settings=SLOW_OK),
        }
        try:  # refused on a CPU without bfloat16 (AVX2 only), where OpenVINO would run float32
            runners["openvino_bf16"] = PolicyRunner.from_artifact(
                tmp, "openvino", THREADS, settings=SLOW_OK, precision="bf16"
            )
        except ValueError as e:
            print(f"bench_deploy: no openvino_bf16 figures: {e}")
        samples: dict[str, list[float]] = {name: [] for name in runners}
        for _ in range(rounds):  # interleaved, so that a machine that slows down mid-run slows every runner
            for name, runner in runners.items():
                time.sleep(0.3)  # the previous runner's worker threads (torch's OpenMP, ORT's) go idle
                samples[name] += bench_runner(runner, steps=STEPS // ROUNDS, raw=True)
        for name, lat in samples.items():
            stats = latency_stats(lat)
            figures[f"deploy.{name}_p50_ms"] = stats["p50_ms"]
            if name in ("eager", "runner", "openvino", "openvino_bf16"):
                figures[f"deploy.{name}_p95_ms"] = stats["p95_ms"]
                figures[f"deploy.{name}_p99_ms"] = stats["p99_ms"]
        figures["deploy.onnx_encoder_ms"], figures["deploy.onnx_planner_ms"] = _graph_ms(onnx)
        figures["deploy.openvino_encoder_ms"], figures["deploy.openvino_planner_ms"] = _graph_ms(openvino)
        for name in [n for n in ("runner", "openvino", "openvino_bf16") if n in runners]:  # bf16 where it runs
            diffs = _differences(runners[name], runners["eager_cached"])
            figures[f"deploy.{name}_action_diff"], figures[f"deploy.{name}_plan_diff_m"] = diffs
        paced = bench_runner(onnx, steps=40, warmup=3, period_s=0.1)  # a 10 Hz camera's pace
        figures["deploy.runner_paced_p50_ms"] = paced["p50_ms"]
        allowed = os.sched_getaffinity(0)
        if len(allowed) >= THREADS:  # last: pinning changes this thread's affinity (restored below)
            cpus = sorted(allowed)[:THREADS]
            pinned = PolicyRunner.from_artifact(tmp, "onnx", THREADS, settings=SLOW_OK, cpus=cpus)
            figures["deploy.runner_pinned_p50_ms"] = bench_runner(pinned, steps=STEPS)["p50_ms"]
            os.sched_setaffinity(0, allowed)
        torch.set_num_threads(1)
        naive = PolicyRunner.from_policy(policy, settings, cache_features=False)
        figures["deploy.eager_1thread_p50_ms"] = bench_runner(naive, steps=STEPS // 2)["p50_ms"]
        torch.set_num_threads(THREADS)
    f = figures
    f["deploy.speedup_x"] = f["deploy.eager_p50_ms"] / f["deploy.runner_p50_ms"]
    f["deploy.openvino_speedup_x"] = f["deploy.eager_p50_ms"] / f["deploy.openvino_p50_ms"]
    if "deploy.openvino_bf16_p50_ms" in f:
        f["deploy.openvino_bf16_speedup_x"] = f["deploy.eager_p50_ms"] / f["deploy.openvino_bf16_p50_ms"]
    f["deploy.speedup_1thread_x"] = f["deploy.eager_1thread_p50_ms"] / f["deploy.runner_1thread_p50_ms"]
    f["deploy.openvino_speedup_1thread_x"] = f["deploy.eager_1thread_p50_ms"] / f["deploy.openvino_1thread_p50_ms"]
    f["deploy.runner_k8_ratio_x"] = f["deploy.runner_k8_p50_ms"] / f["deploy.runner_p50_ms"]
    f["deploy.openvino_k8_ratio_x"] = f["deploy.openvino_k8_p50_ms"] / f["deploy.openvino_p50_ms"]
    return figures


def quick() -> dict[str, float]:
    """:func:`run` with an unoptimised export and 2 rounds: minutes less on a slow machine, figures less exact."""
    return run(quick=True)


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
