"""Acceptance: ``evaluate(cfg)`` of a checkpoint trained at ``experiment=tiny`` on a 2-scene suite, end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from viden.evaluation.run import evaluate

LEVEL_KEYS = {"successes", "trials", "rate", "rate_low", "rate_high", "collisions", "fence_hits", "timeouts",
              "mean_time_to_goal", "mean_path_length", "mean_min_clearance", "escaped_trials"}  # fmt: skip
ROW_KEYS = {"model", "level", "scene", "run", "seed", "outcome", "collided_with", "success", "collision", "timeout",
            "time", "time_to_goal", "path_length", "min_clearance", "final_distance", "frames", "stops",
            "escapes", "forgets", "gif"}  # fmt: skip


@pytest.fixture(scope="module")
def run_ckpt(tmp_path_factory, helpers, tiny_ckpt) -> Path:
    """A tiny random ViDEN whose stored run config names its demo file (so the offline suite finds its
    validation demos), as a training run's checkpoint would."""
    from viden.demofile.file import write_demos
    from viden.evaluation.policies import checkpoint_config
    from viden.models.io import load_policy, save_policy

    tmp = tmp_path_factory.mktemp("run")
    camera, demos = helpers.make_tiny_demos()
    write_demos(tmp / "tiny.h5", demos, camera=camera, rate_hz=10.0, source="fixture")
    policy, _ = load_policy(tiny_ckpt)
    config = {"seed": 0, "data": {"path": str(tmp / "tiny.h5"), "val_fraction": 0.25, "context": 2}}
    return save_policy(tmp / "checkpoints" / "last.ckpt", policy, checkpoint_config(tiny_ckpt)["model_cfg"], config)


@pytest.fixture(scope="module")
def trained_ckpt(tmp_path_factory, helpers) -> Path:
    """``train.py experiment=tiny data=h5`` on the tiny demo file; its last checkpoint."""
    from viden.demofile.file import write_demos
    from viden.training.train import train

    tmp = tmp_path_factory.mktemp("train")
    camera, demos = helpers.make_tiny_demos()
    write_demos(tmp / "tiny.h5", demos, camera=camera, rate_hz=10.0, source="fixture")
    overrides = ["experiment=tiny", "data=h5", f"data.path={tmp / 'tiny.h5'}", "logger=none", "model=viden"]
    train(helpers.compose_config("train", overrides, tmp / "run"))
    return tmp / "run" / "checkpoints" / "last.ckpt"


def _eval(helpers, tmp_path: Path, *overrides: str) -> tuple[dict, Path]:
    out = tmp_path / "eval"
    cfg = helpers.compose_config("eval", ["workers=1", "progress=false", "backend=eager", *overrides], out)
    return evaluate(cfg), out


def test_tiny_checkpoint_and_straight_on_a_two_scene_suite(run_ckpt, scene_folder, tmp_path, helpers):
    results, out = _eval(helpers, tmp_path, f"checkpoints=[{run_ckpt},straight]", "suite=scenes",
                         f"suite.path={scene_folder}", "runs=2", "gifs=1", "seed=7")  # fmt: skip
    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk == json.loads(json.dumps(results))
    assert on_disk["seed"] == 7 and on_disk["robot"]["name"] == "go2" and on_disk["kind"] == "closed_loop"
    assert on_disk["checkpoints"] == [str(run_ckpt), "straight"]
    assert on_disk["levels"] == ["easy", "moderate"]
    scenes = {"easy": {"scenes": ["ahead"], "runs": 2}, "moderate": {"scenes": ["blocked"], "runs": 2}}
    assert on_disk["scenes"] == scenes
    assert list(on_disk["models"]) == ["viden", "straight"]
    for m in on_disk["models"].values():
        for lv in on_disk["levels"]:
            s = m["levels"][lv]
            assert set(s) == LEVEL_KEYS and s["trials"] == 2
            assert s["successes"] + s["collisions"] + s["timeouts"] == s["trials"]
            assert s["rate"] == s["successes"] / s["trials"]
            assert 0.0 <= s["rate_low"] <= s["rate"] <= s["rate_high"] <= 1.0
    rows = on_disk["trials"]
    assert len(rows) == 8 and all(set(r) == ROW_KEYS for r in rows)
    assert all(r["success"] + r["collision"] + r["timeout"] == 1 for r in rows)
    straight = on_disk["models"]["straight"]["levels"]
    assert (straight["easy"]["successes"], straight["moderate"]["collisions"]) == (2, 2)  # the scorer discriminates
    md = (out / "results.md").read_text()
    assert "| straight | 100% (2/2) [34-100] | 0% (0/2) [0-66] |" in md
    assert (out / "success.png").stat().st_size > 0 and not (out / "finetune.png").exists()
    assert sorted(p.name for p in (out / "trajectories").iterdir()) == ["easy_ahead.png", "moderate_blocked.png"]
    assert sorted(p.name for p in (out / "gifs").iterdir()) == ["m0_ahead_run0.mp4", "m1_ahead_run0.mp4"]
    assert [r["gif"] for r in rows if r["gif"]] == ["m0_ahead_run0.mp4", "m1_ahead_run0.mp4"]
    # Same seed, same trials: the table is reproducible.
    again, _ = _eval(helpers, tmp_path / "again", f"checkpoints=[{run_ckpt},straight]", "suite=scenes",
                     f"suite.path={scene_folder}", "runs=2", "gifs=0", "seed=7", "trajectory_plots=false")  # fmt: skip
    assert [dict(r, gif=None) for r in again["trials"]] == [dict(r, gif=None) for r in rows]


