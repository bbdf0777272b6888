"""The trial journal: every finished closed-loop trial, one JSON line each, so that a killed evaluation continues.

``<run>/trials.jsonl`` starts with a header line ``{"journal": 1, "key": <evaluation key>}`` and gets one line per
trial as it finishes (its ``TrialResult.row()`` and its trajectory), flushed at once. ``eval.py resume=true``
reads the journal of the run folder back, runs only the trials it does not hold, and writes the same
``results.json`` as an uninterrupted run (a trial's outcome depends on its seed only, not on when it ran). The
key names everything that decides the trials' outcomes (:func:`evaluation_key`): a journal of another evaluation
is refused, never mixed in. A last line cut short by the kill is dropped.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from viden.deploy.artifact import sha256
from viden.evaluation.closed_loop import TrialResult
from viden.runfolder import config_key

log = logging.getLogger(__name__)

JOURNAL = "trials.jsonl"
_VERSION = 1


def content_ids(checkpoints: Iterable[str]) -> list[str | None]:
    """Each checkpoint's sha256 when it is a file, else None (a reference policy's name, an artifact folder)."""
    return [sha256(c) if Path(c).is_file() else None for c in checkpoints]


def evaluation_key(spec: dict[str, Any], checkpoints: Iterable[str], shas: Iterable[str | None]) -> str:
    """The key of an evaluation: ``spec`` (suite, seed, robot, detector, runner options, backend, ...) and each
    checkpoint by its content (``shas``, from :func:`content_ids`; a reference policy or folder by its name), not
    by its path."""
    named = [s if s is not None else str(c) for c, s in zip(checkpoints, shas, strict=True)]
    return config_key(dict(spec, checkpoints=named))


def trial_id(model: int, level: str, scene: str, run: int) -> tuple[int, str, str, int]:
    """What identifies a trial within an evaluation."""
    return int(model), str(level), str(scene), int(run)


def read_journal(path: str | Path, key: str) -> dict[tuple[int, str, str, int], TrialResult]:
    """The trials a journal holds, by :func:`trial_id` (empty when there is no journal).

    Raises:
        ValueError: the journal was written by another evaluation (its key differs), or a line other than the
            last one is not a trial.
    """
    path = Path(path)
    if not path.is_file():
        return {}
    lines = path.read_text().splitlines()
    if not lines:
        return {}
    try:
        header = json.loads(lines[0])
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: line 1 is not a journal header ({e})") from e
    if header.get("key") != key:
        raise ValueError(
            f"{path}: field 'key' is {header.get('key')!r}, but this evaluation's key is {key!r}: the journal holds "
            "the trials of another evaluation (other checkpoints, suite, seed or runner options); give this run "
            "another folder (hydra.run.dir) or remove that one"
        )
    done: dict[tuple[int, str, str, int], TrialResult] = {}
    for i, line in enumerate(lines[1:], start=2):
        try:
            row = json.loads(line)
            result = _result(row)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
            if i == len(lines):  # cut short by the kill: that trial runs again
                log.info("%s: line %d is incomplete (the run was stopped while writing it): dropped", path, i)
                break
            raise ValueError(f"{path}: line {i} is not a trial row ({e})") from e
        done[trial_id(result.model, result.level, result.scene, result.run)] = result
    return done


def _result(row: dict[str, Any]) -> TrialResult:
    fields = {k: row[k] for k in TrialResult.__dataclass_fields__ if k not in ("trajectory", "trace")}
    trajectory = np.asarray(row["trajectory"], dtype=np.float64)
    if trajectory.ndim != 2 or trajectory.shape[1] != 3:
        raise ValueError(f"trajectory of shape {trajectory.shape}, expected (N, 3)")
    return TrialResult(**fields, trajectory=trajectory)


class Journal:
    """Appends finished trials to ``<folder>/trials.jsonl`` (see the module docstring).

    Args:
        folder: the run folder.
        key: the evaluation's key (:func:`evaluation_key`).
        keep: continue the journal already there (its trials were read with :func:`read_journal` and the same
            key); False starts a new one.
    """

    def __init__(self, folder: str | Path, key: str, keep: bool = False) -> None:
        self.path = Path(folder) / JOURNAL
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if keep and self.path.is_file():
            self._drop_partial_line()
            self._file: TextIO = open(self.path, "a")  # noqa: SIM115 (closed by close() / the with block)
        else:
            self._file = open(self.path, "w")  # noqa: SIM115
            self._write({"journal": _VERSION, "key": key})

    def _drop_partial_line(self) -> None:
        """A last line without its newline is kept when it is whole JSON (read back already), else dropped."""
        text = self.path.read_text()
        if not text or text.endswith("\n"):
            return
        head, _, last = text.rpartition("\n")
        try:
            json.loads(last)
            self.path.write_text(text + "\n")
        except json.JSONDecodeError:
            self.path.write_text(head + "\n" if head else "")

    def _write(self, obj: dict[str, Any]) -> None:
        self._file.write(json.dumps(obj, default=float) + "\n")
        self._file.flush()

    def add(self, result: TrialResult) -> None:
        """Appends one finished trial."""
        self._write(dict(result.row(), trajectory=np.round(result.trajectory, 5).tolist()))

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
