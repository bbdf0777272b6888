"""Results from files: one small summary per measured row, and the tables of the pages written from them.

An evaluation's ``results.json`` (``viden.evaluation.report``) holds every trial of every row it ran. What a
table of the README or of ``docs/`` shows is one row of it, so each measured row is committed as a summary of a
few hundred bytes, ``docs/results/<suite>/<row>.json`` (:func:`row_summary`, ``viden results add``)::

    {"suite": "table1", "row": "viden_cpu", "label": "ViDEN, `experiment=cpu`",
     "model": "viden_cpu" (the row's model name in results.json), "paper": "viden" (the published row it is
     compared with, a key of the suite's ``published``) | null,
     "levels": {level: {"successes", "trials", "rate", "rate_low", "rate_high" (95 % Wilson interval),
                        "collisions", "fence_hits", "timeouts", "mean_time_to_goal", "mean_path_length",
                        "mean_min_clearance"}},
     "command": the command that produced the results, "checkpoint": str, "checkpoint_sha256": str | null,
     "backend": str | null, "runner": {runner options} | null, "seed": int, "scene_seeds": {level: int},
     "robot": str, "code": {"viden", "commit", "dirty"}, "date": "YYYY-MM-DD", "machine": str | null,
     "group": str (only in a grouped row: an ablation, a study's points)}

No weights and no trials: the trials stay in the run folder that ``checkpoint_sha256`` and ``code`` name.

The pages hold generated blocks, each between a line ``<!-- results:<suite> [view] [+group] -->`` and a line
``<!-- /results -->``. :func:`collect` rewrites exactly those blocks from the summaries (``viden results
collect``) and leaves every other line as it is. A block shows the rows without a group; ``+<group>`` shows that
group's rows instead, ``+all`` every row (a study's rows stay out of the README's tables and still have their
summaries). Views:

- ``table`` (the default): rows = measured rows, columns = the suite's levels; a cell reads
  "96% (24/25) [80-99] / 96%": our rate, counts and 95 % Wilson interval, then the paper's number where the
  paper has one for the row's ``paper`` model. A model of the paper with no measured row yet gets a row of
  "— / <paper>" cells, so that the table always shows what it is compared against.
- ``failures``: per level, collisions (of them with the arena's fence) / timeouts.
- ``sources``: per row, the command, the checkpoint's sha256, the code's commit, the date and the machine.

Rows are ordered by the paper's order of their ``paper`` model, then by row name; a summary whose counts and
rates disagree (a number typed by hand) is refused, naming the file, the level and the field.
"""

from __future__ import annotations

import datetime
import json
import os
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from viden.evaluation.report import cell, wilson_interval
from viden.evaluation.suites import suite_conf_dir

LEVEL_FIELDS = (
    "successes",
    "trials",
    "rate",
    "rate_low",
    "rate_high",
    "collisions",
    "fence_hits",
    "timeouts",
    "mean_time_to_goal",
    "mean_path_length",
    "mean_min_clearance",
)
OPTIONAL_LEVEL_FIELDS = ("escaped_trials",)
"""Level fields a summary carries where its ``results.json`` has them (evaluations since the way out of a stop)."""
VIEWS = ("table", "failures", "sources")


def _level_fields(level: dict[str, Any]) -> dict[str, Any]:
    """A level's summary fields: every one of :data:`LEVEL_FIELDS`, and those of :data:`OPTIONAL_LEVEL_FIELDS` that
    the level has."""
    return {f: level.get(f) for f in LEVEL_FIELDS} | {f: level[f] for f in OPTIONAL_LEVEL_FIELDS if f in level}


ROW_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")
BLOCK = re.compile(
    r"^<!-- results:(?P<suite>[\w.-]+)(?: (?P<view>\w+))?(?: \+(?P<group>[a-z0-9][a-z0-9_.-]*))? -->\n.*?"
    r"^<!-- /results -->$",
    re.M | re.S,
)
ALL_GROUPS = "all"
"""``+all`` in a block's marker: every row, grouped or not."""
ABSENT = "—"


class ResultsError(ValueError):
    """A results file, summary or page that cannot be used, named with the field and the value found."""


