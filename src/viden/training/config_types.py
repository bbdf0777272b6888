"""Type checks of a config group's values against the signature of what its ``_target_`` builds.

A command-line override such as ``trainer.max_epochs=abc`` builds fine and fails deep inside the library
later, with a ``TypeError`` that names no key. :func:`check_types` compares every scalar value of a config
(and of its nested ``_target_`` configs) with the type hints of the target's parameters before anything is
built, and raises one ``ValueError`` naming the key, the value and the expected type. Only parameters
annotated with scalars (``int``, ``float``, ``bool``, ``str``, ``None``, ``Literal``, and unions of them) are
checked; anything else is left to the target.
"""

from __future__ import annotations

import types
import typing
from typing import Any

from viden.errors import ConfigError

_SCALARS = (int, float, bool, str, type(None))


def _accepted(hint: Any) -> list | None:
    """The scalar types / literal values a hint accepts, or None when it accepts something else too."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        parts = [_accepted(arg) for arg in typing.get_args(hint)]
        return None if any(p is None for p in parts) else [a for p in parts for a in p]
    if origin is typing.Literal:
        return [("literal", v) for v in typing.get_args(hint)]
    return [hint] if hint in _SCALARS else None


def _fits(value: Any, accepted: list) -> bool:
    for a in accepted:
        if isinstance(a, tuple):
            if value == a[1] and type(value) is type(a[1]):
                return True
        elif a is type(None):
            if value is None:
                return True
        elif a is float:
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                return True
        elif a is int:
            if isinstance(value, int) and not isinstance(value, bool):
                return True
        elif isinstance(value, a):
            return True
    return False


def _name(a: Any) -> str:
    return repr(a[1]) if isinstance(a, tuple) else ("None" if a is type(None) else a.__name__)


def check_types(cfg: Any, where: str) -> None:
    """Raises ``ValueError`` when a scalar value of ``cfg`` does not fit its target's type hints.

    Args:
        cfg: a resolved config (plain dicts and lists); every dict with a ``_target_`` is checked.
        where: the config's key path (e.g. ``"trainer"``), named in the error.
    """
    if isinstance(cfg, list):
        for i, item in enumerate(cfg):
            check_types(item, f"{where}[{i}]")
        return
    if not isinstance(cfg, dict):
        return
    hints = _hints(cfg["_target_"]) if isinstance(cfg.get("_target_"), str) else {}
    for key, value in cfg.items():
        if str(key).startswith("_"):
            continue
        check_types(value, f"{where}.{key}")
        accepted = _accepted(hints[key]) if key in hints else None
        if accepted is not None and not _fits(value, accepted):
            expected = " or ".join(dict.fromkeys(_name(a) for a in accepted))
            raise ConfigError(
                f"{where}.{key} = {value!r} ({type(value).__name__}), expected {expected} ({cfg['_target_']})"
            )


def _hints(target: str) -> dict[str, Any]:
    """The parameter type hints of the class or function ``target`` names ({} when they cannot be read)."""
    from hydra.utils import get_object

    try:
        obj = get_object(target)
        return typing.get_type_hints(obj.__init__ if isinstance(obj, type) else obj)
    except Exception:  # an unresolvable annotation, a missing optional dependency: leave the checks to the target
        return {}
