"""Export a policy into a self-contained artifact folder, and ``deploy.py``'s entry point.

The encoder graph is exported for one frame (1, 1, 1, H, W); the planner graph for one observation and a batch of
``RunnerSettings.candidates`` noise samples (1, the paper's, unless candidate selection is on) with the DDIM
loop unrolled over its fixed timesteps. ONNX uses torch's dynamo exporter (onnxscript); the
TorchScript-based ONNX exporter mis-converts the transformer's key-padding mask, so it is not used.
TorchScript graphs come from ``torch.jit.trace`` of the same modules. The transformer's fused "fast path"
kernel cannot be exported and is switched off while exporting. OpenVINO runs the ONNX graphs: the ``openvino``
format converts them to its IR now (:func:`viden.deploy.artifact.ir_graphs`), which its first load does otherwise.

Only policies with ViDEN's split API (``encode_frames`` / ``condition`` / ``sample``: ViDEN and its variants)
export; the regression baselines raise :class:`NotExportableError` and run eagerly
(``PolicyRunner.from_checkpoint``; ``eval.py backend=onnx`` falls back to eager for them).
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from torch import nn

from viden.deploy.artifact import FORMAT, RUNNER_YAML, ArtifactError, ir_graphs, manifest_digest, sha256
from viden.deploy.backends import ENCODER_INPUTS, ENCODER_OUTPUTS, PLANNER_INPUTS, PLANNER_OUTPUTS, memory_input_names
from viden.deploy.graphs import FrameEncoder, Planner, onnx_friendly
from viden.deploy.settings import RunnerSettings
from viden.runfolder import holds_only_hydra_files, removes_empty_run_on_failure

log = logging.getLogger(__name__)

OPSET = 18


class NotExportableError(ValueError):
    """The policy has no split API, so it has no encoder + planner artifact (it runs eagerly)."""


def exportable(policy: nn.Module) -> bool:
    """Whether ``policy`` has ViDEN's split API, which the artifact's encoder and planner graphs wrap."""
    return all(hasattr(policy, name) for name in ("encode_frames", "condition", "sample"))


def check_exportable(policy: nn.Module) -> None:
    """Raises :class:`NotExportableError` naming the policy's class when it cannot be exported."""
    if not exportable(policy):
        cls = type(policy)
        raise NotExportableError(
            f"export: {cls.__module__}.{cls.__qualname__} has no split encode_frames/condition/sample API, so it "
            "cannot be exported as the encoder + planner artifact; it runs eagerly through its predict() "
            "(PolicyRunner.from_checkpoint / from_policy, eval.py backend=eager; eval.py backend=onnx falls back "
            "to eager for it)"
        )


