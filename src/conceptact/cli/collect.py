"""``conceptact collect --task T --split S --episodes-per-config N --out DIR``: scripted demos → LeRobot v3.0.

Each episode stores, per 30 Hz step, the observation (joint state and both camera images) and the joint
targets the demonstrator sent in it, the configuration's specific description as the task string, and the
configuration's concepts in ``meta/concepts.json``. An episode that misses full score (rare, see
``benchmarks/bench_sim.py success``) is discarded and retried with a fresh seed, so datasets hold only
successful demonstrations; the summary says how many were retried.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from conceptact.constants import ACTION, OBS_STATE, image_key
from conceptact.sim.tasks import SPLITS, task_names

MAX_ATTEMPTS = 5  # per episode, before giving up on a configuration


def register(subparsers) -> None:
    p = subparsers.add_parser("collect", help="record scripted demonstrations as a LeRobot dataset",
                              description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=task_names(), required=True)
    p.add_argument("--split", choices=(*SPLITS, "all"), default="train")
    p.add_argument("--episodes-per-config", type=int, default=1, metavar="N")
    p.add_argument("--out", type=Path, required=True, help="dataset directory to create")
    p.add_argument("--rule", default=None, help="sorting rule variant: formula (default) or prose")
    p.add_argument("--configs", nargs="+", default=None, metavar="ID", help="only these configurations")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--image-size", type=int, nargs=2, default=(96, 128), metavar=("H", "W"))
    p.add_argument("--video-codec", choices=("av1", "h264"), default="av1")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def features(env) -> dict:
    """LeRobot ``info.json`` features for the env's state, action and cameras."""
    from conceptact.sim.env import STATE_NAMES

    out = {
        OBS_STATE: {"dtype": "float32", "shape": [6], "names": STATE_NAMES},
        ACTION: {"dtype": "float32", "shape": [6], "names": STATE_NAMES},
    }
    h, w = env.image_size
    for cam in env.cameras:
        out[image_key(cam)] = {"dtype": "video", "shape": [h, w, 3], "names": ["height", "width", "channels"]}
    return out


def _configs(task, args) -> list:
    from conceptact.cli.main import CLIError

    configs = task.configurations_for(None if args.split == "all" else args.split)
    if args.configs:
        wanted = [task.configuration(c) for c in args.configs]  # KeyError names unknown ids
        configs = [c for c in configs if c in wanted]
        if not configs:
            raise CLIError(f"none of --configs {args.configs} is in split {args.split!r}")
    if args.episodes_per_config < 1:
        raise CLIError(f"--episodes-per-config must be >= 1, got {args.episodes_per_config}")
    return configs


def record_episode(env, demo, writer, config, seed: int) -> tuple[bool, int]:
    """Run one demonstration into ``writer``'s buffer; save it if it reached full score, else drop it."""
    from conceptact.sim.demonstrator import run_episode

    def add(obs, action):
        writer.add_frame({**obs, ACTION: action})

    info = run_episode(env, demo, seed=seed, config=config.id, on_step=add)
    if not info["is_success"]:
        writer.clear_episode_buffer()
        return False, info["steps"]
    writer.save_episode(task=config.description, concepts=dict(config.concepts))
    return True, info["steps"]


def run(args) -> int:
    from tqdm import tqdm

    from conceptact.cli.main import CLIError
    from conceptact.data import LeRobotDatasetWriter
    from conceptact.sim.demonstrator import ScriptedDemonstrator
    from conceptact.sim.env import make_env

    if args.out.exists() and not args.overwrite:
        raise FileExistsError(f"{args.out}: already exists; pass --overwrite to replace it")
    env = make_env(args.task, rule=args.rule, image_size=tuple(args.image_size), terminate_on_success=False)
    configs = _configs(env.task, args)
    writer = LeRobotDatasetWriter.create(
        args.out, fps=env.metadata["render_fps"], features=features(env), robot_type="so100",
        concept_schema=env.task.concept_schema, video_codec=args.video_codec, overwrite=args.overwrite,
    )
    jobs = [(c, k) for c in configs for k in range(args.episodes_per_config)]
    demo = ScriptedDemonstrator(env)
    retries, frames, seed = 0, 0, 0
    with writer:  # finalizes on success; on any error (or Ctrl-C) discards the partial dataset
        for config, _ in tqdm(jobs, desc=f"collect {args.task}/{args.split}", unit="ep",
                              disable=args.no_progress):
            for _attempt in range(MAX_ATTEMPTS):
                demo.rng = np.random.default_rng([args.seed, seed])  # one stream per attempt
                ok, steps = record_episode(env, demo, writer, config, seed=args.seed * 1_000_003 + seed)
                seed += 1
                if ok:
                    frames += steps
                    break
                retries += 1
            else:
                raise CLIError(f"configuration {config.id}: the demonstrator failed {MAX_ATTEMPTS} times")
    env.close()
    print(f"wrote {args.out}: {len(jobs)} episodes ({len(configs)} configurations × "
          f"{args.episodes_per_config}), {frames} frames; {retries} failed demonstrations retried")
    return 0
