"""Train a navigation policy: ``python train.py model=viden [data=...] [trainer=...] [experiment=quick]``.

All logic lives in :mod:`viden.training.train`; this file only hands Hydra's config to it.
"""

import hydra
from omegaconf import DictConfig

from viden.training.train import train


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    metrics, _ = train(cfg)
    value = metrics.get(cfg.get("optimized_metric", "val/ade"))
    return float(value) if value is not None else None  # for Hydra sweepers that optimise a metric


if __name__ == "__main__":
    main()
