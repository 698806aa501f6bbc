"""Simulator benchmarks: env speed, demonstrations per minute, and the demonstrator's success table.

    python benchmarks/bench_sim.py speed [--steps 600] [--image-size 96 128]
    python benchmarks/bench_sim.py success --task sorting --episodes 20 [--json out.json]

``speed`` times env.step with both cameras rendered (the ≥ 100 steps/s target of issue 4) and whole
demonstrations (demonstrator + rendering, what `conceptact collect` does minus the dataset writing).
``success`` runs the demonstrator on every configuration of a task without rendering (scores come from the
physics, not the pixels) and prints each configuration's full-score rate.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from conceptact.sim.demonstrator import ScriptedDemonstrator, run_episode
from conceptact.sim.env import make_env


def bench_speed(args: argparse.Namespace) -> dict:
    results = {}
    for task in ("sorting", "ordering"):
        env = make_env(task, image_size=tuple(args.image_size), terminate_on_success=False)
        demo = ScriptedDemonstrator(env, rng=np.random.default_rng(0))
        env.reset(seed=0)
        demo.reset()
        actions = []
        while not demo.done and len(actions) < args.steps:
            actions.append(demo.act())
        env.reset(seed=0)
        start = time.perf_counter()
        for action in actions:
            env.step(action)
        step_rate = len(actions) / (time.perf_counter() - start)
        start = time.perf_counter()
        lengths = [run_episode(env, demo, seed=s)["steps"] for s in range(args.demos)]
        demo_rate = args.demos / (time.perf_counter() - start) * 60
        results[task] = {
            "env_steps_per_s": round(step_rate, 1),
            "demos_per_min": round(demo_rate, 1),
            "mean_episode_steps": round(float(np.mean(lengths)), 1),
        }
        size = f"{args.image_size[0]}x{args.image_size[1]}"
        print(
            f"{task:9s} env steps/s (2 cameras {size}): {step_rate:7.1f}   "
            f"demos/min: {demo_rate:6.1f}   mean episode length: {np.mean(lengths):.0f} steps"
        )
        env.close()
    return results


def bench_success(args: argparse.Namespace) -> dict:
    env = make_env(args.task, rule=args.rule, cameras=(), terminate_on_success=False)
    demo = ScriptedDemonstrator(env, rng=np.random.default_rng(args.seed))
    table = {}
    start = time.perf_counter()
    for config in env.task.configurations:
        scores, lengths = [], []
        for k in range(args.episodes):
            info = run_episode(env, demo, seed=args.seed * 100_000 + k, config=config.id)
            scores.append(info["score"])
            lengths.append(info["steps"])
        full = float(np.mean([s == env.task.max_score for s in scores]))
        table[config.id] = {
            "split": config.split,
            "full_score_rate": full,
            "mean_score": float(np.mean(scores)),
            "min_score": int(min(scores)),
            "mean_steps": float(np.mean(lengths)),
            "max_steps": int(max(lengths)),
        }
        flag = "" if full >= 0.98 else "   <-- below 98 %"
        print(
            f"{config.id:22s} {config.split:5s} full score {full:6.1%}  mean {np.mean(scores):.2f}  "
            f"steps {np.mean(lengths):.0f} (max {max(lengths)}){flag}",
            flush=True,
        )
    rates = [v["full_score_rate"] for v in table.values()]
    print(
        f"{args.task}: {len(table)} configurations × {args.episodes} episodes in "
        f"{time.perf_counter() - start:.0f} s; overall full-score rate {np.mean(rates):.2%}, "
        f"worst configuration {min(rates):.0%}, configurations below 98 %: {sum(r < 0.98 for r in rates)}"
    )
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    speed = sub.add_parser("speed")
    speed.add_argument("--steps", type=int, default=600)
    speed.add_argument("--demos", type=int, default=3)
    speed.add_argument("--image-size", type=int, nargs=2, default=(96, 128), metavar=("H", "W"))
    success = sub.add_parser("success")
    success.add_argument("--task", default="sorting", choices=("sorting", "ordering"))
    success.add_argument("--rule", default=None)
    success.add_argument("--episodes", type=int, default=20)
    success.add_argument("--seed", type=int, default=0)
    for p in (speed, success):
        p.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args()
    results = bench_speed(args) if args.what == "speed" else bench_success(args)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
