"""The console scripts ``viden-train``, ``viden-eval``, ``viden-deploy`` and ``viden-replay`` (``pyproject.toml``).

Each runs the Hydra app of a root script, with the same config, overrides and flags (``-m``, ``--cfg job``,
``--help``), from any folder: ``viden-train`` is ``python train.py``, ``viden-eval`` is ``python eval.py``,
``viden-deploy`` is ``python deploy.py`` (``viden-deploy replay ...`` too) and ``viden-replay`` is
``python deploy.py replay``. The configs are the repository's ``conf/`` (:func:`conf_dir`); the run folders and
data paths of ``conf/paths`` stay relative to the working folder, as for the scripts.

The root scripts run the same bodies (:func:`train_app`, :func:`eval_app`, :func:`deploy_app`,
:func:`replay_app`). A refusal of the project's own (:func:`project_errors`: a bad demo file, checkpoint,
scene, suite, artifact or config value) prints one line, ``<task>: error: <message>``, and exits with code 2, as
the ``viden`` data tool does; any other exception keeps Hydra's traceback. :class:`RunFolderGuard`, the Hydra
callback of ``conf/hydra/default.yaml``, records what a run folder holds before Hydra writes there
(``viden.runfolder.record_before``) and runs a check of the task's own on it first (``conf/train.yaml``: a
second training in the folder of another is refused before Hydra rewrites that run's ``.hydra/``).
"""

from __future__ import annotations

import contextlib
import copy
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import hydra
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf, open_dict, read_write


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


PROJECT_ERRORS = (
    ("viden.models.io", "CheckpointError"),
    ("viden.sim.scene", "SceneError"),
    ("viden.evaluation.suites", "SuiteError"),
    ("viden.trusted", "UntrustedConfigError"),
    ("viden.deploy.artifact", "ArtifactError"),
    ("viden.deploy.export", "NotExportableError"),
    ("viden.errors", "ConfigError"),
    ("viden.training.module", "NonFiniteLossError"),
)
"""(module, class) of the refusals of the entry points besides those of the ``viden`` tool (``viden.cli``)."""


def project_errors() -> tuple[type[BaseException], ...]:
    """The exceptions that are refusals of the project's own: the ``viden`` tool's (``viden.cli._user_errors``)
    and those of checkpoints, scenes, suites, artifacts, loaded configs and the run's configuration
    (:data:`PROJECT_ERRORS`: only the classes of modules this process has imported, since no other could have
    been raised, and importing Lightning to look would cost seconds)."""
    import importlib

    from viden.cli import _user_errors

    loaded = (getattr(importlib.import_module(m), name) for m, name in PROJECT_ERRORS if m in sys.modules)
    return (*_user_errors(), *loaded)


def _refusal(e: BaseException) -> BaseException | None:
    """``e`` when it is a refusal of the project's own, or the one that Hydra's ``instantiate`` wrapped; else None."""
    from hydra.errors import InstantiationException

    errors = project_errors()
    while isinstance(e, InstantiationException) and e.__cause__ is not None:
        e = e.__cause__
    return e if isinstance(e, errors) else None


@contextlib.contextmanager
def reported(task: str) -> Iterator[None]:
    """Turns a refusal of the project's own into one line on stderr, ``<task>: error: <message>``, and exit code 2
    (``SystemExit``); any other exception goes on (Hydra prints its traceback)."""
    try:
        yield
    except Exception as e:
        refusal = _refusal(e)
        if refusal is None:
            raise
        print(f"{task}: error: {' '.join(str(refusal).split())}", file=sys.stderr)
        raise SystemExit(2) from None


def job_config(config: DictConfig, output_dir: str | Path) -> DictConfig:
    """The task config that Hydra's ``run_job`` will give a job in ``output_dir`` (``hydra`` removed, its
    ``${hydra:...}`` values resolving), composed from the run's ``config`` before the job starts."""
    from hydra.core.hydra_config import HydraConfig

    config = copy.deepcopy(config)
    with read_write(config.hydra.runtime), open_dict(config.hydra.runtime):
        config.hydra.runtime.output_dir = os.path.abspath(output_dir)
    HydraConfig.instance().set_config(config)
    task = copy.deepcopy(config)
    with read_write(task), open_dict(task):
        del task["hydra"]
    return task


