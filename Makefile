# The two commands a newcomer needs: `make demo` and `make test`. Each sets up .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: demo test lint venv clean lerobot-venv bench-vs-lerobot test-lerobot-plugin browser

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,language,ray]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/conceptact demo

test: $(STAMP) browser
	$(BIN)/ruff check src tests benchmarks plugins docs
	$(BIN)/ruff format --check src tests benchmarks plugins docs
	$(BIN)/python -m pytest -q
	$(MAKE) test-lerobot-plugin

# The annotation page's browser test (tests/annotator/test_browser.py) drives Debian's Chromium through
# Playwright (a dev dependency). Install Chromium where this machine lets us (apt-get as root, or passwordless
# sudo); where it cannot, say so: the test then skips with the same message.
APT_INSTALL := DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium
browser:
	@if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		echo "installing Debian's chromium for the browser test"; \
		{ apt-get update -qq && $(APT_INSTALL) >/dev/null; } || echo "apt-get could not install chromium: the browser test will be skipped"; \
	elif command -v apt-get >/dev/null 2>&1 && sudo -n true 2>/dev/null; then \
		echo "installing Debian's chromium for the browser test (sudo)"; \
		{ sudo -n apt-get update -qq && sudo -n env $(APT_INSTALL) >/dev/null; } || echo "apt-get could not install chromium: the browser test will be skipped"; \
	else echo "no Chromium, and no apt-get as root or passwordless sudo to install it: the browser test will be skipped"; fi

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks plugins docs
	$(BIN)/ruff format --check src tests benchmarks plugins docs

# LeRobot, for the speed comparison only (benchmarks/bench_vs_lerobot.py): its own Python 3.12 venv, never a
# dependency of the package. It pulls its own torch (< 2.12) from the package registry: a few minutes.
LEROBOT_VERSION ?= 0.4.4
# pyenv's python3.12 shim fails unless 3.12 is selected; take the installed 3.12 interpreter directly.
LEROBOT_PYTHON ?= $(firstword $(wildcard $(HOME)/.pyenv/versions/3.12*/bin/python3.12) python3.12)
LEROBOT_VENV := .venv-lerobot-$(LEROBOT_VERSION)

$(LEROBOT_VENV)/.installed:
	test -x $(LEROBOT_VENV)/bin/python || $(LEROBOT_PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/python -m pip install --quiet 'lerobot==$(LEROBOT_VERSION)'
	touch $@

lerobot-venv: $(LEROBOT_VENV)/.installed

# The LeRobot plugin (plugins/lerobot_policy_conceptact) inside the LeRobot a new user gets (0.6.1: Python 3.12,
# its own torch), with this package and the plugin installed editable; tests/lerobot_plugin runs there
# (playwright: the annotation page on a dataset LeRobot wrote, in Chromium).
PLUGIN_LEROBOT ?= 0.6.1
PLUGIN_VENV := .venv-lerobot-$(PLUGIN_LEROBOT)
PLUGIN_STAMP := $(PLUGIN_VENV)/.plugin-installed

$(PLUGIN_STAMP): pyproject.toml plugins/lerobot_policy_conceptact/pyproject.toml
	test -x $(PLUGIN_VENV)/bin/python || $(LEROBOT_PYTHON) -m venv $(PLUGIN_VENV)
	$(PLUGIN_VENV)/bin/python -m pip install --quiet 'lerobot[dataset,training]==$(PLUGIN_LEROBOT)' 'pytest>=8,<10' 'pytest-timeout>=2.3,<3' 'pytest-rerunfailures>=15,<17' \
		'playwright>=1.45,<2' -e '.[language]' -e plugins/lerobot_policy_conceptact
	touch $@

test-lerobot-plugin: $(PLUGIN_STAMP)
	$(PLUGIN_VENV)/bin/python -m pytest -q -p no:cacheprovider tests/lerobot_plugin

bench-vs-lerobot: $(STAMP) $(LEROBOT_VENV)/.installed
	$(BIN)/python benchmarks/bench_vs_lerobot.py --lerobot-python $(LEROBOT_VENV)/bin/python --rounds 8 --steps 3 --calls 15

clean:
	rm -rf $(VENV) build *.egg-info
