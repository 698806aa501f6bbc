"""Sources of episode concept values for ``conceptact annotate``: a file, a task-string template, a prompt.

Each source only *proposes* ``{episode: {class: value}}``; :class:`ConceptAnnotations` validates and
applies them all-or-nothing, so a bad row never leaves a half-annotated dataset on disk.
"""

from __future__ import annotations

import csv
import json
import re
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TextIO

from conceptact.concepts import ConceptSchema
from conceptact.data.concepts_io import ConceptAnnotations

Assignments = dict[int, dict[str, str]]
_PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")


# --- schema -----------------------------------------------------------------------------------------
def parse_schema(
    schema_file: str | Path | None = None, class_specs: Iterable[str] = (), base: ConceptSchema | None = None
) -> ConceptSchema | None:
    """The schema to annotate with, or ``None`` when nothing defines one.

    ``--schema FILE`` (JSON ``{"color": [...]}``, ``[{"name", "values"}]`` or a concepts.json) replaces
    ``base`` (the dataset's current schema); each ``--class NAME=V1,V2,...`` then redefines the class of
    that name in place or appends a new class.
    """
    classes: list[dict] = base.to_list() if base is not None else []
    if schema_file is not None:
        path = Path(schema_file)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: schema file not found")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}: invalid JSON ({err.msg} at line {err.lineno})") from None
        data = data["schema"] if isinstance(data, Mapping) and "schema" in data else data
        try:
            classes = ConceptSchema.from_dict(data).to_list()
        except (ValueError, TypeError) as err:
            raise ValueError(f"{path}: {err}") from None
    for spec in class_specs:
        name, sep, values = spec.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(f"--class {spec!r}: expected NAME=VALUE1,VALUE2,...")
        entry = {"name": name, "values": [v.strip() for v in values.split(",") if v.strip()]}
        names = [c["name"] for c in classes]
        if name in names:
            classes[names.index(name)] = entry
        else:
            classes.append(entry)
    return ConceptSchema.from_dict(classes) if classes else None


# --- file import ------------------------------------------------------------------------------------
def _episode_key(raw: object, where: str) -> int:
    text = str(raw).strip()
    if not text.lstrip("-").isdigit():
        raise ValueError(f"{where}: episode index {raw!r} is not an integer")
    return int(text)


def read_assignments(path: str | Path) -> Assignments:
    """Episode values from a file → assignments.

    CSV: header ``episode_index,<class>,...``, an empty cell is unknown. JSON: ``{"3": {...}}``, a list
    of objects with ``episode_index``, or another dataset's concepts.json.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: annotation file not found")
    out: Assignments = {}
    if path.suffix.lower() == ".csv":
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            if not reader.fieldnames or "episode_index" not in reader.fieldnames:
                raise ValueError(f"{path}: CSV needs a header row with an 'episode_index' column")
            for n, row in enumerate(reader, start=2):
                ep = _episode_key(row.pop("episode_index"), f"{path}:{n}")
                out[ep] = {k: v.strip() for k, v in row.items() if k and v is not None and v.strip()}
        return out
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: invalid JSON ({err.msg} at line {err.lineno}); expected .csv or .json") from None
    if isinstance(data, Mapping) and "episodes" in data and "schema" in data:
        data = data["episodes"]  # another dataset's concepts.json
    items = data.items() if isinstance(data, Mapping) else ((r.get("episode_index"), r) for r in data)
    for key, values in items:
        if not isinstance(values, Mapping):
            raise ValueError(f"{path}: episode {key!r}: expected an object of class → value")
        ep = _episode_key(key, str(path))
        out[ep] = {k: v for k, v in values.items() if k != "episode_index" and v not in (None, "")}
    return out


# --- template import --------------------------------------------------------------------------------
def template_fields(template: str) -> list[str]:
    names = _PLACEHOLDER.findall(template)
    if not names:
        raise ValueError(f"template {template!r} has no {{class}} placeholders")
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"template {template!r} repeats placeholder(s) {dupes}")
    return names


def template_regex(template: str) -> re.Pattern:
    """``"Pick up the {color} {shape}"`` → a full-match regex with one named group per placeholder.

    Case and runs of whitespace are ignored (task strings are typed by people).
    """
    parts, last = [], 0
    for m in _PLACEHOLDER.finditer(template):
        parts.append(re.escape(template[last : m.start()]))
        parts.append(f"(?P<{m.group(1)}>.+?)")
        last = m.end()
    parts.append(re.escape(template[last:]))
    pattern = "".join(parts).replace(r"\ ", r"\s+")
    return re.compile(pattern, re.IGNORECASE)


def assignments_from_template(tasks: list[str], template: str) -> tuple[Assignments, list[int]]:
    """Match every episode's task string → (assignments, episodes whose task does not match)."""
    template_fields(template)
    rx = template_regex(template)
    out: Assignments = {}
    unmatched = []
    for ep, task in enumerate(tasks):
        m = rx.fullmatch(task.strip())
        if m is None:
            unmatched.append(ep)
        else:
            out[ep] = {k: v.strip() for k, v in m.groupdict().items()}
    return out, unmatched


def canonicalise_case(assignments: Assignments, schema: ConceptSchema) -> Assignments:
    """Map template values to the schema's spelling when they differ only in case ("Red" → "red")."""
    out: Assignments = {}
    for ep, values in assignments.items():
        fixed = {}
        for name, value in values.items():
            if name in schema.names and value not in schema[name].values:
                lower = {v.lower(): v for v in schema[name].values}
                value = lower.get(value.lower(), value)
            fixed[name] = value
        out[ep] = fixed
    return out


# --- interactive prompt -----------------------------------------------------------------------------
def prompt_episodes(
    ann: ConceptAnnotations,
    episodes: list[int],
    tasks: list[str],
    first_frames: Callable[[int], list[Path]],
    read: Callable[[], str],
    out: TextIO,
    save: Callable[[int, dict[str, str]], None],
) -> int:
    """Walk ``episodes``; for each missing class ask for a value by name or number.

    Enter skips a class, ``q`` stops; ``save(episode, values)`` runs after every episode, so an
    interrupted session keeps what was entered. End of input (Ctrl-D, or a closed stdin) stops like
    ``q``. Returns the number of episodes changed.
    """
    changed = 0
    for n, ep in enumerate(episodes, start=1):
        print(f"\nepisode {ep} ({n}/{len(episodes)})  task: {tasks[ep]!r}", file=out)
        for path in first_frames(ep):
            print(f"  first frame: {path}", file=out)
        current = ann.get(ep)
        new: dict[str, str] = {}
        for cls in ann.schema.classes:
            if cls.name in current:
                continue
            choices = " ".join(f"{i}={v}" for i, v in enumerate(cls.values))
            while True:
                print(f"  {cls.name} [{choices}] (Enter skips, q quits): ", end="", file=out, flush=True)
                answer = read()
                if answer is None or answer.strip().lower() == "q":
                    if new:
                        ann.set(ep, new)
                        save(ep, new)
                    return changed + bool(new)
                answer = answer.strip()
                if not answer:
                    break
                try:
                    new[cls.name] = ann.validated({cls.name: answer})[cls.name]
                    break
                except ValueError as err:
                    print(f"  {err}", file=out)
        if new:
            ann.set(ep, new)
            save(ep, new)
            changed += 1
    return changed
