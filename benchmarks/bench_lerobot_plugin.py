"""lerobot-train steps/s: the plugin's ConceptACT against LeRobot's own ACT at the same shape, same dataset.

Run in the plugin venv (`make test-lerobot-plugin` builds it)::

    .venv-lerobot-0.6.1/bin/python benchmarks/bench_lerobot_plugin.py --dataset DIR [--rounds 2 --steps 30]

The two alternate (ACT first in even rounds, ConceptACT first in odd ones) so the shared machine's drift
falls on both. Each run's step time is LeRobot's own ``updt_s`` (the optimiser update, data loading apart),
averaged over the log windows after the first; the ratio is per round, then the median over rounds.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

# The paper-preset shape both sides share: ResNet-18 (random init: no downloads), d=512, 16 heads,
# 4 encoder / 1 decoder layers, a 4-layer VAE encoder, chunk 100.
ACT_FLAGS = ["--policy.type=act", "--policy.n_heads=16", "--policy.pretrained_backbone_weights=null"]
CONCEPTACT_FLAGS = [
    "--policy.type=conceptact",
    "--policy.preset=paper",
    '--policy.overrides={"pretrained_backbone": false}',
]


def run(flags: list[str], dataset: Path, steps: int, log_freq: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            str(Path(sys.executable).with_name("lerobot-train")),
            "--dataset.repo_id=local/bench",
            f"--dataset.root={dataset}",
            *flags,
            "--policy.push_to_hub=false",
            "--policy.device=cpu",
            f"--steps={steps}",
            "--batch_size=8",
            f"--output_dir={tmp}/out",
            f"--save_freq={steps}",
            f"--log_freq={log_freq}",
            "--wandb.enable=false",
            "--num_workers=0",
            "--seed=0",
        ]
        done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(done.stdout[-2000:] + done.stderr[-2000:])
    windows = [float(v) for v in re.findall(r"updt_s:([\d.]+)", done.stdout + done.stderr)]
    data = [float(v) for v in re.findall(r"data_s:([\d.]+)", done.stdout + done.stderr)]
    return {"updt_s": statistics.mean(windows[1:]), "data_s": statistics.mean(data[1:])}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", type=Path, required=True)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--log-freq", type=int, default=5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    rounds = []
    for r in range(args.rounds):
        order = [("act", ACT_FLAGS), ("conceptact", CONCEPTACT_FLAGS)]
        if r % 2:
            order.reverse()
        result = {name: run(flags, args.dataset, args.steps, args.log_freq) for name, flags in order}
        rounds.append(result)
        print(
            f"round {r}: LeRobot ACT {1 / result['act']['updt_s']:.2f} steps/s, "
            f"plugin ConceptACT {1 / result['conceptact']['updt_s']:.2f} steps/s "
            f"(update {result['act']['updt_s']:.3f} / {result['conceptact']['updt_s']:.3f} s, "
            f"data {result['act']['data_s']:.3f} / {result['conceptact']['data_s']:.3f} s)",
            flush=True,
        )
    ratio = statistics.median(r["conceptact"]["updt_s"] / r["act"]["updt_s"] for r in rounds)
    print(f"plugin ConceptACT / LeRobot ACT update time: {ratio:.2f} (median over {len(rounds)} paired rounds)")
    if args.json:
        print(json.dumps({"rounds": rounds, "ratio": ratio}))


if __name__ == "__main__":
    main()
