"""Export a trained policy for a robot: ``python deploy.py checkpoint=<ckpt> robot=go2 [bench=true]``.

``python deploy.py replay bag=<bag> checkpoint=<ckpt>|artifact=<dir>`` replays a ROS bag through the runner
(``conf/replay.yaml``). All logic lives in :mod:`viden.deploy`; this file only hands Hydra's config to it
(``viden.apps.deploy_app`` / ``replay_app``: a refusal of the project's own prints one line and exits with code 2).
"""

import sys

import hydra
from omegaconf import DictConfig

from viden.apps import deploy_app, replay_app


@hydra.main(version_base="1.3", config_path="conf", config_name="deploy")
def main(cfg: DictConfig) -> None:
    deploy_app(cfg)


@hydra.main(version_base="1.3", config_path="conf", config_name="replay")
def replay_main(cfg: DictConfig) -> None:
    replay_app(cfg)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "replay":
        sys.argv.pop(1)
        replay_main()
    else:
        main()
