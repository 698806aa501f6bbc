"""Training-step time under each thread policy, alone and with a second training process beside it.

    .venv/bin/python benchmarks/bench_threads.py [--method act] [--steps 30] [--rounds 2]

Each measurement is a fresh interpreter (OpenMP reads its variables once, at start-up) running the
trainer's ``train_step`` at the ``cpu`` preset on a synthetic batch of 8. "pair" rows start two such
processes at once with ``CONCEPTACT_PROCESSES=2`` (what ``conceptact.workers`` gives its workers) and
report both medians; their throughput is two steps per (slower) median. The settings alternate, round
after round, so a slow spell of the machine does not land on one of them only.
"""

import argparse
import os
import subprocess
import sys

CHILD = r"""
import conceptact  # first, as the CLI does: it sets the thread policy before torch starts OpenMP
import sys, time, torch
from conceptact.policies import make_config, make_policy
from conceptact.policies.factory import PAPER_SCHEMAS
from conceptact.testing import synthetic_batch
from conceptact.training import TrainConfig
from conceptact.training.trainer import make_optimizer, train_step
method, steps = sys.argv[1], int(sys.argv[2])
schema = PAPER_SCHEMAS["sorting"]
config = make_config(method, "cpu", concept_schema=schema, pretrained_backbone=False)
policy = make_policy(config)
device = torch.device("cpu")
optimizer = make_optimizer(policy, device)
scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: 1.0)
batch = synthetic_batch(config, 8, schema if method != "act" else None)
cfg = TrainConfig(preset="cpu")
times = []
for i in range(steps + 1):
    start = time.perf_counter()
    train_step(policy, policy, optimizer, scheduler, batch, cfg, device)
    if i:
        times.append(time.perf_counter() - start)
print(sorted(times)[len(times) // 2], torch.get_num_threads())
"""

SETTINGS = {
    "2 threads, spinning (one process: the default)": [{}],
    "2 threads, passive": [{"OMP_WAIT_POLICY": "PASSIVE"}],
    "1 thread": [{"OMP_NUM_THREADS": "1"}],
    "pair: 2 processes × 1 thread, passive": [{"CONCEPTACT_PROCESSES": "2"}] * 2,
    "pair: 2 processes × 2 threads, spinning": [{"OMP_NUM_THREADS": "2"}] * 2,
}


def measure(envs: list[dict], method: str, steps: int) -> list[float]:
    procs = []
    for extra in envs:
        env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OMP_WAIT_POLICY")}
        env.pop("CONCEPTACT_PROCESSES", None)
        env.update(extra)
        procs.append(
            subprocess.Popen(
                [sys.executable, "-c", CHILD, method, str(steps)], env=env, stdout=subprocess.PIPE, text=True
            )
        )
    out = []
    for p in procs:
        stdout, _ = p.communicate()
        if p.returncode:
            raise SystemExit(f"benchmark child failed with exit code {p.returncode}")
        out.append(float(stdout.split()[0]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--method", default="act")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    results: dict[str, list[list[float]]] = {name: [] for name in SETTINGS}
    for _ in range(args.rounds):
        for name, envs in SETTINGS.items():
            results[name].append(measure(envs, args.method, args.steps))
    print(f"{args.method}, cpu preset, batch 8, median of {args.steps} steps per process, {args.rounds} rounds")
    print(f"{'setting':<48}{'step ms (each process)':>26}{'steps/s (all)':>15}")
    for name, rounds in results.items():
        per_round = [", ".join(f"{1e3 * t:.0f}" for t in r) for r in rounds]
        throughput = sum(len(r) / max(r) for r in rounds) / len(rounds)
        print(f"{name:<48}{' | '.join(per_round):>26}{throughput:>15.2f}")


if __name__ == "__main__":
    main()
