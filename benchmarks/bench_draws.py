"""Every draw: one recipe trained on several seeds, each scored on the training configurations.

    .venv/bin/python benchmarks/bench_draws.py --dataset demo_output/dataset --label baseline --seeds 0 1 2 3 4 \
        [--methods act conceptact] [--steps 5900] [--policy.FIELD=VALUE ...] [--train.FIELD=VALUE ...]
    .venv/bin/python benchmarks/bench_draws.py --table outputs/draws      # the distribution per label × method

A *draw* is one training seed (it also seeds the evaluation's initial states) on the machine at hand: the demo's
recipe at ``--seed N`` on the demo's data. Each (label, seed, method) trains through ``conceptact.training.train``
at the ``cpu`` preset plus the overrides, as ``make demo`` does (its sorting steps, batch 8, every episode in training),
then rolls out ``--episodes`` training-configuration episodes spread over the split. The held-out configurations
are not touched unless ``--held-out`` is given, which is for the recipe finally chosen only (docs/learning.md,
"Every draw": choosing without peeking).

Jobs run two at a time, one per core, as the demo runs its methods. Each finished job writes
``OUT/LABEL/s{seed}_{method}.json`` (atomically); a rerun skips finished jobs and resumes a stopped one from its
last checkpoint, so the script can be stopped and started again. The table gives, per label and method, the
min / median / max over draws of grasp, success, score and the median closing error, and the CPU of each draw.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import time
from pathlib import Path

from conceptact.experiments.draw_ranges import METRICS

STOPPED = "stopped.json"  # written in a lever's directory when the stopping rule ends it


def parse() -> tuple[argparse.Namespace, list[str]]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", action="append", help="training data (the demo's: demo_output/dataset)")
    p.add_argument("--label", help="the recipe's name in the table (required unless --table)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="the draws (dev seeds: 0–4)")
    p.add_argument("--methods", nargs="+", default=["act", "conceptact"])
    p.add_argument("--steps", type=int, default=None, help="training steps (default: the demo's sorting budget)")
    p.add_argument("--episodes", type=int, default=20, help="training-configuration episodes per draw")
    p.add_argument("--held-out", action="store_true", help="also evaluate the held-out configurations (chosen recipe)")
    p.add_argument("--max-steps", type=int, default=None, help="shorter evaluation episodes (smoke runs)")
    p.add_argument("--workers", type=int, default=None, help="jobs side by side (default: one per core)")
    p.add_argument("--out", type=Path, default=Path("outputs/draws"))
    p.add_argument("--table", type=Path, default=None, metavar="OUT", help="print the table of OUT and exit")
    p.add_argument(
        "--ship",
        metavar="LABEL",
        help="write LABEL's ranges (in --out) into the package's draw_ranges.json, for make demo's summary",
    )
    p.add_argument(
        "--combine",
        nargs="+",
        metavar="LABEL",
        help="BASE LEVER...: print the protocol's combination of the levers (one argument per line), or nothing",
    )
    p.add_argument(
        "--stop-rule",
        action="store_true",
        help="seed by seed; stop the lever once it cannot win (docs/learning.md, 'Order and stopping')",
    )
    args, overrides = p.parse_known_args()
    if args.table is None and args.ship is None and args.combine is None and (not args.dataset or not args.label):
        p.error("--dataset and --label are required (or --table OUT, --ship LABEL, --combine)")
    return args, overrides


def job(spec: dict) -> dict:
    """Train one draw of one method (resuming a stopped run) and evaluate it: the record written to disk."""
    from conceptact.atomic import atomic_write_bytes
    from conceptact.evaluation import EvalConfig, evaluate_policy
    from conceptact.machine import read_machines
    from conceptact.policies import load_policy
    from conceptact.run_layout import last_pointer
    from conceptact.sim import get_task
    from conceptact.training import TrainConfig, apply_overrides, resume_or_train
    from conceptact.training.checkpoint import resolve_policy_dir
    from conceptact.training.logger import read_metrics

    run = Path(spec["run"])
    cfg = TrainConfig(
        datasets=spec["datasets"],
        method=spec["method"],
        preset="cpu",
        steps=spec["steps"],
        batch_size=8,
        holdout=0.0,
        seed=spec["seed"],
        out=str(run),
        log_every=50,
        val_every=spec["steps"],
        save_every=1000,
        keep_checkpoints=1,
        progress=False,
    )
    cfg = apply_overrides(cfg, spec["overrides"])
    tic = time.perf_counter()
    if run.exists() and not last_pointer(run).is_file():
        shutil.rmtree(run)  # stopped before its first checkpoint
    resume_or_train(cfg)
    wall = time.perf_counter() - tic
    policy = load_policy(resolve_policy_dir(run))
    task = get_task("sorting")
    spread = task.spread_configurations("train", spec["episodes"])
    base = EvalConfig(task="sorting", seed=spec["seed"], max_steps=spec["max_steps"], batch=4)
    parts = {
        "train_configs": base.replace(split="train", configs=tuple(c.id for c in spread), episodes=spec["episodes"])
    }
    if spec["held_out"]:
        parts["held_out"] = base.replace(split="eval", episodes=spec["episodes"])
    train_records = [r for r in read_metrics(run) if r.get("split") == "train"]
    last = train_records[-1] if train_records else {}
    record = {
        "label": spec["label"],
        "seed": spec["seed"],
        "method": spec["method"],
        "steps": spec["steps"],
        "overrides": spec["overrides"],
        "datasets": spec["datasets"],
        "train_wall_s": round(wall, 1),
        "train_time_s": last.get("train_time_s"),
        "final_loss": {k: last.get(k) for k in ("loss", "l1_loss", "kl_loss", "concept_loss") if k in last},
        "machines": read_machines(run),
    }
    for name, ecfg in parts.items():
        result = evaluate_policy(policy, ecfg, progress=False)
        record[name] = result.record()
    path = Path(spec["result"])
    atomic_write_bytes(path, json.dumps(record, indent=2).encode())
    tc = record["train_configs"]
    trained = record["train_time_s"] or wall  # the trainer's own clock runs on across a resume; wall is this call's
    print(
        f"[{spec['label']} s{spec['seed']} {spec['method']}] training configurations: grasp {tc['grasp_rate']:.0%}, "
        f"success {tc['success_rate']:.0%}, score {tc['mean_score']:.2f}; trained in {trained / 60:.1f} min",
        flush=True,
    )
    return record


def read_records(out: Path) -> list[dict]:
    """Every finished job's record under OUT (OUT/LABEL/s*_*.json), in label then seed order."""
    return [json.loads(p.read_text()) for p in sorted(out.glob("*/s*_*.json"))]


