"""Runs the speed and memory benchmarks and prints one flat table of figures.

    python benchmarks/run.py [NAME ...] [--json FILE] [--quick]

NAME is the part after ``bench_`` of a module in this folder (``sim``, ``data``, ``train``, ``deploy`` ...);
all of them by default. Each module exposes ``run() -> dict[str, float]`` with dotted figure names that
carry their unit (``sim.depth_fps_96x96``); each figure is a median of several runs after a warm-up.
``--quick`` calls a module's ``quick()`` instead where it has one (fewer rounds: a check that it runs, on a
slow or busy machine, rather than figures to quote).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def available() -> list[str]:
    return sorted(p.stem.removeprefix("bench_") for p in HERE.glob("bench_*.py"))


def load(name: str):
    path = HERE / f"bench_{name}.py"
    if not path.exists():
        raise SystemExit(f"benchmarks/run.py: no benchmark {name!r} (have: {', '.join(available())})")
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help=f"benchmarks to run (default all: {', '.join(available())})")
    parser.add_argument("--json", type=Path, help="write the figures to this JSON file")
    parser.add_argument("--quick", action="store_true", help="a module's quick() where it has one")
    args = parser.parse_args(argv)
    figures: dict[str, float] = {}
    for name in args.names or available():
        start = time.perf_counter()
        module = load(name)
        figures.update(module.quick() if args.quick and hasattr(module, "quick") else module.run())
        print(f"[{name}: {time.perf_counter() - start:.1f} s]", file=sys.stderr)
    width = max((len(k) for k in figures), default=10)
    for key, value in figures.items():
        print(f"{key:<{width}}  {value:>14.4g}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2, sort_keys=True))
    return figures


if __name__ == "__main__":
    main()
