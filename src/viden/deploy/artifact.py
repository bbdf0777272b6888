"""The exported artifact folder: ``runner.yaml`` plus the graphs, read without torch or training code.

Layout (written by :func:`viden.deploy.export.export_artifact`)::

    runner.yaml      format, settings (RunnerSettings), trained_on (what the policy was trained on: demo files'
                     names and sha256, frame rate, camera, context spacing, viden's version and git commit;
                     ``viden.training.record``; null when the checkpoint predates it), source (the checkpoint's
                     file name and sha256), normaliser values, graph files, input and output names and shapes,
                     opset, sha256 checksums of the graph files, and ``sha256``: the checksum of runner.yaml's
                     own content (:func:`manifest_digest`), so that an edited setting is refused like a
                     changed graph
    encoder.onnx     per-frame encoder          planner.onnx   condition + DDIM + normaliser
    encoder.pt       the same as TorchScript    planner.pt
    encoder.xml/.bin the ONNX graphs as OpenVINO IR, with their record openvino.yaml: converted at export
    planner.xml/.bin (formats with openvino) or at the first OpenVINO load (:func:`ir_graphs`)

The OpenVINO IR is a cache of the ONNX graphs: ``openvino.convert_model`` converts them and ``save_model``
writes them with float32 weights (it halves them to float16 by default). The converter's passes halve the
planner's nodes, so its IR reads in about half the time of the ONNX file (``Core.read_model`` of the ONNX file
compiles to the same outputs, to the bit, and the same speed). The record ``openvino.yaml`` holds the OpenVINO
version and the sha256 of the ONNX graphs the IR came from and of every IR file. IR is reused when its record
matches (the same ONNX graphs, the same OpenVINO version, intact files) and converted again otherwise. Every
file is written under a temporary name and renamed into place, the record last, so that runners loading one
folder at once never read half a file; a folder that cannot be written (a read-only install) is converted in
memory at each load instead (logged).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any

import yaml

from viden.deploy.openvino_backend import import_openvino
from viden.deploy.settings import RunnerSettings

log = logging.getLogger(__name__)

FORMAT = 4  # 2: the encoder also returns depth features; the planner takes memory_features. 3: the planner takes
# the observation at batch 1 and the noise at batch K (conditions once for the K candidates). 4: runner.yaml carries
# the checksum of its own content and the checkpoint it was exported from
RUNNER_YAML = "runner.yaml"
IR_RECORD = "openvino.yaml"
BACKENDS = ("onnx", "openvino", "torchscript")
"""What runs an artifact; OpenVINO runs the ONNX graphs (converted to its IR)."""


class ArtifactError(ValueError):
    """An artifact folder cannot be used or written as asked; the message names the folder or file and the field."""


def sha256(path: str | Path) -> str:
    """Hex sha256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


MAX_MANIFEST_BYTES = 1 << 20  # runner.yaml is a few KiB