@contextlib.contextmanager
def _quiet_exporter():
    """The ONNX exporter's libraries log every pass at INFO (900 lines per artifact under Hydra's logging)."""
    loggers = [logging.getLogger(name) for name in ("onnx_ir", "onnxscript", "torch.onnx")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(max(lg.getEffectiveLevel(), logging.WARNING))
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


@contextlib.contextmanager
def _no_fastpath():
    previous = torch.backends.mha.get_fastpath_enabled()
    torch.backends.mha.set_fastpath_enabled(False)
    try:
        yield
    finally:
        torch.backends.mha.set_fastpath_enabled(previous)


def example_inputs(policy: nn.Module, settings: RunnerSettings) -> tuple[tuple, tuple]:
    """Example (encoder, planner) inputs with the artifact's shapes: encoder batch 1; planner observation batch 1
    and noise batch K (``settings.candidates``)."""
    h, w = settings.image_size
    d = policy.config.token_dim
    k = settings.candidates
    g = torch.Generator().manual_seed(0)
    enc = (torch.rand(1, 1, 1, h, w, generator=g), torch.randn(1, 1, 2, generator=g), torch.ones(1, 1))
    plan = (
        torch.randn(1, settings.context + 1, d, generator=g),
        torch.randn(1, 2, generator=g),
        torch.zeros(1),
        torch.randn(1, d, generator=g),
        torch.randn(1, 2, generator=g),
        torch.ones(1),
        torch.ones(1),
        torch.randn(k, settings.horizon, 4, generator=g),
        torch.tensor([settings.beta]),
    )
    spec = getattr(policy.config, "memory_inputs", None)
    memory = {
        "scan_raster": lambda: (torch.rand(1, 1, *spec.grid.shape, generator=g) > 0.9).float(),
        "search": lambda: torch.randn(1, 2, generator=g),
        "search_valid": lambda: torch.ones(1),
    }
    plan += tuple(memory[name]() for name in memory_input_names(spec))  # ViDEN-M's inputs, after beta
    return enc, plan  # the observation once (batch 1), the noise for each of the K candidates


def _shapes(names: tuple[str, ...], tensors: tuple) -> dict[str, list[int]]:
    return {n: list(t.shape) for n, t in zip(names, tensors)}


def export_artifact(
    policy: nn.Module,
    settings: RunnerSettings,
    out: str | Path,
    formats: tuple[str, ...] = ("onnx", "torchscript"),
    optimize: bool = True,
    trained_on: dict[str, Any] | None = None,
    source: dict[str, Any] | None = None,
) -> Path:
    """Writes the artifact of ``policy`` for ``settings`` into ``out`` (created) and returns the folder.

    Args:
        policy: a ViDEN policy (``encode_frames`` / ``condition`` / ``sample``, owns ``normalizer``).
        settings: deployment settings, saved as ``runner.yaml``.
        out: folder.
        formats: "onnx", "torchscript" and / or "openvino" (the ONNX graphs converted to OpenVINO IR and
            cached in ``out``; needs "onnx").
        optimize: run onnxscript's graph optimiser on the ONNX graphs (about 10 % faster in ONNX Runtime
            on the paper-size planner; doubles the export time).
        trained_on: what the policy was trained on (the checkpoint's ``config["trained_on"]``,
            ``viden.training.record``), saved in ``runner.yaml``; None = unknown (a checkpoint that predates it).
        source: what the policy was exported from (``{"checkpoint": file name, "sha256": ...}``, as
            :func:`deploy` gives it), saved in ``runner.yaml``; None = not a file (a policy in memory).

    Raises:
        NotExportableError: ``policy`` has no split API (a regression baseline); nothing is written.
    """
    check_exportable(policy)
    unknown = sorted(set(formats) - {"onnx", "torchscript", "openvino"})
    if unknown or ("openvino" in formats and "onnx" not in formats):
        raise ValueError(
            f"export: formats={list(formats)}: expected some of onnx, torchscript, openvino (openvino converts the "
            "ONNX graphs, so it needs onnx)"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    policy = policy.eval()
    encoder, planner = FrameEncoder(policy).eval(), Planner(policy, settings.num_steps).eval()
    enc_in, plan_in = example_inputs(policy, settings)
    planner_names = PLANNER_INPUTS + memory_input_names(getattr(policy.config, "memory_inputs", None))
    graphs: dict[str, dict[str, Any]] = {}
    with _no_fastpath(), _quiet_exporter(), torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if "onnx" in formats:
            friendly = onnx_friendly(policy)  # a deep copy: only when ONNX is exported
            onnx_graphs = FrameEncoder(friendly).eval(), Planner(friendly, settings.num_steps).eval()
            for name, module, args, ins, outs in (
                ("encoder", onnx_graphs[0], enc_in, ENCODER_INPUTS, ENCODER_OUTPUTS),
                ("planner", onnx_graphs[1], plan_in, planner_names, PLANNER_OUTPUTS),
            ):
                torch.onnx.export(
                    module, args, str(out / f"{name}.onnx"), input_names=list(ins), output_names=list(outs),
                    opset_version=OPSET, dynamo=True, external_data=False, optimize=optimize, verbose=False,
                )  # fmt: skip
            graphs["onnx"] = {"encoder": "encoder.onnx", "planner": "planner.onnx", "opset": OPSET}
        if "torchscript" in formats:
            torch.jit.trace(encoder, enc_in, check_trace=False).save(str(out / "encoder.pt"))
            torch.jit.trace(planner, plan_in, check_trace=False).save(str(out / "planner.pt"))
            graphs["torchscript"] = {"encoder": "encoder.pt", "planner": "planner.pt"}
    files = [f for g in graphs.values() for k, f in g.items() if k in ("encoder", "planner")]
    norm = policy.normalizer
    manifest = {
        "format": FORMAT,
        "settings": settings.to_dict(),
        "trained_on": trained_on,
        "source": source,
        "normalizer": {
            "beta_min": norm.beta_min.tolist(),
            "beta_max": norm.beta_max.tolist(),
            "speed": float(norm.speed),
        },
        "token_dim": int(policy.config.token_dim),
        "graphs": graphs,
        "inputs": {"encoder": _shapes(ENCODER_INPUTS, enc_in), "planner": _shapes(planner_names, plan_in)},
        "outputs": {
            "encoder": {k: [1, 1, int(policy.config.token_dim)] for k in ENCODER_OUTPUTS},
            "planner": {
                "action": [settings.candidates, settings.horizon, 4],
                "waypoints": [settings.candidates, settings.horizon, 3],
            },
        },
        "checksums": {f: sha256(out / f) for f in files},
    }
    manifest["sha256"] = manifest_digest(yaml.safe_load(yaml.safe_dump(manifest)))  # of what a reader will load
    (out / RUNNER_YAML).write_text(yaml.safe_dump(manifest, sort_keys=False))
    if "openvino" in formats:
        ir_graphs(out, {"encoder": "encoder.onnx", "planner": "planner.onnx"})
    log.info("wrote the %s artifact to %s", "+".join(formats), out)
    return out


def latency_stats(samples_ms: list[float]) -> dict[str, float]:
    """p50 / p95 / p99 / mean (ms) of latencies."""
    a = np.asarray(samples_ms, dtype=np.float64)
    return {
        "p50_ms": float(np.percentile(a, 50)),
        "p95_ms": float(np.percentile(a, 95)),
        "p99_ms": float(np.percentile(a, 99)),
        "mean_ms": float(a.mean()),
    }


def bench_runner(runner, steps: int = 50, warmup: int = 5, seed: int = 0, raw: bool = False, period_s: float = 0.0):
    """Latency of ``runner.step`` on random 10 Hz frames with a visible target: ms percentiles
    (:func:`latency_stats`), or with ``raw`` the list of per-step milliseconds.

    ``period_s`` > 0 starts the steps that often (0.1: as a 10 Hz camera paces a robot's runner, with the
    worker threads asleep and the caches cooled between steps) instead of back to back.
    """
    s = runner.settings
    rng = np.random.default_rng(seed)
    runner.reset()
    lat = []
    for i in range(warmup + steps):
        t0 = time.perf_counter()
        depth = rng.uniform(0.5, s.max_depth, s.image_size).astype(np.float32)
        res = runner.step(depth, i * s.frame_dt, target=np.array([3.0, 0.5]), odom=np.array([0.1 * i, 0.0, 0.0]))
        if i >= warmup:
            lat.append(res.latency_ms)
        if period_s > 0:
            time.sleep(max(0.0, period_s - (time.perf_counter() - t0)))
    return lat if raw else latency_stats(lat)


def check_artifact_out(out: Path, source: dict[str, Any], settings: RunnerSettings, force: bool) -> None:
    """Raises :class:`ArtifactError` unless an export may write into ``out``.

    ``out`` may be written when it does not exist, is empty or holds only Hydra's files (the run folder), when
    it holds the same export (a ``runner.yaml`` of the same checkpoint, by sha256, with the same settings: the
    export is written again), or with ``force``. Anything else (another artifact, files of the user's) is
    refused before any work, so that ``deploy.py out=<folder>`` never overwrites what another export or the
    user put there.
    """
    if out.exists() and not out.is_dir():
        raise ArtifactError(f"out={out}: is a file, expected a folder to write the artifact into")
    if not out.is_dir() or holds_only_hydra_files(out) or force:
        return
    try:
        found = yaml.safe_load((out / RUNNER_YAML).read_text()) if (out / RUNNER_YAML).is_file() else None
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        found = None
    if isinstance(found, dict):
        theirs = found.get("source") if isinstance(found.get("source"), dict) else {}
        same = theirs.get("sha256") == source["sha256"]
        if same and found.get("settings") == yaml.safe_load(yaml.safe_dump(settings.to_dict())):
            return
        what = (
            f"the artifact of another checkpoint ({theirs.get('checkpoint', 'unknown')})"
            if not same
            else "an artifact of this checkpoint with other settings"
        )
    else:
        shown = sorted(p.name for p in out.iterdir())
        what = f"files that are not this export's ({', '.join(shown[:5])}{', ...' if len(shown) > 5 else ''})"
    raise ArtifactError(
        f"out={out}: holds {what}, which the export would overwrite; refused (give another out=, or force=true to "
        "write over it)"
    )


@removes_empty_run_on_failure
def deploy(cfg) -> Path:
    """``deploy.py``: export ``cfg.checkpoint`` for ``cfg.robot`` into ``cfg.out`` (default the run folder).

    An ``out`` that holds anything but Hydra's files or the same export is refused unless ``cfg.force``
    (:func:`check_artifact_out`).

    With ``cfg.bench`` the exported runners (ONNX, TorchScript, OpenVINO fp32 and bf16, as exported) and the
    eager policy are timed and the figures printed as JSON.
    """
    from hydra.utils import instantiate

    from viden.deploy.runner import PolicyRunner
    from viden.deploy.settings import runner_overrides, settings_from_config
    from viden.models.io import load_policy

    robot = instantiate(cfg.robot)
    policy, config = load_policy(cfg.checkpoint, ema=bool(cfg.get("ema", True)))
    overrides = runner_overrides(cfg.get("runner"))
    settings = settings_from_config(config, policy.config, robot, **overrides)
    out = Path(cfg.get("out") or cfg.paths.output_dir)
    formats = tuple(cfg.get("formats", ("onnx", "torchscript")))
    source = {"checkpoint": Path(cfg.checkpoint).name, "sha256": sha256(cfg.checkpoint)}
    check_artifact_out(out, source, settings, bool(cfg.get("force", False)))
    export_artifact(policy, settings, out, formats, trained_on=config.get("trained_on"), source=source)
    if cfg.get("bench", False):
        threads = int(cfg.get("threads", 2))
        torch.set_num_threads(threads)
        no_timeout = {"timeout_ms": 1e9}  # measure, do not stop
        figures = {}
        spin, cpus = bool(cfg.get("spin", True)), cfg.get("cpus") or None

        def exported(backend: str, **kwargs):
            return lambda: PolicyRunner.from_artifact(out, backend, threads, settings=no_timeout, **kwargs)

        runners = {  # ONNX last: with ``cpus`` it pins the calling thread
            "torchscript": ("torchscript", exported("torchscript")),
            "eager": (None, lambda: PolicyRunner.from_policy(policy, replace(settings, **no_timeout))),
            "openvino": ("openvino", exported("openvino")),
            "openvino_bf16": ("openvino", exported("openvino", precision="bf16")),
            "onnx": ("onnx", exported("onnx", spin=spin, cpus=cpus)),
        }
        for name, (fmt, make) in runners.items():
            if fmt is not None and fmt not in formats:
                continue
            runner = make()
            figures.update({f"{name}_{k}": v for k, v in bench_runner(runner).items()})
        print(json.dumps(figures, indent=2))  # CLI output for people
    print(f"artifact: {out}")
    return out