class RunFolderGuard(Callback):
    """The Hydra callback of every app: before Hydra makes the run folder and writes its files there, it records
    what the folder holds (``viden.runfolder``: a failed run then removes only what it made) and, in a single
    run, runs ``check`` on the job's config, refusing the run in one line (exit code 2) before anything is
    written.

    Args:
        check: ``check(cfg)`` raises when the task would refuse this run folder (``conf/train.yaml``:
            ``viden.training.train.check_run_folder``); None = no check.
        task: the name its refusals are printed with.
    """

    def __init__(self, check: Callable[[DictConfig], None] | None = None, task: str = "viden") -> None:
        self.check, self.task = check, task

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        from viden.runfolder import record_before

        folder = str(OmegaConf.select(config, "hydra.run.dir"))
        record_before(folder)
        if self.check is not None:
            with reported(self.task):
                self.check(job_config(config, folder))

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        from viden.runfolder import record_sweep_before

        record_sweep_before(str(OmegaConf.select(config, "hydra.sweep.dir")))


def _run(config_name: str, body: Callable[[DictConfig], Any]) -> None:
    """Runs ``body`` as the Hydra app of ``conf/<config_name>.yaml`` on the command line's overrides."""
    hydra.main(version_base="1.3", config_path=str(conf_dir()), config_name=config_name)(body)()


def train_app(cfg: DictConfig) -> float | None:
    """The body of ``train.py`` / ``viden-train``: ``viden.training.train.train``; returns the metric a Hydra
    sweeper optimises (``optimized_metric``, default ``val/ade``)."""
    from viden.training.train import train

    with reported("train"):
        metrics, _ = train(cfg)
    value = metrics.get(cfg.get("optimized_metric", "val/ade"))
    return float(value) if value is not None else None  # for Hydra sweepers that optimise a metric


def eval_app(cfg: DictConfig) -> None:
    """The body of ``eval.py`` / ``viden-eval``: ``viden.evaluation.run.evaluate``."""
    from viden.evaluation.run import evaluate

    with reported("eval"):
        evaluate(cfg)


def deploy_app(cfg: DictConfig) -> None:
    """The body of ``deploy.py`` / ``viden-deploy``: ``viden.deploy.export.deploy``."""
    from viden.deploy.export import deploy

    with reported("deploy"):
        deploy(cfg)


def replay_app(cfg: DictConfig) -> None:
    """The body of ``deploy.py replay`` / ``viden-replay``: ``viden.deploy.replay.replay``."""
    from viden.deploy.replay import replay

    with reported("replay"):
        replay(cfg)


def train_main() -> None:
    """``viden-train [overrides]``: ``python train.py`` (``conf/train.yaml``, ``viden.training.train.train``)."""
    _run("train", train_app)


def eval_main() -> None:
    """``viden-eval [overrides]``: ``python eval.py`` (``conf/eval.yaml``, ``viden.evaluation.run.evaluate``)."""
    _run("eval", eval_app)


def deploy_main() -> None:
    """``viden-deploy [overrides]``: ``python deploy.py`` (``conf/deploy.yaml``, ``viden.deploy.export.deploy``);
    ``viden-deploy replay [overrides]`` is :func:`replay_main`, as ``python deploy.py replay`` is."""
    if len(sys.argv) > 1 and sys.argv[1] == "replay":
        sys.argv.pop(1)
        replay_main()
    else:
        _run("deploy", deploy_app)


def replay_main() -> None:
    """``viden-replay [overrides]``: ``python deploy.py replay`` (``conf/replay.yaml``, ``viden.deploy.replay``)."""
    _run("replay", replay_app)
