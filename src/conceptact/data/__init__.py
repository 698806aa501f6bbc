"""LeRobot v3.0 datasets (read/write, v2.1 read), concept annotations, and the torch training Dataset.

The names load on first use, so a command that only parses its arguments (``conceptact annotate --help``)
never imports torch or pyarrow.
"""

from conceptact.lazy import lazy_names

_LAZY = {
    "ConceptAnnotations": "conceptact.data.concepts_io",
    "EpisodeFrameDataset": "conceptact.data.dataset",
    "LeRobotDataset": "conceptact.data.reader",
    "split_episodes": "conceptact.data.selection",
    "combined_stats": "conceptact.data.stats",
    "LeRobotDatasetWriter": "conceptact.data.writer",
}

__getattr__ = lazy_names(__name__, _LAZY)


__all__ = list(_LAZY)
