"""What the closed loop drives: a ``PolicyRunner`` per checkpoint (or a reference policy by name), and row labels."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import yaml

from viden.evaluation.reference import is_reference, reference_policy

log = logging.getLogger(__name__)

# The simulator is not wall-clock bound: a step slower than the runner's real-time limit (a busy CPU)
# must not count as a stop, so evaluation lifts that limit. Every other safety check stays.
SIM_SETTINGS = {"timeout_ms": 1e9}


BACKENDS = ("eager", "onnx")


def load_runner(checkpoint: str, robot, artifact: str | Path | None = None, options: dict[str, Any] | None = None):
    """The deploy runner of ``checkpoint`` for ``robot`` (a ``RobotSpec``), or a reference policy.

    Args:
        checkpoint: a checkpoint path, or a reference policy's name (``viden.evaluation.reference.REFERENCES``).
        robot: the robot it drives (sets beta).
        artifact: an artifact folder exported by :func:`export_for_eval` to run with ONNX Runtime (one
            thread), or None for the eager PyTorch runner of the checkpoint (ViDEN's caching backend, or the
            observation backend of a policy with only ``predict``: the regression baselines).
        options: ``RunnerSettings`` overrides of the eager runner (``conf/runner``: candidates, selection,
            monitor); an artifact was exported with them (:func:`export_for_eval`). Reference policies ignore them.

    Returns:
        An object with ``settings``, ``reset()`` and ``step(depth, stamp, target=, odom=, noise=)``.
    """
    if is_reference(checkpoint):
        return reference_policy(str(checkpoint), robot)
    from viden.deploy.runner import PolicyRunner

    if artifact is not None:
        return PolicyRunner.from_artifact(artifact, "onnx", threads=1)
    return PolicyRunner.from_checkpoint(checkpoint, robot=robot, settings={**(options or {}), **SIM_SETTINGS})


def export_for_eval(checkpoint: str, robot, folder: str | Path, options: dict[str, Any] | None = None) -> Path | None:
    """Exports ``checkpoint`` for ``robot`` as an ONNX artifact (what ``deploy.py`` ships) into ``folder``, with the
    runner ``options`` (``RunnerSettings`` overrides: candidates, selection, monitor).

    The exported runner matches the eager one to about 1e-4 (the deploy tests) and runs several times
    faster on a CPU. Returns None for a reference policy, and for a policy that cannot be exported (no split
    API: the regression baselines), which then runs eagerly (logged).
    """
    if is_reference(checkpoint):
        return None
    from viden.deploy.export import export_artifact, exportable
    from viden.deploy.settings import settings_from_config
    from viden.models.io import load_policy

    policy, config = load_policy(checkpoint)
    if not exportable(policy):
        log.info(
            "%s: %s has no exportable split API; it runs eagerly (PyTorch) in the closed loop",
            checkpoint,
            type(policy).__name__,
        )
        return None
    settings = settings_from_config(config, policy.config, robot, **{**(options or {}), **SIM_SETTINGS})
    log.info("exporting %s to %s (ONNX) for the closed loop", checkpoint, folder)
    return export_artifact(policy, settings, folder, formats=("onnx",), trained_on=config.get("trained_on"))


def checkpoint_config(checkpoint: str) -> dict[str, Any]:
    """The run config stored in a checkpoint (``{}`` for a reference policy or when unknown).

    Raises ``viden.models.io.CheckpointError`` naming the file when it is not a usable viden checkpoint.
    """
    if is_reference(checkpoint):
        return {}
    from viden.models.io import read_checkpoint

    _, meta = read_checkpoint(checkpoint)
    return {"config": meta.get("config") or {}, "model_cfg": meta["model_cfg"]}


def check_runnable(checkpoint: str, meta: dict[str, Any]) -> None:
    """Raises a clear error, before any trial runs, when the deploy runner cannot drive the checkpoint's policy.

    The runner drives ViDEN's split ``encode_frames`` / ``condition`` / ``sample`` API (cached tokens) and any
    policy with the plain ``predict(obs)`` API (the regression baselines, from the assembled observation).
    Only the policy classes of ``viden.trusted.POLICIES`` are imported to look (anything else is refused).
    """
    if is_reference(checkpoint):
        return
    from hydra.utils import get_class

    from viden.trusted import POLICIES, check_config

    model_cfg = meta.get("model_cfg") or {}
    check_config(model_cfg, POLICIES, checkpoint, "viden.model_cfg")
    target = model_cfg.get("_target_")
    if target and not any(hasattr(get_class(target), name) for name in ("encode_frames", "predict")):
        raise ValueError(
            f"{checkpoint}: the deploy runner drives policies with the split encode_frames/condition/sample API "
            f"or the plain predict(obs) API; {target} has neither, so it cannot be evaluated closed loop"
        )


def _hydra_choice(checkpoint: Path, group: str) -> str | None:
    """The Hydra choice of ``group`` of the run that wrote ``<run>/checkpoints/<ckpt>``, if recorded."""
    for run in (checkpoint.parent.parent, checkpoint.parent):
        f = run / ".hydra" / "hydra.yaml"
        if f.is_file():
            choice = (yaml.safe_load(f.read_text()) or {}).get("hydra", {}).get("runtime", {}).get("choices", {})
            return choice.get(group)
    return None


def model_name(checkpoint: str, meta: dict[str, Any] | None = None) -> str:
    """A checkpoint's model name: ``model_name`` or ``model.name`` of its run config, else the run's Hydra
    ``model=`` choice (``<run>/.hydra/hydra.yaml``), else the policy class name (lower case), else the file stem."""
    if is_reference(checkpoint):
        return str(checkpoint)
    meta = checkpoint_config(checkpoint) if meta is None else meta
    config = meta.get("config") or {}
    if config.get("model_name"):
        return str(config["model_name"])
    model = config.get("model") or {}
    if isinstance(model, dict) and model.get("name"):
        return str(model["name"])
    choice = _hydra_choice(Path(checkpoint), "model")
    if choice:
        return str(choice)
    target = (meta.get("model_cfg") or {}).get("_target_")
    return str(target).rsplit(".", 1)[-1].lower() if target else Path(checkpoint).stem


def row_labels(checkpoints: list[str], names: list[str]) -> list[str]:
    """Row labels: the model names, disambiguated by run folder (then by index) where they repeat."""
    labels = list(names)
    for name in set(names):
        idx = [i for i, n in enumerate(names) if n == name]
        if len(idx) < 2:
            continue
        for i in idx:
            p = Path(checkpoints[i])
            run = p.parent.parent if p.parent.name == "checkpoints" else p.parent
            labels[i] = f"{name} ({run.name or p.stem})"
        if len({labels[i] for i in idx}) < len(idx):
            for k, i in enumerate(idx):
                labels[i] = f"{name} ({k + 1})"
    return labels
