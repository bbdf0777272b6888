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
from viden.trusted import SCENE_GENERATORS, check_size, instantiate_trusted

SCENE_SUFFIXES = (".yaml", ".yml", ".json")


class SuiteError(ValueError):
    """A suite (its file, its config or a value given for it) cannot be used; the message names the file or
    config, the field, the value and what was expected."""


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


MAX_SCENES = 1000
"""Most scenes one level may have (a generator's ``n``, or after ``max_scenes``); Table I's levels have 5."""
MAX_RUNS = 1000
"""Most runs per scene; the paper's suites run each scene 5 times."""
FIRST_SCENES_FIXED = frozenset(
    {
        *(f"viden.sim.suites.{n}" for n in ("easy", "moderate", "hard", "outdoor", "indoor")),
        *(f"viden.sim.stress.{n}" for n in ("clutter", "trap", "narrow", "low", "hidden", "bystander")),
    }
)
"""The generators whose first k scenes do not depend on their ``n`` (each scene is drawn after the ones before
it from one stream): ``max_scenes=k`` asks them for k scenes instead of cutting a longer list."""


def _count(value: Any, field: str, source: str, limit: int, low: int = 1) -> int:
    """``value`` as a count in [low, limit]; a bool, a float with a fraction, a string or None is refused."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
        raise SuiteError(f"{source}: {field} = {value!r}, expected a whole number from {low} to {limit}")
    if not low <= value <= limit:
        raise SuiteError(f"{source}: {field} = {value!r}, expected a whole number from {low} to {limit}")
    return int(value)


def _level(name: str, spec: dict[str, Any], runs: int, source: str, base: Path, max_scenes: int | None) -> Level:
    if not isinstance(spec, dict) or ("scenes" in spec) == ("path" in spec):
        raise SuiteError(f"{source}: levels.{name} must have exactly one of 'scenes' (a _target_) or 'path'")
    prefix = spec.get("prefix")
    if prefix is not None and not isinstance(prefix, str):
        raise SuiteError(f"{source}: levels.{name}.prefix = {prefix!r}, expected a scene-name prefix (a string)")
    runs = _count(spec.get("runs", runs), f"levels.{name}.runs", source, MAX_RUNS)
    if "path" in spec:
        if not isinstance(spec["path"], str):
            raise SuiteError(f"{source}: levels.{name}.path = {spec['path']!r}, expected a scene file or folder")
        p = Path(spec["path"])
        scenes = [load_scene(f) for f in scene_files(p if p.is_absolute() or p.exists() else base / p)]
    else:
        where = f"levels.{name}.scenes"
        gen = spec["scenes"]
        if not isinstance(gen, dict) or "_target_" not in gen:
            raise SuiteError(f"{source}: {where} = {gen!r}, expected a generator config with a _target_")
        if "n" in gen:
            n = _count(gen["n"], f"{where}.n", source, 10**18)
            if max_scenes and not prefix and gen["_target_"] in FIRST_SCENES_FIXED:
                n = min(n, max_scenes)  # the same first scenes, without drawing the rest
            gen = {**gen, "n": _count(n, f"{where}.n", source, MAX_SCENES)}
        try:
            scenes = instantiate_trusted(gen, SCENE_GENERATORS, source, where)
        except InstantiationException as e:
            raise SuiteError(f"{source}: {where} does not build its scenes: {' '.join(str(e).split())}") from e
        if not isinstance(scenes, list) or not all(isinstance(sc, Scene) for sc in scenes):
            raise SuiteError(f"{source}: {where} built a {type(scenes).__name__}, expected a list of scenes")
    if prefix:
        scenes = [s for s in scenes if s.name.startswith(prefix)]
    if not scenes:
        raise SuiteError(f"{source}: levels.{name} has no scenes (prefix={prefix!r})")
    return Level(name, scenes[:max_scenes] if max_scenes else scenes, runs)


def suite_from_dict(
    d: dict[str, Any], name: str, source: str = "<dict>", base: Path = Path("."), max_scenes: int | None = None
) -> Suite:
    """Builds a suite from its config dict (see the module docstring); ``base`` resolves relative paths and
    ``max_scenes`` keeps at most that many scenes per level (asking the generators for no more)."""
    if not isinstance(d, dict):
        raise SuiteError(f"{source}: holds a {type(d).__name__}, expected a mapping (name, kind, runs, levels)")
    check_size(d, source)
    kind = d.get("kind", "closed_loop")
    if kind not in ("closed_loop", "offline"):
        raise SuiteError(f"{source}: kind must be 'closed_loop' or 'offline', got {kind!r}")
    levels_cfg = d.get("levels") or {}
    if not isinstance(levels_cfg, dict):
        raise SuiteError(f"{source}: levels = {levels_cfg!r}, expected a mapping of level name -> level")
    if kind == "closed_loop" and not levels_cfg:
        raise SuiteError(f"{source}: a closed_loop suite needs 'levels'")
    runs = _count(d.get("runs", 5), "runs", source, MAX_RUNS)
    published = d.get("published") or {}
    if not isinstance(published, dict):
        raise SuiteError(f"{source}: published = {published!r}, expected a mapping of model name -> numbers")
    levels = [_level(str(k), v, runs, source, base, max_scenes) for k, v in levels_cfg.items()]
    return Suite(name, kind, levels, dict(published), bool(d.get("curve", False)))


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
        runs: overrides the runs per scene of every level (None = the suite's; 5 for scene files); 1 to
            :data:`MAX_RUNS`.
        max_scenes: keep at most this many scenes per level (None = all), for quick looks; generators whose
            first scenes do not depend on their ``n`` are asked for no more (:data:`FIRST_SCENES_FIXED`).

    Raises:
        SuiteError: naming the suite file or config, the field and the value: ``runs`` or ``max_scenes`` that is
            not a whole number from 1 (``runs=0`` is refused, not ignored), a generator's ``n`` above
            :data:`MAX_SCENES`, a file too large or too deep to be a suite (YAML aliases), ...
    """
    if runs is not None:
        runs = _count(runs, "runs", "eval", MAX_RUNS)
    if max_scenes is not None:
        max_scenes = _count(max_scenes, "max_scenes", "eval", MAX_SCENES)
    if isinstance(spec, dict):
        d = dict(spec)
        if d.get("path"):
            suite = _from_path(Path(d["path"]), _count(d.get("runs", 5), "runs", "suite", MAX_RUNS), max_scenes)
        else:
            suite = suite_from_dict(d, str(d.get("name", "suite")), f"suite {d.get('name', '')}", max_scenes=max_scenes)
    else:
        named = suite_conf_dir() / f"{spec}.yaml"
        path = named if named.is_file() and not Path(spec).exists() else Path(spec)
        if not path.exists():
            known = sorted(p.stem for p in suite_conf_dir().glob("*.yaml"))
            raise FileNotFoundError(f"suite {spec!r}: neither a suite in {suite_conf_dir()} {known} nor a file/folder")
        suite = _from_path(path, 5, max_scenes)
    for lv in suite.levels:
        lv.runs = runs if runs is not None else lv.runs
        lv.scenes = lv.scenes[:max_scenes] if max_scenes else lv.scenes
    return suite


def _from_path(path: Path, runs: int, max_scenes: int | None = None) -> Suite:
    """A suite YAML file (``levels`` / ``kind``), or scene file(s)."""
    if not path.exists():
        raise FileNotFoundError(f"suite path {path}: no such file or folder")
    d = read_yaml(path) if path.is_file() else None
    if isinstance(d, dict) and ("levels" in d or "kind" in d):
        d.pop("path", None)
        return suite_from_dict({"runs": runs, **d}, str(d.get("name", path.stem)), str(path), path.parent, max_scenes)
    return suite_from_scenes(path, runs)


def read_yaml(path: Path) -> Any:
    """A YAML file's content; a syntax error names the file, line and column."""
    try:
        with open(path) as f:  # an open file: PyYAML's marks then name it
            data = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError) as e:
        raise SuiteError(f"suite file {path}: cannot read it ({e})") from e
    except yaml.YAMLError as e:
        raise SuiteError(f"suite file {path}: not valid YAML: {e}") from e
    check_size(data, f"suite file {path}")  # YAML aliases can make a small file hold a huge document
    return data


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
