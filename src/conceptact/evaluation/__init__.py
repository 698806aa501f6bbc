"""Closed-loop evaluation in the simulated benchmark: rollouts, scores, concept diagnostics, videos.

Usage::

    result = evaluate_policy(policy, EvalConfig(task="sorting", split="eval", episodes=10, seed=0))
    result.summary()   # {"mean_score", "success_rate", "grasp_rate", "episodes", ...}
    result.to_dict()   # what `conceptact eval` writes to eval.json
"""

from conceptact.lazy import lazy_names

_LAZY = {
    "EvalConfig": "conceptact.evaluation.config",
    "concept_predictions": "conceptact.evaluation.episode",
    "ConceptPrediction": "conceptact.evaluation.results",
    "EpisodeResult": "conceptact.evaluation.results",
    "EvalResult": "conceptact.evaluation.results",
    "check_compatible": "conceptact.evaluation.rollout",
    "concept_sensitivity": "conceptact.evaluation.sensitivity",
    "evaluate_policy": "conceptact.evaluation.rollout",
    "fixed_observations": "conceptact.evaluation.sensitivity",
    "run_episode": "conceptact.evaluation.rollout",
}

__getattr__ = lazy_names(__name__, _LAZY)


__all__ = sorted(_LAZY)
