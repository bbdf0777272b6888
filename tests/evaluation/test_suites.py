"""Suites: configs, scene folders and per-trial seeds."""

from __future__ import annotations

import pytest

from viden.evaluation.suites import load_suite, make_trials, trial_seed
from viden.sim.scene import save_scene
from viden.sim.suites import make_suite, write_suite


def test_table1_config_is_five_scenes_times_five_runs_per_level():
    suite = load_suite("table1")
    assert [lv.name for lv in suite.levels] == ["easy", "moderate", "hard"]
    assert all(len(lv.scenes) == 5 and lv.runs == 5 for lv in suite.levels)
    assert [s.name for s in suite.levels[1].scenes] == [f"moderate_{i}" for i in range(5)]
    assert suite.published["viden"]["hard"] == 84
    assert len(make_trials(suite, n_models=2, seed=0)) == 2 * 75


def test_robustness_levels_split_by_disturbance():
    suite = load_suite("robustness")
    names = {lv.name: [s.name for s in lv.scenes] for lv in suite.levels}
    assert names == {"low_light": ["lowlight_0", "lowlight_1", "lowlight_2"], "pushes": ["push_0", "push_1", "push_2"],
                     "dynamic_obstacles": ["dynamic_0", "dynamic_1", "dynamic_2"]}  # fmt: skip
    assert all(s.lighting == "low" for s in suite.levels[0].scenes)
    assert all(s.pushes for s in suite.levels[1].scenes) and all(s.moving_obstacles for s in suite.levels[2].scenes)


def test_folder_of_scene_files_groups_levels_by_scene_level(tmp_path, scenes):
    write_suite(make_suite("easy", n=2) + make_suite("moderate", n=1), tmp_path / "mine")
    suite = load_suite({"name": "scenes", "kind": "closed_loop", "runs": 3, "path": str(tmp_path / "mine")})
    assert [(lv.name, len(lv.scenes), lv.runs) for lv in suite.levels] == [("easy", 2, 3), ("moderate", 1, 3)]
    one = load_suite(str(save_scene(scenes.aside(), tmp_path / "one.yaml")), runs=2)
    assert [(lv.name, [s.name for s in lv.scenes], lv.runs) for lv in one.levels] == [("easy", ["aside"], 2)]


def test_suite_yaml_with_relative_paths_and_overrides(tmp_path):
    write_suite(make_suite("easy", n=3), tmp_path / "courses")
    (tmp_path / "my_suite.yaml").write_text("name: mine\nruns: 2\nlevels:\n  flat: {path: courses, runs: 4}\n")
    suite = load_suite(str(tmp_path / "my_suite.yaml"), max_scenes=2)
    assert suite.name == "mine" and [(lv.name, len(lv.scenes), lv.runs) for lv in suite.levels] == [("flat", 2, 4)]
    assert load_suite(str(tmp_path / "my_suite.yaml"), runs=1).levels[0].runs == 1


def test_bad_suites_name_the_problem(tmp_path):
    with pytest.raises(FileNotFoundError, match="no_such_suite"):
        load_suite("no_such_suite")
    with pytest.raises(ValueError, match=r"levels\.x has no scenes"):
        load_suite({"name": "t", "levels": {"x": {"scenes": {"_target_": "viden.sim.suites.easy", "n": 1},
                                                   "prefix": "nope"}}})  # fmt: skip
    with pytest.raises(ValueError, match="exactly one of"):
        load_suite({"name": "t", "levels": {"x": {"runs": 2}}})


def test_trial_seeds_depend_on_seed_scene_and_run_only():
    assert trial_seed(0, "easy_0", 1) == trial_seed(0, "easy_0", 1)
    seeds = {trial_seed(s, n, r) for s in (0, 1) for n in ("easy_0", "easy_1") for r in range(5)}
    assert len(seeds) == 20
    suite = load_suite("table1", runs=2, max_scenes=1)
    trials = make_trials(suite, n_models=2, seed=3, gifs=1)
    assert len(trials) == 12
    by_model = [[t.seed for t in trials if t.model == m] for m in (0, 1)]
    assert by_model[0] == by_model[1]  # every model meets the same noise
    assert [t.record for t in trials if t.model == 0] == [True, False, False, False, False, False]


