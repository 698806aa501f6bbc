"""What the annotation page reads and writes, independent of HTTP.

The store never trusts its own memory of ``meta/concepts.json``: every write re-reads the file,
compares *that episode's* values with the version the page last saw of them, applies the change through
:class:`ConceptAnnotations` (the CLI's validation) and saves through its atomic writer (which keeps
``concepts.json.bak`` and, under the file lock, writes only this change into the file as it is then).
Annotators on other episodes (other tabs, other people, ``conceptact annotate --file``) never block each
other; a save whose episode someone else changed meanwhile fails with :class:`ConflictError` naming what
the episode holds now, as does a schema changed underneath or ``meta/info.json`` changing (episodes added
or rewritten).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from conceptact.data.annotate import assignments_from_template, canonicalise_case
from conceptact.data.concepts_io import ConceptAnnotations, ConcurrentEditError, file_version
from conceptact.data.format import CONCEPTS_PATH, INFO_PATH
from conceptact.data.reader import LeRobotDataset


class ConflictError(RuntimeError):
    """The dataset on disk is not the one the page last read; nothing was written."""


def _digest(path: Path) -> str | None:
    try:
        return file_version(path.read_bytes())
    except FileNotFoundError:
        return None


def _check_inside(path: Path, root: Path) -> None:
    """A video the page may serve lies in the dataset (lexically: symlinked files, as in a hub cache, are fine)."""
    inside, top = (os.path.normpath(os.path.abspath(p)) for p in (path, root))
    if os.path.commonpath([inside, top]) != top:
        raise ValueError(f"{root / INFO_PATH}: video path {path} lies outside the dataset; refusing to serve it")


def episode_state(values: Mapping[str, str], num_classes: int) -> str:
    """``complete`` / ``partial`` / ``none``: the episode list's badge and filter."""
    if not values:
        return "none"
    return "complete" if len(values) >= num_classes else "partial"


@dataclass(frozen=True)
class VideoSegment:
    """One camera's view of one episode: a time window inside a (possibly shared) mp4 file."""

    camera: str
    file_id: int
    start: float
    end: float


