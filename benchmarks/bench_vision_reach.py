"""How much a checkpoint's action chunk rests on its camera images and how much on its joint state (issue 47:
do the draws that miss the object fail to look at it?).

    .venv/bin/python benchmarks/bench_vision_reach.py --dataset outputs/demo_noise1 \
        --checkpoint good=outputs/draws/noise1/runs/s0_act --checkpoint missed=outputs/draws/noise1/runs/s3_act

On the fixed observations of ``conceptact.evaluation.sensitivity`` (frames at 0, 25, 50 and 75 % of ten
training episodes), the images (or the state) of each observation are swapped for those of the next picked
episode at the same phase, and the mean absolute change of the chunk is printed beside the chunks' own spread
(their mean absolute deviation over the observations), for all phases and for the first frame alone, where the
object's place is all the images can tell and the state cannot.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from conceptact.constants import OBS_STATE
from conceptact.evaluation.sensitivity import FRACTIONS, fixed_observations
from conceptact.training.checkpoint import resolve_policy_dir


def swapped_chunks(policy, obs: dict, other: np.ndarray) -> dict:
    """The chunks (N, T, A) as observed, with the images from the ``other`` rows, and with the state from them."""
    images = {k: v[other] if k.startswith("observation.images.") else v for k, v in obs.items()}
    state = {k: v[other] if k == OBS_STATE else v for k, v in obs.items()}
    with torch.no_grad():
        return {
            "free": policy.predict_chunk(obs),
            "images": policy.predict_chunk(images),
            "state": policy.predict_chunk(state),
        }


def reach(chunks: dict, rows: np.ndarray) -> dict[str, float]:
    """Mean absolute chunk change on ``rows`` when swapped, as a share of the free chunks' spread there."""
    free = chunks["free"][rows]
    spread = (free - free.mean(dim=0)).abs().mean()
    out = {"spread": float(spread)}
    for what in ("images", "state"):
        out[what] = float((chunks[what][rows] - free).abs().mean() / spread)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", type=Path, required=True, help="training data of the checkpoints")
    p.add_argument("--checkpoint", action="append", required=True, metavar="LABEL=RUN_DIR")
    args = p.parse_args()
    from conceptact.policies import load_policy

    obs = fixed_observations(args.dataset, episodes=10)
    n, phases = len(obs[OBS_STATE]), len(FRACTIONS)
    other = (np.arange(n) + phases) % n  # the same phase of the next picked episode
    every, first = np.arange(n), np.arange(0, n, phases)
    print("label: change when swapped, as a share of the chunks' spread (all phases; first frame)")
    for spec in args.checkpoint:
        label, _, run = spec.partition("=")
        chunks = swapped_chunks(load_policy(resolve_policy_dir(run)).eval(), obs, other)
        a, f = reach(chunks, every), reach(chunks, first)
        print(
            f"{label}: images {a['images']:.3f}; {f['images']:.3f}   state {a['state']:.3f}; {f['state']:.3f}   "
            f"(spread {a['spread']:.2f}; {f['spread']:.2f})",
            flush=True,
        )


if __name__ == "__main__":
    main()
