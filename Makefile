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
	$(BIN)/pip install -q -e ".[dev,ray,gym]" -c constraints.txt
	touch $(STAMP)

test: venv
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

test-fast: venv
	$(BIN)/python -m pytest -q -m "not slow"

# The main job, under fastfiz execution noise (the default): a short training run on
# configs/cpu.yaml (about 3 minutes of self-play and updates) with its held-out evaluation
# against mcts and its plots; then the learned player that ships with the package (the
# reference run's weights) on 40 held-out games and in a replay GIF; a replay page of the
# pure-search player's game (game.html: open it in a browser); shot pictures. In runs/demo/.
demo: venv
	$(BIN)/ninepool train --config cpu --run-dir runs/demo --fresh
	$(BIN)/ninepool eval --agent rl --games 40 --seed 11 --json runs/demo/eval_shipped_rl.json --quiet
	$(BIN)/ninepool play --agent rl --seed 5 --output runs/demo/game.gif
	$(BIN)/ninepool play --agent mcts --seed 13 --output runs/demo/game.html
	$(BIN)/python -m ninepool_ti.io.demo --out runs/demo/shots
	@echo "demo: see runs/demo/ (summary.json, losses.png, actions.png, eval_final.png, game.gif, game.html)"

bench: venv
	$(BIN)/python benchmarks/bench_physics.py --json benchmarks/results/physics.json
	$(BIN)/python benchmarks/bench_search.py --json benchmarks/results/search.json
	$(BIN)/python benchmarks/bench_learn.py --json benchmarks/results/learn.json
	$(BIN)/python benchmarks/bench_scale.py --json benchmarks/results/scale.json
	$(BIN)/python benchmarks/bench_env.py --json benchmarks/results/env.json

lint: venv
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: venv
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf out benchmarks/results .pytest_cache
