"""Training-step time and single-observation inference latency of every method, for both presets.

    .venv/bin/python benchmarks/bench_policies.py [--presets paper cpu] [--steps 5] [--batch 8] [--precision fp32]

Training steps go through the trainer's ``train_step`` (fused AdamW, gradient clipping), as ``conceptact
train`` runs them.

Synthetic batches, two 96×128 cameras, 6-D state/action, the paper's Task 1 concept classes.
"""

import argparse
import time

import torch

from conceptact.policies import CONCEPT_METHODS, POLICIES, make_config, make_policy
from conceptact.policies.factory import PAPER_SCHEMAS
from conceptact.testing import synthetic_batch
from conceptact.training import TrainConfig
from conceptact.training.trainer import make_optimizer, train_step


def bench(method: str, preset: str, steps: int, batch_size: int, precision: str) -> tuple[float, float]:
    schema = PAPER_SCHEMAS["sorting"]
    config = make_config(method, preset, concept_schema=schema, pretrained_backbone=False)
    policy = make_policy(config)
    device = torch.device("cpu")
    optimizer = make_optimizer(policy, device)  # the trainer's own step: fused AdamW, clipping, schedule
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: 1.0)
    cfg = TrainConfig(preset=preset, precision=precision)
    batch = synthetic_batch(config, batch_size, schema if method in CONCEPT_METHODS else None)
    times = []
    for i in range(steps + 1):  # the first step warms up allocators
        start = time.perf_counter()
        train_step(policy, policy, optimizer, scheduler, batch, cfg, device)
        if i:
            times.append(time.perf_counter() - start)
    policy.eval()
    obs = {k: v[0] for k, v in batch.items() if k.startswith("observation.") or k == "task"}
    latencies = []
    for i in range(steps + 1):
        start = time.perf_counter()
        policy.predict_chunk(obs)
        if i:
            latencies.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2], sorted(latencies)[len(latencies) // 2]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--presets", nargs="+", default=["paper", "cpu"])
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--precision", choices=("fp32", "bf16"), default="fp32")
    args = parser.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, batch {args.batch}, median of {args.steps}")
    print(f"{'preset':<7}{'method':<18}{'train step (s)':>15}{'samples/s':>11}{'inference (ms)':>16}")
    for preset in args.presets:
        for method in POLICIES:
            step, latency = bench(method, preset, args.steps, args.batch, args.precision)
            print(f"{preset:<7}{method:<18}{step:>15.3f}{args.batch / step:>11.1f}{latency * 1e3:>16.1f}", flush=True)


if __name__ == "__main__":
    main()
