# ninepool: `make demo` runs the main job on defaults, `make test` runs the test suite.
# Both create .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv test test-fast demo bench lint format clean

venv: $(STAMP)

$(STAMP): setup.cfg pyproject.toml constraints.txt
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e ".[dev,ray]" -c constraints.txt
	touch $(STAMP)

test: venv
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

test-fast: venv
	$(BIN)/python -m pytest -q -m "not slow"

# The main job: a short training run on configs/cpu.yaml (about 3 minutes of self-play and
# updates), then its held-out evaluation, plots, a replay GIF and shot pictures in runs/demo/.
demo: venv
	$(BIN)/ninepool train --config configs/cpu.yaml --run-dir runs/demo --fresh
	$(BIN)/ninepool play --agent rl --checkpoint runs/demo/ckpt.pt --seed 3 --output runs/demo/game.gif
	$(BIN)/python -m ninepool_ti.io.demo --out runs/demo/shots
	@echo "demo: see runs/demo/ (summary.json, losses.png, actions.png, eval_final.png, game.gif)"

bench: venv
	$(BIN)/python benchmarks/bench_physics.py --json benchmarks/results/physics.json
	$(BIN)/python benchmarks/bench_search.py --json benchmarks/results/search.json
	$(BIN)/python benchmarks/bench_learn.py --json benchmarks/results/learn.json
	$(BIN)/python benchmarks/bench_scale.py --json benchmarks/results/scale.json

lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: venv
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf out benchmarks/results .pytest_cache
