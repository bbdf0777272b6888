"""The output folder of an export: refused when it holds something else, written atomically.

An export builds its dataset in a temporary folder beside ``out`` (``.<name>.<pid>.tmp``) and renames it to
``out`` only when everything was written; on any error the temporary folder is removed and ``out`` is left as
it was. An existing ``out`` is refused unless it is an empty folder, or ``overwrite`` is given and the folder
holds a dataset of the same format (``looks_like``): an export never deletes a folder of anything else. An ``out``
that holds the export's own input (the demo file, however deep inside and through whatever links) is refused
even with ``overwrite``: replacing it would delete the file being exported.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path


class ExportError(ValueError):
    """A demo file cannot be exported as asked; the message names the file, demo, field and value."""


def check_out_folder(
    out, overwrite: bool, kind: str, looks_like: Callable[[Path], bool], source: str | Path | None = None
) -> Path:
    """Raises :class:`ExportError` unless ``out`` may be written as a ``kind`` dataset folder; returns it.

    Args:
        out: the folder to write.
        overwrite: an existing ``kind`` dataset in ``out`` may be replaced.
        kind: the format's name, for messages.
        looks_like: whether a folder holds a ``kind`` dataset (only such a folder is ever replaced).
        source: the file being exported; an ``out`` that holds it is refused, with or without ``overwrite``.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out}: is a file, expected a folder to write the {kind} dataset into")
    if source is not None and out.exists() and Path(source).resolve().is_relative_to(out.resolve()):
        raise ExportError(
            f"{out}: holds the demo file being exported ({source}), and writing the {kind} dataset there would "
            "replace it; refused even with --force: give --out a folder outside it"
        )
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise ExportError(f"{out}: exists already and would be replaced; refused (pass --force to replace it)")
        if not looks_like(out):
            raise ExportError(
                f"{out}: is not a {kind} dataset; refused even with --force, so that no other folder is deleted"
            )
    return out


@contextlib.contextmanager
def folder_output(out: Path) -> Iterator[Path]:
    """Yields a temporary folder beside ``out`` that replaces ``out`` when the ``with`` block ends cleanly.

    The caller has checked ``out`` with :func:`check_out_folder`.
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
        if out.exists():
            old = out.parent / f".{out.name}.{os.getpid()}.old"
            out.rename(old)
            try:
                tmp.rename(out)
            except OSError:
                old.rename(out)  # the old dataset stays where it was
                raise
            shutil.rmtree(old)
        else:
            tmp.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