def records_by_label(out: Path) -> dict[str, list[dict]]:
    """read_records grouped by recipe."""
    by_label: dict[str, list[dict]] = {}
    for r in read_records(out):
        by_label.setdefault(r["label"], []).append(r)
    return by_label


def complete(out: Path, label: str, records: list[dict], draws: set[tuple[int, str]]) -> bool:
    """Whether LABEL ran every (seed, method) draw asked for and was not stopped."""
    return not (out / label / STOPPED).exists() and draws <= {(r["seed"], r["method"]) for r in records}


def cpu_of(record: dict) -> str:
    """The CPU the draw trained on (the first machines.jsonl line), short: 'AMD EPYC (avx2)'."""
    from conceptact.machine import machine_label

    machines = record.get("machines") or []
    return machine_label(machines[0]) if machines else "?"


def spread(values: list[float], fmt: str) -> str:
    """``min / median / max`` of the draws' values."""
    if not values:
        return "-"
    return " / ".join(fmt.format(v) for v in (min(values), statistics.median(values), max(values)))


def table(out: Path, part: str = "train_configs") -> str:
    """Markdown: one row per label × method, min / median / max over its draws, then the per-draw values."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in read_records(out):
        if part in r:
            groups.setdefault((r["label"], r["method"]), []).append(r)
    head = " | ".join(f"{name} (min / median / max)" for _, name, _ in METRICS)
    rows = [
        f"| recipe | method | draws | {head} | closing mm (median of draws) | per draw (seed: grasp, success) | CPUs |",
        "| --- | --- | ---: | " + " | ".join("---" for _ in METRICS) + " | ---: | --- | --- |",
    ]
    for (label, method), records in groups.items():
        records.sort(key=lambda r: r["seed"])
        if (out / label / STOPPED).exists():
            label = f"{label} (stopped)"
        cells = [spread([r[part][key] for r in records], fmt) for key, _, fmt in METRICS]
        mm = [r[part]["median_closing_error_mm"] for r in records if r[part]["median_closing_error_mm"] is not None]
        draws = ", ".join(f"{r['seed']}: {r[part]['grasp_rate']:.0%} {r[part]['success_rate']:.0%}" for r in records)
        cpus = ", ".join(sorted({cpu_of(r) for r in records}))
        rows.append(
            f"| {label} | {method} | {len(records)} | {' | '.join(cells)} "
            f"| {statistics.median(mm):.1f} | {draws} | {cpus} |"
            if mm
            else f"| {label} | {method} | {len(records)} | {' | '.join(cells)} | - | {draws} | {cpus} |"
        )
    return "\n".join(rows)


def lowest_grasp(records: list[dict], part: str = "train_configs") -> float:
    """A recipe's figure on the protocol's first criterion: the lowest grasp over its draws, worse method's."""
    return min(r[part]["grasp_rate"] for r in records)


