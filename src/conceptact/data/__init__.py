"""LeRobot v3.0 datasets (read/write, v2.1 read), concept annotations, and the torch training Dataset.

The names load on first use, so a command that only parses its arguments (``conceptact annotate --help``)
never imports torch or pyarrow.
"""

import importlib

_LAZY = {
    "ConceptAnnotations": "conceptact.data.concepts_io",
    "EpisodeFrameDataset": "conceptact.data.dataset",
    "LeRobotDataset": "conceptact.data.reader",
    "split_episodes": "conceptact.data.selection",
    "combined_stats": "conceptact.data.stats",
    "LeRobotDatasetWriter": "conceptact.data.writer",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'conceptact.data' has no attribute {name!r}")


__all__ = list(_LAZY)
