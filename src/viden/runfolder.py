"""Run folders: a run that fails before it wrote anything of its own leaves nothing of its own behind, and never
removes what was there before it.

Hydra makes the run folder (``outputs/<task>/<date>/<time>``, or a sweep's job folder) before the job starts and
writes its own files there: ``.hydra/`` (the composed config, the overrides) and the job's ``<name>.log``. A
run that stops on a bad override, a missing file or a refused checkpoint would otherwise leave such a folder
per try, and ``outputs/`` fills with runs that hold nothing. :func:`removes_empty_run_on_failure` wraps the
entry points (``train``, ``evaluate``, ``deploy``, ``replay``): on an exception it cleans the run folder up
(:func:`clean_failed_run`), then re-raises. A folder with anything else of the run's (a checkpoint, a results
file, a CSV log) is kept as it is.

What was in the folder before the run is recorded before Hydra writes there (:func:`record_before`, called by
the apps' Hydra callback ``viden.apps.RunFolderGuard``), so that the clean-up removes only what the run made:
a folder that existed before the run (``hydra.run.dir=<a folder of the user's>``) is never removed; only the
Hydra files that this run added go, and the ones it replaced get their old content back. Without a record (a
job in another process, a library call) a folder is removed only when it holds nothing but the files one Hydra
job writes (``.hydra/{config,hydra,overrides}.yaml`` and ``<job name>.log``).

A run folder also records what made it, so that a sweep killed half-way and started again with the same command
skips what is done (``resume=true``, ``docs/evaluation.md#resumable-sweeps``): :func:`config_key` names a
configuration by a hash, :func:`code_version` names the code (the package version and, in a git checkout, the
commit and whether the tree had changes), and :func:`write_json` writes a record whole or not at all.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from viden import __version__

log = logging.getLogger(__name__)

F = TypeVar("F", bound=Callable[..., Any])


HYDRA_DIR = ".hydra"
HYDRA_FILES = ("config.yaml", "hydra.yaml", "overrides.yaml")  # what one Hydra job writes into .hydra/
MAX_RECORDED_BYTES = 1 << 20  # a .hydra file larger than this is not Hydra's; it is not copied into the record


def holds_only_hydra_files(folder: str | Path, job: str | None = None) -> bool:
    """Whether every file under ``folder`` is Hydra's own (under ``.hydra/``, or a ``*.log`` at its top).

    Args:
        folder: the run folder.
        job: the Hydra job's name: then only ``.hydra/{config,hydra,overrides}.yaml`` and ``<job>.log`` count as
            Hydra's (what one job writes), not any other file in ``.hydra/`` or any other log.
    """
    folder = Path(folder)
    for path in folder.rglob("*"):
        if path.is_dir():
            continue
        rel = path.relative_to(folder)
        if job is None and (rel.parts[0] == HYDRA_DIR or (len(rel.parts) == 1 and rel.suffix == ".log")):
            continue
        if job is not None and (rel.parts in ((HYDRA_DIR, n) for n in HYDRA_FILES) or rel.parts == (f"{job}.log",)):
            continue
        return False
    return True


@dataclass(frozen=True)
class FolderBefore:
    """What a run folder held before a run.

    Attributes:
        existed: whether the folder was there.
        names: the names at its top.
        hydra_names: the names in its ``.hydra/``.
        hydra: ``.hydra/<name>`` -> content, of the files there (those up to :data:`MAX_RECORDED_BYTES`).
    """

    existed: bool
    names: frozenset[str] = frozenset()
    hydra_names: frozenset[str] = frozenset()
    hydra: dict[str, bytes] = field(default_factory=dict)


_BEFORE: dict[str, FolderBefore] = {}  # absolute run folder -> what it held before the run (this process)
_SWEEPS: set[str] = set()  # absolute sweep folders whose job folders were recorded


def _key(folder: str | Path) -> str:
    return os.path.abspath(folder)  # as Hydra names runtime.output_dir


def _state(folder: Path) -> FolderBefore:
    if not folder.is_dir():
        return FolderBefore(existed=False)
    names, hydra = set(), {}
    if (folder / HYDRA_DIR).is_dir():
        for p in (folder / HYDRA_DIR).iterdir():
            names.add(p.name)
            if p.is_file() and not p.is_symlink() and p.stat().st_size <= MAX_RECORDED_BYTES:
                hydra[p.name] = p.read_bytes()
    return FolderBefore(True, frozenset(p.name for p in folder.iterdir()), frozenset(names), hydra)


def record_before(folder: str | Path) -> None:
    """Records what a run folder holds before Hydra writes there (before a single run)."""
    _BEFORE[_key(folder)] = _state(Path(folder))


def record_sweep_before(sweep: str | Path) -> None:
    """Records what a sweep folder's job folders hold before the sweep's jobs start: a job folder that is not
    there now is made by its job."""
    sweep = Path(sweep)
    _SWEEPS.add(_key(sweep))
    if sweep.is_dir():
        for child in sweep.iterdir():
            if child.is_dir():
                record_before(child)


def folder_before(folder: str | Path) -> FolderBefore | None:
    """What ``folder`` held before this process's run, or None when it was not recorded."""
    key = _key(folder)
    if key in _BEFORE:
        return _BEFORE[key]
    return FolderBefore(existed=False) if os.path.dirname(key) in _SWEEPS else None