def best_complete(out: Path, seeds: list[int], methods: list[str], but: str) -> tuple[str, float] | None:
    """The completed recipe (every seed × method recorded, not stopped) with the highest lowest grasp."""
    draws = {(s, m) for s in seeds for m in methods}
    best = None
    for label, records in records_by_label(out).items():
        if label == but or not complete(out, label, records, draws):
            continue
        low = lowest_grasp(records)
        if best is None or low > best[1]:
            best = (label, low)
    return best


def should_stop(out: Path, label: str, seeds: list[int], methods: list[str], target: float = 0.9) -> str | None:
    """Why the lever LABEL is stopped now (its running lowest grasp can no longer win), or None to go on."""
    records = [r for r in read_records(out) if r["label"] == label]
    if not records:
        return None
    low = lowest_grasp(records)
    best = best_complete(out, seeds, methods, but=label)
    if low >= target or best is None or low >= best[1]:
        return None
    return (
        f"after {len(records) // len(methods)} draws its lowest grasp is {low:.0%}: below the {target:.0%} target "
        f"and below {best[0]}'s {best[1]:.0%}"
    )


def ranking(records: list[dict], part: str = "train_configs") -> tuple[float, float, float]:
    """The protocol's criteria in order, each the worse method's: lowest grasp, median success, median score."""
    methods = {r["method"] for r in records}

    def worst_median(key: str) -> float:
        return min(statistics.median(r[part][key] for r in records if r["method"] == m) for m in methods)

    return lowest_grasp(records, part), worst_median("success_rate"), worst_median("mean_score")


def settings(records: list[dict]) -> dict:
    """What a recipe changes: its data, its steps and its overrides (the same in every draw of a label)."""
    (dataset,) = {tuple(r["datasets"]) for r in records}
    (steps,) = {r["steps"] for r in records}
    (overrides,) = {tuple(r["overrides"]) for r in records}
    return {"datasets": list(dataset), "steps": steps, "overrides": list(overrides)}


def family(lever: dict, base: dict) -> str:
    """Which of the protocol's levers a recipe is a setting of: the noise (its data), L4 (steps or batch: the
    two together would pass the demo's time), or the field it overrides (shift, EMA, state dropout)."""
    keys = [o.split("=", 1)[0] for o in lever["overrides"] if o not in base["overrides"]]
    if lever["datasets"] != base["datasets"]:
        keys.append("data")
    if lever["steps"] != base["steps"] or "--train.batch_size" in keys:
        keys = [k for k in keys if k != "--train.batch_size"] + ["L4"]
    return "+".join(sorted(keys))


