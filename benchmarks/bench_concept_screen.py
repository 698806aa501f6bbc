"""Concept-signal screening (issue 49): ConceptACT variants trained a short budget on each task and dev seed, beside
ConceptACT-Heads and ConceptACT as shipped, judged as docs/learning.md "Concept signal" (its protocol) says.

    .venv/bin/python benchmarks/bench_concept_screen.py --dataset outputs/demo_data --dataset outputs/ordering_data \
        --variant "nll + N(0,1): --policy.concept_loss=nll --policy.concept_embedding_init=normal" ... \
        [--steps 3000] [--seeds 0 1 2] [--episodes 10] [--out outputs/screen] [--policy.FIELD=VALUE ...]
    .venv/bin/python benchmarks/bench_concept_screen.py --table outputs/screen

Each (task, variant, seed) trains through ``conceptact.training.train`` at the ``cpu`` preset (batch 8, 10 % of
the episodes held out for the validation L1, which only that needs) plus the variant's overrides and any
``--policy.*`` / ``--train.*`` given for every job, two jobs side by side. Its record,
``OUT/TASK/VARIANT/s{seed}.json``, holds what the protocol judges on:

- the training-batch concept accuracy per class along training (``metrics.jsonl``, windows of 500 steps) and
  the logged ``concept_signal``;
- the final validation L1;
- ``--episodes`` training-configuration rollouts (score, success, grasp), spread over the split;
- the reach of the directed class (sorting ``target``, ordering ``ordering``): the largest chunk change when
  it is forced, as a share of the joint's range (``conceptact.evaluation.sensitivity``). Heads has none.

With ``--stop``, the protocol's stopping rule (amended 2026-12-25) decides at each job's start whether it still
runs: a variant at the shipped layer's level on two ordering seeds runs nothing more, and once at most two variants
are left, each with two ordering seeds, no job runs that would give a (task, variant) its third seed.

The held-out configurations are never evaluated here. A rerun skips finished jobs and resumes interrupted ones.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shlex
import shutil
import statistics
import sys
import time
from pathlib import Path

WINDOW = 500  # steps per concept-accuracy window
DIRECTED = {"sorting": "target", "ordering": "ordering"}
REFERENCES = (("conceptact-heads", "Heads as shipped", []), ("conceptact", "as shipped", []))
REFERENCE_NAMES = {name for _, name, _ in REFERENCES}
STOP_MARGIN = 0.05  # the stopping rule: no more than this above the shipped layer's accuracy ...
STOP_SEEDS = 2  # ... on this many ordering seeds stops a variant; this many seeds each settle the screening


def parse() -> tuple[argparse.Namespace, list[str]]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", action="append", default=[], help="one per task: the task's demo data")
    p.add_argument("--variant", action="append", default=[], metavar='"NAME: --policy.FIELD=VALUE ..."')
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="dev seeds (never the study's)")
    p.add_argument(
        "--steps", type=steps_arg, default=3000, help="the screening budget, or 'full': each task's demo budget"
    )
    p.add_argument("--episodes", type=int, default=10, help="training-configuration rollouts per job")
    p.add_argument("--max-steps", type=int, default=None, help="shorter rollouts (smoke runs)")
    p.add_argument("--workers", type=int, default=None, help="jobs side by side (default: one per core)")
    p.add_argument("--out", type=Path, default=Path("outputs/screen"))
    p.add_argument("--table", type=Path, default=None, metavar="OUT", help="print OUT's table and exit")
    p.add_argument("--stop", action="store_true", help="apply the protocol's stopping rule (and mark it in tables)")
    args, common = p.parse_known_args()  # --policy.FIELD=VALUE / --train.FIELD=VALUE for every job
    if args.table is None and not args.dataset:
        p.error("--dataset is required (or --table OUT)")
    return args, common


def steps_arg(value: str) -> int | str:
    if value == "full":
        return value
    try:
        steps = int(value)
    except ValueError:
        steps = 0
    if steps < 1:
        raise argparse.ArgumentTypeError(f"{value!r}: expected a whole number of steps ≥ 1, or 'full'")
    return steps


def budget(steps: int | str, task: str) -> int:
    """The training steps of one job: the protocol's full budget is the task's demo budget (``DEMO_STEPS``)."""
    from conceptact.experiments.demo import DEMO_STEPS

    return DEMO_STEPS[task] if steps == "full" else int(steps)


def slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+=-]+", "_", name).strip("_") or "variant"


def concept_windows(records: list[dict]) -> dict[str, dict[str, float]]:
    """{class and "mean": {window end: mean training-batch accuracy}} from a run's metrics.jsonl lines."""
    from conceptact.experiments.report.concept_learning import accuracy_windows

    return {
        c: {end: round(v, 4) for end, v in by_end.items()} for c, by_end in accuracy_windows(records, WINDOW).items()
    }


