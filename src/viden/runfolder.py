"""Run folders: a run that fails before it wrote anything of its own leaves no folder behind.

Hydra makes the run folder (``outputs/<task>/<date>/<time>``, or a sweep's job folder) before the job starts and
writes its own files there: ``.hydra/`` (the composed config, the overrides) and the job's ``<name>.log``. A
run that stops on a bad override, a missing file or a refused checkpoint would otherwise leave such a folder
per try, and ``outputs/`` fills with runs that hold nothing. :func:`removes_empty_run_on_failure` wraps the
entry points (``train``, ``evaluate``, ``deploy``, ``replay``): on an exception it removes the run folder when
nothing but Hydra's files and empty folders are in it, then re-raises. A folder with anything else (a
checkpoint, a results file, a CSV log) is kept as it is.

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
from pathlib import Path
from typing import Any, TypeVar

from viden import __version__

log = logging.getLogger(__name__)

F = TypeVar("F", bound=Callable[..., Any])


def holds_only_hydra_files(folder: str | Path) -> bool:
    """Whether every file under ``folder`` is Hydra's own (under ``.hydra/``, or a ``*.log`` at its top)."""
    folder = Path(folder)
    for path in folder.rglob("*"):
        if path.is_dir():
            continue
        rel = path.relative_to(folder)
        if rel.parts[0] == ".hydra" or (len(rel.parts) == 1 and rel.suffix == ".log"):
            continue
        return False
    return True


def run_folder() -> Path | None:
    """The current Hydra job's output folder, or None outside a Hydra app (tests composing configs)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        return Path(HydraConfig.get().runtime.output_dir)
    except Exception:  # no runtime section (a config composed without a job)
        return None


def remove_if_empty(folder: str | Path | None) -> bool:
    """Removes ``folder`` when it holds only Hydra's files; returns whether it did."""
    if folder is None or not Path(folder).is_dir() or not holds_only_hydra_files(folder):
        return False
    shutil.rmtree(folder, ignore_errors=True)
    return True


def removes_empty_run_on_failure(fn: F) -> F:
    """Decorates an entry point ``fn(cfg, ...)``: when it raises, its Hydra run folder is removed if it holds
    only Hydra's files (see the module's docstring), and the exception goes on."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except BaseException:
            folder = run_folder()
            if remove_if_empty(folder):
                log.info("the run failed before writing anything: removed its folder %s", folder)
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
