"""What ViDEN-M's two memory inputs cost beside the ViDEN it extends, side by side in one run (interleaved rounds).

Both at experiment=cpu's size: ``model=viden_cpu`` (the ViDEN of ``experiment=cpu``) and ``model=viden_m`` (the same
network with the obstacle raster and the search state).

Figures:
    memory.train_samples_per_s_viden / _viden_m: AdamW steps on synthetic batches of 64 (the raster random at 10 %
        occupancy, every other sample searching); ``memory.train_x``: ViDEN-M's rate over the ViDEN's (1 = free).
    memory.loader_samples_per_s_viden / _viden_m: samples/s of experiment=cpu's training loader (no workers) over a
        synthetic demo file, without and with the memory inputs (ViDEN-M's windows look up the frame's raster and
        search state, made when the dataset is built, which is not timed); ``memory.loader_x``: their ratio.
    memory.scan_kb_per_frame: the scans and rasters those windows keep in memory, per demo frame (nothing is on
        disk).
    memory.runner_p50_ms_viden / _viden_m: ``PolicyRunner.step`` of each one's exported ONNX artifact on 10 Hz frames
        moving 0.1 m a frame (ViDEN-M scans each depth frame, keeps 6 s of scans and rasterises them);
        ``memory.runner_x``: ViDEN-M's p50 over the ViDEN's (1 = free).

``quick()`` runs one round and fewer steps: a check that it runs, not figures to quote.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import torch
from bench_train import _loader_file, build
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from viden import keys
from viden.deploy.export import bench_runner, export_artifact, latency_stats
from viden.deploy.runner import PolicyRunner
from viden.deploy.settings import settings_from_config
from viden.models.synthetic import random_batch
from viden.sim.robots import get_robot

CONF = Path(__file__).resolve().parents[1] / "conf"
MODELS = {"viden": "viden_cpu", "viden_m": "viden_m"}
BATCH = 64
THREADS = 2


def _batch(policy: torch.nn.Module, data: dict) -> dict[str, torch.Tensor]:
    batch = random_batch(BATCH, data["context"], 32, data["size"], seed=0)
    spec = policy.config.memory_inputs
    if spec is not None:
        g = torch.Generator().manual_seed(1)
        batch[keys.SCAN_RASTER] = (torch.rand(BATCH, 1, *spec.grid.shape, generator=g) > 0.9).float()
        batch[keys.SEARCH] = torch.randn(BATCH, 2, generator=g) * 3
        batch[keys.SEARCH_VALID] = (torch.arange(BATCH) % 2).float()
    return batch


def train_rates(rounds: int, steps: int) -> dict[str, float]:
    """Median training samples/s of each model, in interleaved rounds after a warm-up step."""
    runs = {}
    for name, model in MODELS.items():
        policy, data = build(model, "cpu")
        policy.train()
        runs[name] = (policy, _batch(policy, data), torch.optim.AdamW(policy.parameters(), lr=1e-4))

    def step(policy, batch, opt) -> None:
        loss = policy.compute_loss(batch)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()

    for run in runs.values():
        step(*run)
    rates: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, run in runs.items():
            start = time.perf_counter()
            for _ in range(steps):
                step(*run)
            rates[name].append(steps * BATCH / (time.perf_counter() - start))
    return {name: statistics.median(r) for name, r in rates.items()}


def loader_rates(path: Path, rounds: int, batches: int) -> tuple[dict[str, float], float]:
    """Median samples/s of experiment=cpu's loader (no workers) with each model's inputs, and ViDEN-M's scan
    kilobytes per frame."""
    loaders, kb = {}, 0.0
    for name, model in MODELS.items():
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            overrides = ["experiment=cpu", f"model={model}", "data=h5", f"data.path={path}", "data.cache=true",
                         "data.pin_memory=false", "data.num_workers=0", "data.normalizer_windows=500"]  # fmt: skip
            cfg = compose("train", overrides=overrides)
        datamodule = instantiate(cfg.data, _convert_="all")
        datamodule.setup("fit")
        loaders[name] = datamodule.train_dataloader()
        train = datamodule.train_set
        if getattr(train, "memory", None) is not None:
            frames = sum(len(t) for t in train.tracks)
            arrays = [train.memory_arrays(k) for k in range(len(train.tracks))]
            kb = sum(sum(s.nbytes for s in scans) + rasters.nbytes for scans, rasters, _, _ in arrays) / frames / 1024
    rates: dict[str, list[float]] = {name: [] for name in loaders}
    for _ in range(rounds):
        for name, loader in loaders.items():
            start, samples = time.perf_counter(), 0
            for i, batch in enumerate(loader):
                samples += batch[keys.WAYPOINTS].shape[0]
                if i + 1 == batches:
                    break
            rates[name].append(samples / (time.perf_counter() - start))
    return {name: statistics.median(r) for name, r in rates.items()}, kb


def runner_p50(tmp: Path, rounds: int, steps: int, optimize: bool) -> dict[str, float]:
    """p50 ms of each model's exported ONNX runner, in interleaved rounds."""
    robot = get_robot("go2")
    runners = {}
    for name, model in MODELS.items():
        policy, _ = build(model, "cpu")
        settings = settings_from_config({}, policy.eval().config, robot, timeout_ms=1e6)
        folder = export_artifact(policy, settings, tmp / name, ("onnx",), optimize=optimize)
        runners[name] = PolicyRunner.from_artifact(folder, "onnx", THREADS, settings={"timeout_ms": 1e6})
    samples: dict[str, list[float]] = {name: [] for name in runners}
    for _ in range(rounds):
        for name, runner in runners.items():
            time.sleep(0.3)  # the other runner's worker threads go idle
            samples[name] += bench_runner(runner, steps=steps, raw=True)
    return {name: latency_stats(lat)["p50_ms"] for name, lat in samples.items()}


def run(quick: bool = False) -> dict[str, float]:
    torch.set_num_threads(THREADS)
    torch.manual_seed(0)
    rounds = 1 if quick else 5
    f: dict[str, float] = {}
    train = train_rates(rounds, steps=1 if quick else 3)
    f["memory.train_samples_per_s_viden"], f["memory.train_samples_per_s_viden_m"] = train["viden"], train["viden_m"]
    f["memory.train_x"] = train["viden_m"] / train["viden"]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "loader.h5"
        _loader_file(path)
        loader, f["memory.scan_kb_per_frame"] = loader_rates(path, rounds, batches=2 if quick else 6)
        f["memory.loader_samples_per_s_viden"] = loader["viden"]
        f["memory.loader_samples_per_s_viden_m"] = loader["viden_m"]
        f["memory.loader_x"] = loader["viden_m"] / loader["viden"]
        p50 = runner_p50(Path(tmp), rounds, steps=5 if quick else 20, optimize=not quick)
    f["memory.runner_p50_ms_viden"], f["memory.runner_p50_ms_viden_m"] = p50["viden"], p50["viden_m"]
    f["memory.runner_x"] = p50["viden_m"] / p50["viden"]
    return f


def quick() -> dict[str, float]:
    """:func:`run` with one round, few steps and an unoptimised export: a check that it runs."""
    return run(quick=True)


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key:<36} {value:>12.4g}")