# --- summaries ----------------------------------------------------------------------------------------------
def row_summary(
    results: dict[str, Any],
    command: str,
    model: str | None = None,
    label: str | None = None,
    paper: str | None = None,
    date: str | None = None,
    machine: str | None = None,
    source: str = "results.json",
    group: str | None = None,
) -> dict[str, Any]:
    """The summary of one row of a closed-loop ``results.json``.

    Args:
        results: the parsed ``results.json`` of ``eval.py``.
        command: the command that produced it, as it was typed (kept in the summary for whoever reproduces it).
        model: the row's label in ``results["models"]``; None when it holds exactly one row.
        label: the row's label in the tables; None = ``model``.
        paper: the published model (a key of ``results["published"]``) the row is compared with; None = the row's
            model name when the paper has it, else no comparison. "" = no comparison.
        date: "YYYY-MM-DD" the evaluation ran; None = today.
        machine: the machine it ran on, in words (for example "2-core Intel Xeon VM"); None = unknown.
        source: the file ``results`` came from, for the error messages.
        group: the row's group (an ablation, a study), shown only by blocks that name it; None = none.

    Returns:
        The summary dict (the module's docstring lists its fields).
    """
    if results.get("kind") != "closed_loop":
        raise ResultsError(f"{source}: kind {results.get('kind')!r}: only closed-loop results have rows of rates")
    models = results.get("models") or {}
    if model is None:
        if len(models) != 1:
            raise ResultsError(f"{source}: {len(models)} rows ({', '.join(models)}): pick one with --model <label>")
        model = next(iter(models))
    if model not in models:
        raise ResultsError(f"{source}: no row {model!r}; its rows are: {', '.join(models)}")
    m = models[model]
    published = results.get("published") or {}
    name = str(m.get("name", model))
    if paper is None:
        paper = name if name in published else None
    elif paper == "":
        paper = None
    elif paper not in published:
        raise ResultsError(
            f"{source}: --paper {paper!r} is not a published row of suite {results.get('suite')!r}; "
            f"expected one of: {', '.join(published) or '(none)'}"
        )
    if not command.strip():
        raise ResultsError("--command is empty: give the command that produced the results")
    if date is not None and not re.fullmatch(r"\d{4}-\d{2}-\d{2}", date):
        raise ResultsError(f"--date {date!r}: expected YYYY-MM-DD")
    if group is not None and (not ROW_NAME.match(group) or group == ALL_GROUPS):
        raise ResultsError(f"--group {group!r}: expected lower-case letters, digits, '_', '.' or '-', and not 'all'")
    robot = results.get("robot")
    summary = {
        "suite": str(results["suite"]),
        "row": "",
        "label": label or model,
        "model": name,
        "paper": paper,
        "levels": {lv: _level_fields(m["levels"][lv]) for lv in results["levels"]},
        "command": command.strip(),
        "checkpoint": _portable(str(m.get("checkpoint", ""))),
        "checkpoint_sha256": m.get("checkpoint_sha256"),
        "backend": m.get("backend"),
        "runner": m.get("runner"),
        "seed": results.get("seed"),
        "scene_seeds": results.get("scene_seeds") or {},
        "robot": robot.get("name") if isinstance(robot, dict) else robot,
        "code": results.get("code"),
        "date": date or datetime.date.today().isoformat(),
        "machine": machine,
    }
    return summary | ({"group": group} if group is not None else {})


def _portable(path: str) -> str:
    """A checkpoint path as the summary keeps it: relative paths and reference names as they are, an absolute path
    relative to the current folder when it lies below it, else its last three parts (``<run>/checkpoints/x.ckpt``):
    no path of one machine goes into the repository."""
    p = Path(path)
    if not p.is_absolute():
        return path
    try:
        return p.relative_to(Path.cwd()).as_posix()
    except ValueError:
        return Path(*p.parts[-3:]).as_posix()


def add_row(
    results_file: str | Path, root: str | Path, row: str, command: str, force: bool = False, **fields: Any
) -> Path:
    """Writes the summary of one row of ``results_file`` to ``root/<suite>/<row>.json``; returns its path.

    Args:
        results_file: an evaluation's ``results.json``.
        root: the summaries' folder (``docs/results``).
        row: the row's file name, lower case (``[a-z0-9_.-]``).
        command: the command that produced ``results_file``.
        force: replace an existing summary of that name (refused otherwise).
        **fields: ``model``, ``label``, ``paper``, ``date`` (default: the day ``results_file`` was written),
            ``machine`` and ``group`` of :func:`row_summary`.
    """
    results_file = Path(results_file)
    if not ROW_NAME.match(row):
        raise ResultsError(f"--row {row!r}: expected lower-case letters, digits, '_', '.' or '-'")
    try:
        results = json.loads(results_file.read_text())
    except OSError as e:
        raise ResultsError(f"{results_file}: cannot read it ({e.strerror})") from e
    except json.JSONDecodeError as e:
        raise ResultsError(f"{results_file}: not JSON (line {e.lineno}: {e.msg})") from e
    if fields.get("date") is None:
        fields["date"] = datetime.date.fromtimestamp(results_file.stat().st_mtime).isoformat()
    summary = row_summary(results, command, source=str(results_file), **fields)
    summary["row"] = row
    path = Path(root) / summary["suite"] / f"{row}.json"
    if path.exists() and not force:
        raise ResultsError(f"{path} exists: pass --force to replace it")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(summary, indent=1, ensure_ascii=False) + "\n")
    os.replace(tmp, path)
    return path


