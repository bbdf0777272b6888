"""What the closed loop drives: a ``PolicyRunner`` per checkpoint (or a reference policy by name), and row labels.

With ``backend=onnx`` (or ``openvino``, which runs the same artifact's ONNX graphs converted to OpenVINO IR) a
checkpoint runs as its exported artifact. :func:`cached_export` keeps those in a cache
folder, one per (checkpoint file's sha256, runner options, robot, artifact format), so that evaluating the same
checkpoint again exports nothing; an already exported folder runs as it is (:func:`artifact_row`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import yaml

from viden.evaluation.reference import is_reference, reference_policy

log = logging.getLogger(__name__)

# The simulator is not wall-clock bound: a step slower than the runner's real-time limit (a busy CPU)
# must not count as a stop, so evaluation lifts that limit. Every other safety check stays.
SIM_SETTINGS = {"timeout_ms": 1e9}


BACKENDS = ("eager", "onnx", "openvino")


def load_runner(
    checkpoint: str,
    robot,
    artifact: str | Path | None = None,
    options: dict[str, Any] | None = None,
    backend: str = "onnx",
    precision: str = "fp32",
):
    """The deploy runner of ``checkpoint`` for ``robot`` (a ``RobotSpec``), or a reference policy.

    Args:
        checkpoint: a checkpoint path, or a reference policy's name (``viden.evaluation.reference.REFERENCES``).
        robot: the robot it drives (sets beta).
        artifact: an artifact folder exported by :func:`export_for_eval` to run with ``backend`` (one thread),
            or None for the eager PyTorch runner of the checkpoint (ViDEN's caching backend, or the
            observation backend of a policy with only ``predict``: the regression baselines).
        options: ``RunnerSettings`` overrides of the eager runner (``conf/runner``: candidates, selection,
            monitor); an artifact was exported with them (:func:`export_for_eval`). A reference policy's are its
            own parameters (:func:`~viden.evaluation.reference.reference_policy`).
        backend: what runs an artifact: "onnx" or "openvino".
        precision: OpenVINO's, "fp32" or "bf16" (``viden.deploy.openvino_backend``).

    Returns:
        An object with ``settings``, ``reset()`` and ``step(depth, stamp, target=, odom=, noise=)``.
    """
    if is_reference(checkpoint):
        return reference_policy(str(checkpoint), robot, options)
    from viden.deploy.runner import PolicyRunner

    if artifact is not None:
        return PolicyRunner.from_artifact(artifact, backend, threads=1, settings=SIM_SETTINGS, precision=precision)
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


def export_key(checkpoint: str, robot, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """What an evaluation export of ``checkpoint`` depends on: the file's sha256, the runner ``options``, the robot's
    spec, the simulator's settings, the artifact format, the ONNX opset and viden's version.

    Returns:
        {"key": 20 hex digits (of the sha256 of the rest as sorted JSON), "checkpoint_sha256", "options",
        "robot", "sim", "format", "opset", "version"}.
    """
    from viden import __version__
    from viden.deploy.artifact import FORMAT, sha256
    from viden.deploy.export import OPSET

    spec = {
        "checkpoint_sha256": sha256(checkpoint),
        "options": options or {},
        "robot": asdict(robot) if is_dataclass(robot) else dict(vars(robot)),
        "sim": SIM_SETTINGS,
        "format": FORMAT,
        "opset": OPSET,
        "version": __version__,
    }
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()
    return {"key": digest[:20], **spec}


def cached_export(checkpoint: str, robot, cache: str | Path, options: dict[str, Any] | None = None) -> Path | None:
    """:func:`export_for_eval` through a cache: ``<cache>/<key>`` (:func:`export_key`), exported only when missing.

    A cached folder is reused when its ``runner.yaml`` and checksums read back
    (``viden.deploy.artifact.read_manifest``), else exported again. An export is written beside the cache's
    entry and renamed into place, so that sweep jobs exporting the same checkpoint at once never see a half
    written folder. Each entry holds ``cache_key.json`` (what it was exported from).

    Returns:
        The artifact folder, or None where :func:`export_for_eval` gives None (a reference policy, a policy
        without the split API).
    """
    if is_reference(checkpoint):
        return None
    from viden.deploy.artifact import RUNNER_YAML, read_manifest

    spec = export_key(checkpoint, robot, options)
    cache = Path(cache)
    folder = cache / spec["key"]
    if (folder / RUNNER_YAML).is_file():
        try:
            read_manifest(folder)
        except (OSError, ValueError) as e:
            log.warning("%s: cached artifact unusable (%s); exporting it again", folder, e)
            shutil.rmtree(folder, ignore_errors=True)
        else:
            log.info(
                "%s: reusing its ONNX export %s (same checkpoint sha256, runner options and robot)", checkpoint, folder
            )
            return folder
    tmp = cache / f".{spec['key']}.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        if export_for_eval(checkpoint, robot, tmp, options) is None:
            return None
        (tmp / "cache_key.json").write_text(json.dumps({"checkpoint": str(checkpoint), **spec}, indent=1, default=str))
        try:
            tmp.rename(folder)
        except OSError:  # another job renamed the same export into place first
            if not (folder / RUNNER_YAML).is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder


ROBOT_FIELDS = ("max_lin", "max_ang", "holonomic", "radius", "camera_height", "camera_pitch")


def artifact_row(folder: str | Path, robot) -> tuple[str, dict[str, Any]]:
    """The row of an already exported artifact folder (``eval.py artifact=<folder>``): (name, runner options).

    The name is the folder's; the options are the ones it was exported with (candidates, selection, monitor).

    Raises:
        FileNotFoundError, ValueError: not a readable artifact (``viden.deploy.artifact.read_manifest``).
        ValueError: it was exported for another robot than ``robot`` (its beta and limits are that robot's),
            naming the fields that differ.
    """
    from viden.deploy.artifact import read_manifest

    folder = Path(folder)
    s = read_manifest(folder)["settings"]
    differ = [f"{k} {s.get(k)!r} (robot={robot.name}: {getattr(robot, k)!r})" for k in ROBOT_FIELDS
              if s.get(k) != getattr(robot, k)]  # fmt: skip
    if s.get("robot") != robot.name or differ:
        raise ValueError(
            f"{folder}: exported for robot {s.get('robot')!r}, the evaluation drives {robot.name!r}"
            + (f" ({', '.join(differ)})" if differ else "")
            + f": pass robot={s.get('robot')}, or export the checkpoint for this robot "
            f"(deploy.py checkpoint=<ckpt> robot={robot.name})"
        )
    return folder.name, {k: s[k] for k in ("candidates", "selection", "monitor") if k in s}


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
