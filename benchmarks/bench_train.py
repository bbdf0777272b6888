"""Training speed and memory of the policies on CPU, with synthetic batches.

Figures:
    train.samples_per_s: paper-size ViDEN (experiment=paper: 96x96, context 2), batch 16, AdamW steps.
    train.samples_per_s_quick: the experiment=quick ViDEN, batch 32.
    train.samples_per_s_bf16 / train.samples_per_s_quick_bf16: the same steps under bf16 autocast
        (``trainer.precision=bf16-mixed``), in rounds interleaved with the fp32 ones; ``train.bf16_x`` /
        ``train.bf16_quick_x`` their ratios to fp32 (> 1 = bf16 faster).
    train.peak_rss_mb: peak resident memory of this process after those steps.
    model.params_<name>: parameters of each of the five models at paper size (millions, ``_m``).
"""

from __future__ import annotations

import resource
import statistics
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from viden.models.synthetic import random_batch

CONF = Path(__file__).resolve().parents[1] / "conf"
NAMES = ("viden", "viden_simplified", "viden_no_target", "bc_convmlp", "vint_relative")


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
    for name in NAMES:
        model, _ = build(name, "paper")
        figures[f"model.params_{name}_m"] = sum(p.numel() for p in model.parameters()) / 1e6
    return figures


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key:<32} {value:>12.4g}")
