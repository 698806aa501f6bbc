"""conceptact: imitation learning with episode-level concepts (ConceptACT and its baselines)."""

from conceptact.threads import configure as _configure_threads
from conceptact.threads import yield_session as _yield_session

# Before torch is first imported: one process keeps OpenMP's fast spinning wait, several sharing the cores
# get passive waiting and their share of the cores (conceptact/threads.py has the measurements).
_configure_threads()
_yield_session()  # `setsid nice …`: the nice holds against other sessions too

__version__ = "0.2.0"  # as pyproject.toml and CHANGELOG.md (tests/test_cli_front.py)
