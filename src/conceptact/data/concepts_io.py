"""Episode-level concept annotations: the ``meta/concepts.json`` sidecar.

The file holds a version, the schema (ordered classes with named values) and, per episode, the value
name of each annotated class. Values are stored by name, not index, so re-ordering a class's values
in a later schema cannot silently change what an episode means. A class may be missing for an episode
(it trains as ``UNKNOWN_CONCEPT``, masked out of the concept loss).

Every frame of an episode carries its episode's concepts (paper, "Episode-to-Step Concept Mapping"),
so nothing per-frame is stored; :meth:`ConceptAnnotations.encode` is the mapping φ.

Every write is atomic (temp file + ``os.replace``) and keeps the previous file as
``concepts.json.bak``; a validation error raises before anything touches the disk. Writers in several
processes (annotators on the web page, a CLI import, an interactive prompt) never overwrite each other:
an object remembers the file it was loaded from (its digest and every episode's values), and
:meth:`ConceptAnnotations.save`, under an exclusive lock on ``meta/``, re-reads the file and writes only
this object's own changes into it. Episodes others changed meanwhile are kept; a conflict is an episode
both changed (or a schema changed under the other), refused naming the episode and what it holds now.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import warnings
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

from conceptact import dirlock
from conceptact.concepts import ConceptSchema
from conceptact.data.format import CONCEPTS_PATH, atomic_write_bytes, json_bytes

CONCEPTS_VERSION = 1
BACKUP_SUFFIX = ".bak"

EpisodeValues = dict[str, str]


class ConcurrentEditError(ValueError):
    """``meta/concepts.json`` changed on disk after these annotations were read; nothing was written."""


def file_version(raw: bytes | None) -> str | None:
    """The version of a concepts.json: a digest of its bytes (``None``: no file)."""
    return None if raw is None else hashlib.sha256(raw).hexdigest()[:20]


def episode_version(values: Mapping[str, str] | None) -> str:
    """The version of one episode's values (what a writer read them as): a digest of their content."""
    raw = json.dumps(dict(values or {}), sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(raw).hexdigest()[:12]


def _read_bytes(path: Path) -> bytes | None:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        return None


@contextlib.contextmanager
def _locked(directory: Path) -> Iterator[None]:
    """An exclusive ``flock`` on the directory itself (no lock file left in the dataset).

    Where there is none (not POSIX; NFS), the digest check still runs, without the lock around it: two
    saves at the same moment could then both pass it, and the later one's episodes win.
    """
    if not dirlock.AVAILABLE:
        yield
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        if dirlock.lock(fd) is None:
            warnings.warn(
                f"{directory}: its filesystem does not lock directories, so two annotators saving at the same "
                "moment are not kept apart (a save still refuses an episode changed since it was read)",
                stacklevel=3,
            )
        yield
    finally:
        os.close(fd)  # releases the lock


class ConceptAnnotations:
    """A schema plus per-episode values; every mutation validates against schema and episode range."""

    def __init__(
        self,
        schema: ConceptSchema,
        episodes: Mapping[int, Mapping[str, str | int | None]] | None = None,
        num_episodes: int | None = None,
        source: Mapping[str, str] | None = None,
    ):
        self.schema = schema
        self.num_episodes = num_episodes
        # Where the values came from when a program wrote them, e.g. the simulator's {"task": "sorting",
        # "rule": "prose"}: a sorting episode's `target` depends on the rule it was collected under.
        self.source = _check_source(source)
        self.disk_version: str | None = None  # version of the file these were read from; None: no file
        self._values: dict[int, EpisodeValues] = {}
        self._base: ConceptAnnotations | None = None  # the file as read (schema, values): what save() diffs
        for ep, values in (episodes or {}).items():
            self.set(ep, values)

    # --- queries ----------------------------------------------------------------------------------
    def get(self, episode: int) -> EpisodeValues:
        """Class → value name for the classes annotated on ``episode`` (empty if none)."""
        return dict(self._values.get(int(episode), {}))

    def encode(self, episode: int) -> list[int]:
        """Per-class value indices for ``episode``, ``-1`` where unknown (φ in the paper)."""
        return self.schema.encode(self._values.get(int(episode), {}))

    @property
    def episodes(self) -> list[int]:
        return sorted(self._values)

    def is_complete(self, episode: int) -> bool:
        return len(self._values.get(int(episode), {})) == len(self.schema)

    def unannotated(self, num_episodes: int | None = None) -> list[int]:
        """Episodes lacking at least one class (what the interactive prompt walks)."""
        n = num_episodes if num_episodes is not None else self.num_episodes
        if n is None:
            raise ValueError("unannotated() needs the dataset's number of episodes")
        return [e for e in range(n) if not self.is_complete(e)]

    def value_counts(self) -> dict[str, dict[str, int]]:
        counts = {c.name: dict.fromkeys(c.values, 0) for c in self.schema.classes}
        for values in self._values.values():
            for name, value in values.items():
                counts[name][value] += 1
        return counts

    def coverage(self, num_episodes: int | None = None) -> dict:
        n = num_episodes if num_episodes is not None else self.num_episodes
        n = n if n is not None else (max(self._values, default=-1) + 1)
        per_class = {c.name: sum(c.name in v for v in self._values.values()) for c in self.schema.classes}
        complete = sum(self.is_complete(e) for e in range(n))
        partial = sum(1 for e in range(n) if 0 < len(self._values.get(e, {})) < len(self.schema))
        return {
            "episodes": n,
            "complete": complete,
            "partial": partial,
            "none": n - complete - partial,
            "per_class": per_class,
        }

    # --- mutation ---------------------------------------------------------------------------------
    def _check_episode(self, episode: int) -> int:
        try:
            ep = int(episode)
        except (TypeError, ValueError):
            ep = None
        if ep is None or isinstance(episode, bool) or str(ep) != str(episode).strip():
            raise ValueError(f"episode index must be an integer, got {episode!r}")
        if ep < 0 or (self.num_episodes is not None and ep >= self.num_episodes):
            top = "" if self.num_episodes is None else f" (dataset has episodes 0..{self.num_episodes - 1})"
            raise ValueError(f"episode {ep} does not exist{top}")
        return ep

    def validated(self, values: Mapping[str, str | int | None]) -> EpisodeValues:
        """Class/value names or numbers → canonical ``{class: value name}``; errors name class and value."""
        unknown = [k for k in values if k not in self.schema.names]
        if unknown:
            raise ValueError(f"unknown concept class(es) {unknown}; schema has {self.schema.names}")
        out: EpisodeValues = {}
        for name, value in values.items():
            if value is None or value == "":
                continue
            cls = self.schema[name]
            v = value
            if isinstance(v, str) and v not in cls.values and v.strip().isdigit():
                v = int(v.strip())
            out[name] = cls.values[cls.index(v)]
        return out

    def set(self, episode: int, values: Mapping[str, str | int | None], replace: bool = True) -> None:
        """Set classes of one episode. ``replace=False`` refuses to change an existing different value."""
        ep = self._check_episode(episode)
        clean = self.validated(values)
        current = self._values.setdefault(ep, {})
        if not replace:
            clashes = {k: (current[k], v) for k, v in clean.items() if k in current and current[k] != v}
            if clashes:
                raise ValueError(
                    f"episode {ep}: already annotated differently {clashes} (old, new); "
                    "pass replace/--replace to overwrite"
                )
        current.update(clean)
        for name, value in values.items():  # explicit None clears a class
            if value is None:
                current.pop(name, None)
        if not current:
            del self._values[ep]

    def update(self, assignments: Mapping[int, Mapping[str, str | int | None]], replace: bool = True) -> None:
        """Apply many episodes at once, all-or-nothing: any bad entry leaves this object unchanged."""
        trial = self.copy()
        errors = []
        for ep, values in assignments.items():
            try:
                trial.set(ep, values, replace=replace)
            except ValueError as err:
                errors.append(str(err))
        if errors:
            more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
            raise ValueError("; ".join(errors[:5]) + more)
        self._values = trial._values

    def copy(self) -> ConceptAnnotations:
        new = ConceptAnnotations(self.schema, num_episodes=self.num_episodes, source=self.source)
        new._values = {e: dict(v) for e, v in self._values.items()}
        new.disk_version, new._base = self.disk_version, self._base
        return new

    def with_schema(self, schema: ConceptSchema) -> ConceptAnnotations:
        """Re-home the annotations in ``schema``; refuses if a stored class or value would be orphaned."""
        orphans = []
        for ep, values in sorted(self._values.items()):
            for name, value in values.items():
                if name not in schema.names:
                    orphans.append(f"episode {ep}: class {name!r}")
                elif value not in schema[name].values:
                    orphans.append(f"episode {ep}: {name}={value!r}")
        if orphans:
            more = f" (and {len(orphans) - 5} more)" if len(orphans) > 5 else ""
            raise ValueError(
                "new concept schema would orphan existing annotations: "
                + ", ".join(orphans[:5])
                + more
                + "; remove those annotations first"
            )
        new = ConceptAnnotations(schema, num_episodes=self.num_episodes, source=self.source)
        new._values = {e: dict(v) for e, v in self._values.items()}
        new.disk_version, new._base = self.disk_version, self._base
        return new

    # --- serialisation ----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "version": CONCEPTS_VERSION,
            "schema": self.schema.to_list(),
            "episodes": {str(e): dict(self._values[e]) for e in sorted(self._values)},
            **({"source": dict(self.source)} if self.source else {}),
        }

    @classmethod
    def from_dict(
        cls, data: Mapping, num_episodes: int | None = None, where: str = CONCEPTS_PATH
    ) -> ConceptAnnotations:
        if not isinstance(data, Mapping) or "schema" not in data:
            raise ValueError(f"{where}: expected an object with 'version', 'schema' and 'episodes'")
        version = data.get("version")
        if version != CONCEPTS_VERSION:
            raise ValueError(f"{where}: concepts version {version!r} is not supported (expected {CONCEPTS_VERSION})")
        try:
            schema = ConceptSchema.from_dict(data["schema"])
            episodes = {int(k): v for k, v in (data.get("episodes") or {}).items()}
            return cls(schema, episodes, num_episodes=num_episodes, source=data.get("source"))
        except (ValueError, KeyError, TypeError) as err:
            msg = err.args[0] if err.args else err
            raise ValueError(f"{where}: {msg}") from None

    @classmethod
    def from_bytes(cls, raw: bytes, num_episodes: int | None = None, where: str = CONCEPTS_PATH) -> ConceptAnnotations:
        """Parse a concepts.json's bytes; the result remembers their version for :meth:`save`."""
        try:
            data = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise ValueError(f"{where}: invalid JSON ({err})") from None
        ann = cls.from_dict(data, num_episodes=num_episodes, where=where)
        ann.disk_version = file_version(raw)
        ann._base = ann.copy()
        return ann

    @classmethod
    def load(cls, root: Path, num_episodes: int | None = None) -> ConceptAnnotations | None:
        """The dataset's annotations, or ``None`` when it has no ``meta/concepts.json``."""
        path = Path(root) / CONCEPTS_PATH
        raw = _read_bytes(path) if path.is_file() else None
        return None if raw is None else cls.from_bytes(raw, num_episodes=num_episodes, where=str(path))

    def version_of(self, episode: int) -> str:
        """:func:`episode_version` of one episode's values here."""
        return episode_version(self._values.get(int(episode)))

    def changed_episodes(self) -> list[int]:
        """Episodes whose values differ from the file these were read from (all, if read from none)."""
        base = self._base._values if self._base is not None else {}
        return sorted(e for e in set(self._values) | set(base) if self._values.get(e, {}) != base.get(e, {}))

    def save(self, root: Path) -> Path:
        """Atomically write these annotations' changes into ``meta/concepts.json`` as it is now, first copying
        the previous file to ``.bak``.

        The file unchanged since it was read: written as it is here (schema changes included). Changed by
        another writer: only the episodes changed here are written into it, the others' edits kept; refused
        (:class:`ConcurrentEditError`, nothing written) if one of those episodes, or the schema, changed there
        too. Afterwards this object holds the file as written.
        """
        path = Path(root) / CONCEPTS_PATH
        path.parent.mkdir(parents=True, exist_ok=True)
        with _locked(path.parent):
            on_disk = _read_bytes(path)
            merged = self if file_version(on_disk) == self.disk_version else self._merged_into(on_disk, path)
            if on_disk is not None:
                atomic_write_bytes(path.with_name(path.name + BACKUP_SUFFIX), on_disk)
            raw = json_bytes(merged.to_dict())
            atomic_write_bytes(path, raw)
        self.schema, self.source = merged.schema, merged.source
        self._values = {e: dict(v) for e, v in merged._values.items()}
        self.disk_version = file_version(raw)
        self._base = self.copy()
        return path

    def _merged_into(self, on_disk: bytes | None, path: Path) -> ConceptAnnotations:
        """The changes made here, applied to the file another writer left (or ConcurrentEditError)."""
        if on_disk is None:
            if self.disk_version is not None:
                raise ConcurrentEditError(
                    f"{path} was deleted by another process since it was read; nothing was written"
                )
            theirs = ConceptAnnotations(self.schema, num_episodes=self.num_episodes, source=self.source)
        else:
            theirs = ConceptAnnotations.from_bytes(on_disk, num_episodes=self.num_episodes, where=str(path))
        base = self._base or ConceptAnnotations(self.schema, num_episodes=self.num_episodes)
        if theirs.schema != base.schema or (self.schema != base.schema and theirs._values != base._values):
            raise ConcurrentEditError(
                f"{path}: its concept schema was changed by another process since it was read (now "
                f"{theirs.schema.names}); nothing was written: reload it and make the change again"
            )
        mine = self.changed_episodes()
        clash = [e for e in mine if theirs._values.get(e, {}) != base._values.get(e, {})]
        if clash:
            ep = clash[0]
            raise ConcurrentEditError(
                f"{path}: episode {ep} was changed by another process since it was read (it now holds "
                f"{theirs.get(ep) or 'nothing'}); nothing was written: reload it and make the change again"
                + (f" (also episodes {clash[1:]})" if len(clash) > 1 else "")
            )
        merged = theirs.copy() if self.schema == base.schema else self.copy()
        for ep in mine:
            if self._values.get(ep):
                merged._values[ep] = dict(self._values[ep])
            else:
                merged._values.pop(ep, None)
        if self.source != base.source:
            merged.source = self.source
        return merged


