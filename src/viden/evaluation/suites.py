"""Evaluation suites: levels of scenes, each run several times with seeds derived from (seed, scene, run).

A suite is data, a config of the Hydra group ``conf/suite`` (``suite=table1``) or any YAML file::

    name: table1
    kind: closed_loop               # or offline
    runs: 5                         # runs per scene (per level: ``levels.<name>.runs``)
    levels:                         # table columns, in order
      easy:
        scenes: {_target_: viden.sim.suites.easy, seed: 0, n: 5}   # a generator of viden.trusted.SCENE_GENERATORS
      low_light:
        scenes: {_target_: viden.sim.suites.robustness, seed: 0}
        prefix: lowlight_           # keep only scenes whose name starts with this
      mine:
        path: my_courses/           # a scene file or a folder of them (instead of ``scenes``)
    published: {viden: {label: ViDEN, easy: 100}}  # the paper's numbers (%) by model name

A suite with ``path`` (``suite=scenes suite.path=<scene file | folder | suite YAML>``) takes its levels
from there: a suite YAML's ``levels``, or the scene files grouped into levels by their ``level`` field
(so ``write_suite(make_suite("table1"), folder)`` gives Table I's columns back).

A suite file may come from anyone: its ``scenes`` may only name the scene generators of
``viden.trusted.SCENE_GENERATORS`` (anything else is refused before it is imported), and every error names
the file and the field.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from hydra.errors import InstantiationException

from viden.sim.playable import load_scene
from viden.sim.scene import Scene
from viden.trusted import SCENE_GENERATORS, instantiate_trusted

SCENE_SUFFIXES = (".yaml", ".yml", ".json")


def suite_conf_dir() -> Path:
    """The repository's ``conf/suite`` folder, found from the package location (editable install)."""
    return Path(__file__).resolve().parents[3] / "conf" / "suite"


@dataclass
class Level:
    """One column of a table: scenes and how often each is run."""

    name: str
    scenes: list[Scene]
    runs: int


@dataclass
class Suite:
    """A resolved suite.

    Attributes:
        name: the suite's name (config stem or path).
        kind: "closed_loop" or "offline".
        levels: the columns, in order (empty for offline suites).
        published: the paper's numbers (%) by model name and level, for reference.
        curve: for generalization: plot success against fine-tuning minutes.
    """

    name: str
    kind: str
    levels: list[Level] = field(default_factory=list)
    published: dict[str, dict[str, float]] = field(default_factory=dict)
    curve: bool = False


@dataclass(frozen=True)
class Trial:
    """One closed-loop episode to run (picklable: sent to worker processes).

    Attributes:
        model: index of the model (row) it belongs to.
        level: level name.
        scene: the scene.
        run: run index within the scene.
        seed: the trial's seed (sensor, detector and diffusion noise).
        record: write a rollout GIF of this trial.
    """

    model: int
    level: str
    scene: Scene
    run: int
    seed: int
    record: bool = False


def trial_seed(seed: int, scene_name: str, run: int) -> int:
    """A 63-bit seed from (seed, scene, run): independent of worker assignment and of the other trials."""
    ss = np.random.SeedSequence([int(seed), zlib.crc32(scene_name.encode()), int(run)])
    return int(ss.generate_state(2, np.uint64)[0] >> np.uint64(1))


def scene_files(path: str | Path) -> list[Path]:
    """A scene file itself, or the scene files of a folder (sorted by name)."""
    path = Path(path)
    if path.is_file():
        return [path]
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in SCENE_SUFFIXES)
        if files:
            return files
        raise FileNotFoundError(f"{path}: folder has no scene files ({', '.join(SCENE_SUFFIXES)})")
    raise FileNotFoundError(f"{path}: no such scene file or folder")


def _level(name: str, spec: dict[str, Any], runs: int, source: str, base: Path) -> Level:
    if not isinstance(spec, dict) or ("scenes" in spec) == ("path" in spec):
        raise ValueError(f"{source}: levels.{name} must have exactly one of 'scenes' (a _target_) or 'path'")
    if "path" in spec:
        p = Path(spec["path"])
        scenes = [load_scene(f) for f in scene_files(p if p.is_absolute() or p.exists() else base / p)]
    else:
        where = f"levels.{name}.scenes"
        if not isinstance(spec["scenes"], dict) or "_target_" not in spec["scenes"]:
            raise ValueError(f"{source}: {where} = {spec['scenes']!r}, expected a generator config with a _target_")
        try:
            scenes = instantiate_trusted(spec["scenes"], SCENE_GENERATORS, source, where)
        except InstantiationException as e:
            raise ValueError(f"{source}: {where} does not build its scenes: {e}") from e
        if not isinstance(scenes, list) or not all(isinstance(sc, Scene) for sc in scenes):
            raise ValueError(f"{source}: {where} built a {type(scenes).__name__}, expected a list of scenes")
    prefix = spec.get("prefix")
    if prefix:
        scenes = [s for s in scenes if s.name.startswith(prefix)]
    if not scenes:
        raise ValueError(f"{source}: levels.{name} has no scenes (prefix={prefix!r})")
    runs = int(spec.get("runs", runs))
    if runs < 1:
        raise ValueError(f"{source}: levels.{name}.runs must be >= 1, got {runs}")
    return Level(name, scenes, runs)


