"""Training-step time and single-observation inference latency of every method, for both presets.

    .venv/bin/python benchmarks/bench_policies.py [--presets paper cpu] [--methods act ...] [--steps 5]
        [--batch 8 [10 ...]] [--rounds 1] [--precision fp32]

Training steps go through the trainer's ``train_step`` (fused AdamW, gradient clipping), as ``conceptact
train`` runs them.

Synthetic batches, two 96×128 cameras, 6-D state/action, the paper's Task 1 concept classes.
"""

import argparse
import statistics
import time

import torch

from conceptact.policies import CONCEPT_METHODS, POLICIES, make_config, make_policy
from conceptact.policies.factory import PAPER_SCHEMAS
from conceptact.testing import synthetic_batch
from conceptact.training import TrainConfig
from conceptact.training.trainer import make_optimizer, train_step


def bench(method: str, preset: str, steps: int, batch_sizes: list[int], rounds: int, precision: str):
    """Median training step per batch size (the sizes alternating round by round on one policy, so that the
    machine's drift falls on all of them alike) and the median single-observation inference latency.
    """
    schema = PAPER_SCHEMAS["sorting"]
    config = make_config(method, preset, concept_schema=schema, pretrained_backbone=False)
    policy = make_policy(config)
    device = torch.device("cpu")
    optimizer = make_optimizer(policy, device)  # the trainer's own step: fused AdamW, clipping, schedule
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: 1.0)
    cfg = TrainConfig(preset=preset, precision=precision)
    concepts = schema if method in CONCEPT_METHODS else None
    batches = {size: synthetic_batch(config, size, concepts) for size in batch_sizes}
    times: dict[int, list[float]] = {size: [] for size in batch_sizes}
    for _ in range(rounds):
        for size, batch in batches.items():
            for i in range(steps + 1):  # the first step warms up allocators for this shape
                start = time.perf_counter()
                train_step(policy, policy, optimizer, scheduler, batch, cfg, device)
                if i:
                    times[size].append(time.perf_counter() - start)
    policy.eval()
    batch = batches[batch_sizes[0]]
    obs = {k: v[0] for k, v in batch.items() if k.startswith("observation.") or k == "task"}
    latencies = []
    for i in range(steps + 1):
        start = time.perf_counter()
        policy.predict_chunk(obs)
        if i:
            latencies.append(time.perf_counter() - start)
    return {size: statistics.median(t) for size, t in times.items()}, statistics.median(latencies)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--presets", nargs="+", default=["paper", "cpu"])
    parser.add_argument("--methods", nargs="+", default=list(POLICIES), choices=list(POLICIES))
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--batch", type=int, nargs="+", default=[8], help="several: alternated, with the ratio")
    parser.add_argument("--rounds", type=int, default=1, help="rounds over the batch sizes")
    parser.add_argument("--precision", choices=("fp32", "bf16"), default="fp32")
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, median of {args.steps} × {args.rounds}")
    header = f"{'preset':<7}{'method':<18}{'batch':>6}{'train step (s)':>15}{'ratio':>7}{'samples/s':>11}"
    print(header + f"{'inference (ms)':>16}")
    for preset in args.presets:
        for method in args.methods:
            steps, latency = bench(method, preset, args.steps, args.batch, args.rounds, args.precision)
            first = steps[args.batch[0]]
            for size, step in steps.items():
                row = f"{preset:<7}{method:<18}{size:>6}{step:>15.3f}{step / first:>7.2f}{size / step:>11.1f}"
                print(row + f"{latency * 1e3:>16.1f}", flush=True)


if __name__ == "__main__":
    main()