def test_offline_suite_scores_the_runs_validation_demos(run_ckpt, tmp_path, helpers):
    results, out = _eval(helpers, tmp_path, f"checkpoint={run_ckpt}", "suite=offline", "offline.max_windows=16")
    m = results["models"]["viden"]["offline"]
    assert m["demos"] == 1 and m["windows"] == 16 and m["steps"] == 32  # val_fraction 0.25 of 4 demos
    assert 0 < m["ade"] < m["fde"] + 1e-6 and 0 <= m["heading_deg"] <= 180
    assert "ADE (m)" in (out / "results.md").read_text()


def test_offline_ablations_score_the_same_windows(run_ckpt, tmp_path, helpers):
    results, out = _eval(helpers, tmp_path, f"checkpoint={run_ckpt}", "suite=offline", "offline.max_windows=16",
                         "offline.ablations=[depth_mirrored,no_targets]")  # fmt: skip
    m = results["models"]["viden"]["offline"]
    assert list(m["ablations"]) == ["depth_mirrored", "no_targets"]
    for a in m["ablations"].values():
        assert a["windows"] == m["windows"] == 16 and a["demos"] == m["demos"] and a["ade"] > 0
    assert m["ablations"]["no_targets"]["ade"] != m["ade"]  # the same noise: only the inputs differ
    text = (out / "results.md").read_text()
    assert "Input ablations" in text and "| depth_mirrored | no_targets |" in text
    ceiling = m["ade_plan_mirrored"]
    assert f"| {m['ablations']['depth_mirrored']['ade']:.3f} (" in text and f"| {ceiling:.3f} (" in text
    with pytest.raises(ValueError, match=r"offline\.ablations: unknown \['depth'\]"):
        _eval(helpers, tmp_path / "bad", f"checkpoint={run_ckpt}", "suite=offline", "offline.ablations=[depth]")


