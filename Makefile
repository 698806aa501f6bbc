# The two commands a newcomer needs: `make demo` and `make test`. Each sets up .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test lint venv clean lerobot-venv bench-vs-lerobot

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,language,ray]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/conceptact demo

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

# LeRobot, for the speed comparison only (benchmarks/bench_vs_lerobot.py): its own Python 3.12 venv, never a
# dependency of the package. It pulls its own torch (< 2.12) from the package registry: a few minutes.
LEROBOT_VERSION ?= 0.4.4
LEROBOT_PYTHON ?= python3.12
LEROBOT_VENV := .venv-lerobot-$(LEROBOT_VERSION)

$(LEROBOT_VENV)/.installed:
	test -x $(LEROBOT_VENV)/bin/python || $(LEROBOT_PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/python -m pip install --quiet 'lerobot==$(LEROBOT_VERSION)'
	touch $@

lerobot-venv: $(LEROBOT_VENV)/.installed

bench-vs-lerobot: $(STAMP) $(LEROBOT_VENV)/.installed
	$(BIN)/python benchmarks/bench_vs_lerobot.py --lerobot-python $(LEROBOT_VENV)/bin/python --rounds 8 --steps 3 --calls 15

clean:
	rm -rf $(VENV) build *.egg-info
