"""What a demo run should expect: the spread of its training-configuration figures over draws.

A draw is one seed on one machine type (docs/learning.md, "Every draw"). ``benchmarks/bench_draws.py --ship
LABEL`` writes a recipe's min / median / max over its draws into ``draw_ranges.json`` beside this module,
with the settings it was measured at. ``make demo`` puts the range beside its own figures in
``report/summary.md`` when it ran those settings, so a newcomer can tell a bad draw from a broken run. Any
other settings get no range: the figures were never measured there. Held-out configurations have no range:
they are evaluated once per chosen recipe, never while choosing it.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

RANGES_FILE = Path(__file__).with_name("draw_ranges.json")
METRICS = (("grasp_rate", "grasp", "{:.0%}"), ("success_rate", "success", "{:.0%}"), ("mean_score", "score", "{:.2f}"))
# The demo settings a recipe's ranges were measured at; a demo that differs in any gets none.
RECIPE_KEYS = (
    "task",
    "rule",
    "steps",
    "batch_size",
    "holdout",
    "episodes_per_config",
    "configs",
    "noise",
    "policy",
    "train_eval_episodes",
)


def spread(records: list[dict], part: str = "train_configs") -> dict[str, dict[str, list[float]]]:
    """{method: {metric: [min, median, max]}} over a recipe's draw records (bench_draws.py's JSON files)."""
    out: dict[str, dict[str, list[float]]] = {}
    for method in sorted({r["method"] for r in records}):
        mine = [r[part] for r in records if r["method"] == method]
        values = {key: [p[key] for p in mine] for key, _, _ in METRICS}
        out[method] = {k: [min(v), statistics.median(v), max(v)] for k, v in values.items()}
    return out


def ranges_entry(label: str, records: list[dict], recipe: dict[str, Any], cpus: list[str]) -> dict:
    """One recipe's entry of draw_ranges.json."""
    seeds = sorted({r["seed"] for r in records})
    return {"label": label, "recipe": recipe, "seeds": seeds, "cpus": cpus, "methods": spread(records)}


def load_ranges(path: Path = RANGES_FILE) -> list[dict]:
    """The shipped entries ([] when none has been measured)."""
    if not path.is_file():
        return []
    try:
        entries = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from err
    if not isinstance(entries, list):
        raise ValueError(f"{path}: expected a list of recipe entries")
    return entries


def matching_entry(config: dict, entries: list[dict]) -> dict | None:
    """The entry whose recipe is the demo config's (``asdict(DemoConfig)``, resolved), or None."""
    for entry in entries:
        recipe = entry.get("recipe", {})
        if all(config.get(k) == recipe.get(k) for k in RECIPE_KEYS):
            return entry
    return None


def ranges_markdown(config: dict, methods: list[str], entries: list[dict] | None = None) -> list[str]:
    """summary.md's lines on what to expect, or one line saying why there is no range."""
    entries = load_ranges() if entries is None else entries
    entry = matching_entry(config, entries)
    if entry is None:
        return [
            "No expected range: these settings differ from every recipe measured over draws "
            f"({', '.join(e['label'] for e in entries) or 'none yet'})."
        ]
    seeds = ", ".join(str(s) for s in entry["seeds"])
    lines = [
        f"Expected on this recipe ({entry['label']}), training configurations, min / median / max over "
        f"{len(entry['seeds'])} draws (seeds {seeds}; {', '.join(entry['cpus'])}):",
        "",
        "| method | " + " | ".join(name for _, name, _ in METRICS) + " |",
        "| --- | " + " | ".join("---" for _ in METRICS) + " |",
    ]
    for method in methods:
        values = entry["methods"].get(method)
        if values is not None:
            cells = [" / ".join(fmt.format(v) for v in values[key]) for key, _, fmt in METRICS]
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return lines
