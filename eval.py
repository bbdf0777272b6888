"""Evaluate policies closed-loop or offline: ``python eval.py checkpoint=<ckpt> suite=table1``.

All logic lives in :mod:`viden.evaluation.run`; this file only hands Hydra's config to it (``viden.apps.eval_app``:
a refusal of the project's own prints one line and exits with code 2).
"""

import hydra
from omegaconf import DictConfig

from viden.apps import eval_app


@hydra.main(version_base="1.3", config_path="conf", config_name="eval")
def main(cfg: DictConfig) -> None:
    eval_app(cfg)


if __name__ == "__main__":
    main()