def check_summary(summary: dict[str, Any], source: str) -> None:
    """Refuses a summary whose numbers disagree with each other: per level, the rate and its Wilson interval must be
    those of the counts (rounded to 4 decimals, as ``report.level_summary`` writes them), and successes,
    collisions and timeouts must add up to the trials."""
    for key in ("suite", "row", "label", "levels", "command"):
        if key not in summary:
            raise ResultsError(f"{source}: field {key!r} missing")
    if Path(source).stem != summary["row"] or Path(source).parent.name != summary["suite"]:
        raise ResultsError(
            f"{source}: holds row {summary['row']!r} of suite {summary['suite']!r}; "
            f"expected <suite>/<row>.json, the path `viden results add` writes"
        )
    for lv, s in summary["levels"].items():
        needed = ("successes", "trials", "rate", "rate_low", "rate_high", "collisions", "timeouts")
        missing = [f for f in needed if not isinstance(s.get(f), (int, float))]
        if missing:
            raise ResultsError(f"{source}: level {lv!r}: field {missing[0]!r} missing or not a number")
        k, n = s["successes"], s["trials"]
        if not (isinstance(k, int) and isinstance(n, int) and 0 <= k <= n):
            raise ResultsError(f"{source}: level {lv!r}: successes={k}, trials={n}: expected 0 <= successes <= trials")
        low, high = wilson_interval(k, n)
        expected = {"rate": round(k / n, 4) if n else 0.0, "rate_low": round(low, 4), "rate_high": round(high, 4)}
        for f, want in expected.items():
            if abs(float(s[f]) - want) > 1e-9:
                raise ResultsError(
                    f"{source}: level {lv!r}: {f}={s[f]} disagrees with {k}/{n} (expected {want}): "
                    f"write summaries with `viden results add`, not by hand"
                )
        if k + s["collisions"] + s["timeouts"] != n:
            raise ResultsError(
                f"{source}: level {lv!r}: {k} successes + {s['collisions']} collisions + {s['timeouts']} timeouts "
                f"!= {n} trials"
            )


def read_summaries(root: str | Path) -> dict[str, list[dict[str, Any]]]:
    """Every summary under ``root`` (``<suite>/<row>.json``), checked (:func:`check_summary`), by suite."""
    out: dict[str, list[dict[str, Any]]] = {}
    for path in sorted(Path(root).glob("*/*.json")):
        try:
            summary = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ResultsError(f"{path}: not JSON (line {e.lineno}: {e.msg})") from e
        check_summary(summary, str(path))
        out.setdefault(summary["suite"], []).append(summary)
    return out


# --- tables -------------------------------------------------------------------------------------------------
def suite_spec(suite: str, conf_dir: str | Path | None = None) -> tuple[list[str], dict[str, dict[str, Any]]] | None:
    """(levels, published) of ``conf/suite/<suite>.yaml``, read as plain YAML (no scene is drawn); None without
    such a file."""
    path = Path(conf_dir or suite_conf_dir()) / f"{suite}.yaml"
    if not path.is_file():
        return None
    spec = yaml.safe_load(path.read_text()) or {}
    return list(spec.get("levels") or {}), dict(spec.get("published") or {})


def _columns(spec_levels: list[str], rows: list[dict[str, Any]]) -> list[str]:
    levels = list(spec_levels)
    for r in rows:
        levels += [lv for lv in r["levels"] if lv not in levels]
    return levels


def _ordered(rows: list[dict[str, Any]], published: dict[str, Any]) -> list[dict[str, Any]]:
    order = {name: i for i, name in enumerate(published)}
    return sorted(rows, key=lambda r: (order.get(r.get("paper"), len(order)), r["row"]))


