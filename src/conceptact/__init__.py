"""conceptact: imitation learning with episode-level concepts (ConceptACT and its baselines)."""

__version__ = "0.1.0"