def test_a_viden_m_offline_scores_its_windows_in_search_without_each_memory_input(run_ckpt, tmp_path, helpers):
    from dataclasses import asdict

    import torch

    from viden.evaluation.policies import checkpoint_config
    from viden.models.io import load_policy, save_policy
    from viden.models.viden import ViDEN, VidenConfig
    from viden.scanmemory import MemorySpec, RasterGrid

    paper, _ = load_policy(run_ckpt)
    spec = MemorySpec(memory_s=2.0, grid=RasterGrid(ahead=4.0, behind=2.0, side=3.0, cell=0.25))
    torch.manual_seed(0)
    fields = {**asdict(paper.config), "memory_inputs": spec, "raster_channels": (8, 8, 16, 16)}
    policy = ViDEN(VidenConfig(**fields), paper.normalizer).eval()
    model_cfg = checkpoint_config(run_ckpt)["model_cfg"]
    model_cfg = {**model_cfg, "config": {**model_cfg["config"], **asdict(policy.config)}}
    ckpt = save_policy(tmp_path / "m" / "last.ckpt", policy, model_cfg, checkpoint_config(run_ckpt)["config"])
    demos = checkpoint_config(run_ckpt)["config"]["data"]["path"]  # all 4 demos: the last one searches throughout
    results, out = _eval(helpers, tmp_path, f"checkpoint={ckpt}", "suite=offline", "offline.max_windows=64",
                         f"offline.path={demos}", "offline.ablations=[search_hidden,raster_cleared]")  # fmt: skip
    m = next(iter(results["models"].values()))["offline"]
    assert m["searching"] > 0 and m["ablations"]["search_hidden"]["searching"] == m["searching"]
    assert m["ablations"]["search_hidden"]["ade_searching"] != m["ade_searching"]  # the search token counts
    assert m["ablations"]["raster_cleared"]["ade"] != m["ade"]
    text = (out / "results.md").read_text()
    assert "The windows in search" in text and f"| {m['searching']} | {m['ade_searching']:.3f} |" in text
    # the paper's inputs have no search state to take away: refused before scoring
    with pytest.raises(ValueError, match=r"offline\.ablations: \['search_hidden'\] take away ViDEN-M memory inputs"):
        _eval(helpers, tmp_path / "bad", f"checkpoint={run_ckpt}", "suite=offline", "offline.ablations=[search_hidden]")


def test_generalization_rows_are_keyed_by_minutes(tiny_ckpt, scene_folder, tmp_path, helpers):
    results, out = _eval(helpers, tmp_path, f"checkpoints=[{tiny_ckpt},{tiny_ckpt}]", "minutes=[0,10]", "suite=scenes",
                         f"suite.path={scene_folder}", "runs=1", "gifs=0", "max_scenes=1")  # fmt: skip
    assert list(results["models"]) == ["viden (0 min)", "viden (10 min)"]
    assert [m["minutes"] for m in results["models"].values()] == [0.0, 10.0]
    assert (out / "finetune.png").stat().st_size > 0


def test_the_fine_tuning_curve_takes_rows_with_the_same_minutes(tmp_path):
    """Two rows at 0 min (two zero-shot models) once made sorting compare their dicts and fail."""
    from viden.evaluation.plots import finetune_curve

    row = lambda m, r: {"minutes": m, "levels": {"indoor": {"rate": r}}}  # noqa: E731
    results = {"levels": ["indoor"], "models": {"a": row(0.0, 0.2), "b": row(0.0, 0.6), "c": row(5.0, 0.4)}}
    assert finetune_curve(results, tmp_path / "f.png").stat().st_size > 0


def test_legends_leave_out_the_runner_settings():
    from viden.evaluation.plots import legend_name, legend_names

    label = (
        "viden_m + selection (K=8, fallback 5) + monitor (memory 6 s, hold 0.5 m, view-cleared 0.15 m, escape 3 s, "
        "progress 0.5 m in 2 s within 1.5 m) (20.16 min) (n80_seed1)"
    )
    assert legend_name(label) == "viden_m + selection + monitor (20.16 min) (n80_seed1)"
    assert legend_name(label, minutes=False) == "viden_m + selection + monitor (n80_seed1)"
    assert legend_name("viden (0 min)", minutes=False) == "viden" and legend_name("reactive") == "reactive"
    # two rows that differ only in their settings keep them, so the legend still tells them apart
    assert legend_names(["a (K=8, b)", "c (K=8, b)"]) == ["a", "c"]
    assert legend_names(["a (K=8, b)", "a (K=4, b)"]) == ["a (K=8, b)", "a (K=4, b)"]


def test_fine_tuning_minutes_from_run_configs(tiny_demo_file):
    from viden.evaluation.run import fine_tuning_minutes

    zero = {"config": {"data": {"path": "outdoor.h5"}}}
    tuned = {"config": {"finetune": {"checkpoint": "x"}, "data": {"path": str(tiny_demo_file)}}}
    given = {"config": {"finetune": {"minutes": 10}}}
    # the tiny file holds 4 demos of 60 frames at 10 Hz: 24 s = 0.4 min
    assert fine_tuning_minutes(None, [zero, tuned, given], curve=True) == [0.0, 0.4, 10.0]
    assert fine_tuning_minutes(None, [zero], curve=False) == [None]
    assert fine_tuning_minutes([5, None], [zero, tuned], curve=True) == [5.0, None]
    # a reference policy (reactive) beside them is no point of the curve
    assert fine_tuning_minutes(None, [zero, {}], curve=True, references=[False, True]) == [0.0, None]
    with pytest.raises(ValueError, match="one entry per checkpoint"):
        fine_tuning_minutes([5], [zero, tuned], curve=True)


