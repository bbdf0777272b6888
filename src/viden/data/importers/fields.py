"""Checks of the metadata fields that the importers read from files (JSON, pickles, parquet rows).

Files from elsewhere hold anything: a list where a mapping belongs, a rate written as a string, a null index. Each
check takes the value as the file gave it, returns it as the type the importer needs, or raises the importer's
own error class (``error``) naming the file, the field, the value found (cut to a short ``repr``) and what was
expected: ``<file>: field 'camera.width' is 'wide', expected a whole number``. None of them raises anything else.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from viden.demofile.file import DEMO_ID_RE


def show(value: Any, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters (a message stays one short line)."""
    try:
        text = repr(value)
    except Exception:  # a repr that raises: its type is enough
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def fail(error: type[Exception], path: Any, field: str, value: Any, expected: str) -> Exception:
    """The importer's error: ``<path>: field '<field>' is <value>, expected <expected>``."""
    return error(f"{path}: field {field!r} is {show(value)}, expected {expected}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def number(
    value: Any,
    path: Any,
    field: str,
    error: type[Exception],
    positive: bool = False,
    span: tuple[float, float] | None = None,
) -> float:
    """A finite real number (bools and strings refused); with ``positive`` one > 0; with ``span`` one in it."""
    ok = _is_number(value) and math.isfinite(value) and (not positive or value > 0)
    if not ok:
        raise fail(error, path, field, value, "a positive finite number" if positive else "a finite number")
    if span is not None and not span[0] <= value <= span[1]:
        raise fail(error, path, field, value, f"a number from {span[0]:g} to {span[1]:g}")
    return float(value)


def whole(value: Any, path: Any, field: str, error: type[Exception], low: int = 0, high: int | None = None) -> int:
    """A whole number in [low, high] (a float with no fraction passes; bools, NaN and strings do not)."""
    ok = _is_number(value) and math.isfinite(value) and value == int(value)
    ok = ok and int(value) >= low and (high is None or int(value) <= high)
    if not ok:
        span = f"from {low}" + (f" to {high}" if high is not None else "")
        raise fail(error, path, field, value, f"a whole number {span}")
    return int(value)


def text(value: Any, path: Any, field: str, error: type[Exception], choices: tuple[str, ...] | None = None) -> str:
    """A string (one of ``choices`` when given)."""
    if not isinstance(value, str) or (choices is not None and value not in choices):
        raise fail(error, path, field, value, f"one of {list(choices)}" if choices else "a string")
    return value


def flag(value: Any, path: Any, field: str, error: type[Exception]) -> bool:
    """true or false."""
    if not isinstance(value, (bool, np.bool_)):
        raise fail(error, path, field, value, "true or false")
    return bool(value)


def mapping(value: Any, path: Any, field: str, error: type[Exception]) -> dict:
    """A mapping (a JSON object)."""
    if not isinstance(value, dict):
        raise fail(error, path, field, value, "a mapping (a JSON object)")
    return value


def sequence(value: Any, path: Any, field: str, error: type[Exception], length: int | None = None) -> list:
    """A list (of ``length`` entries when given)."""
    if not isinstance(value, (list, tuple)) or (length is not None and len(value) != length):
        n = f"{length} entries (one per frame)" if length is not None else "entries"
        raise fail(
            error,
            path,
            field,
            value if not isinstance(value, (list, tuple)) else f"a list of {len(value)}",
            f"a list of {n}",
        )
    return list(value)


def vector(value: Any, path: Any, field: str, error: type[Exception], width: int) -> np.ndarray:
    """``width`` finite numbers as a float64 array."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != width or not all(map(_is_number, value)):
        raise fail(error, path, field, value, f"a list of {width} finite numbers")
    out = np.asarray(value, dtype=np.float64)
    if not np.isfinite(out).all():
        raise fail(error, path, field, value, f"a list of {width} finite numbers")
    return out


def rows(value: Any, path: Any, field: str, error: type[Exception], frames: int, width: int) -> np.ndarray:
    """One entry per frame, each null (none: a NaN row) or ``width`` finite numbers -> (frames, width) float32."""
    entries = sequence(value, path, field, error, frames)
    out = np.full((frames, width), np.nan, np.float32)
    for i, row in enumerate(entries):
        if row is not None:
            out[i] = vector(row, path, f"{field}[{i}]", error, width)
    return out


def stamps(value: Any, path: Any, field: str, error: type[Exception], frames: int) -> np.ndarray:
    """One finite time (s) per frame, strictly increasing -> (frames,) float64."""
    entries = sequence(value, path, field, error, frames)
    out = np.array([number(t, path, f"{field}[{i}]", error) for i, t in enumerate(entries)], np.float64)
    increasing(out, path, field, error)
    return out


def increasing(t: np.ndarray, path: Any, field: str, error: type[Exception]) -> None:
    """Refuses stamps that are not finite or not strictly increasing."""
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise fail(error, path, f"{field}[{bad[0]}]", float(t[bad[0]]), "finite seconds")
    steps = np.flatnonzero(~(np.diff(t) > 0))
    if steps.size:
        i = int(steps[0]) + 1
        raise fail(error, path, f"{field}[{i}]", float(t[i]), f"a time after {field}[{i - 1}] = {float(t[i - 1])!r}")


def finite_rows(a: np.ndarray, path: Any, field: str, error: type[Exception]) -> None:
    """Refuses an (T, n) array with a NaN / inf in any row (odometry must be known in every frame)."""
    bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
    if bad.size:
        raise fail(error, path, f"{field}[{bad[0]}]", a[bad[0]].tolist(), "finite numbers in every frame")


def demo_id(value: Any, path: Any, field: str, error: type[Exception]) -> str:
    """A demo id: letters, digits, '_' or '-' (the demo file's group names)."""
    if not isinstance(value, str) or not DEMO_ID_RE.match(value):
        raise fail(error, path, field, value, "a demo id of letters, digits, '_' or '-'")
    return value


def attrs(value: Any, path: Any, field: str, error: type[Exception], reserved: tuple[str, ...] = ()) -> dict:
    """A mapping of a demo's extra attributes: names (not ``reserved``) to strings, numbers or bools."""
    found = mapping(value, path, field, error)
    for k, v in found.items():
        if not isinstance(k, str) or not k or k in reserved:
            raise fail(error, path, f"{field}", k, f"attribute names that are strings, not one of {list(reserved)}")
        ok = isinstance(v, (str, bool)) or (isinstance(v, int) and -(2**63) <= v < 2**63)
        if not (ok or (isinstance(v, float) and math.isfinite(v))):
            raise fail(error, path, f"{field}.{k}", v, "a string, a finite number or true / false")
    return dict(found)
