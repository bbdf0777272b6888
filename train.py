"""Train a navigation policy: ``python train.py model=viden [data=...] [trainer=...] [experiment=quick]``.

All logic lives in :mod:`viden.training.train`; this file only hands Hydra's config to it (``viden.apps.train_app``:
a refusal of the project's own prints one line and exits with code 2).
"""

import hydra
from omegaconf import DictConfig

from viden.apps import train_app


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    return train_app(cfg)  # the metric Hydra sweepers optimise


if __name__ == "__main__":
    main()
