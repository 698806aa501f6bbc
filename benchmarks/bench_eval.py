"""Evaluation throughput: episodes per minute of ``evaluate_policy`` at several lockstep batch sizes.

    .venv/bin/python benchmarks/bench_eval.py --checkpoint RUN_DIR --episodes 8 --batches 1 4 8 --rounds 2

Each round evaluates the same held-out episodes (same seeds) once per batch size, in alternating order, so
a machine that is busier in one part of the run weighs on every size alike; it prints each size's median
episodes per minute and its ratio to batch 1, plus the mean score at each size (batched rollouts agree with
batch 1 to float32 rounding, so scores match in distribution, not bit for bit). Run it the way the
evaluations it stands for run: ``CONCEPTACT_PROCESSES=2`` gives the process one thread, as a sweep worker
or a demo worker beside another has.
"""

import argparse
import statistics
import time

from conceptact.evaluation import EvalConfig, evaluate_policy
from conceptact.policies import load_policy
from conceptact.training.checkpoint import resolve_policy_dir


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", required=True, help="run directory or policy checkpoint")
    p.add_argument("--task", default="sorting")
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--batches", type=int, nargs="+", default=[1, 4, 8])
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--max-steps", type=int, default=None, help="shorter episodes (quick checks)")
    args = p.parse_args()
    policy = load_policy(resolve_policy_dir(args.checkpoint))
    rates: dict[int, list[float]] = {b: [] for b in args.batches}
    scores: dict[int, list[float]] = {b: [] for b in args.batches}
    for r in range(args.rounds):
        order = args.batches if r % 2 == 0 else list(reversed(args.batches))
        for b in order:
            cfg = EvalConfig(task=args.task, episodes=args.episodes, seed=1000, batch=b, max_steps=args.max_steps)
            tic = time.perf_counter()
            result = evaluate_policy(policy, cfg, progress=False)
            rates[b].append(args.episodes / ((time.perf_counter() - tic) / 60))
            scores[b].append(result.mean_score)
            print(
                f"round {r} batch {b}: {rates[b][-1]:.2f} episodes/min, mean score {result.mean_score:.2f}", flush=True
            )
    base = statistics.median(rates[args.batches[0]])
    print(f"{'batch':>6}{'episodes/min':>14}{'ratio':>8}{'mean score':>12}")
    for b in args.batches:
        rate = statistics.median(rates[b])
        print(f"{b:>6}{rate:>14.2f}{rate / base:>8.2f}{statistics.mean(scores[b]):>12.2f}")


if __name__ == "__main__":
    main()
