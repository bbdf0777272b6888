"""The exported artifact folder: ``runner.yaml`` plus the graphs, read without torch or training code.

Layout (written by :func:`viden.deploy.export.export_artifact`)::

    runner.yaml      format, settings (RunnerSettings), trained_on (what the policy was trained on: demo files'
                     names and sha256, frame rate, camera, context spacing, viden's version and git commit;
                     ``viden.training.record``; null when the checkpoint predates it), normaliser values, graph
                     files, input and output names and shapes, opset, sha256 checksums of the graph files
    encoder.onnx     per-frame encoder          planner.onnx   condition + DDIM + normaliser
    encoder.pt       the same as TorchScript    planner.pt
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import yaml

from viden.deploy.settings import RunnerSettings

FORMAT = 2  # 2: the encoder also returns depth features; the planner takes memory_features
RUNNER_YAML = "runner.yaml"


def sha256(path: str | Path) -> str:
    """Hex sha256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """``runner.yaml`` of an artifact folder, with its format and checksums verified."""
    folder = Path(folder)
    path = folder / RUNNER_YAML
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: not a viden artifact (no {RUNNER_YAML})")
    manifest = yaml.safe_load(path.read_text())
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        found = manifest.get("format") if isinstance(manifest, dict) else None
        raise ValueError(f"{path}: format is {found!r}, expected {FORMAT}")
    for name, digest in manifest.get("checksums", {}).items():
        file = folder / name
        if not file.is_file():
            raise FileNotFoundError(f"{path}: lists {name}, which is missing")
        if sha256(file) != digest:
            raise ValueError(f"{path}: checksum of {name} does not match (file changed or corrupt)")
    return manifest


def load_artifact(
    folder: str | Path,
    backend: str = "onnx",
    threads: int = 2,
    spin: bool = True,
    settings: dict | None = None,
    cpus: tuple[int, ...] | None = None,
):
    """The backend and settings of an artifact.

    Args:
        folder: the artifact folder.
        backend: "onnx" (onnxruntime + numpy only) or "torchscript" (torch).
        threads: CPU threads (ORT intra-op threads, or torch's).
        spin: ORT worker threads busy-wait for work during a run (ORT's default; see
            :func:`viden.deploy.backends.ort_session`).
        settings: overrides of the saved :class:`RunnerSettings` fields (e.g. ``timeout_ms``).
        cpus: ONNX only: pin the runner's threads to these CPUs (see :class:`viden.deploy.backends.OnnxBackend`).

    Returns:
        (backend, RunnerSettings).
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    graphs = manifest["graphs"].get(backend)
    if graphs is None:
        raise ValueError(f"{folder / RUNNER_YAML}: no {backend!r} graphs; has {sorted(manifest['graphs'])}")
    settings = RunnerSettings.from_dict({**manifest["settings"], **(settings or {})})
    exported = manifest.get("inputs", {}).get("planner", {}).get("noise", [1])[0]
    if settings.candidates != exported:
        raise ValueError(
            f"{folder / RUNNER_YAML}: the planner is exported for {exported} candidate(s), the settings ask for "
            f"{settings.candidates}: export again with runner.candidates={settings.candidates}"
        )
    if backend == "onnx":
        from viden.deploy.backends import OnnxBackend

        return OnnxBackend(folder / graphs["encoder"], folder / graphs["planner"], threads, spin, cpus=cpus), settings
    if cpus:
        raise ValueError(f"cpus={list(cpus)}: pinning is an ONNX Runtime option; the {backend!r} backend has none")
    if backend == "torchscript":
        import torch

        from viden.deploy.torch_backends import TorchBackend

        torch.set_num_threads(threads)
        return TorchBackend.from_torchscript(folder / graphs["encoder"], folder / graphs["planner"]), settings
    raise ValueError(f"unknown backend {backend!r}; expected 'onnx' or 'torchscript'")