def job(spec: dict) -> dict | None:
    """Train one (task, variant, seed), then measure it: the record written to disk (None when the stopping
    rule, read from the records at the job's start, says it no longer runs)."""
    if spec.get("stop"):
        reason = skip_reason(Path(spec["out"]), spec["task"], spec["variant"], spec["variants"])
        if reason:
            print(f"[{spec['task']} {spec['variant']} s{spec['seed']}] not run: {reason}", flush=True)
            return None
    from conceptact.atomic import atomic_write_bytes
    from conceptact.evaluation import EvalConfig, evaluate_policy
    from conceptact.evaluation.sensitivity import concept_sensitivity, fixed_observations
    from conceptact.machine import read_machines
    from conceptact.policies import load_policy
    from conceptact.run_layout import last_pointer
    from conceptact.sim import get_task
    from conceptact.training import TrainConfig, apply_overrides, resume_or_train
    from conceptact.training.checkpoint import resolve_policy_dir
    from conceptact.training.logger import read_metrics

    run = Path(spec["run"])
    held = _hold(run)
    if held is None or Path(spec["result"]).exists():  # the second: recorded by another process since planned
        busy = "another process trains it" if held is None else "recorded meanwhile"
        print(f"[{spec['task']} {spec['variant']} s{spec['seed']}] not run: {busy}", flush=True)
        return None
    cfg = TrainConfig(
        datasets=[spec["dataset"]],
        method=spec["method"],
        preset="cpu",
        steps=spec["steps"],
        batch_size=8,
        holdout=0.1,
        seed=spec["seed"],
        out=str(run),
        log_every=50,
        val_every=WINDOW,
        save_every=1000,
        keep_checkpoints=1,
        progress=False,
    )
    cfg = apply_overrides(cfg, spec["overrides"])
    if run.exists() and not last_pointer(run).is_file():
        shutil.rmtree(run)  # stopped before its first checkpoint
    tic = time.perf_counter()
    resume_or_train(cfg)
    wall = time.perf_counter() - tic
    policy = load_policy(resolve_policy_dir(run)).eval()
    task = get_task(spec["task"])
    configs = tuple(c.id for c in task.spread_configurations("train", spec["episodes"]))
    ecfg = EvalConfig(task=spec["task"], split="train", configs=configs, episodes=spec["episodes"], seed=spec["seed"])
    result = evaluate_policy(policy, ecfg.replace(max_steps=spec["max_steps"], batch=4), progress=False)
    logged = read_metrics(run)
    val = [r for r in logged if r.get("split") == "val"]
    record = {
        "task": spec["task"],
        "variant": spec["variant"],
        "method": spec["method"],
        "seed": spec["seed"],
        "steps": spec["steps"],
        "overrides": spec["overrides"],
        "train_wall_s": round(wall, 1),  # this call's, which a resumed job's is only part of
        "train_time_s": max((float(r.get("train_time_s", 0.0)) for r in logged), default=0.0),
        "concept_accuracy": concept_windows(logged),
        "concept_signal": [r["concept_signal"] for r in logged if "concept_signal" in r],
        "val_l1": val[-1]["l1_loss"] if val else None,
        "train_configs": result.record(),
        "machines": read_machines(run),
    }
    if spec["method"] == "conceptact":
        reach = concept_sensitivity(policy, fixed_observations(spec["dataset"]))
        record["reach"] = {name: r["max_rel_range"] for name, r in reach.items()}
    atomic_write_bytes(Path(spec["result"]), json.dumps(record, indent=2).encode())
    acc = record["concept_accuracy"].get("mean", {})
    print(
        f"[{spec['task']} {spec['variant']} s{spec['seed']}] concept accuracy at the end "
        f"{list(acc.values())[-1] if acc else float('nan'):.2f}, val L1 {record['val_l1']}, "
        f"score {result.mean_score:.2f}; trained {record['train_time_s'] / 60:.1f} min, this call {wall / 60:.1f} min",
        flush=True,
    )
    held.close()
    return record


def _hold(run: Path):
    """An open lock file beside ``run`` that this process alone holds (kept until the job returns), or None
    when another process holds it: two chains that share OUT (the interventions chain trains the references
    too) then never train one run at once."""
    from conceptact.dirlock import lock

    run.parent.mkdir(parents=True, exist_ok=True)
    held = open(run.parent / f"{run.name}.lock", "a")  # held open for the job
    if lock(held.fileno(), wait=False) is False:
        held.close()
        return None
    return held


def read_records(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(out.glob("*/*/s*.json"))]


def _at(curve: dict[str, float], step: int) -> float | None:
    """The window holding ``step``, or the last one before it."""
    ends = [int(k) for k in curve if int(k) <= max(1, math.ceil(step / WINDOW)) * WINDOW]
    return curve[str(max(ends))] if ends else None


