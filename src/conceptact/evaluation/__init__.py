"""Closed-loop evaluation in the simulated benchmark: rollouts, scores, concept diagnostics, videos.

Usage::

    result = evaluate_policy(policy, EvalConfig(task="sorting", split="eval", episodes=10, seed=0))
    result.summary()   # {"mean_score", "success_rate", "grasp_rate", "episodes", ...}
    result.to_dict()   # what `conceptact eval` writes to eval.json
"""

from conceptact.evaluation.config import EvalConfig
from conceptact.evaluation.episode import concept_predictions
from conceptact.evaluation.results import ConceptPrediction, EpisodeResult, EvalResult
from conceptact.evaluation.rollout import check_compatible, evaluate_policy, run_episode

__all__ = [
    "ConceptPrediction",
    "EpisodeResult",
    "EvalConfig",
    "EvalResult",
    "check_compatible",
    "concept_predictions",
    "evaluate_policy",
    "run_episode",
]
