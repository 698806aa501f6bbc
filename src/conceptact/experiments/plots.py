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


def plot_concept_curves(curves: dict[str, dict[str, dict]], path: Path) -> Path:
    """Concept accuracy against the fraction of the episode elapsed: one panel per (method, configurations),
    one line per concept class. ``curves[method][label]`` is an ``EvalResult.concept_curve()``.
    """
    panels = [(m, label, c) for m, by_label in curves.items() for label, c in by_label.items() if c]
    if not panels:
        raise ValueError("plot_concept_curves: no concept predictions to plot (plain ACT only?)")
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False, sharey=True)
    for ax, (method, label, curve) in zip(axes[0], panels):
        fractions = curve["fractions"]
        for i, (name, values) in enumerate((k, v) for k, v in curve.items() if k != "fractions"):
            points = [(f, v) for f, v in zip(fractions, values) if v is not None]
            if points:
                ax.plot(*zip(*points), marker="o", markersize=3, label=name, color=f"C{i}")
        ax.set_title(f"{method}: {label}")
        ax.set_xlabel("fraction of the episode elapsed")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("concept accuracy (argmax)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
