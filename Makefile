# Quick start targets. All are idempotent: the venv is built once (stamp file) and reused.
#   make demo     synthesize demos -> train a quick ViDEN -> evaluate closed-loop (Table I) -> print the table
#   make replay   replay the sample bag (data/samples/) through an exported runner -> video + latency JSON
#   make test     run the default (fast) test suite
#   make test-gpu run the tests that need a CUDA GPU (they skip without one)
#   make docs     build the documentation site into site/ (mkdocs build --strict; offline)
#   make results  rewrite the results tables of README.md and docs/ from docs/results/
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.viden-installed
DOCS_STAMP := $(VENV)/.viden-docs-installed
# CPU torch pinned in the same pip command as everything else (constraints.txt), so that no CUDA build
# is pulled in. With a GPU: `make install TORCH_CONSTRAINT=` and install your CUDA torch first (docs/index.md).
TORCH_CONSTRAINT ?= -c constraints.txt
DEMO_DIR ?= outputs/demo
REPLAY_DIR ?= outputs/replay

.PHONY: install demo replay test test-slow test-gpu lint bench clean-demo docs results

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet $(TORCH_CONSTRAINT) -e ".[dev]"
	touch $(STAMP)

$(DEMO_DIR)/train/checkpoints/last.ckpt: | $(STAMP)
	$(PY) train.py experiment=quick hydra.run.dir=$(DEMO_DIR)/train

demo: $(DEMO_DIR)/train/checkpoints/last.ckpt
	$(PY) eval.py checkpoint=$(DEMO_DIR)/train/checkpoints/last.ckpt suite=table1 hydra.run.dir=$(DEMO_DIR)/eval
	@echo "Results: $(DEMO_DIR)/eval/results.md  $(DEMO_DIR)/eval/results.json  (checkpoint: $(DEMO_DIR)/train/checkpoints/)"

# The checkpoint of `make demo` where it exists, else an untrained paper-size ViDEN (the output says which).
replay: $(STAMP)
	$(PY) -m viden.deploy.sample replay --checkpoint $(DEMO_DIR)/train/checkpoints/last.ckpt --out $(REPLAY_DIR)

test: $(STAMP)
	$(PY) -m pytest -m "not slow and not gpu" -q --durations=15

test-slow: $(STAMP)
	$(PY) -m pytest -m "slow and not gpu" -q

# With a CUDA build of torch (README: installing with a GPU); without CUDA every test here skips.
test-gpu: $(STAMP)
	$(PY) -m pytest -m gpu -q -rs

# The docs extra (mkdocs, mkdocs-material, mkdocstrings), pinned in constraints.txt like everything else.
$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet $(TORCH_CONSTRAINT) -e ".[dev,docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

results: $(STAMP)
	$(VENV)/bin/viden results collect docs/results

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(PY) benchmarks/run.py --json outputs/benchmarks.json

clean-demo:
	rm -rf $(DEMO_DIR)
