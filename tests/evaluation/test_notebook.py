"""notebooks/success_tables.ipynb runs on a small sweep of results and shows the tables against the paper."""

from __future__ import annotations

from pathlib import Path

import pytest

from viden.evaluation.report import summarize, write_results

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "success_tables.ipynb"


def _rows(model: int, level: str, ok: int, n: int) -> list[dict]:
    return [{"model": model, "level": level, "success": i < ok, "collision": i >= ok, "timeout": False,
             "time_to_goal": 5.0 if i < ok else None, "path_length": 4.0, "min_clearance": 0.4}
            for i in range(n)]  # fmt: skip


def _write(folder: Path, suite: str, levels: list[str], counts: dict, names: list[str], minutes=None) -> None:
    rows = [r for m, per in enumerate(counts) for lv, (ok, n) in zip(levels, per) for r in _rows(m, lv, ok, n)]
    summary = summarize(rows, names, levels)
    models = {lab: {"name": "viden", "checkpoint": f"{lab}.ckpt", "minutes": None if minutes is None else minutes[i],
                    "levels": summary[lab]} for i, lab in enumerate(names)}  # fmt: skip
    write_results({"suite": suite, "kind": "closed_loop", "seed": 0, "robot": {"name": "go2"}, "levels": levels,
                   "published": {}, "models": models, "trials": rows}, folder)  # fmt: skip


def _kernel_env(tmp_path: Path) -> dict[str, str]:
    """Environment with a python3 kernelspec: the installed one, else one made in tmp_path."""
    from jupyter_client.kernelspec import find_kernel_specs

    env = {}
    if "python3" not in find_kernel_specs():
        from ipykernel.kernelspec import install

        install(prefix=str(tmp_path / "jupyter"))
        env["JUPYTER_PATH"] = str(tmp_path / "jupyter" / "share" / "jupyter")
    return env


def test_notebook_shows_sweep_tables_against_the_paper(tmp_path, monkeypatch):
    sweep = tmp_path / "multirun"
    _write(sweep / "0_model=viden", "table1", ["easy", "moderate", "hard"], [[(21, 25), (24, 25), (20, 25)]], ["viden"])
    _write(sweep / "1_model=other", "table1", ["easy", "moderate", "hard"], [[(25, 25), (12, 25), (3, 25)]], ["viden"])
    _write(tmp_path / "gen", "generalization", ["indoor"], [[(11, 25)], [(20, 25)]], ["zero", "ft"], [0.0, 10.0])
    for k, v in _kernel_env(tmp_path).items():
        monkeypatch.setenv(k, v)
    monkeypatch.setenv("VIDEN_RESULTS", f"{sweep}:{tmp_path / 'gen'}")
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend shows the figures
    nb = nbformat.read(NOTEBOOK, as_version=4)
    repo = {"metadata": {"path": str(NOTEBOOK.parents[1])}}
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3", resources=repo)
    client.execute()
    text = "\n".join(
        str(o.get("text", "")) + str(o.get("data", {}).get("text/markdown", ""))
        for c in nb.cells if c.cell_type == "code" for o in c.outputs
    )  # fmt: skip
    assert "3 results file(s): table1 (closed_loop, 2), generalization (closed_loop, 1)" in text
    assert (
        "| viden | 84% (21/25) [65-94] [-16 vs paper] | 96% (24/25) [80-99] [+0 vs paper] "
        "| 80% (20/25) [61-91] [-4 vs paper] |" in text
    )
    assert "| viden (job 1) | 100% (25/25) [87-100] [+0 vs paper] |" in text
    assert "| *paper: BC-ConvMLP* | *60%* | *48%* | *12%* |" in text
    assert "| zero | 44% (11/25) [27-63] [-11 vs paper] |" in text
    figures = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(figures) == 2  # success bars (both suites in one figure) and the fine-tuning curve


def test_notebook_reads_outputs_by_default_and_says_when_it_finds_no_results(tmp_path, monkeypatch):
    for k, v in _kernel_env(tmp_path).items():
        monkeypatch.setenv(k, v)
    monkeypatch.delenv("VIDEN_RESULTS", raising=False)
    (tmp_path / "outputs").mkdir()  # the default: outputs/ of the folder the notebook runs in, empty here
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    text = "\n".join(str(o.get("text", "")) for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "no results.json found in 'outputs'" in text and "0 results file(s)" in text