def combination(out: Path, base: str, levers: list[str], target: float = 0.9) -> tuple[list[str], str]:
    """The protocol's combination (docs/learning.md, 'L4 within the demo's time, and the combination'): the
    bench_draws arguments to run, or [] with the reason none is run. Every lever whose figure beats the base's
    joins it, at the better of its settings by the protocol's criteria."""
    by_label = records_by_label(out)
    if base not in by_label:
        raise SystemExit(f"--combine: no draw records for the base {base!r} in {out}")
    base_settings, base_figure = settings(by_label[base]), lowest_grasp(by_label[base])
    ran = [lv for lv in levers if lv in by_label]
    draws = {(r["seed"], r["method"]) for r in by_label[base]}  # a lever meets the target over the base's draws
    on_target = [lv for lv in ran if complete(out, lv, by_label[lv], draws) and lowest_grasp(by_label[lv]) >= target]
    if on_target:
        return [], f"{', '.join(on_target)} met the {target:.0%} target alone: no combination is run"
    best: dict[str, str] = {}
    for lv in ran:
        if lowest_grasp(by_label[lv]) <= base_figure:
            continue
        fam = family(settings(by_label[lv]), base_settings)
        if fam not in best or ranking(by_label[lv]) > ranking(by_label[best[fam]]):
            best[fam] = lv
    if len(best) < 2:
        beating = ", ".join(best.values()) or "none"
        return [], f"levers beating {base}'s {base_figure:.0%}: {beating}; nothing to combine"
    chosen = [settings(by_label[lv]) for lv in best.values()]
    datasets = next(
        (c["datasets"] for c in chosen if c["datasets"] != base_settings["datasets"]), base_settings["datasets"]
    )
    steps = next((c["steps"] for c in chosen if c["steps"] != base_settings["steps"]), base_settings["steps"])
    overrides = list(dict.fromkeys(o for c in [base_settings, *chosen] for o in c["overrides"]))
    args = [a for d in datasets for a in ("--dataset", d)]
    args += ["--steps", str(steps), *overrides]
    return args, f"combining {', '.join(sorted(best.values()))} (each beats {base}'s {base_figure:.0%})"


BATCH = "--train.batch_size="


def overrides_off_preset(records: list[dict]) -> list[str]:
    """The records' overrides that change what the ``cpu`` preset trains, for any of their methods.

    A lever's draws ran the preset plus its overrides; once the preset has taken the lever, the same overrides
    change nothing and the draws are the preset's own.
    """
    from conceptact.policies.registry import make_config
    from conceptact.training import TrainConfig, apply_overrides

    def trained(cfg: TrainConfig) -> tuple[dict, object]:
        values = cfg.to_dict()
        return {k: v for k, v in values.items() if k != "policy"}, make_config(cfg.method, "cpu", **cfg.policy)

    changing = []
    for override in dict.fromkeys(o for r in records for o in r["overrides"]):
        if override.startswith(BATCH):
            continue  # the demo's own setting (DemoConfig.batch_size): the recipe records it
        for method in sorted({r["method"] for r in records}):
            base = TrainConfig(method=method, preset="cpu")
            if trained(apply_overrides(base, [override])) != trained(base):
                changing.append(override)
                break
    return changing


def dataset_recipe(dataset: str) -> dict:
    """What the demo's data settings were for a dataset: its rule, demonstrations per configuration and noise."""
    from conceptact.data import LeRobotDataset

    ds = LeRobotDataset(dataset, check_videos=False)
    source = ds.concepts.source or {}
    configs = len(set(ds.episode_tasks))  # one task string per sorting configuration
    return {
        "rule": source.get("rule"),
        "episodes_per_config": ds.num_episodes // configs,
        "noise": float(source.get("demonstrator_noise_deg", 0.0)),
    }