def manifest_digest(manifest: dict[str, Any]) -> str:
    """The sha256 of a manifest's content without its own ``sha256`` field (canonical JSON: sorted keys)."""
    body = {k: v for k, v in manifest.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """``runner.yaml`` of an artifact folder, with its format, its own checksum and the graphs' checksums verified.

    Raises:
        FileNotFoundError: the folder has no ``runner.yaml``, or a graph it lists is missing.
        ArtifactError: naming ``runner.yaml`` and what is wrong: not YAML, too large, another format, content
            that does not match its ``sha256`` (an edited setting), a graph whose checksum does not match.
    """
    folder = Path(folder)
    path = folder / RUNNER_YAML
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: not a viden artifact (no {RUNNER_YAML})")
    size = path.stat().st_size
    if size > MAX_MANIFEST_BYTES:
        raise ArtifactError(f"{path}: {size} bytes, expected a runner.yaml of at most {MAX_MANIFEST_BYTES} bytes")
    try:
        with open(path) as f:  # an open file: PyYAML's marks then name it
            manifest = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise ArtifactError(f"{path}: not a readable runner.yaml ({' '.join(str(e).split())})") from e
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        found = manifest.get("format") if isinstance(manifest, dict) else None
        raise ArtifactError(f"{path}: format is {found!r}, expected {FORMAT} (export the checkpoint again)")
    try:
        digest = manifest_digest(manifest)
    except (TypeError, ValueError) as e:  # a value JSON cannot hold: not written by the export
        raise ArtifactError(f"{path}: content is not plain data ({e})") from e
    if manifest.get("sha256") != digest:
        raise ArtifactError(
            f"{path}: field 'sha256' is {manifest.get('sha256')!r} but the content's checksum is {digest}: the file "
            "was edited or is corrupt (export the checkpoint again to change its settings)"
        )
    checksums = manifest.get("checksums")
    if not isinstance(checksums, dict):
        raise ArtifactError(f"{path}: field 'checksums' is {checksums!r}, expected file -> sha256")
    for name, digest in checksums.items():
        file = folder / str(name)
        if not file.is_file():
            raise FileNotFoundError(f"{path}: lists {name}, which is missing")
        if sha256(file) != digest:
            raise ArtifactError(f"{path}: checksum of {name} does not match (file changed or corrupt)")
    return manifest


def _record_matches(folder: Path, onnx: dict[str, str], version: str) -> bool:
    path = folder / IR_RECORD
    if not path.is_file():
        return False
    try:
        record = yaml.safe_load(path.read_text())
        graphs = record["graphs"]
        if record.get("openvino") != version or sorted(graphs) != sorted(onnx):
            return False
        for name, source in onnx.items():
            entry = graphs[name]
            if entry["onnx"] != source or entry["onnx_sha256"] != sha256(folder / source):
                return False
            if set(entry["files"]) != {f"{name}.xml", f"{name}.bin"}:
                return False
            if any(sha256(folder / file) != digest for file, digest in entry["files"].items()):
                return False
    except (OSError, KeyError, TypeError, AttributeError, yaml.YAMLError):
        return False
    return True


def _write_ir(folder: Path, models: dict[str, Any], onnx: dict[str, str], version: str) -> None:
    """Writes converted graphs as IR and then their record, each file under a temporary name renamed into place."""
    ov = import_openvino()

    tag = f".{os.getpid()}.tmp"
    graphs: dict[str, Any] = {}
    try:
        for name, model in models.items():
            xml, weights = folder / f"{name}.xml", folder / f"{name}.bin"
            tmp = folder / f"{name}{tag}.xml"  # save_model writes the weights beside it, as <name><tag>.bin
            ov.save_model(model, str(tmp), compress_to_fp16=False)
            os.replace(tmp.with_suffix(".bin"), weights)  # the weights first, the graph that reads them after
            os.replace(tmp, xml)
            source = onnx[name]
            files = {xml.name: sha256(xml), weights.name: sha256(weights)}
            graphs[name] = {"onnx": source, "onnx_sha256": sha256(folder / source), "files": files}
        record = folder / f"{Path(IR_RECORD).stem}{tag}.yaml"
        record.write_text(yaml.safe_dump({"openvino": version, "graphs": graphs}, sort_keys=False))
        os.replace(record, folder / IR_RECORD)
    finally:
        for left in folder.glob(f"*{tag}.*"):
            left.unlink(missing_ok=True)


def ir_graphs(folder: str | Path, onnx: dict[str, str]) -> dict[str, Any]:
    """The OpenVINO models of an artifact's ONNX graphs: its cached IR, or converted (and cached) when that is
    missing or stale.

    Args:
        folder: the artifact folder.
        onnx: graph name -> ONNX file in ``folder`` (``{"encoder": "encoder.onnx", "planner": "planner.onnx"}``).

    Returns:
        Graph name -> ``openvino.Model``. A process that converts runs the models it converted, not the files
        it wrote, so that another process writing the same files at the same time cannot mix their halves.
    """
    ov = import_openvino()

    folder = Path(folder)
    version = ov.get_version()
    if _record_matches(folder, onnx, version):
        core = ov.Core()
        return {name: core.read_model(str(folder / f"{name}.xml")) for name in onnx}
    models = {name: ov.convert_model(str(folder / source)) for name, source in onnx.items()}
    try:
        _write_ir(folder, models, onnx, version)
        log.info("%s: converted %s to OpenVINO IR (%s)", folder, ", ".join(onnx.values()), IR_RECORD)
    except OSError as e:
        log.warning("%s: cannot cache OpenVINO IR (%s); converting in memory at every load", folder, e)
    return models


def convert_artifact(folder: str | Path) -> None:
    """Converts an artifact folder's ONNX graphs (as ``runner.yaml`` lists them) to OpenVINO IR in the folder,
    unless its IR is current (:func:`ir_graphs`)."""
    graphs = read_manifest(folder)["graphs"]
    if "onnx" not in graphs:
        raise ValueError(f"{Path(folder) / RUNNER_YAML}: no 'onnx' graphs to convert to OpenVINO; has {sorted(graphs)}")
    ir_graphs(folder, {name: graphs["onnx"][name] for name in ("encoder", "planner")})


def load_artifact(
    folder: str | Path,
    backend: str = "onnx",
    threads: int = 2,
    spin: bool = True,
    settings: dict | None = None,
    cpus: tuple[int, ...] | None = None,
    precision: str = "fp32",
):
    """The backend and settings of an artifact.

    Args:
        folder: the artifact folder.
        backend: "onnx" (onnxruntime + numpy only), "openvino" (openvino + numpy only: the ONNX graphs as
            OpenVINO IR, cached in the folder) or "torchscript" (torch).
        threads: CPU threads (ORT intra-op threads, OpenVINO inference threads, or torch's).
        spin: ORT worker threads busy-wait for work during a run (ORT's default; see
            :func:`viden.deploy.backends.ort_session`); the other backends have no such option.
        settings: overrides of the saved :class:`RunnerSettings` fields (e.g. ``timeout_ms``).
        cpus: ONNX only: pin the runner's threads to these CPUs (see :class:`viden.deploy.backends.OnnxBackend`).
        precision: OpenVINO only: "fp32" (default) or "bf16" (its inference precision hint; see
            :mod:`viden.deploy.openvino_backend`). The other backends run fp32.

    Returns:
        (backend, RunnerSettings).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {list(BACKENDS)}")
    if cpus and backend != "onnx":
        raise ValueError(f"cpus={list(cpus)}: pinning is an ONNX Runtime option; the {backend!r} backend has none")
    if precision != "fp32" and backend != "openvino":
        raise ValueError(
            f"precision={precision!r}: only the 'openvino' backend has a precision option; {backend!r} runs fp32"
        )
    folder = Path(folder)
    manifest = read_manifest(folder)
    source = "onnx" if backend == "openvino" else backend
    graphs = manifest["graphs"].get(source)
    if graphs is None:
        raise ValueError(
            f"{folder / RUNNER_YAML}: no {source!r} graphs for the {backend!r} backend; "
            f"has {sorted(manifest['graphs'])}"
        )
    saved = manifest.get("settings")
    if not isinstance(saved, dict):
        raise ArtifactError(f"{folder / RUNNER_YAML}: field 'settings' is {saved!r}, expected the runner settings")
    try:
        settings = RunnerSettings.from_dict({**saved, **(settings or {})})
    except (TypeError, ValueError) as e:
        raise ArtifactError(f"{folder / RUNNER_YAML}: field 'settings': {e}") from e
    exported = manifest.get("inputs", {}).get("planner", {}).get("noise", [1])[0]
    if settings.candidates != exported:
        raise ValueError(
            f"{folder / RUNNER_YAML}: the planner is exported for {exported} candidate(s), the settings ask for "
            f"{settings.candidates}: export again with runner.candidates={settings.candidates}"
        )
    if backend == "onnx":
        from viden.deploy.backends import OnnxBackend

        return OnnxBackend(folder / graphs["encoder"], folder / graphs["planner"], threads, spin, cpus=cpus), settings
    if backend == "openvino":
        from viden.deploy.openvino_backend import OpenVinoBackend

        ir = ir_graphs(folder, {"encoder": graphs["encoder"], "planner": graphs["planner"]})
        return OpenVinoBackend(ir["encoder"], ir["planner"], threads, precision), settings
    import torch

    from viden.deploy.backends import memory_input_names
    from viden.deploy.torch_backends import TorchBackend

    torch.set_num_threads(threads)
    memory = memory_input_names(settings.memory_inputs)
    return TorchBackend.from_torchscript(folder / graphs["encoder"], folder / graphs["planner"], memory), settings