def test_a_suite_file_naming_a_foreign_target_is_refused_and_runs_nothing(tmp_path, monkeypatch):
    import sys

    from viden.trusted import UntrustedConfigError

    (tmp_path / "canary_suite_mod.py").write_text(f"open({str(tmp_path / 'imported.txt')!r}, 'w')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    victim = tmp_path / "victim.txt"
    for target, args in (("builtins.open", f"file: {victim}, mode: w"), ("canary_suite_mod.scenes", "n: 1")):
        suite = tmp_path / "planted.yaml"
        suite.write_text(f"name: planted\nlevels:\n  easy: {{scenes: {{_target_: {target}, {args}}}}}\n")
        with pytest.raises(UntrustedConfigError) as e:
            load_suite(str(suite))
        assert str(e.value).startswith(f"{suite}: levels.easy.scenes._target_ = {target!r} is not one of the viden")
    assert not victim.exists() and not (tmp_path / "imported.txt").exists() and "canary_suite_mod" not in sys.modules


def test_a_suite_file_with_a_yaml_syntax_error_names_the_file_and_line(tmp_path):
    suite = tmp_path / "broken.yaml"
    suite.write_text("name: broken\nlevels:\n  easy: {path: [courses\n")
    with pytest.raises(ValueError) as e:
        load_suite(str(suite))
    assert str(e.value).startswith(f"suite file {suite}: not valid YAML") and f'in "{suite}", line 4' in str(e.value)


def test_results_name_the_seed_each_levels_scenes_were_drawn_with():
    from pathlib import Path

    from omegaconf import OmegaConf

    from viden.evaluation.report import markdown
    from viden.evaluation.run import scene_seeds

    conf = Path(__file__).resolve().parents[2] / "conf" / "suite"
    spec = {name: OmegaConf.to_container(OmegaConf.load(conf / f"{name}.yaml")) for name in ("table1", "table1_s1")}
    assert scene_seeds(spec["table1"]) == {"easy": 0, "moderate": 0, "hard": 0}
    assert scene_seeds(spec["table1_s1"]) == {"easy": 1, "moderate": 1, "hard": 1}
    assert scene_seeds({"name": "scenes", "path": "some/folder"}) == {} and scene_seeds("table1") == {}
    results = {"suite": "table1_s1", "kind": "closed_loop", "seed": 0, "robot": {"name": "go2"}, "levels": [],
               "models": {}, "scene_seeds": scene_seeds(spec["table1_s1"])}  # fmt: skip
    assert markdown(results).startswith("# table1_s1: closed-loop evaluation (robot go2, trial seed 0, scene seed 1)")


def test_a_yaml_anchor_bomb_in_a_suite_file_is_refused_at_once(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("\n".join(lines) + "\nname: bomb\nlevels:\n  easy: {scenes: {_target_: viden.sim.suites.easy, "
                    "n: 1, seed: *a8}}\n")  # fmt: skip
    assert bomb.stat().st_size < 1000  # 10^9 values once expanded
    from viden.trusted import UntrustedConfigError

    with pytest.raises(UntrustedConfigError, match=rf"^suite file {bomb}: the config holds more than 100000 values"):
        load_suite(str(bomb))


@pytest.mark.parametrize(
    ("levels", "runs", "needle"),
    [
        ("easy: {scenes: {_target_: viden.sim.suites.easy, n: 100000000}}", "5",
         "levels.easy.scenes.n = 100000000, expected a whole number from 1 to 1000"),
        ("easy: {scenes: {_target_: viden.sim.suites.easy, n: 1}}", "1000000000",
         "runs = 1000000000, expected a whole number from 1 to 1000"),
        ("easy: {scenes: {_target_: viden.sim.suites.easy, n: 1}, runs: 0}", "5",
         "levels.easy.runs = 0, expected a whole number from 1 to 1000"),
        ("easy: {scenes: {_target_: viden.sim.suites.easy, n: 1.5}}", "5",
         "levels.easy.scenes.n = 1.5, expected a whole number from 1"),
        ("easy: {scenes: {_target_: viden.sim.suites.easy, n: 1}}", "five",
         "runs = 'five', expected a whole number from 1 to 1000"),
    ],
)  # fmt: skip
def test_a_suite_too_large_to_run_is_refused_before_any_scene_is_made(tmp_path, levels, runs, needle):
    from viden.evaluation.suites import SuiteError

    path = tmp_path / "big.yaml"
    path.write_text(f"name: big\nruns: {runs}\nlevels:\n  {levels}\n")
    with pytest.raises(SuiteError) as e:
        load_suite(str(path))
    assert str(e.value).startswith(f"{path}: {needle}")


def test_runs_and_max_scenes_of_zero_are_refused_not_ignored():
    from viden.evaluation.suites import SuiteError

    with pytest.raises(SuiteError, match=r"^eval: runs = 0, expected a whole number from 1 to 1000$"):
        load_suite("table1", runs=0)
    with pytest.raises(SuiteError, match=r"^eval: max_scenes = -1, expected a whole number from 1 to 1000$"):
        load_suite("table1", max_scenes=-1)


def test_max_scenes_asks_the_generator_for_no_more_scenes(monkeypatch):
    import viden.sim.suites as generators

    asked = []
    easy = generators.easy
    monkeypatch.setattr(generators, "easy", lambda seed=0, n=5: asked.append(n) or easy(seed, n))
    suite = load_suite({"name": "t", "levels": {"e": {"scenes": {"_target_": "viden.sim.suites.easy", "n": 100000}}}},
                       max_scenes=1)  # fmt: skip
    assert asked == [1] and [len(lv.scenes) for lv in suite.levels] == [1]
    assert suite.levels[0].scenes == easy(0, 2)[:1]  # the same first scene as a longer list's


@pytest.mark.slow
def test_the_first_scenes_of_these_generators_do_not_depend_on_n():
    from hydra.utils import get_method

    from viden.evaluation.suites import FIRST_SCENES_FIXED

    assert len(FIRST_SCENES_FIXED) == 11
    for target in sorted(FIRST_SCENES_FIXED):
        make = get_method(target)
        assert make(seed=0, n=1) == make(seed=0, n=2)[:1], target
