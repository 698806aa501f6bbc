"""LeRobot v3.0 datasets (read/write, v2.1 read), concept annotations, and the torch training Dataset."""

from conceptact.data.concepts_io import ConceptAnnotations
from conceptact.data.dataset import EpisodeFrameDataset
from conceptact.data.reader import LeRobotDataset
from conceptact.data.selection import split_episodes
from conceptact.data.stats import combined_stats
from conceptact.data.writer import LeRobotDatasetWriter

__all__ = [
    "ConceptAnnotations",
    "EpisodeFrameDataset",
    "LeRobotDataset",
    "LeRobotDatasetWriter",
    "combined_stats",
    "split_episodes",
]