def _table(header: list[str], body: Iterable[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    return lines + ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in body]


def _ours(level: dict[str, Any] | None) -> str:
    return ABSENT if level is None else cell(level)


def _paper(value: Any) -> str:
    return f"{value:g}%" if isinstance(value, (int, float)) else ""


def table(
    suite: str,
    rows: list[dict[str, Any]],
    view: str = "table",
    conf_dir: str | Path | None = None,
    unmeasured: bool = True,
) -> str:
    """The Markdown of one generated block (without its marker lines): ``view`` of ``suite``'s measured ``rows``;
    ``unmeasured``: the table view also shows each published row that no measured row is compared with."""
    if view not in VIEWS:
        raise ResultsError(f"view {view!r} of suite {suite!r}: expected one of {', '.join(VIEWS)}")
    spec = suite_spec(suite, conf_dir)
    if spec is None and not rows:
        raise ResultsError(f"suite {suite!r}: no conf/suite/{suite}.yaml and no measured row")
    spec_levels, published = spec or ([], {})
    levels, rows = _columns(spec_levels, rows), _ordered(rows, published)
    if view == "table":
        body = []
        for r in rows:
            paper = published.get(r.get("paper")) or {}
            cells = [_ours(r["levels"].get(lv)) + (f" / {_paper(paper[lv])}" if lv in paper else "") for lv in levels]
            body.append([r["label"], *cells])
        measured = {r.get("paper") for r in rows}
        for name, p in published.items():
            if unmeasured and name not in measured:
                cells = [f"{ABSENT} / {_paper(p[lv])}" if lv in p else ABSENT for lv in levels]
                body.append([str(p.get("label", name)), *cells])
        if not body:
            return f"No row of `{suite}` is measured yet."
        return "\n".join(_table(["Model", *levels], body))
    if not rows:
        return f"No row of `{suite}` is measured yet."
    if view == "failures":
        body = [[r["label"], *(_failures(r["levels"].get(lv)) for lv in levels)] for r in rows]
        return "\n".join(_table(["Model", *levels], body))
    body = [
        [
            r["label"],
            f"`{r['command']}`",
            f"`{(r.get('checkpoint_sha256') or '')[:12]}`" if r.get("checkpoint_sha256") else ABSENT,
            _code(r.get("code")),
            str(r.get("date") or ABSENT),
            str(r.get("machine") or ABSENT),
        ]
        for r in rows
    ]
    return "\n".join(_table(["Model", "command", "checkpoint sha256", "code", "date", "machine"], body))


def _failures(level: dict[str, Any] | None) -> str:
    if level is None:
        return ABSENT
    fence = level.get("fence_hits") or 0
    collisions = f"{level['collisions']} ({fence} fence)" if fence else str(level["collisions"])
    return f"{collisions} / {level['timeouts']}"


def _code(code: dict[str, Any] | None) -> str:
    if not code:
        return ABSENT
    commit = code.get("commit")
    text = f"{code.get('viden', '?')} `{commit[:8]}`" if commit else str(code.get("viden", "?"))
    return text + (" (changed)" if code.get("dirty") else "")


# --- pages --------------------------------------------------------------------------------------------------
def render(
    text: str, summaries: dict[str, list[dict[str, Any]]], conf_dir: str | Path | None = None, source: str = "<page>"
) -> str:
    """``text`` with every generated block rewritten from ``summaries`` (:func:`read_summaries`)."""

    def block(m: re.Match) -> str:
        suite, view, group = m.group("suite"), m.group("view") or "table", m.group("group")
        rows = [r for r in summaries.get(suite, []) if group == ALL_GROUPS or r.get("group") == group]
        try:
            body = table(suite, rows, view, conf_dir, unmeasured=group in (None, ALL_GROUPS))
        except ResultsError as e:
            line = text.count("\n", 0, m.start()) + 1
            raise ResultsError(f"{source}:{line}: {e}") from e
        head = f"<!-- results:{suite}{'' if view == 'table' else ' ' + view}{'' if group is None else ' +' + group} -->"
        return f"{head}\n\n{body}\n\n<!-- /results -->"

    return BLOCK.sub(block, text)


def pages(paths: Iterable[str | Path]) -> list[Path]:
    """The Markdown files of ``paths`` (files, and the ``*.md`` files under folders)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if not p.exists():
            raise ResultsError(f"{p}: no such page or folder of pages")
        out += sorted(p.rglob("*.md")) if p.is_dir() else [p]
    return out


def collect(root: str | Path, paths: Iterable[str | Path], conf_dir: str | Path | None = None) -> dict[Path, str]:
    """The pages whose generated blocks differ from what the summaries under ``root`` give: {page: its new text}.

    Args:
        root: the summaries' folder (``docs/results``).
        paths: the pages, or folders of pages (``README.md``, ``docs``).
        conf_dir: the suites' configs (default: the repository's ``conf/suite``), for their levels and the
            paper's numbers.
    """
    summaries = read_summaries(root)
    changed = {}
    for page in pages(paths):
        text = page.read_text(encoding="utf-8")
        new = render(text, summaries, conf_dir, str(page))
        if new != text:
            changed[page] = new
    return changed