class AnnotationStore:
    """One dataset's episodes, videos and concept annotations, with versioned, validated writes."""

    def __init__(self, dataset: LeRobotDataset, annotations: ConceptAnnotations, template: str | None = None):
        self.root = dataset.root
        self.name = dataset.root.name
        self.fps = dataset.fps
        self.cameras = list(dataset.camera_keys)
        self.tasks = list(dataset.episode_tasks)
        self.lengths = [int(n) for n in dataset.episode_lengths]
        self.num_episodes = dataset.num_episodes
        self.schema = annotations.schema
        self.template = template
        self._lock = threading.Lock()
        self.video_files: list[Path] = []
        self._segments: list[list[VideoSegment]] = []
        file_ids: dict[Path, int] = {}
        for ep in range(self.num_episodes):
            segments = []
            for cam in self.cameras:
                path, start = dataset.video_location(ep, cam)
                if path not in file_ids:
                    _check_inside(path, self.root)
                    file_ids[path] = len(self.video_files)
                    self.video_files.append(path)
                segments.append(VideoSegment(cam, file_ids[path], start, start + self.lengths[ep] / self.fps))
            self._segments.append(segments)
        self.suggestions = self._suggest(template) if template else {}
        with self._lock:
            on_disk = ConceptAnnotations.load(self.root, num_episodes=self.num_episodes)
            if on_disk is None or on_disk.to_dict() != annotations.to_dict():
                annotations.save(self.root)  # a new or re-homed schema is stored before the first pick
        self._info_version = _digest(self.root / INFO_PATH)

    @classmethod
    def open(cls, root: str | Path, annotations: ConceptAnnotations | None, template: str | None = None):
        """``annotations`` None: the dataset's own ``meta/concepts.json`` (which must then exist)."""
        dataset = LeRobotDataset(root, check_videos=False)
        annotations = annotations if annotations is not None else dataset.concepts
        if annotations is None:
            raise ValueError(
                f"{dataset.root / CONCEPTS_PATH}: no concept schema to annotate with; give --schema FILE, "
                "--class NAME=V1,V2,... or a --template whose values define it"
            )
        return cls(dataset, annotations, template)

    # --- suggestions ------------------------------------------------------------------------------
    def _suggest(self, template: str) -> dict[int, dict[str, str]]:
        """Template values that are valid schema values, per episode (the rest cannot be picked)."""
        found, _unmatched = assignments_from_template(self.tasks, template)
        out: dict[int, dict[str, str]] = {}
        for ep, values in canonicalise_case(found, self.schema).items():
            valid = {k: v for k, v in values.items() if k in self.schema.names and v in self.schema[k].values}
            if valid:
                out[ep] = valid
        return out

    # --- reads ------------------------------------------------------------------------------------
    @property
    def concepts_path(self) -> Path:
        return self.root / CONCEPTS_PATH

    def _read(self) -> tuple[str, ConceptAnnotations]:
        """The file's version (digest of the bytes parsed) and its annotations."""
        try:
            raw = self.concepts_path.read_bytes()
        except FileNotFoundError:
            raise ConflictError(f"{self.concepts_path} was deleted by another process; restart the annotator") from None
        try:
            ann = ConceptAnnotations.from_bytes(raw, num_episodes=self.num_episodes, where=str(self.concepts_path))
        except ValueError as err:
            raise ConflictError(f"{err} (written by another process); fix the file and reload") from None
        if ann.schema != self.schema:
            raise ConflictError(
                f"{self.concepts_path}: its concept schema was changed by another process "
                f"(now {ann.schema.names}); restart the annotator"
            )
        return ann.disk_version, ann

    def _check_dataset(self) -> None:
        if _digest(self.root / INFO_PATH) != self._info_version:
            raise ConflictError(
                f"{self.root / INFO_PATH} changed on disk (episodes added or rewritten); restart the annotator"
            )

    def _check_episode(self, episode: int) -> int:
        if not 0 <= int(episode) < self.num_episodes:
            raise IndexError(f"episode {episode} does not exist (dataset has episodes 0..{self.num_episodes - 1})")
        return int(episode)

    def _summary(self, ep: int, ann: ConceptAnnotations) -> dict:
        values = ann.get(ep)
        return {
            "index": ep,
            "task": self.tasks[ep],
            "length": self.lengths[ep],
            "state": episode_state(values, len(self.schema)),
            "values": values,
            "suggestion": self.suggestions.get(ep, {}),
            "version": ann.version_of(ep),  # what a save of this episode must carry
        }

    def overview(self) -> dict:
        """The whole dataset: schema, version, coverage and every episode's summary."""
        with self._lock:
            self._check_dataset()
            version, ann = self._read()
        return {
            "name": self.name,
            "root": str(self.root),
            "fps": self.fps,
            "cameras": self.cameras,
            "schema": self.schema.to_list(),
            "template": self.template,
            "version": version,  # of the whole file (each episode's own is in its summary)
            "coverage": ann.coverage(self.num_episodes),
            "episodes": [self._summary(ep, ann) for ep in range(self.num_episodes)],
        }

    def episode(self, episode: int) -> dict:
        """One episode's summary plus its video segments (URLs point at :meth:`video_file` ids)."""
        ep = self._check_episode(episode)
        with self._lock:
            self._check_dataset()
            version, ann = self._read()
        return {
            **self._summary(ep, ann),
            "duration": self.lengths[ep] / self.fps,
            "videos": [
                {"camera": s.camera, "url": f"/videos/{s.file_id}", "start": s.start, "end": s.end}
                for s in self._segments[ep]
            ],
            "file_version": version,
        }

    def video_file(self, file_id: int) -> Path:
        if not 0 <= int(file_id) < len(self.video_files):
            raise IndexError(f"video {file_id} does not exist")
        return self.video_files[int(file_id)]

    # --- writes -----------------------------------------------------------------------------------
    def set_values(self, episode: int, values: Mapping[str, str | None], version: str) -> dict:
        """Apply ``{class: value name, or None for unknown}`` to one episode if ``version`` (that episode's, as
        the page read it) is still current; other episodes may have changed meanwhile.

        Raises :class:`ConflictError` when the episode (or the schema, or the dataset) changed since, ``ValueError``
        (class and value named) for anything the schema rejects; neither writes anything. The reply carries
        every episode's state as the file holds it now, so a page shows the other annotators' progress.
        """
        ep = self._check_episode(episode)
        if not isinstance(values, Mapping) or not values:
            raise ValueError("expected 'values': an object of concept class → value name (or null for unknown)")
        if not isinstance(version, str):
            raise ValueError("expected 'version': the episode's version as the page last read it (a string)")
        with self._lock:
            self._check_dataset()
            _, ann = self._read()
            if version != ann.version_of(ep):
                raise ConflictError(
                    f"episode {ep} was changed by another annotator since this page read it (it now holds "
                    f"{ann.get(ep) or 'nothing'}); your change was not saved: reload to see it"
                )
            ann.set(ep, values)
            try:  # under the file lock: written into the file as it is then, other episodes' edits kept
                ann.save(self.root)
            except ConcurrentEditError as err:
                raise ConflictError(f"{err}; your change was not saved") from None
        return {
            "episode": self._summary(ep, ann),
            "version": ann.version_of(ep),
            "file_version": ann.disk_version,  # what this save wrote, not a later writer's
            "coverage": ann.coverage(self.num_episodes),
            "states": [episode_state(ann.get(e), len(self.schema)) for e in range(self.num_episodes)],
        }


__all__ = ["AnnotationStore", "ConflictError", "VideoSegment", "episode_state"]