def _mean(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return statistics.mean(values) if values else None


def grouped(out: Path) -> dict[tuple[str, str], list[dict]]:
    """OUT's records by (task, variant)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in read_records(out):
        groups.setdefault((r["task"], r["variant"]), []).append(r)
    return groups


def _flat(record: dict, shipped: dict) -> bool:
    """Whether ``record``'s mean concept accuracy is no more than STOP_MARGIN above ``shipped``'s (the same task,
    seed and budget) at every point the issue's target is read at."""
    at = points(record["steps"])
    ours = [_at(record["concept_accuracy"].get("mean", {}), s) for s in at]
    ref = [_at(shipped["concept_accuracy"].get("mean", {}), s) for s in at]
    return all(a is not None and b is not None and a <= b + STOP_MARGIN for a, b in zip(ours, ref))


def stopped(groups: dict[tuple[str, str], list[dict]]) -> set[str]:
    """The variants the stopping rule stops among ``groups`` (``grouped(OUT)``): STOP_SEEDS ordering seeds each
    flat against the shipped layer."""
    shipped = {r["seed"]: r for r in groups.get(("ordering", REFERENCES[1][1]), [])}
    names = set()
    for (task, variant), records in groups.items():
        if task != "ordering" or variant in REFERENCE_NAMES:
            continue
        same = [(r, shipped[r["seed"]]) for r in records if shipped.get(r["seed"], {}).get("steps") == r["steps"]]
        if sum(_flat(r, base) for r, base in same) >= STOP_SEEDS:
            names.add(variant)
    return names


def skip_reason(out: Path, task: str, variant: str, variants: list[str]) -> str | None:
    """Why the stopping rule says (task, variant)'s next job no longer runs, or None. ``variants``: the
    screening's (the references aside); those only ordering has are read from its records."""
    groups = grouped(out)
    off = stopped(groups)
    if variant in off:
        return f"stopped (at the shipped layer's level on {STOP_SEEDS} ordering seeds)"
    everyone = dict.fromkeys([*variants, *(v for t, v in groups if t == "ordering" and v not in REFERENCE_NAMES)])
    left = [v for v in everyone if v not in off]
    settled = len(left) <= 2 and all(len(groups.get(("ordering", v), [])) >= STOP_SEEDS for v in left)
    if settled and len(groups.get((task, variant), [])) >= STOP_SEEDS:
        return f"settled: {' and '.join(left) or 'none'} left, each with {STOP_SEEDS} ordering seeds"
    return None


def weakest(records: list[dict], classes, step: int) -> tuple[str | None, float | None]:
    """The class of ``classes`` with the lowest mean accuracy over ``records`` at ``step``, and that mean."""
    finals = {c: _mean([_at(r["concept_accuracy"].get(c, {}), step) for r in records]) for c in classes}
    finals = {c: v for c, v in finals.items() if v is not None}
    name = min(finals, key=lambda c: finals[c]) if finals else None
    return name, finals.get(name)


def _label(variant: str, off: set[str]) -> str:
    return f"{variant} (*stopped*)" if variant in off else variant


def table(out: Path, stop: bool = False) -> str:
    """One row per task × variant: means over seeds of what the protocol judges on (``stop``: the stopping
    rule's variants marked)."""
    groups = grouped(out)
    off = stopped(groups) if stop else set()
    shipped = {(t, r["seed"]): r["val_l1"] for (t, v), rs in groups.items() if v == "as shipped" for r in rs}
    rows = [
        "| task | variant | seeds | concept acc. @1000 / @2000 / end | weakest class at the end "
        "| val L1 (÷ shipped, same seeds) | score | success | reach of the directed class | signal (median) |",
        "| --- | --- | ---: | --- | --- | --- | ---: | ---: | ---: | ---: |",
    ]
    fmt = lambda v, f="{:.2f}": "-" if v is None else f.format(v)  # noqa: E731
    for (task, variant), records in sorted(groups.items()):
        end = records[0]["steps"]
        acc = [_mean([_at(r["concept_accuracy"].get("mean", {}), s) for r in records]) for s in (1000, 2000, end)]
        classes = {c for r in records for c in r["concept_accuracy"] if c != "mean"}
        low, low_acc = weakest(records, sorted(classes), end)  # sorted: a tie names the same class each run
        l1 = _mean([r["val_l1"] for r in records])
        pairs = [(r["val_l1"], shipped[(task, r["seed"])]) for r in records if (task, r["seed"]) in shipped]
        ratio = _mean([v for v, _ in pairs]) / _mean([b for _, b in pairs]) if pairs else None  # the same seeds
        reach = _mean([r.get("reach", {}).get(DIRECTED[task]) for r in records])
        signal = _mean([statistics.median(r["concept_signal"]) if r["concept_signal"] else None for r in records])
        rows.append(
            f"| {task} | {_label(variant, off)} | {len(records)} | {' / '.join(fmt(a) for a in acc)} "
            f"| {low or '-'} {fmt(low_acc)} | {fmt(l1, '{:.4f}')} ({fmt(ratio, '{:.3f}')}) "
            f"| {fmt(_mean([r['train_configs']['mean_score'] for r in records]))} "
            f"| {fmt(_mean([r['train_configs']['success_rate'] for r in records]), '{:.0%}')} "
            f"| {fmt(reach, '{:.2%}')} | {fmt(signal, '{:.3f}')} |"
        )
    return "\n".join(rows)


def points(end: int, every: int = 2000) -> list[int]:
    """The steps the issue's accuracy target is read at: every ``every`` steps, and the end."""
    return [*range(every, end, every), end]


def along(out: Path, stop: bool = False) -> str:
    """Concept accuracy along training against Heads at every 2000 steps (the issue's target), and for
    ordering the per-zone colour classes, which the protocol judges separately; means over seeds."""
    groups = grouped(out)
    off = stopped(groups) if stop else set()
    rows = [
        "| task | variant | seeds | concept acc. at every 2000 steps and the end | ≥ Heads at each point "
        "| colour classes at the same points | weakest colour class at the end |",
        "| --- | --- | ---: | --- | --- | --- | --- |",
    ]
    fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731

    def curve(records: list[dict], classes: list[str], at: list[int]) -> list[float | None]:
        return [
            _mean([_mean([_at(r["concept_accuracy"].get(c, {}), s) for c in classes]) for r in records]) for s in at
        ]

    for (task, variant), records in sorted(groups.items()):
        at = points(records[0]["steps"])
        mean = curve(records, ["mean"], at)
        heads = {h["seed"]: h for h in groups.get((task, REFERENCES[0][1]), [])}
        common = [r for r in records if r["seed"] in heads]  # compared on the seeds both have
        versus = "-"
        if common and variant != REFERENCES[0][1] and heads[common[0]["seed"]]["steps"] == records[0]["steps"]:
            ours, ref = curve(common, ["mean"], at), curve([heads[r["seed"]] for r in common], ["mean"], at)
            versus = " ".join("-" if a is None or h is None else "yes" if a >= h else "no" for a, h in zip(ours, ref))
        colours = sorted({c for r in records for c in r["concept_accuracy"] if c.endswith("_color")})
        low, low_acc = weakest(records, colours, at[-1])
        rows.append(
            f"| {task} | {_label(variant, off)} | {len(records)} | {' / '.join(fmt(a) for a in mean)} | {versus} "
            f"| {' / '.join(fmt(a) for a in curve(records, colours, at)) if colours else '-'} "
            f"| {f'{low} {fmt(low_acc)}' if low else '-'} |"
        )
    return "\n".join(rows)


def main() -> int:
    args, common = parse()
    if args.table is not None:
        print(table(args.table, args.stop))
        print()
        print(along(args.table, args.stop))
        return 0
    from conceptact.data import LeRobotDataset
    from conceptact.training import TrainConfig, apply_overrides
    from conceptact.training.setup import simulated_task
    from conceptact.workers import map_in_processes, worker_count

    plan = list(REFERENCES)
    for item in args.variant:
        name, _, flags = item.partition(":")
        plan.append(("conceptact", name.strip(), shlex.split(flags)))
    plan = [(method, name, [*overrides, *common]) for method, name, overrides in plan]
    for _, _, overrides in plan:
        apply_overrides(TrainConfig(datasets=args.dataset), overrides)  # a typo fails now, not in a worker
    specs = []
    for dataset in args.dataset:
        task = simulated_task(LeRobotDataset(dataset, check_videos=False).concepts.schema)
        if task not in DIRECTED:
            raise SystemExit(f"--dataset {dataset}: not a simulated task's data (its concepts match no task)")
        for method, name, overrides in plan:
            for seed in args.seeds:
                root = args.out / task / slug(name)
                result = root / f"s{seed}.json"
                if result.exists():
                    continue
                specs.append(
                    {
                        "task": task,
                        "variant": name,
                        "method": method,
                        "seed": seed,
                        "steps": budget(args.steps, task),
                        "episodes": args.episodes,
                        "max_steps": args.max_steps,
                        "dataset": str(dataset),
                        "overrides": overrides,
                        "run": str(root / "runs" / f"s{seed}"),
                        "result": str(result),
                        "stop": args.stop,
                        "out": str(args.out),
                        "variants": [name for _, name, _ in plan[len(REFERENCES) :]],
                    }
                )
    map_in_processes(job, specs, worker_count(len(specs), args.workers))
    print(table(args.out, args.stop))
    print()
    print(along(args.out, args.stop))
    return 0


if __name__ == "__main__":
    sys.exit(main())
