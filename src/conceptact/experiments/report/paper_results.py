"""The paper's reported results (its probability-of-improvement and optimality-gap tables), so that
``conceptact report`` can set a study's estimates beside them and say where the two agree.

Figures are the paper's (point, interval low, interval high); its PoI table aggregates the sample-efficiency
experiment (every data fraction and evaluation step), its optimality-gap table the learning-efficiency one
(Task 1, all the data, 5 seeds). A sweep's methods are matched to the paper's by what they are (policy type,
and LAV-ACT's description mode), not by name, so a renamed method or a variant such as a λ sweep of
ConceptACT is compared with the paper's figure for its kind.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from conceptact.experiments.sweep.config import MethodSpec

BOTH = "both"  # the column over every task (the paper's "Both")

Interval = tuple[float, float, float]  # point, low, high

PAPER_LABELS = {
    "conceptact": "ConceptACT-Transformer",
    "conceptact-heads": "ConceptACT-Heads",
    "lav-act-specific": "LAV-ACT Specific",
    "lav-act-generic": "LAV-ACT Generic",
    "act": "ACT",
}

# Table "Sample efficiency results: Probability of Improvement" (keys: sorting = Task 1, ordering = Task 2).
PAPER_POI: dict[tuple[str, str], dict[str, Interval]] = {
    ("conceptact", "act"): {
        "sorting": (0.64, 0.53, 0.75),
        "ordering": (0.70, 0.57, 0.83),
        BOTH: (0.66, 0.58, 0.75),
    },
    ("conceptact", "lav-act-specific"): {
        "sorting": (0.65, 0.54, 0.76),
        "ordering": (0.81, 0.67, 0.91),
        BOTH: (0.71, 0.63, 0.79),
    },
    ("conceptact", "lav-act-generic"): {
        "sorting": (0.71, 0.60, 0.81),
        "ordering": (0.83, 0.72, 0.92),
        BOTH: (0.75, 0.72, 0.83),
    },
    ("conceptact", "conceptact-heads"): {
        "sorting": (0.79, 0.69, 0.87),
        "ordering": (0.93, 0.83, 1.00),
        BOTH: (0.84, 0.77, 0.90),
    },
    ("conceptact-heads", "act"): {
        "sorting": (0.31, 0.21, 0.43),
        "ordering": (0.13, 0.04, 0.25),
        BOTH: (0.24, 0.17, 0.32),
    },
}

# Table "Learning efficiency results: Optimality gap" (Task 1 only; LAV-ACT was not in it).
PAPER_OPTIMALITY_GAP: dict[str, dict[str, Interval]] = {
    "sorting": {
        "act": (0.549, 0.48, 0.58),
        "conceptact-heads": (0.515, 0.45, 0.56),
        "conceptact": (0.317, 0.27, 0.40),
    },
}

LAV_ACT_DEFAULT_MODE = "specific"  # LAVACTConfig.description_mode's default (a test ties the two)


def paper_method(policy: str | None, overrides: Mapping[str, object] | None = None) -> str | None:
    """The paper's method a sweep method is an instance of (a key of ``PAPER_LABELS``), or None."""
    if policy == "lav-act":
        mode = (overrides or {}).get("description_mode", LAV_ACT_DEFAULT_MODE)
        policy = f"lav-act-{mode}"
    return policy if policy in PAPER_LABELS else None


def verdict(point: float, low: float, high: float) -> str:
    """What a PoI interval says: ``better`` / ``worse`` when it excludes 0.5 (the paper's bold), else ``unclear``."""
    if low > 0.5:
        return "better"
    if high < 0.5:
        return "worse"
    return "unclear"


def beside_the_paper(
    report: Mapping,
    identities: Mapping[str, str | None],
    keys: Sequence[str],
    specs: Mapping[str, MethodSpec] | None = None,
) -> dict:
    """The report's PoI and optimality-gap estimates next to the paper's, for every pair and method it has.

    ``identities``: sweep method name → ``paper_method``; ``keys``: the report's columns (its tasks, and
    ``BOTH``); ``specs``: the sweep's methods, whose ``tasks`` limit the columns a method enters (a variant
    run on one task is never in the others, nor in ``BOTH``). A PoI cell *agrees* when both intervals give the same
    ``verdict``; a column the study has no estimate for yet (a task not run so far) is None on our side.
    """
    specs = specs or {}
    tasks = [k for k in keys if k != BOTH]

    def runs(method: str, key: str) -> bool:
        spec = specs.get(method)
        return spec is None or all(spec.runs_on(t) for t in (tasks if key == BOTH else [key]))

    poi = []
    for x, y in report["poi_pairs"]:
        paper_pair = (identities.get(x), identities.get(y))
        paper = PAPER_POI.get(paper_pair)
        if paper is None:
            continue
        by_task = {}
        for key in keys:
            if key not in paper or not (runs(x, key) and runs(y, key)):
                continue
            ours = report["probability_of_improvement"].get(key, {}).get(f"{x} > {y}")
            ours_says = verdict(ours["point"], *ours["ci"]) if ours else None
            paper_says = verdict(*paper[key])
            by_task[key] = {
                "ours": ours,
                "paper": _interval(paper[key]),
                "ours_says": ours_says,
                "paper_says": paper_says,
                "agrees": None if ours is None else ours_says == paper_says,
            }
        poi.append({"pair": f"{x} > {y}", "paper_pair": " > ".join(PAPER_LABELS[m] for m in paper_pair), **by_task})
    gap = []
    for task, figures in PAPER_OPTIMALITY_GAP.items():
        for name, identity in identities.items():
            if identity in figures and name in report["optimality_gap"].get(task, {}):
                gap.append(
                    {
                        "task": task,
                        "method": name,
                        "paper_method": PAPER_LABELS[identity],
                        "ours": report["optimality_gap"][task][name],
                        "paper": _interval(figures[identity]),
                    }
                )
    return {"probability_of_improvement": poi, "optimality_gap": gap}


def _interval(figure: Interval) -> dict:
    return {"point": figure[0], "ci": [figure[1], figure[2]]}
