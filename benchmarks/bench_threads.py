"""Training-step time under each thread policy, alone and with a second training process beside it.

    .venv/bin/python benchmarks/bench_threads.py [--method act] [--steps 30] [--rounds 2] [--lone] [--nice N]
        [--only TEXT]

Each measurement is a fresh interpreter (OpenMP reads its variables once, at start-up) running the
trainer's ``train_step`` at the ``cpu`` preset on a synthetic batch of 8. "pair" rows start two such
processes at once with ``CONCEPTACT_PROCESSES=2`` (what ``conceptact.workers`` gives its workers) and
report both medians; their throughput is two steps per (slower) median. The "load-aware" row leaves the
choice to ``conceptact.threads`` (which samples how busy the cores are) and prints what it chose. The
settings alternate, round after round, so a slow spell of the machine does not land on one of them only.

The "started together" rows start two processes that each believe they are alone (the race of two jobs
started at once, as two terminals or two scripts can): unwatched, each keeps libgomp's spinning threads on
both cores; watched, ``conceptact.threads.CoreWatch`` (polled every 2 s here, every 10 s in training) narrows
them once it sees the other. The thread count each ended with is printed; a watched process's median mixes
the steps before and after it narrowed.

Beside another job (a sweep), ``--lone`` measures one process at a time and ``--nice N`` runs it at that
niceness (a sweep started with ``nice`` runs at 10).
"""

import argparse
import os
import subprocess
import sys

CHILD = r"""
import conceptact  # first, as the CLI does: it sets the thread policy before torch starts OpenMP
import os, sys, time, torch
from conceptact import threads
threads._WATCH = threads.CoreWatch(every_s=2.0)  # the trainer's watch, polled sooner: these runs are short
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
    threads.poll_cores()  # as the training loop does after each step
    if i:
        times.append(time.perf_counter() - start)
print(sorted(times)[len(times) // 2], torch.get_num_threads(), os.environ.get("OMP_WAIT_POLICY", "spinning").lower())
"""

ALONE = {"CONCEPTACT_PROCESSES": "1"}  # tells conceptact.threads the process is alone: no load sample
SETTINGS = {
    "load-aware (what conceptact chooses)": [{}],
    "2 threads, spinning (an idle machine's choice)": [ALONE],
    "2 threads, passive": [{**ALONE, "OMP_WAIT_POLICY": "PASSIVE"}],
    "1 thread": [{**ALONE, "OMP_NUM_THREADS": "1"}],
    "pair: 2 processes × 1 thread, passive": [{"CONCEPTACT_PROCESSES": "2"}] * 2,
    "pair: 2 processes × 2 threads, spinning": [{**ALONE, "OMP_NUM_THREADS": "2"}] * 2,
    # two jobs started at the same moment: each samples idle cores and keeps libgomp's spinning threads
    "pair started together, unwatched": [{"CONCEPTACT_WATCH_CORES": "0"}] * 2,
    "pair started together, watched (the trainer's)": [{}] * 2,
}


def measure(envs: list[dict], method: str, steps: int, nice: int) -> list[tuple[float, str]]:
    procs = []
    for extra in envs:
        decides = ("OMP_NUM_THREADS", "OMP_WAIT_POLICY", "CONCEPTACT_PROCESSES", "CONCEPTACT_WATCH_CORES")
        env = {k: v for k, v in os.environ.items() if k not in decides}
        env.update(extra)
        procs.append(
            subprocess.Popen(
                ["nice", "-n", str(nice), sys.executable, "-c", CHILD, method, str(steps)],
                env=env,
                stdout=subprocess.PIPE,
                text=True,
            )
        )
    out = []
    for p in procs:
        stdout, _ = p.communicate()
        if p.returncode:
            raise SystemExit(f"benchmark child failed with exit code {p.returncode}")
        median, threads, wait = stdout.split()
        out.append((float(median), f"{threads} {wait}"))
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--method", default="act")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--lone", action="store_true", help="one process at a time (no pair rows)")
    parser.add_argument("--nice", type=int, default=0, help="niceness of the measured processes")
    parser.add_argument("--only", default="", help="the settings whose name holds this text")
    args = parser.parse_args()
    settings = {k: v for k, v in SETTINGS.items() if not (args.lone and len(v) > 1) and args.only in k}
    results: dict[str, list[list[tuple[float, str]]]] = {name: [] for name in settings}
    for _ in range(args.rounds):
        for name, envs in settings.items():
            results[name].append(measure(envs, args.method, args.steps, args.nice))
    load = " ".join(open("/proc/loadavg").read().split()[:3]) if os.path.exists("/proc/loadavg") else "?"
    print(
        f"{args.method}, cpu preset, batch 8, median of {args.steps} steps per process, {args.rounds} rounds,"
        f" nice {args.nice}, load average at the end {load}"
    )
    print(f"{'setting':<48}{'step ms (each process)':>26}{'steps/s (all)':>15}  threads, wait")
    for name, rounds in results.items():
        per_round = [", ".join(f"{1e3 * t:.0f}" for t, _ in r) for r in rounds]
        throughput = sum(len(r) / max(t for t, _ in r) for r in rounds) / len(rounds)
        chosen = sorted({c for r in rounds for _, c in r})
        print(f"{name:<48}{' | '.join(per_round):>26}{throughput:>15.2f}  {', '.join(chosen)}")


if __name__ == "__main__":
    main()
