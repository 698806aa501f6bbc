"""The sweep report's figures. Like ``plots``, they consume results only: plain dicts of numbers in, PNG out.

Each figure is rendered to memory and written with ``atomic_write_bytes``, so a reader never sees half a
PNG when ``conceptact report`` is rerun over an existing report.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: never needs a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from conceptact.atomic import atomic_write_bytes  # noqa: E402

Curves = Mapping[str, Mapping[float, Sequence[float]]]  # {method: {x (fraction or step): values over seeds}}


def plot_score_vs_fraction(scores: Curves, task: str, path: Path) -> Path:
    """Final-step normalised score against data fraction: mean over seeds, a bar from min to max. Methods are
    set slightly apart along x so that six of them at two fractions stay readable.
    """
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    fractions = sorted({f for by_fraction in scores.values() for f in by_fraction})
    span = (fractions[-1] - fractions[0]) if len(fractions) > 1 else 1.0
    step = 0.025 * span
    for i, (method, by_fraction) in enumerate(scores.items()):
        x, values = _sorted(by_fraction)
        shift = (i - (len(scores) - 1) / 2) * step
        mean = np.array([np.mean(v) for v in values])
        low, high = mean - [min(v) for v in values], [max(v) for v in values] - mean
        low, high = np.maximum(low, 0.0), np.maximum(high, 0.0)  # a mean of equal values can round past them
        ax.errorbar([f + shift for f in x], mean, yerr=[low, high], marker="o", capsize=3, color=f"C{i}", label=method)
    ax.set_title(f"{task}: final-step score\n(mean over seeds; bar: min–max)", fontsize=10)
    ax.set_xlabel("data fraction")
    ax.set_xticks(fractions)
    ax.set_ylabel("normalised score")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    return _save(fig, path)


def plot_learning(score: Curves, val_loss: Curves, task: str, fraction: float, path: Path) -> Path:
    """Validation loss and evaluation score against step (mean ± std over seeds); no loss panel if none logged."""
    panels = [(score, "normalised score")]
    if any(val_loss.values()):
        panels.insert(0, (val_loss, "validation loss"))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels) + 1.6, 3.6), squeeze=False)
    colors = {method: f"C{i}" for i, method in enumerate(score)}  # one colour per method on both panels
    for ax, (curves, label) in zip(axes[0], panels):
        for method, by_step in curves.items():
            if not by_step:
                continue
            x, values = _sorted(by_step)
            mu, sd = np.array([np.mean(v) for v in values]), np.array([np.std(v) for v in values])
            ax.plot(x, mu, marker="o", markersize=3, color=colors.get(method), label=method)
            ax.fill_between(x, mu - sd, mu + sd, color=colors.get(method), alpha=0.2)
        if label == "normalised score":
            ax.set_ylim(-0.02, 1.02)
        ax.set_title(label)
        ax.set_xlabel("step")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)  # one legend: the colours are shared
    fig.suptitle(f"{task}, data fraction {fraction:g}: mean ± std over seeds")
    return _save(fig, path)


def plot_interval_estimates(estimates: Mapping[str, Mapping[str, dict]], title: str, path: Path) -> Path:
    """rliable-style panels, one per metric: a horizontal bar per method spanning its interval, a tick at the point.

    ``estimates`` is ``{metric label: {method: {"point": p, "ci": [low, high]}}}``.
    """
    fig, axes = plt.subplots(1, len(estimates), figsize=(3.6 * len(estimates), 1.4 + 0.45 * _rows(estimates)))
    axes = np.atleast_1d(axes)
    for ax, (label, by_method) in zip(axes, estimates.items()):
        for i, e in enumerate(by_method.values()):
            low, high = e["ci"]
            ax.barh(i, max(high - low, 1e-3), left=low, height=0.6, color=f"C{i}", alpha=0.75)
            ax.vlines(e["point"], i - 0.3, i + 0.3, color="k", linewidth=2)
        ax.set_yticks(range(len(by_method)), list(by_method) if ax is axes[0] else [""] * len(by_method))
        ax.invert_yaxis()  # first method on top, as listed
        ax.set_xlim(-0.02, 1.02)  # every metric here lives on normalised scores in [0, 1]
        ax.set_title(label)
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def plot_concept_learning(task_curves: Mapping[str, object], task: str, path: Path, columns: int = 4) -> Path:
    """Training-batch concept accuracy against step, one panel for the mean over classes then one per class;
    mean ± std over seeds per method, chance (the mean of 1 / values) dashed on the mean panel.

    ``task_curves`` is one task of ``concept_learning``'s output: ``{"chance": c, "methods": {method: {curve:
    {step: [per seed]}}}}``.
    """
    methods = task_curves["methods"]
    names = sorted({c for curves in methods.values() for c in curves if c != "mean"})
    panels = ["mean", *names]
    rows = math.ceil(len(panels) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.6 * rows), squeeze=False, sharex=True)
    for ax, curve in zip(axes.flat, panels):
        for i, (method, curves) in enumerate(methods.items()):
            by_step = {int(k): v for k, v in curves.get(curve, {}).items()}
            if not by_step:
                continue
            x, values = _sorted(by_step)
            mu, sd = np.array([np.mean(v) for v in values]), np.array([np.std(v) for v in values])
            ax.plot(x, mu, color=f"C{i}", label=method)
            ax.fill_between(x, mu - sd, mu + sd, color=f"C{i}", alpha=0.2)
        if curve == "mean" and task_curves.get("chance") is not None:
            ax.axhline(task_curves["chance"], color="k", linestyle="--", linewidth=1, label="chance")
        ax.set_title("mean over classes" if curve == "mean" else curve, fontsize=9)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("step")
    axes[0][0].set_ylabel("training-batch accuracy")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{task}: concept learning (mean ± std over seeds)")
    return _save(fig, path)


def _sorted(curve: Mapping[float, Sequence[float]]) -> tuple[list[float], list[Sequence[float]]]:
    x = sorted(curve)
    return x, [curve[k] for k in x]


def _rows(estimates: Mapping[str, Mapping[str, dict]]) -> int:
    return max((len(v) for v in estimates.values()), default=1)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
    return path
