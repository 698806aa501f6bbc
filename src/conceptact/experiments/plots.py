"""Plots consume results only (rliable's split): metrics.jsonl records in, PNG out."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: never needs a display
import matplotlib.pyplot as plt  # noqa: E402


def plot_training_curves(runs: dict[str, list[dict]], path: Path) -> Path:
    """Train L1 and held-out (validation) L1 per method against step, plus the concept loss when logged.

    A panel nothing was logged for (no validation split, no concept method) is left out.
    """
    panels = [
        (split, key, title)
        for split, key, title in (
            ("train", "l1_loss", "train L1 (normalised actions)"),
            ("val", "l1_loss", "held-out L1 (z = 0)"),
            ("train", "concept_loss", "concept loss (train)"),
        )
        if any(r["split"] == split and r.get(key) is not None for records in runs.values() for r in records)
    ]
    if not panels:
        raise ValueError("plot_training_curves: the runs logged no training records")
    fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels), 3.6), squeeze=False)
    axes = axes[0]
    colors = {method: f"C{i}" for i, method in enumerate(runs)}  # one colour per method on every panel
    for ax, (split, key, title) in zip(axes, panels):
        for method, records in runs.items():
            points = [(r["step"], r[key]) for r in records if r["split"] == split and r.get(key) is not None]
            if points:
                steps, values = zip(*points)
                ax.plot(
                    steps,
                    values,
                    label=method,
                    color=colors[method],
                    marker="o" if split == "val" else None,
                    markersize=3,
                )
        ax.set_title(title)
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
        if key.endswith("l1_loss"):
            ax.set_yscale("log")
    axes[0].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
