"""The console scripts ``viden-train``, ``viden-eval``, ``viden-deploy`` and ``viden-replay`` (``pyproject.toml``).

Each runs the Hydra app of a root script, with the same config, overrides and flags (``-m``, ``--cfg job``,
``--help``), from any folder: ``viden-train`` is ``python train.py``, ``viden-eval`` is ``python eval.py``,
``viden-deploy`` is ``python deploy.py`` (``viden-deploy replay ...`` too) and ``viden-replay`` is
``python deploy.py replay``. The configs are the repository's ``conf/`` (:func:`conf_dir`); the run folders and
data paths of ``conf/paths`` stay relative to the working folder, as for the scripts.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig


def conf_dir() -> Path:
    """The ``conf/`` folder the apps read: ``$VIDEN_ROOT/conf`` when ``VIDEN_ROOT`` is set, else the one of the
    source checkout the package is installed from (an editable install, ``make install``), else ``./conf``.

    Raises:
        FileNotFoundError: none of them holds ``train.yaml``, naming the folders looked in.
    """
    root = os.environ.get("VIDEN_ROOT")
    candidates = [Path(root) / "conf"] if root else []
    candidates += [Path(__file__).resolve().parents[2] / "conf", Path.cwd() / "conf"]
    for folder in candidates:
        if (folder / "train.yaml").is_file():
            return folder.resolve()
    raise FileNotFoundError(
        f"viden: no Hydra configs (conf/train.yaml) in {[str(c) for c in candidates]}; install the package from "
        "its repository (pip install -e .) or set VIDEN_ROOT to the repository's root"
    )


def _run(config_name: str, body: Callable[[DictConfig], Any]) -> None:
    """Runs ``body`` as the Hydra app of ``conf/<config_name>.yaml`` on the command line's overrides."""
    hydra.main(version_base="1.3", config_path=str(conf_dir()), config_name=config_name)(body)()


def _train(cfg: DictConfig) -> float | None:
    from viden.training.train import train

    metrics, _ = train(cfg)
    value = metrics.get(cfg.get("optimized_metric", "val/ade"))
    return float(value) if value is not None else None  # for Hydra sweepers that optimise a metric


def _eval(cfg: DictConfig) -> None:
    from viden.evaluation.run import evaluate

    evaluate(cfg)


def _deploy(cfg: DictConfig) -> None:
    from viden.deploy.export import deploy

    deploy(cfg)


def _replay(cfg: DictConfig) -> None:
    from viden.deploy.replay import replay

    replay(cfg)


def train_main() -> None:
    """``viden-train [overrides]``: ``python train.py`` (``conf/train.yaml``, ``viden.training.train.train``)."""
    _run("train", _train)


def eval_main() -> None:
    """``viden-eval [overrides]``: ``python eval.py`` (``conf/eval.yaml``, ``viden.evaluation.run.evaluate``)."""
    _run("eval", _eval)


def deploy_main() -> None:
    """``viden-deploy [overrides]``: ``python deploy.py`` (``conf/deploy.yaml``, ``viden.deploy.export.deploy``);
    ``viden-deploy replay [overrides]`` is :func:`replay_main`, as ``python deploy.py replay`` is."""
    if len(sys.argv) > 1 and sys.argv[1] == "replay":
        sys.argv.pop(1)
        replay_main()
    else:
        _run("deploy", _deploy)


def replay_main() -> None:
    """``viden-replay [overrides]``: ``python deploy.py replay`` (``conf/replay.yaml``, ``viden.deploy.replay``)."""
    _run("replay", _replay)
