"""Evaluate policies closed-loop or offline: ``python eval.py checkpoint=<ckpt> suite=table1``.

All logic lives in :mod:`viden.evaluation.run`; this file only hands Hydra's config to it.
"""

import hydra
from omegaconf import DictConfig

from viden.evaluation.run import evaluate


@hydra.main(version_base="1.3", config_path="conf", config_name="eval")
def main(cfg: DictConfig) -> None:
    evaluate(cfg)


if __name__ == "__main__":
    main()