@pytest.mark.slow
def test_a_checkpoint_trained_at_experiment_tiny_end_to_end(trained_ckpt, scene_folder, tmp_path, helpers):
    results, _ = _eval(helpers, tmp_path, f"checkpoint={trained_ckpt}", "suite=scenes", f"suite.path={scene_folder}",
                         "runs=1", "gifs=0")  # fmt: skip
    assert list(results["models"]) == ["viden"] and len(results["trials"]) == 2
    s = results["models"]["viden"]["levels"]["easy"]
    assert s["successes"] + s["collisions"] + s["timeouts"] == s["trials"] == 1
    offline, _ = _eval(helpers, tmp_path / "offline", f"checkpoint={trained_ckpt}", "suite=offline")
    assert offline["models"]["viden"]["offline"]["demos"] == 1  # the training run's validation demo


def test_the_regression_baselines_are_evaluated_closed_loop(baseline_ckpts, scene_folder, tmp_path, helpers, caplog):
    """Table I's baseline rows: with backend=onnx (the eval default) they cannot be exported, so they run
    eagerly (a logged note, recorded per model) instead of failing the table."""
    ckpts = [str(baseline_ckpts["bc_convmlp"]), str(baseline_ckpts["vint_relative"]), "straight"]
    with caplog.at_level("INFO", logger="viden.evaluation.policies"):
        results, out = _eval(helpers, tmp_path, f"checkpoints=[{','.join(ckpts)}]", "backend=onnx", "suite=scenes",
                             f"suite.path={scene_folder}", "runs=1", "gifs=0", "trajectory_plots=false")  # fmt: skip
    assert sum("runs eagerly" in r.getMessage() for r in caplog.records) == 2
    assert not (out / "artifacts").exists() and results["backend"] == "onnx"
    assert list(results["models"]) == ["bc_convmlp", "vint_relative", "straight"]
    assert [m["backend"] for m in results["models"].values()] == ["eager", "eager", "reference"]
    for m in results["models"].values():
        for lv in ("easy", "moderate"):
            s = m["levels"][lv]
            assert s["trials"] == 1 and s["successes"] + s["collisions"] + s["timeouts"] == 1
    rows = results["trials"]
    assert len(rows) == 6 and sorted(r["model"] for r in rows) == [0, 0, 1, 1, 2, 2]
    assert all(r["success"] + r["collision"] + r["timeout"] == 1 and r["stops"] == 0 for r in rows)
    assert all(r["frames"] > 0 for r in rows)
    assert "| bc_convmlp |" in (out / "results.md").read_text()


def test_a_scene_the_robot_starts_stuck_in_is_refused_before_any_trial(tmp_path, helpers):
    from viden.sim.scene import SceneError

    folder = tmp_path / "courses"
    folder.mkdir()
    (folder / "tight.yaml").write_text(  # loads (a TurtleBot fits), but a Go2 (radius 0.35 m) starts in the tree
        "name: tight\nrobot_start: [0, 0, 0]\ntarget: {start: [4, 0]}\n"
        "obstacles:\n  - {type: cylinder, x: 0, y: 0.5, radius: 0.3}\n"
    )
    with pytest.raises(SceneError) as e:
        _eval(helpers, tmp_path, "checkpoint=straight", "suite=scenes", f"suite.path={folder}")
    assert str(e.value).startswith("scene tight (suite ") and "a robot of radius 0.35 m inside obstacles[0]" in str(
        e.value
    )
    assert not (tmp_path / "eval" / "results.json").exists()