def ship(out: Path, label: str, ranges_file: Path | None = None) -> dict:
    """Write ``label``'s draws as the demo's expected ranges (draw_ranges.json), replacing that recipe's entry."""
    from conceptact.atomic import atomic_write_bytes
    from conceptact.experiments import draw_ranges

    path = ranges_file or draw_ranges.RANGES_FILE
    records = [r for r in read_records(out) if r["label"] == label]
    if not records:
        raise SystemExit(f"--ship {label}: no draw records in {out / label}")
    if changing := overrides_off_preset(records):
        raise SystemExit(
            f"--ship {label}: its draws ran with {' '.join(changing)}, which the cpu preset does not set; ship a "
            "recipe once the preset is it (the demo runs the preset as it is)"
        )
    (dataset,) = {d for r in records for d in r["datasets"]}
    data = dataset_recipe(dataset)
    recipe = {
        "task": "sorting",
        "rule": data["rule"],
        "steps": records[0]["steps"],
        "batch_size": next((int(o[len(BATCH) :]) for o in records[0]["overrides"] if o.startswith(BATCH)), 8),
        "holdout": 0.0,
        "episodes_per_config": data["episodes_per_config"],
        "configs": None,  # the demo's data: every training configuration
        "noise": data["noise"],
        "policy": {},
        "train_eval_episodes": records[0]["train_configs"]["episodes"],
    }
    entry = draw_ranges.ranges_entry(label, records, recipe, sorted({cpu_of(r) for r in records}))
    entries = [e for e in draw_ranges.load_ranges(path) if e["recipe"] != recipe] + [entry]
    atomic_write_bytes(path, (json.dumps(entries, indent=2) + "\n").encode())
    print(f"{path}: {label}'s ranges over seeds {entry['seeds']} for {recipe}")
    return entry


def main() -> None:
    args, overrides = parse()
    if args.ship is not None:
        ship(args.out, args.ship)
        return
    if args.combine is not None:
        combo, why = combination(args.out, args.combine[0], args.combine[1:])
        print(why, file=sys.stderr)
        if combo:
            print("\n".join(combo))
        return
    if args.table is not None:
        print(table(args.table))
        if any("held_out" in r for r in read_records(args.table)):
            print("\nHeld-out configurations (the chosen recipe only):\n")
            print(table(args.table, "held_out"))
        return
    from conceptact.atomic import atomic_write_bytes
    from conceptact.training import TrainConfig, apply_overrides
    from conceptact.workers import map_in_processes, worker_count

    apply_overrides(TrainConfig(datasets=args.dataset), overrides)  # a typo fails now, not in a worker
    if args.steps is None:
        from conceptact.experiments.demo import DEMO_STEPS

        args.steps = DEMO_STEPS["sorting"]
    wanted = {"datasets": [str(d) for d in args.dataset], "steps": args.steps, "overrides": overrides}
    if (earlier := records_by_label(args.out).get(args.label)) and (had := settings(earlier)) != wanted:
        raise SystemExit(
            f"--label {args.label}: its draws in {args.out / args.label} ran with {had}, this run asks for {wanted}; "
            "a label is one recipe: give the new settings a label of their own"
        )
    root = args.out / args.label
    root.mkdir(parents=True, exist_ok=True)
    specs = []
    for seed in args.seeds:
        for method in args.methods:
            result = root / f"s{seed}_{method}.json"
            if result.exists():
                print(f"[{args.label} s{seed} {method}] done earlier: {result}", flush=True)
                continue
            specs.append(
                {
                    "label": args.label,
                    "seed": seed,
                    "method": method,
                    "steps": args.steps,
                    "episodes": args.episodes,
                    "held_out": args.held_out,
                    "max_steps": args.max_steps,
                    "datasets": [str(d) for d in args.dataset],
                    "overrides": overrides,
                    "run": str(root / "runs" / f"s{seed}_{method}"),
                    "result": str(result),
                }
            )
    batches = [[s for s in specs if s["seed"] == seed] for seed in args.seeds] if args.stop_rule else [specs]
    for batch in batches:
        if args.stop_rule and (why := should_stop(args.out, args.label, args.seeds, args.methods)):
            atomic_write_bytes(root / STOPPED, json.dumps({"why": why}).encode())
            print(f"[{args.label}] stopped: {why}", flush=True)
            break
        map_in_processes(job, batch, worker_count(len(batch), args.workers))
    print(table(args.out))


if __name__ == "__main__":
    sys.exit(main())