def run_folder() -> Path | None:
    """The current Hydra job's output folder, or None outside a Hydra app (tests composing configs)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        return Path(HydraConfig.get().runtime.output_dir)
    except Exception:  # no runtime section (a config composed without a job)
        return None


def job_name() -> str | None:
    """The current Hydra job's name (its log is ``<name>.log``), or None outside a Hydra app."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return str(HydraConfig.get().job.name) if HydraConfig.initialized() else None
    except Exception:  # a config composed without a job section
        return None


def remove_if_empty(folder: str | Path | None, job: str | None = None) -> bool:
    """Removes ``folder`` when it holds only Hydra's files (with ``job``: only what that job writes); returns
    whether it did."""
    if folder is None or not Path(folder).is_dir() or not holds_only_hydra_files(folder, job):
        return False
    shutil.rmtree(folder, ignore_errors=True)
    return True


def _restore(folder: Path, before: FolderBefore) -> list[str]:
    """Takes a folder that existed before a failed run back to what it held, as far as Hydra's files go: the
    ``.hydra`` files the run replaced get their content back, those it added and its new logs go. Returns what
    it removed or restored."""
    done = []
    hydra = folder / HYDRA_DIR
    if hydra.is_dir() and not hydra.is_symlink():
        for p in hydra.iterdir():
            if p.is_file() and p.name not in before.hydra_names:
                p.unlink()
                done.append(f"{HYDRA_DIR}/{p.name}")
        for name, data in before.hydra.items():
            p = hydra / name
            if not p.is_file() or p.read_bytes() != data:
                p.write_bytes(data)
                done.append(f"{HYDRA_DIR}/{name} (restored)")
        if HYDRA_DIR not in before.names and not any(hydra.iterdir()):
            hydra.rmdir()
    for p in folder.glob("*.log"):
        if p.name not in before.names and p.is_file():
            p.unlink()
            done.append(p.name)
    return done


def clean_failed_run(folder: str | Path | None) -> None:
    """What a failed run leaves of its folder (see the module's docstring): a folder the run made is removed when
    it holds only Hydra's files; one that existed before keeps everything it held, and loses only the Hydra
    files this run added (their old content back where it replaced them), when the run wrote nothing else."""
    if folder is None or not Path(folder).is_dir():
        return
    folder = Path(folder)
    before = folder_before(folder)
    if before is None or not before.existed:
        if remove_if_empty(folder, job_name() if before is None else None):
            log.info("the run failed before writing anything: removed its folder %s", folder)
        return
    new = {p.name for p in folder.iterdir()} - before.names - {HYDRA_DIR}
    if all(name.endswith(".log") for name in new):  # the run wrote nothing of its own
        done = _restore(folder, before)
        if done:
            log.info("the run failed before writing anything: %s of %s taken back (the folder was there)",
                     ", ".join(done), folder)  # fmt: skip


def removes_empty_run_on_failure(fn: F) -> F:
    """Decorates an entry point ``fn(cfg, ...)``: when it raises, its Hydra run folder is cleaned up
    (:func:`clean_failed_run`: only what this run made is removed), and the exception goes on."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except BaseException:
            clean_failed_run(run_folder())
            raise

    return wrapper  # type: ignore[return-value]


def config_key(config: Any) -> str:
    """A configuration's key: the sha256 of its canonical JSON (sorted keys; values JSON cannot hold as text)."""
    text = json.dumps(config, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def code_version() -> dict[str, Any]:
    """What code ran: ``{"viden": version, "commit": sha or None, "dirty": bool or None}``.

    ``commit`` and ``dirty`` come from git when the package runs from a git checkout (an editable install) and git
    is there; ``dirty`` is whether tracked files differ from the commit. Otherwise both are None.
    """
    root = Path(__file__).resolve().parents[2]
    found: dict[str, Any] = {"viden": __version__, "commit": None, "dirty": None}
    if not (root / ".git").exists():
        return found
    try:
        run = functools.partial(subprocess.run, cwd=root, capture_output=True, text=True, timeout=10, check=True)
        found["commit"] = run(["git", "rev-parse", "HEAD"]).stdout.strip() or None
        found["dirty"] = bool(run(["git", "status", "--porcelain", "--untracked-files=no"]).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return found


def write_json(path: str | Path, obj: Any) -> None:
    """Writes ``obj`` as JSON to ``path`` through a temporary file renamed over it: a reader finds the old
    record or the new one, never half of one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=str) + "\n")
    os.replace(tmp, path)
