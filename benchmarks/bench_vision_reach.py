"""How much a checkpoint's action chunk rests on its camera images and how much on its joint state (issue 47:
do the draws that miss the object fail to look at it?).

    .venv/bin/python benchmarks/bench_vision_reach.py --dataset outputs/demo_noise1 \
        --checkpoint good=outputs/draws/noise1/runs/s0_act --checkpoint missed=outputs/draws/noise1/runs/s3_act
    .venv/bin/python benchmarks/bench_vision_reach.py --along outputs/draws/noise2/runs/s*_act   # as training logged it

On the fixed observations of ``conceptact.evaluation.sensitivity`` (frames at 0, 25, 50 and 75 % of ten
training episodes), the images (or the state) of each observation are swapped for those of the next picked
episode at the same phase (``conceptact.evaluation.reach``, which ``make demo`` reports too), and the mean
absolute change of the chunk is printed as a share of the chunks' own spread, for all phases and for the first
frame alone, where the object's place is all the images can tell and the state cannot.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from conceptact.evaluation.reach import vision_reach
from conceptact.evaluation.sensitivity import fixed_observations
from conceptact.training.checkpoint import resolve_policy_dir


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", type=Path, help="training data of the checkpoints")
    p.add_argument("--checkpoint", action="append", default=[], metavar="LABEL=RUN_DIR")
    p.add_argument("--along", type=Path, nargs="+", default=[], metavar="RUN_DIR", help="print the runs' logged reach")
    args = p.parse_args()
    if args.along:
        return along(args.along)
    if not (args.dataset and args.checkpoint):
        p.error("--dataset and --checkpoint are required (or --along RUN_DIR ...)")
    from conceptact.policies import load_policy

    obs = fixed_observations(args.dataset, episodes=10)
    print("label: change when swapped, as a share of the chunks' spread (all phases; first frame)")
    for spec in args.checkpoint:
        label, _, run = spec.partition("=")
        r = vision_reach(load_policy(resolve_policy_dir(run)).eval(), obs)
        a, f = r["all"], r["first"]
        print(
            f"{label}: images {a['images']:.3f}; {f['images']:.3f}   state {a['state']:.3f}; {f['state']:.3f}   "
            f"(spread {a['spread']:.2f}; {f['spread']:.2f})",
            flush=True,
        )


def along(runs: list[Path]) -> None:
    """Each run's first-frame images / state shares as its training logged them (``reach/…``, ``reach_every``)."""
    from conceptact.evaluation.reach import from_metrics
    from conceptact.training.logger import read_metrics

    for run in runs:
        logged = [(m["step"], r) for m in read_metrics(run) if (r := from_metrics(m)) is not None]
        if not logged:
            print(f"{run}: no reach logged (older than reach_every, run with it off, or not yet measured)")
            continue
        steps = "  ".join(f"{s}: {r['first']['images']:.2f} / {r['first']['state']:.2f}" for s, r in logged)
        print(f"{run} (first frame, images / state)  {steps}", flush=True)


if __name__ == "__main__":
    main()
