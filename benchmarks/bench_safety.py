"""The safety layer's cost with obstacle memory: paper-size ViDEN, K = 8 candidates, the exported ONNX runner,
2 threads.

Side by side in the same interleaved rounds, each ``PolicyRunner.step`` on random 10 Hz depth frames with a
visible target and odometry moving 0.1 m a frame (every column of every frame gives a scan point, so 6 s of
memory hold 60 frames of points, the most a 96-column camera gives):

- ``safety.runner_k8_p50_ms``: candidate selection on the current frame's points (``runner.candidates=8``; what
  ``deploy.runner_k8_p50_ms`` of ``python benchmarks/run.py deploy`` measures);
- ``safety.runner_k8_memory_p50_ms``: the same scored against 6 s of remembered points as well
  (``runner.memory_s=6``);
- ``safety.runner_monitor_p50_ms``: K = 8, the collision monitor, 6 s of memory held for 0.5 m, the way out of a
  stop (``runner=monitor``);
- ``safety.runner_monitor_cleared_p50_ms``: the same, the remembered points the current frame sees through
  forgotten (``runner.memory_clear_m=0.15``: ``viden.scan.free_view`` per frame);
- ``safety.memory_ratio_x`` / ``safety.monitor_ratio_x`` / ``safety.cleared_ratio_x``: those three against
  ``runner_k8``.

``quick()`` exports without onnxscript's graph optimiser and runs 2 rounds instead of 6.
"""

from __future__ import annotations

import tempfile
import time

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
SLOW_OK = {"timeout_ms": 1e6}  # measure, do not stop
MONITOR = {**SLOW_OK, "memory_s": 6.0, "memory_hold_m": 0.5, "monitor": {"enabled": True, "escape_s": 3.0}}
OPTIONS = {
    "runner_k8": SLOW_OK,
    "runner_k8_memory": {**SLOW_OK, "memory_s": 6.0},
    "runner_monitor": MONITOR,
    "runner_monitor_cleared": {**MONITOR, "memory_clear_m": 0.15},
}


def run(quick: bool = False) -> dict[str, float]:
    torch.set_num_threads(THREADS)
    torch.manual_seed(0)
    policy = ViDEN(VidenConfig(), Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15)).eval()
    robot = RobotSpec("go2", radius=0.35, max_lin=1.0, max_ang=1.5, holonomic=True, camera_height=0.28)
    settings = settings_from_config({}, policy.config, robot, candidates=8, timeout_ms=1e6)
    rounds = 2 if quick else ROUNDS
    with tempfile.TemporaryDirectory() as tmp:
        export_artifact(policy, settings, tmp, ("onnx",), optimize=not quick)
        runners = {name: PolicyRunner.from_artifact(tmp, "onnx", THREADS, settings=o) for name, o in OPTIONS.items()}
        samples: dict[str, list[float]] = {name: [] for name in runners}
        for _ in range(rounds):  # interleaved, so that a machine that slows down mid-run slows every runner
            for name, runner in runners.items():
                time.sleep(0.3)
                # warm-up 60 frames: the memory is full (6 s) when the measured steps begin
                samples[name] += bench_runner(runner, steps=STEPS // ROUNDS, warmup=60, raw=True)
    f = {f"safety.{name}_p50_ms": latency_stats(lat)["p50_ms"] for name, lat in samples.items()}
    f["safety.memory_ratio_x"] = f["safety.runner_k8_memory_p50_ms"] / f["safety.runner_k8_p50_ms"]
    f["safety.monitor_ratio_x"] = f["safety.runner_monitor_p50_ms"] / f["safety.runner_k8_p50_ms"]
    f["safety.cleared_ratio_x"] = f["safety.runner_monitor_cleared_p50_ms"] / f["safety.runner_k8_p50_ms"]
    return f


def quick() -> dict[str, float]:
    """:func:`run` with an unoptimised export and 2 rounds: a check that it runs, not figures to quote."""
    return run(quick=True)


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