@pytest.mark.slow
def test_runner_rows_score_one_checkpoint_with_each_option_set(tiny_ckpt, scene_folder, tmp_path, helpers):
    rows = "rows=[{},{candidates:3},{candidates:3,monitor:{enabled:true}}]"
    results, out = _eval(helpers, tmp_path, f"checkpoints=[{tiny_ckpt},straight]", "suite=scenes",
                         f"suite.path={scene_folder}", "runs=1", "gifs=0", "trajectory_plots=false", rows)  # fmt: skip
    labels = list(results["models"])
    assert labels == ["viden", "viden + selection (K=3)", "viden + selection (K=3) + monitor", "straight"]
    runners = [results["models"][lb]["runner"] for lb in labels[:3]]
    assert [r["candidates"] for r in runners] == [1, 3, 3]
    assert [r["monitor"]["enabled"] for r in runners] == [False, False, True]
    assert runners[0]["selection"]["margin"] == 0.1 and results["models"]["straight"]["runner"] is None
    assert [results["models"][lb]["backend"] for lb in labels] == ["eager"] * 3 + ["reference"]
    assert len(results["trials"]) == 4 * 2
    assert "| viden + selection (K=3) + monitor |" in (out / "results.md").read_text()


def test_an_eval_run_ends_with_one_summary_line(scene_folder, tmp_path, helpers, capsys, caplog):
    with caplog.at_level("INFO", logger="viden.evaluation.run"):
        _, out = _eval(helpers, tmp_path, "checkpoint=straight", "suite=scenes", f"suite.path={scene_folder}", "runs=1",
                       "gifs=0", "trajectory_plots=false")  # fmt: skip
    line = f"eval finished: results {out / 'results.json'} (results.md and the figures beside it)"
    printed = capsys.readouterr().out.splitlines()
    assert printed.count(line) == 1 and printed[-1] == line
    assert [r.getMessage() for r in caplog.records].count(line) == 1


@pytest.mark.slow
def test_a_second_eval_of_a_checkpoint_reuses_its_export_and_artifact_runs_a_folder(
    tiny_ckpt, scene_folder, tmp_path, helpers, monkeypatch, caplog
):
    import viden.deploy.export as export

    real, exported = export.export_artifact, []

    def counting(policy, settings, out, formats=("onnx",), optimize=True, trained_on=None):
        exported.append(Path(out))
        return real(policy, settings, out, formats, optimize=False, trained_on=trained_on)  # half the export time

    monkeypatch.setattr(export, "export_artifact", counting)
    cache = tmp_path / "cache"
    scenes = ("suite=scenes", f"suite.path={scene_folder}", "runs=1", "max_scenes=1", "gifs=0",
              "trajectory_plots=false")  # fmt: skip
    ckpt = (f"checkpoint={tiny_ckpt}", "backend=onnx", f"artifact_cache={cache}", *scenes)
    first, out = _eval(helpers, tmp_path / "first", *ckpt)
    folder = Path(first["models"]["viden"]["artifact"])
    assert len(exported) == 1 and folder.parent == cache and (folder / "runner.yaml").is_file()
    assert first["models"]["viden"]["backend"] == "onnx" and not (out / "artifacts").exists()
    with caplog.at_level("INFO", logger="viden.evaluation.policies"):
        second, _ = _eval(helpers, tmp_path / "second", *ckpt)
    assert len(exported) == 1  # the same checkpoint file and options: nothing exported
    assert sum("reusing its ONNX export" in r.getMessage() for r in caplog.records) == 1
    assert second["models"]["viden"]["artifact"] == str(folder) and second["trials"] == first["trials"]
    other, _ = _eval(helpers, tmp_path / "other", *ckpt, "runner.candidates=2")  # other options: another export
    assert len(exported) == 2 and other["models"]["viden + selection (K=2)"]["artifact"] != str(folder)
    # artifact=<folder>: that folder, as it was exported, and nothing else
    ran, _ = _eval(helpers, tmp_path / "folder", f"artifact={folder}", "backend=onnx", *scenes)
    assert len(exported) == 2 and list(ran["models"]) == [folder.name]
    row = ran["models"][folder.name]
    assert (row["backend"], row["artifact"], row["runner"]["candidates"]) == ("onnx", str(folder), 1)
    assert ran["trials"] == first["trials"]  # the same seed and the same graphs
    with pytest.raises(ValueError, match=r"exported for robot 'go2', the evaluation drives 'turtlebot3'"):
        _eval(helpers, tmp_path / "robot", f"artifact={folder}", "robot=turtlebot3", *scenes)
    with pytest.raises(ValueError, match="not both"):
        _eval(helpers, tmp_path / "both", f"artifact={folder}", f"checkpoint={tiny_ckpt}", *scenes)