def suite_from_dict(d: dict[str, Any], name: str, source: str = "<dict>", base: Path = Path(".")) -> Suite:
    """Builds a suite from its config dict (see the module docstring); ``base`` resolves relative paths."""
    kind = d.get("kind", "closed_loop")
    if kind not in ("closed_loop", "offline"):
        raise ValueError(f"{source}: kind must be 'closed_loop' or 'offline', got {kind!r}")
    levels_cfg = d.get("levels") or {}
    if kind == "closed_loop" and not levels_cfg:
        raise ValueError(f"{source}: a closed_loop suite needs 'levels'")
    runs = int(d.get("runs", 5))
    levels = [_level(str(k), v, runs, source, base) for k, v in levels_cfg.items()]
    return Suite(name, kind, levels, dict(d.get("published") or {}), bool(d.get("curve", False)))


def suite_from_scenes(path: str | Path, runs: int) -> Suite:
    """A suite of a scene file or folder: one level per distinct ``scene.level``, in order of appearance."""
    groups: dict[str, list[Scene]] = {}
    for f in scene_files(path):
        s = load_scene(f)
        groups.setdefault(s.level, []).append(s)
    return Suite(str(path), "closed_loop", [Level(k, v, runs) for k, v in groups.items()])


def load_suite(spec: str | dict[str, Any], runs: int | None = None, max_scenes: int | None = None) -> Suite:
    """Resolves a suite: its config dict, a name in ``conf/suite``, a suite YAML file or scene file(s).

    Args:
        spec: the suite's config (``cfg.suite``), or a name / path.
        runs: overrides the runs per scene of every level (None = the suite's; 5 for scene files).
        max_scenes: keep at most this many scenes per level (None = all), for quick looks.
    """
    if isinstance(spec, dict):
        d = dict(spec)
        if d.get("path"):
            suite = _from_path(Path(d["path"]), int(d.get("runs", 5)))
        else:
            suite = suite_from_dict(d, str(d.get("name", "suite")), f"suite {d.get('name', '')}")
    else:
        named = suite_conf_dir() / f"{spec}.yaml"
        path = named if named.is_file() and not Path(spec).exists() else Path(spec)
        if not path.exists():
            known = sorted(p.stem for p in suite_conf_dir().glob("*.yaml"))
            raise FileNotFoundError(f"suite {spec!r}: neither a suite in {suite_conf_dir()} {known} nor a file/folder")
        suite = _from_path(path, 5)
    for lv in suite.levels:
        lv.runs = int(runs) if runs else lv.runs
        lv.scenes = lv.scenes[:max_scenes] if max_scenes else lv.scenes
    return suite


def _from_path(path: Path, runs: int) -> Suite:
    """A suite YAML file (``levels`` / ``kind``), or scene file(s)."""
    if not path.exists():
        raise FileNotFoundError(f"suite path {path}: no such file or folder")
    d = read_yaml(path) if path.is_file() else None
    if isinstance(d, dict) and ("levels" in d or "kind" in d):
        d.pop("path", None)
        return suite_from_dict({"runs": runs, **d}, str(d.get("name", path.stem)), str(path), path.parent)
    return suite_from_scenes(path, runs)


def read_yaml(path: Path) -> Any:
    """A YAML file's content; a syntax error names the file, line and column."""
    try:
        with open(path) as f:  # an open file: PyYAML's marks then name it
            return yaml.safe_load(f)
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"suite file {path}: cannot read it ({e})") from e
    except yaml.YAMLError as e:
        raise ValueError(f"suite file {path}: not valid YAML: {e}") from e


def make_trials(suite: Suite, n_models: int, seed: int, gifs: int = 0) -> list[Trial]:
    """Every (model, level, scene, run) of the suite; the first run of the first ``gifs`` levels is recorded.

    The seed of a trial depends on (seed, scene name, run) only, so every model meets the same noise.
    """
    trials = []
    for m in range(n_models):
        for li, lv in enumerate(suite.levels):
            for si, scene in enumerate(lv.scenes):
                for run in range(lv.runs):
                    record = li < gifs and si == 0 and run == 0
                    trials.append(Trial(m, lv.name, scene, run, trial_seed(seed, scene.name, run), record))
    return trials
