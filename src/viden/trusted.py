"""The ``_target_`` names that a file from elsewhere may build: checkpoints' model configs and suite files.

A checkpoint or a suite YAML can come from anyone, and Hydra's ``instantiate`` imports and calls whatever
``_target_`` a config names (``builtins.open``, ``os.system``, ...). The loaders of such files therefore check
every ``_target_`` of the config against a fixed set of the viden classes and functions that the project
builds from these files, *before anything is imported*, and refuse the rest with an
:class:`UntrustedConfigError` naming the file, the field and the value. Interpolations (``${...}``) are
refused too: the configs stored in checkpoints are resolved, and a resolver could read the environment.

The run's own configs (``conf/``, command-line overrides) are the user's and are built as they are.
"""

from __future__ import annotations

from typing import Any

POLICIES = frozenset(
    {
        "viden.models.viden.ViDEN",
        "viden.models.viden.VidenConfig",
        "viden.models.baselines.BCConvMLP",
        "viden.models.baselines.BCConvMLPConfig",
        "viden.models.baselines.ViNTRelative",
        "viden.models.baselines.ViNTRelativeConfig",
        "viden.data.normalize.Normalizer",
    }
)
"""What a checkpoint's ``model_cfg`` may build: the policies, their config dataclasses and the normaliser."""

SCENE_GENERATORS = frozenset(
    {
        *(f"viden.sim.suites.{n}" for n in ("easy", "moderate", "hard", "robustness", "outdoor", "indoor")),
        "viden.sim.suites.make_suite",
        *(f"viden.sim.stress.{n}" for n in ("clutter", "trap", "narrow", "low", "hidden", "bystander", "search")),
        "viden.sim.stress.stress",
    }
)
"""What a suite file's ``levels.<name>.scenes`` may build: the seeded scene generators (pure functions)."""


class UntrustedConfigError(ValueError):
    """A loaded file's config names something outside the allowlist; nothing of it was imported or run."""


def check_config(cfg: Any, allowed: frozenset[str], source: str, where: str = "") -> None:
    """Raises :class:`UntrustedConfigError` unless every ``_target_`` in ``cfg`` is in ``allowed``.

    Args:
        cfg: a plain config (dicts, lists, scalars), walked recursively; nothing is imported.
        allowed: the ``_target_`` names this loader builds (:data:`POLICIES`, :data:`SCENE_GENERATORS`).
        source: the file the config comes from (named in the error).
        where: the config's field path in that file (named in the error).
    """
    if isinstance(cfg, dict):
        if "_target_" in cfg:
            target = cfg["_target_"]
            if not isinstance(target, str) or target not in allowed:
                raise UntrustedConfigError(
                    f"{source}: {where + '.' if where else ''}_target_ = {target!r} is not one of the viden "
                    f"classes this loader builds (expected one of {sorted(allowed)}); refused, nothing was imported"
                )
        for key, value in cfg.items():
            check_config(value, allowed, source, f"{where}.{key}" if where else str(key))
    elif isinstance(cfg, (list, tuple)):
        for i, value in enumerate(cfg):
            check_config(value, allowed, source, f"{where}[{i}]")
    elif isinstance(cfg, str) and "${" in cfg:
        raise UntrustedConfigError(f"{source}: {where} = {cfg!r} is an interpolation; expected a resolved value")


def instantiate_trusted(cfg: dict[str, Any], allowed: frozenset[str], source: str, where: str = "") -> Any:
    """Hydra's ``instantiate(cfg, _convert_="all")`` after :func:`check_config` passed."""
    check_config(cfg, allowed, source, where)
    from hydra.utils import instantiate

    return instantiate(cfg, _convert_="all")
