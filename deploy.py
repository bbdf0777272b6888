"""Export a trained policy for a robot: ``python deploy.py checkpoint=<ckpt> robot=go2 [bench=true]``.

All logic lives in :mod:`viden.deploy`; this file only hands Hydra's config to it.
"""

import hydra
from omegaconf import DictConfig

from viden.deploy.export import deploy


@hydra.main(version_base="1.3", config_path="conf", config_name="deploy")
def main(cfg: DictConfig) -> None:
    deploy(cfg)


if __name__ == "__main__":
    main()
