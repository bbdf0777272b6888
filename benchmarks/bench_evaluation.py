"""Closed-loop evaluation speed: trials and camera frames per second through the deploy runner.

Figures (one process, torch on one thread, as each evaluation worker):
``evaluation.straight_trials_per_s`` / ``evaluation.straight_frames_per_s`` (the reference policy: the
simulator, controller and scorer alone, on table1's first two scenes per level x 2 runs);
``evaluation.viden_{eager,onnx}_frames_per_s`` (a random ViDEN of experiment=quick's size, 96x96 depth,
5 DDIM steps, through the eager runner and through the exported ONNX runner, on 60-frame trials that
time out, so every trial runs the same number of frames); ``evaluation.viden_onnx_export_s`` (the
one-off export). Medians of several runs after a warm-up. 75 trials of table1 cost about
75 x (mean frames per trial) / (frames per s x workers) seconds.
"""

from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import torch

from viden.evaluation.closed_loop import run_trials
from viden.evaluation.policies import export_for_eval
from viden.evaluation.suites import Trial, load_suite, make_trials, trial_seed
from viden.sim.robots import get_robot

REPEATS = 3
QUICK = dict(context=2, horizon=32, image_size=(96, 96), token_dim=128, cnn_channels=(16, 32, 64, 64), target_dim=32,
             n_layers=2, n_heads=4, unet_channels=(32, 64, 128), step_embed_dim=64)  # fmt: skip


def _quick_ckpt(folder: Path) -> Path:
    from viden.data.normalize import Normalizer
    from viden.models.io import save_policy
    from viden.models.viden import ViDEN, VidenConfig

    torch.manual_seed(0)
    policy = ViDEN(VidenConfig(**QUICK), Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15))
    cfg = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(VidenConfig(**QUICK)).items()}
    model_cfg = {"_target_": "viden.models.viden.ViDEN",
                 "config": {"_target_": "viden.models.viden.VidenConfig", **cfg}}  # fmt: skip
    return save_policy(folder / "quick.ckpt", policy.eval(), model_cfg, {"data": {"rate_hz": 10.0}})


def _rate(trials, ckpt, robot, artifacts=None) -> tuple[float, float]:
    """Median (trials/s, frames/s) of REPEATS runs after a warm-up."""
    list(run_trials(trials[:1], [ckpt], robot, artifacts=artifacts))
    tps, fps = [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        res = list(run_trials(trials, [ckpt], robot, artifacts=artifacts))
        dt = time.perf_counter() - t0
        tps.append(len(res) / dt)
        fps.append(sum(r.frames for r in res) / dt)
    return statistics.median(tps), statistics.median(fps)


def run() -> dict[str, float]:
    robot = get_robot("go2")
    out: dict[str, float] = {}
    trials = make_trials(load_suite("table1", runs=2, max_scenes=2), 1, seed=0)
    out["evaluation.straight_trials_per_s"], out["evaluation.straight_frames_per_s"] = _rate(trials, "straight", robot)
    easy = load_suite("table1", runs=1, max_scenes=2).levels[0].scenes
    short = [dataclasses.replace(s, time_limit=6.0) for s in easy]
    trials = [Trial(0, "easy", s, 0, trial_seed(0, s.name, 0)) for s in short]
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = str(_quick_ckpt(Path(tmp)))
        out["evaluation.viden_eager_frames_per_s"] = _rate(trials, ckpt, robot)[1]
        t0 = time.perf_counter()
        art = export_for_eval(ckpt, robot, Path(tmp) / "art")
        out["evaluation.viden_onnx_export_s"] = time.perf_counter() - t0
        out["evaluation.viden_onnx_frames_per_s"] = _rate(trials, ckpt, robot, [art])[1]
    return out
