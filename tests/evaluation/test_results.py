"""Results from files: a row of a results.json becomes a known summary, and the summaries a known table."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from viden.cli import main
from viden.evaluation.results import ResultsError, collect, read_summaries, row_summary, table

SUITE = """name: tiny
kind: closed_loop
runs: 5
levels:
  easy: {scenes: {_target_: viden.sim.suites.easy, seed: 0, n: 1}}
  hard: {scenes: {_target_: viden.sim.suites.hard, seed: 0, n: 1}}
published:
  viden: {label: ViDEN, easy: 100, hard: 84}
  bc_convmlp: {label: BC-ConvMLP, easy: 60, hard: 12}
"""


def _level(successes: int, collisions: int, fence: int, timeouts: int, low: float, high: float) -> dict:
    n = successes + collisions + timeouts
    return {"successes": successes, "trials": n, "rate": round(successes / n, 4), "rate_low": low,
            "rate_high": high, "collisions": collisions, "fence_hits": fence, "timeouts": timeouts,
            "mean_time_to_goal": 9.5, "mean_path_length": 6.25, "mean_min_clearance": 0.41}  # fmt: skip


# Wilson intervals at z = 1.96 of 5/5, 1/5 and 3/5 (tests/evaluation/test_report.py derives the formula).
EASY, HARD = _level(5, 0, 0, 0, 0.5655, 1.0), _level(1, 2, 1, 2, 0.0362, 0.6245)
REACTIVE_HARD = _level(3, 0, 0, 2, 0.2307, 0.8824)


def _results() -> dict:
    """A results.json of two rows on the tiny suite, as eval.py writes it (the fields a summary reads)."""
    code = {"viden": "0.1.0", "commit": "0123456789abcdef0123456789abcdef01234567", "dirty": False}
    return {
        "key": "k", "code": code, "suite": "tiny", "kind": "closed_loop", "seed": 0,
        "robot": {"name": "go2", "radius": 0.35}, "levels": ["easy", "hard"], "scene_seeds": {"easy": 0, "hard": 0},
        "published": {"viden": {"label": "ViDEN", "easy": 100, "hard": 84}},
        "models": {
            "viden_cpu": {"name": "viden_cpu", "checkpoint": "outputs/cpu/checkpoints/last.ckpt",
                          "checkpoint_sha256": "ab" * 32, "minutes": None, "backend": "onnx", "artifact": "a",
                          "runner": {}, "levels": {"easy": EASY, "hard": HARD}},
            "reactive": {"name": "reactive", "checkpoint": "reactive", "checkpoint_sha256": None, "minutes": None,
                         "backend": "reference", "artifact": None, "runner": None,
                         "levels": {"easy": EASY, "hard": REACTIVE_HARD}},
        },
        "trials": [{"model": 0}], "wall_s": 12.0,
    }  # fmt: skip


@pytest.fixture
def repo(tmp_path, monkeypatch):
    """A folder laid out as the repository, and the current folder: conf/suite/tiny.yaml, a results.json written on
    2026-12-18, a README.md without tables and a page with two generated blocks."""
    (tmp_path / "conf" / "suite").mkdir(parents=True)
    (tmp_path / "conf" / "suite" / "tiny.yaml").write_text(SUITE)
    run = tmp_path / "outputs" / "eval"
    run.mkdir(parents=True)
    (run / "results.json").write_text(json.dumps(_results()))
    stamp = time.mktime((2026, 12, 18, 12, 0, 0, 0, 0, -1))
    os.utime(run / "results.json", (stamp, stamp))
    (tmp_path / "README.md").write_text("# Front page\n\nNo table.\n")
    (tmp_path / "docs").mkdir()
    page = "# Page\n\nBefore.\n\n<!-- results:tiny -->\nold\n<!-- /results -->\n\n<!-- results:tiny failures -->\n"
    (tmp_path / "docs" / "page.md").write_text(page + "<!-- /results -->\n\nAfter.\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("viden.evaluation.results.suite_conf_dir", lambda: tmp_path / "conf" / "suite")
    return tmp_path


ADD = ["results", "add", "outputs/eval/results.json", "--row", "viden_cpu", "--model", "viden_cpu", "--paper", "viden",
       "--label", "ViDEN, `experiment=cpu`", "--command", "python eval.py checkpoint=outputs/cpu/checkpoints/last.ckpt "
       "suite=tiny", "--machine", "2-core VM"]  # fmt: skip


def test_add_writes_the_known_summary(repo, capsys):
    assert main(ADD) == 0
    assert "docs/results/tiny/viden_cpu.json: written" in capsys.readouterr().out
    summary = json.loads((repo / "docs" / "results" / "tiny" / "viden_cpu.json").read_text())
    assert summary == {
        "suite": "tiny", "row": "viden_cpu", "label": "ViDEN, `experiment=cpu`", "model": "viden_cpu",
        "paper": "viden", "levels": {"easy": EASY, "hard": HARD},
        "command": "python eval.py checkpoint=outputs/cpu/checkpoints/last.ckpt suite=tiny",
        "checkpoint": "outputs/cpu/checkpoints/last.ckpt", "checkpoint_sha256": "ab" * 32, "backend": "onnx",
        "runner": {}, "seed": 0, "scene_seeds": {"easy": 0, "hard": 0}, "robot": "go2",
        "code": {"viden": "0.1.0", "commit": "0123456789abcdef0123456789abcdef01234567", "dirty": False},
        "date": "2026-12-18", "machine": "2-core VM",
    }  # fmt: skip
    assert main(ADD) == 2  # never replaced without --force
    assert "viden_cpu.json exists: pass --force" in capsys.readouterr().err
    assert main([*ADD, "--force"]) == 0


def test_a_reference_row_is_compared_with_nothing_and_its_model_is_asked_for(repo, capsys):
    add = ["results", "add", "outputs/eval/results.json", "--row", "reactive", "--command", "python eval.py x"]
    assert main(add) == 2  # two rows: which one?
    assert "2 rows (viden_cpu, reactive): pick one with --model" in capsys.readouterr().err
    assert main([*add, "--model", "reactive", "--paper", "vint"]) == 2
    assert "--paper 'vint' is not a published row of suite 'tiny'; expected one of: viden" in capsys.readouterr().err
    assert main([*add, "--model", "reactive"]) == 0
    summary = json.loads((repo / "docs" / "results" / "tiny" / "reactive.json").read_text())
    assert (summary["label"], summary["paper"], summary["checkpoint_sha256"]) == ("reactive", None, None)
    assert summary["machine"] is None and summary["levels"]["hard"] == REACTIVE_HARD


def test_collect_writes_the_known_tables(repo, capsys):
    assert main(ADD) == 0
    assert main(["results", "add", "outputs/eval/results.json", "--row", "reactive", "--model", "reactive",
                 "--command", "python eval.py checkpoint=reactive suite=tiny"]) == 0  # fmt: skip
    assert main(["results", "collect", "--check"]) == 1  # the page still holds "old"
    assert f"{Path('docs', 'page.md')}: its results tables differ from docs/results" in capsys.readouterr().out
    assert main(["results", "collect"]) == 0
    assert (repo / "docs" / "page.md").read_text() == (
        "# Page\n\nBefore.\n\n"
        "<!-- results:tiny -->\n\n"
        "| Model | easy | hard |\n"
        "| --- | --- | --- |\n"
        "| ViDEN, `experiment=cpu` | 100% (5/5) [57-100] / 100% | 20% (1/5) [4-62] / 84% |\n"
        "| reactive | 100% (5/5) [57-100] | 60% (3/5) [23-88] |\n"
        "| BC-ConvMLP | — / 60% | — / 12% |\n\n"
        "<!-- /results -->\n\n"
        "<!-- results:tiny failures -->\n\n"
        "| Model | easy | hard |\n"
        "| --- | --- | --- |\n"
        "| ViDEN, `experiment=cpu` | 0 / 0 | 2 (1 fence) / 2 |\n"
        "| reactive | 0 / 0 | 0 / 2 |\n\n"
        "<!-- /results -->\n\nAfter.\n"
    )
    capsys.readouterr()
    assert main(["results", "collect", "--check"]) == 0
    assert main(["results", "collect"]) == 0
    assert "every results table agrees with docs/results" in capsys.readouterr().out


def test_sources_and_the_tables_before_any_row_is_measured(repo):
    assert table("tiny", []) == (
        "| Model | easy | hard |\n| --- | --- | --- |\n| ViDEN | — / 100% | — / 84% |\n"
        "| BC-ConvMLP | — / 60% | — / 12% |"
    )
    assert table("tiny", [], "sources") == "No row of `tiny` is measured yet."
    summary = {**row_summary(_results(), "python eval.py a|b", "reactive", date="2026-12-18"), "row": "reactive"}
    assert table("tiny", [summary], "sources") == (
        "| Model | command | checkpoint sha256 | code | date | machine |\n"
        "| --- | --- | --- | --- | --- | --- |\n"
        "| reactive | `python eval.py a\\|b` | — | 0.1.0 `01234567` | 2026-12-18 | — |"
    )
    with pytest.raises(ResultsError, match=r"suite 'tine': no conf/suite/tine\.yaml and no measured row"):
        table("tine", [])
    with pytest.raises(ResultsError, match="view 'chart' of suite 'tiny': expected one of table, failures, sources"):
        table("tiny", [], "chart")


def test_a_summary_edited_by_hand_is_refused_or_shows_as_stale(repo, capsys):
    assert main(ADD) == 0
    assert main(["results", "collect"]) == 0
    path = repo / "docs" / "results" / "tiny" / "viden_cpu.json"
    summary = json.loads(path.read_text())
    summary["levels"]["hard"]["successes"] = 2  # a number typed in: its rate and counts now disagree
    path.write_text(json.dumps(summary))
    with pytest.raises(ResultsError, match=r"viden_cpu.json: level 'hard': rate=0.2 disagrees with 2/5"):
        read_summaries("docs/results")
    assert main(["results", "collect", "--check"]) == 2
    # Edited consistently, the summary reads, and the page no longer agrees with it.
    summary["levels"]["hard"].update(rate=0.4, rate_low=0.1176, rate_high=0.7693, timeouts=1)
    path.write_text(json.dumps(summary))
    assert set(collect("docs/results", ["docs"])) == {Path("docs", "page.md")}
    capsys.readouterr()
    assert main(["results", "collect", "--check"]) == 1
    summary["levels"]["hard"]["timeouts"] = 0  # 2 + 2 + 0 != 5
    path.write_text(json.dumps(summary))
    with pytest.raises(ResultsError, match=r"2 successes \+ 2 collisions \+ 0 timeouts != 5 trials"):
        read_summaries("docs/results")
    path.rename(path.with_name("other.json"))
    with pytest.raises(ResultsError, match=r"holds row 'viden_cpu' of suite 'tiny'; expected <suite>/<row>\.json"):
        read_summaries("docs/results")


def test_a_grouped_row_shows_only_in_the_blocks_that_name_its_group(repo, capsys):
    assert main(ADD) == 0
    ablation = ["results", "add", "outputs/eval/results.json", "--row", "reactive_ablation", "--model", "reactive",
                "--label", "reactive, ablated", "--group", "ablations", "--command", "python eval.py x"]  # fmt: skip
    assert main([*ablation[:-4], "--group", "all", "--command", "python eval.py x"]) == 2
    assert "--group 'all': expected lower-case letters" in capsys.readouterr().err
    assert main(ablation) == 0
    summary = json.loads((repo / "docs" / "results" / "tiny" / "reactive_ablation.json").read_text())
    assert summary["group"] == "ablations"
    assert "group" not in json.loads((repo / "docs" / "results" / "tiny" / "viden_cpu.json").read_text())
    page = repo / "docs" / "page.md"
    page.write_text(
        "<!-- results:tiny +ablations -->\n<!-- /results -->\n\n"
        "<!-- results:tiny failures +all -->\n<!-- /results -->\n"
    )
    assert main(["results", "collect"]) == 0
    text = page.read_text()
    grouped, everything = text.split("<!-- results:tiny failures +all -->")
    # the group's block: its row alone, without the published rows nobody measured
    assert "| reactive, ablated | 100% (5/5) [57-100] | 60% (3/5) [23-88] |" in grouped
    assert "ViDEN" not in grouped and "BC-ConvMLP" not in grouped
    assert "| ViDEN, `experiment=cpu` | 0 / 0 | 2 (1 fence) / 2 |" in everything
    assert "| reactive, ablated | 0 / 0 | 0 / 2 |" in everything
    readme = repo / "docs" / "readme_like.md"
    readme.write_text("<!-- results:tiny -->\n<!-- /results -->\n")
    assert main(["results", "collect"]) == 0
    assert "ablated" not in readme.read_text() and "ViDEN, `experiment=cpu`" in readme.read_text()
