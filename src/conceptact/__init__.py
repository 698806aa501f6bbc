"""conceptact: imitation learning with episode-level concepts (ConceptACT and its baselines)."""

import os

# OpenMP threads that spin while waiting make torch up to 7× slower whenever another process holds a core
# (measured on the 2-core dev machine: ResNet-18 fwd+bwd 2.8 s vs 0.41 s). Passive waiting costs nothing
# measurable when the machine is idle. Must be set before torch is first imported; a user's value wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