@pytest.mark.slow
def test_backend_openvino_runs_the_export_in_openvino(tiny_ckpt, scene_folder, tmp_path, helpers, monkeypatch):
    import viden.deploy.export as export

    real = export.export_artifact

    def unoptimised(policy, settings, out, formats=("onnx",), optimize=True, trained_on=None):
        return real(policy, settings, out, formats, optimize=False, trained_on=trained_on)  # half the export time

    monkeypatch.setattr(export, "export_artifact", unoptimised)
    scenes = ("suite=scenes", f"suite.path={scene_folder}", "runs=1", "max_scenes=1", "gifs=0",
              "trajectory_plots=false", "artifact_cache=null")  # fmt: skip
    with pytest.raises(ValueError, match="precision=bf16: expected fp32, or bf16 with backend=openvino"):
        _eval(helpers, tmp_path / "bad", f"checkpoint={tiny_ckpt}", "backend=onnx", "precision=bf16", *scenes)
    results, out = _eval(helpers, tmp_path, f"checkpoint={tiny_ckpt}", "backend=openvino", *scenes)
    assert (results["backend"], results["precision"]) == ("openvino", "fp32")
    row = results["models"]["viden"]
    assert row["backend"] == "openvino" and Path(row["artifact"]) == out / "artifacts" / "m0"
    assert (out / "artifacts" / "m0" / "openvino.yaml").is_file()  # converted once, before the trials


@pytest.mark.parametrize(("override", "needle"), [
    ("workers=-1", "eval: workers=-1, expected a whole number of processes >= 1 (or null: min(2, CPUs))"),
    ("workers=0", "eval: workers=0, expected a whole number of processes >= 1"),
    ("runs=0", "eval: runs = 0, expected a whole number from 1 to 1000"),
])  # fmt: skip
def test_workers_and_runs_below_one_are_refused_not_run_or_ignored(scene_folder, tmp_path, helpers, override, needle):
    from viden.errors import ConfigError
    from viden.evaluation.suites import SuiteError

    cfg = helpers.compose_config("eval", ["checkpoint=straight", "suite=scenes", f"suite.path={scene_folder}",
                                          "progress=false", "backend=eager", override], tmp_path / "eval")  # fmt: skip
    with pytest.raises((ConfigError, SuiteError)) as e:
        evaluate(cfg)
    assert str(e.value).startswith(needle)
    assert not (tmp_path / "eval" / "results.json").exists() and not (tmp_path / "eval" / "trials.jsonl").exists()


def test_fine_tuning_curves_follow_the_checkpoint_each_row_started_from(tmp_path):
    from viden.evaluation.plots import finetune_curve
    from viden.evaluation.report import finetune_curves as curves

    def row(minutes, sha, start=None, rate=0.5):
        cell = {"rate": rate, "rate_low": rate / 2, "rate_high": (1 + rate) / 2}
        return {"minutes": minutes, "checkpoint_sha256": sha, "finetuned_from": start, "levels": {"indoor": cell}}

    models = {
        "viden": row(0.0, "a"), "viden_m": row(0.0, "b"), "reactive": row(None, None),
        "viden 5": row(5.0, "c", "a"), "viden 10 s0": row(10.0, "d", "a"), "viden 10 s1": row(10.0, "e", "a", 0.7),
        "viden_m 5": row(5.0, "f", "b"), "other 5": row(5.0, "g", "zzzzzzzzzz"),
    }  # fmt: skip
    assert curves(models) == {
        "viden": [(0.0, "viden"), (5.0, "viden 5"), (10.0, "viden 10 s0"), (10.0, "viden 10 s1")],
        "viden_m": [(0.0, "viden_m"), (5.0, "viden_m 5")],
        "from zzzzzzzz": [(5.0, "other 5")],
    }
    # minutes given by hand (no recorded start) join the one zero-shot row
    assert curves({"z": row(0.0, "a"), "t": row(10.0, "a")}) == {"z": [(0.0, "z"), (10.0, "t")]}
    assert finetune_curve({"levels": ["indoor"], "models": models}, tmp_path / "f.png").stat().st_size > 0
