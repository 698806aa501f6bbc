"""ConceptACT's training step against ACT's at the `cpu` preset, alternating in one run (issue 49's cost target:
≤ 1.1×), the `beside` arrangement's, and what the logged ``concept_signal`` costs (target: under 2 %).

    .venv/bin/python benchmarks/bench_concept_layer.py [--task sorting] [--rounds 6] [--steps 5] [--threads 1]

Each round times ``--steps`` training steps (the trainer's ``train_step``: fused AdamW, clipping) of ACT, then
of ConceptACT, on the same synthetic batch of 8 (two 96×128 cameras, the task's concept classes); the ratio
is the median over rounds of the round's ConceptACT / ACT median. One thread by default, as a demo or sweep
worker runs.

Tried (2026-12-23, AMD EPYC, both cores busy with other runs): the K class attentions batched into one query
projection, padded score and value products and one batched output matmul gave 1.09× / 1.13× ACT (sorting /
ordering) against 1.09× / 1.14× class by class: no gain, so the class-by-class layer stays.

Kept (2026-12-23): the layer computes W_O (α V) + b_O as α (V W_Oᵀ + b_O), W_proj's concept blocks on the
values, and Q Kᵀ as X (K W_Q)ᵀ, so that no D × D map runs per token per class. Same arithmetic up to float
rounding (tests/policies/test_numerics.py holds). Sorting, one thread, 10 alternating rounds beside a training
run: 1.066× ACT against 1.097× before, the folded step 0.95× the unfolded one (rounds 0.90–1.14).
"""

import argparse
import statistics
import time

import torch

from conceptact.policies import make_config, make_policy
from conceptact.sim import get_task
from conceptact.testing import synthetic_batch
from conceptact.training import TrainConfig
from conceptact.training.trainer import make_optimizer, train_step


def runner(method: str, schema, overrides: dict):
    config = make_config(method, "cpu", concept_schema=schema, pretrained_backbone=False, **overrides)
    policy = make_policy(config)
    device = torch.device("cpu")
    optimizer = make_optimizer(policy, device)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: 1.0)
    cfg = TrainConfig(preset="cpu")
    batch = synthetic_batch(config, 8, schema if method != "act" else None, torch.Generator().manual_seed(0))

    def steps(n: int) -> float:
        times = []
        for _ in range(n):
            start = time.perf_counter()
            train_step(policy, policy, optimizer, scheduler, batch, cfg, device)
            times.append(time.perf_counter() - start)
        return statistics.median(times)

    def signal(n: int) -> float:  # what the trainer adds every concept_signal_every steps
        times = []
        for _ in range(n):
            start = time.perf_counter()
            policy.concept_signal(batch)
            times.append(time.perf_counter() - start)
        return statistics.median(times)

    steps(2)  # warm-up
    return steps, signal


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=("sorting", "ordering"), default="sorting")
    p.add_argument("--rounds", type=int, default=6)
    p.add_argument("--steps", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    schema = get_task(args.task).concept_schema
    runs = {
        "ACT": runner("act", schema, {}),
        "ConceptACT": runner("conceptact", schema, {}),
        "ConceptACT beside": runner("conceptact", schema, {"concept_arrangement": "beside"}),
    }
    times: dict[str, list[float]] = {name: [] for name in runs}
    signal: list[float] = []  # ConceptACT's concept_signal measurement, against its own step
    for _ in range(args.rounds):
        for name, (run, _) in runs.items():
            times[name].append(run(args.steps))
        signal.append(runs["ConceptACT"][1](2) / times["ConceptACT"][-1])
    print(f"{args.task}, {args.threads} thread(s), torch {torch.__version__}, median of {args.rounds} rounds:")
    for name, values in times.items():
        ratios = [v / a for v, a in zip(values, times["ACT"])]
        print(
            f"  {name:<30} {statistics.median(values) * 1e3:6.0f} ms per step, {statistics.median(ratios):.3f}× ACT "
            f"(rounds: {', '.join(f'{r:.2f}' for r in ratios)})"
        )
    every = TrainConfig().concept_signal_every
    cost = statistics.median(signal)
    print(
        f"  concept_signal: {cost:.2f} steps' time per measurement; every {every} steps that is "
        f"{cost / every:.2%} of training"
    )


if __name__ == "__main__":
    main()