def _check_source(source: Mapping[str, str] | None) -> dict[str, str] | None:
    if source is None:
        return None
    if not isinstance(source, Mapping) or not all(isinstance(k, str) and isinstance(v, str) for k, v in source.items()):
        raise ValueError(f"'source': expected an object of strings (e.g. task and rule), got {source!r}")
    return dict(source)


def schema_from_values(assignments: Iterable[Mapping[str, str]], order: list[str] | None = None) -> ConceptSchema:
    """Infer a schema from observed values (first-seen order), for imports without ``--schema``."""
    classes: dict[str, list[str]] = {name: [] for name in (order or [])}
    for values in assignments:
        for name, value in values.items():
            if value is None or value == "":
                continue
            seen = classes.setdefault(name, [])
            if str(value) not in seen:
                seen.append(str(value))
    few = {n: v for n, v in classes.items() if len(v) < 2}
    if few:
        raise ValueError(
            f"cannot infer a concept schema: class(es) {few} have fewer than 2 distinct values; "
            "give the schema explicitly (--schema FILE or --class NAME=V1,V2,...)"
        )
    return ConceptSchema.from_dict(classes)


__all__ = [
    "ConceptAnnotations",
    "ConcurrentEditError",
    "episode_version",
    "file_version",
    "schema_from_values",
    "CONCEPTS_VERSION",
]
