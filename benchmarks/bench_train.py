"""Training speed and memory of the policies on CPU, with synthetic batches.

Figures:
    train.samples_per_s: paper-size ViDEN (experiment=paper: 96x96, context 2), batch 16, AdamW steps.
    train.samples_per_s_quick: the experiment=quick ViDEN, batch 32.
    train.samples_per_s_bf16 / train.samples_per_s_quick_bf16: the same steps under bf16 autocast
        (``trainer.precision=bf16-mixed``), in rounds interleaved with the fp32 ones; ``train.bf16_x`` /
        ``train.bf16_quick_x`` their ratios to fp32 (> 1 = bf16 faster).
    train.peak_rss_mb: peak resident memory of this process after those steps.
    train.loader_samples_per_s_w0 / _w2 / _w4: training samples/s that experiment=paper's loader delivers
        (batch 64, 96x96, context 2, augmentations on, depth cached as data=sim caches it) with
        ``data.num_workers`` 0, 2 and 4, from a synthetic demo file (``_synthetic``); ``train.loader_x_w<n>``
        their ratios to ``train.samples_per_s`` (> 1: the loader outpaces the paper-size ViDEN's steps on this CPU).
    model.params_<name>: parameters of each of the five models at paper size (millions, ``_m``).
"""

from __future__ import annotations

import resource
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _synthetic import synthetic_depth
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from viden import keys
from viden.camera import Intrinsics
from viden.demofile.demo import Demo
from viden.demofile.file import write_demos
from viden.models.synthetic import random_batch

CONF = Path(__file__).resolve().parents[1] / "conf"
NAMES = ("viden", "viden_simplified", "viden_no_target", "bc_convmlp", "vint_relative")
WORKERS = (0, 2, 4)
LOADER_DEMOS, LOADER_FRAMES, LOADER_BATCHES = 8, 200, 12


def build(model: str, experiment: str) -> tuple[torch.nn.Module, dict]:
    """The policy of ``model=<model> experiment=<experiment>`` and its data settings."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"model={model}", f"experiment={experiment}", "data=h5", "data.path=x"])
    return instantiate(cfg.model, _convert_="all"), dict(context=cfg.data.context, size=tuple(cfg.data.image_size))


def samples_per_s(
    policy: torch.nn.Module, data: dict, batch_size: int, steps: int = 3, repeats: int = 3
) -> dict[str, float]:
    """Median training samples/s in fp32 and under bf16 autocast, measured in interleaved rounds."""
    batch = random_batch(batch_size, data["context"], 32, data["size"], seed=0)
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-4)
    policy.train()

    def step(bf16: bool) -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = policy.compute_loss(batch)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()

    step(False)  # warm-up of both
    step(True)
    rates: dict[str, list[float]] = {"fp32": [], "bf16": []}
    for _ in range(repeats):
        for name in rates:
            start = time.perf_counter()
            for _ in range(steps):
                step(name == "bf16")
            rates[name].append(steps * batch_size / (time.perf_counter() - start))
    return {name: statistics.median(r) for name, r in rates.items()}


def _loader_file(path: Path) -> None:
    """A demo file of ``LOADER_DEMOS`` walks of ``LOADER_FRAMES`` frames of 96x96 synthetic depth, target seen 80 %."""
    rng = np.random.default_rng(0)
    demos = []
    for k in range(LOADER_DEMOS):
        depth = synthetic_depth(rng, k, LOADER_FRAMES, 96, 96)
        yaw = np.linspace(0.0, 0.5 * (k - LOADER_DEMOS / 2) / LOADER_DEMOS, LOADER_FRAMES)
        steps = np.arange(LOADER_FRAMES)
        pose = np.stack([0.08 * steps, 0.02 * steps * np.sin(yaw), yaw], -1)
        visible = rng.random(LOADER_FRAMES) < 0.8
        target = np.where(visible[:, None], np.float32([[3.0, 0.5]]), np.nan).astype(np.float32)
        task = "explore" if k == 0 else "target"
        demos.append(Demo(f"d{k:03d}", depth, pose, target, visible, steps / 10.0, task=task, source="bench"))
    write_demos(path, demos, Intrinsics.zed_mini(96, 96), 10.0, "bench")


def loader_samples_per_s(path: Path, num_workers: int, repeats: int = 3) -> float:
    """Median samples/s of ``LOADER_BATCHES`` batches of experiment=paper's training loader over ``path`` with
    ``num_workers`` workers (persistent, so each round after the warm-up one reuses them)."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        overrides = ["experiment=paper", "data=h5", f"data.path={path}", "data.cache=true", "data.pin_memory=false",
                     f"data.num_workers={num_workers}", "data.normalizer_windows=500"]  # fmt: skip
        cfg = compose("train", overrides=overrides)
    datamodule = instantiate(cfg.data, _convert_="all")
    datamodule.setup("fit")
    loader = datamodule.train_dataloader()
    rates = []
    for rep in range(repeats + 1):  # the first round starts the workers: the warm-up
        start, samples = time.perf_counter(), 0
        for i, batch in enumerate(loader):
            samples += batch[keys.WAYPOINTS].shape[0]
            if i + 1 == LOADER_BATCHES:
                break
        if rep:
            rates.append(samples / (time.perf_counter() - start))
    del loader
    return statistics.median(rates)


def run() -> dict[str, float]:
    torch.manual_seed(0)
    figures: dict[str, float] = {}
    policy, data = build("viden", "paper")
    paper = samples_per_s(policy, data, batch_size=16)
    figures["train.samples_per_s"], figures["train.samples_per_s_bf16"] = paper["fp32"], paper["bf16"]
    quick, quick_data = build("viden", "quick")
    q = samples_per_s(quick, quick_data, batch_size=32)
    figures["train.samples_per_s_quick"], figures["train.samples_per_s_quick_bf16"] = q["fp32"], q["bf16"]
    figures["train.bf16_x"] = paper["bf16"] / paper["fp32"]
    figures["train.bf16_quick_x"] = q["bf16"] / q["fp32"]
    figures["train.peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "loader.h5"
        _loader_file(path)
        for n in WORKERS:
            rate = figures[f"train.loader_samples_per_s_w{n}"] = loader_samples_per_s(path, n)
            figures[f"train.loader_x_w{n}"] = rate / figures["train.samples_per_s"]
    for name in NAMES:
        model, _ = build(name, "paper")
        figures[f"model.params_{name}_m"] = sum(p.numel() for p in model.parameters()) / 1e6
    return figures


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key:<32} {value:>12.4g}")
