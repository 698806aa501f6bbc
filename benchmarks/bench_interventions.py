"""Do ConceptACT's concepts cause its actions? Interventions on trained checkpoints (docs/interventions.md).

    .venv/bin/python benchmarks/bench_interventions.py --checkpoint cpu-s0=outputs/draws/cpu/runs/s0_conceptact \
        --dataset outputs/demo_data --task sorting --split train [--episodes 20] [--out outputs/interventions]
    .venv/bin/python benchmarks/bench_interventions.py --table outputs/interventions   # markdown + followed.png

Per checkpoint (``LABEL=RUN_DIR``; a non-ConceptACT one is recorded as refusing, the contrast):

- **sensitivity** on fixed observations (frames at 0, 25, 50 and 75 % of ten training episodes of
  ``--dataset``): per class, the largest change of any action-chunk entry when the class is forced to any of
  its values or to uniform, in the action's units (degrees; the gripper 0–100) and as a share of that joint's
  range over the unforced chunks;
- **rollouts** through ``evaluate_policy`` (what ``conceptact eval --intervene`` runs) on ``--split``: the
  policy as it is, the directed class (sorting ``target``, ordering ``ordering``) set to each of its values,
  each class ablated (``uniform``) and ``all=uniform``. Each records the score under the task's own rule,
  success, grasp and the followed rate; the unforced run also gets, per directed value, the share of its
  episodes that would count as following it anyway (the baseline the followed rates are read against);
- with ``--control``, the policy left alone once more at lockstep size 1: what the float rounding of another
  batch size changes, the floor under an intervention's "outcomes changed".

One JSON line per (label, split, intervention) in ``OUT/rollouts.jsonl`` and per label in
``OUT/sensitivity.jsonl``; a rerun skips what is there.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DIRECTED = {"sorting": "target", "ordering": "ordering"}


def parse() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", action="append", default=[], metavar="LABEL=RUN_DIR")
    p.add_argument("--dataset", type=Path, help="training data, for the fixed observations of the sensitivity")
    p.add_argument("--task", choices=sorted(DIRECTED), default="sorting")
    p.add_argument("--split", choices=("train", "eval"), default="train")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--batch", type=int, default=4, help="episodes stepped in lockstep")
    p.add_argument("--max-steps", type=int, default=None, help="shorter episodes (smoke runs)")
    p.add_argument("--control", action="store_true", help="also the policy left alone at batch 1 (rounding floor)")
    p.add_argument("--out", type=Path, default=Path("outputs/interventions"))
    p.add_argument("--table", type=Path, default=None, metavar="OUT")
    return p.parse_args()


def rollouts(policy, args, label: str, done: set) -> list[dict]:
    from conceptact.evaluation import EvalConfig, evaluate_policy
    from conceptact.evaluation.interventions import followed
    from conceptact.sim import get_task
    from conceptact.training.checkpoint import read_training_data

    rule = (read_training_data(args.policy_dir) or {}).get("rule")
    task = get_task(args.task, rule)
    schema = policy.config.schema
    directed = DIRECTED[args.task]
    values = list(schema.classes[schema.names.index(directed)].values)
    plans = [{}] + [{directed: v} for v in values] + [{c: "uniform"} for c in schema.names] + [{"all": "uniform"}]
    runs = [(plan, None) for plan in plans] + ([({}, CONTROL)] if args.control and args.batch != 1 else [])
    base = EvalConfig(task=args.task, rule=task.rule, split=args.split, episodes=args.episodes, seed=3000)
    base = base.replace(batch=args.batch, max_steps=args.max_steps)
    if args.split == "train":
        base = base.replace(configs=tuple(c.id for c in task.spread_configurations("train", args.episodes)))
    configs = {c.id: c for c in task.configurations}
    records = []
    for plan, control in runs:
        if _key(label, args.split, plan, control) in done:
            continue
        config = base.replace(interventions=plan or None, **({"batch": 1} if control else {}))
        result = evaluate_policy(policy, config, progress=False)
        record = {
            "label": label,
            "split": args.split,
            "task": args.task,
            "interventions": plan,
            **({"control": control} if control else {}),
            **{k: result.summary()[k] for k in ("mean_score", "max_score", "success_rate", "grasp_rate", "episodes")},
            "followed_rate": result.followed_rate,
            "outcomes": [e.outcome for e in result.episodes],
            "configs": [e.config_id for e in result.episodes],
        }
        if not plan and not control:  # how often the policy left alone lands where each directed value would send it
            record["would_follow"] = {
                f"{directed}={v}": sum(
                    bool(followed(args.task, task.rule, configs[e.config_id], e.outcome, {directed: v}))
                    for e in result.episodes
                )
                / len(result.episodes)
                for v in values
            }
        records.append(record)
        forced = _name(record)
        rate = "-" if result.followed_rate is None else f"{result.followed_rate:.0%}"
        print(
            f"[{label} {args.split}] {forced}: followed {rate}, success {result.success_rate:.0%}, "
            f"grasp {result.grasp_rate:.0%}, score {result.mean_score:.2f}",
            flush=True,
        )
        _append(args.out / "rollouts.jsonl", record)
    return records


CONTROL = "batch 1"  # the control run's name: the policy left alone, one episode per policy call


def _key(label: str, split: str, plan: dict, control: str | None = None) -> tuple:
    """What a rerun skips: one line per (checkpoint, split, intervention, control)."""
    return label, split, json.dumps(plan, sort_keys=True), control


def _name(record: dict) -> str:
    """The intervention as the tables print it: "target=B", "none", "none (control: batch 1)"."""
    forced = ", ".join(f"{k}={v}" for k, v in record["interventions"].items()) or "none"
    return f"{forced} (control: {record['control']})" if record.get("control") else forced


def _append(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as f:
        f.write(json.dumps(record) + "\n")


def _read(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []


def main() -> int:
    args = parse()
    if args.table is not None:
        print(table(args.table))
        return 0
    from conceptact.evaluation.sensitivity import concept_sensitivity, fixed_observations
    from conceptact.policies import load_policy
    from conceptact.policies.common.interventions import InterventionError
    from conceptact.training.checkpoint import resolve_policy_dir

    done = {
        _key(r["label"], r["split"], r["interventions"], r.get("control")) for r in _read(args.out / "rollouts.jsonl")
    }
    measured = {r["label"] for r in _read(args.out / "sensitivity.jsonl")}
    labels = {item.partition("=")[0] for item in args.checkpoint}
    # the fixed observations decode ten episodes' videos: only when a checkpoint still needs its sensitivity
    obs = fixed_observations(args.dataset) if args.dataset and labels - measured else None
    for item in args.checkpoint:
        label, _, run = item.partition("=")
        args.policy_dir = resolve_policy_dir(Path(run))
        policy = load_policy(args.policy_dir).eval()
        try:
            policy.intervene({DIRECTED[args.task]: "uniform"})
            policy.intervene({})
        except InterventionError as err:
            if label not in measured:
                _append(args.out / "sensitivity.jsonl", {"label": label, "method": policy.name, "refused": str(err)})
            print(f"[{label}] {err}")
            continue
        if obs is not None and label not in measured:
            reach = concept_sensitivity(policy, obs)
            _append(args.out / "sensitivity.jsonl", {"label": label, "method": policy.name, **reach})
        rollouts(policy, args, label, done)
    return 0


def table(out: Path) -> str:
    """Markdown tables (sensitivity; rollouts per label × split) and ``OUT/followed.png``."""
    lines = [
        "| checkpoint | class | largest chunk change (units) | share of the joint's range |",
        "| --- | --- | ---: | ---: |",
    ]
    for r in _read(out / "sensitivity.jsonl"):
        if "refused" in r:
            lines.append(f"| {r['label']} ({r['method']}) | - | refuses: no concept pathway | |")
            continue
        for cls, s in r.items():
            if isinstance(s, dict):
                lines.append(f"| {r['label']} | {cls} | {s['max_abs']:.4f} | {s['max_rel_range']:.2%} |")
    lines += [
        "",
        "| checkpoint | split | intervention | followed | baseline would-follow | success | grasp | score "
        "| outcomes changed |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    records = _read(out / "rollouts.jsonl")
    baselines = {(r["label"], r["split"]): r for r in records if not r["interventions"] and not r.get("control")}
    first = {}  # (label, split) → where it first appears: a resumed run's later rows join their checkpoint's
    for i, r in enumerate(records):
        first.setdefault((r["label"], r["split"]), i)
    for r in sorted(records, key=lambda r: first[(r["label"], r["split"])]):
        forced = _name(r)
        base = baselines.get((r["label"], r["split"]), {})
        would = base.get("would_follow", {}).get(forced)
        rate = r["followed_rate"]
        lines.append(
            f"| {r['label']} | {r['split']} | {forced} | {'-' if rate is None else f'{rate:.0%}'} "
            f"| {'-' if would is None else f'{would:.0%}'} | {r['success_rate']:.0%} | {r['grasp_rate']:.0%} "
            f"| {r['mean_score']:.2f} / {r['max_score']} | {_changed(r, base)} |"
        )
    lines += placements(records)
    if records:
        plot(records, baselines, out / "followed.png")
    return "\n".join(lines)


def episode_configs(record: dict) -> list[str]:
    """Each episode's configuration id: recorded, or (records written before it was) rebuilt as the rollouts chose
    them: the split's configurations in the task's order (training: the spread subset), episode i on the i-th."""
    if "configs" in record:
        return record["configs"]
    from conceptact.evaluation.rollout import _configurations
    from conceptact.sim import get_task

    task = get_task(record["task"])
    spread = task.spread_configurations("train", record["episodes"]) if record["split"] == "train" else ()
    chosen = _configurations(task, record["split"], [c.id for c in spread])
    return [chosen[i % len(chosen)].id for i in range(record["episodes"])]


def placements(records: list[dict]) -> list[str]:
    """Sorting's held-out rollouts: where each object type ended, left alone and with ``target`` forced."""
    from conceptact.sim import get_task

    rows = [
        r
        for r in records
        if r["task"] == "sorting" and r["split"] == "eval" and set(r["interventions"]) <= {DIRECTED["sorting"]}
    ]
    if not rows:
        return []
    task = get_task("sorting")
    lines = [
        "",
        "| checkpoint | intervention | object | A | B | not placed |",
        "| --- | --- | --- | ---: | ---: | ---: |",
    ]
    for r in rows:
        counts: dict[str, dict] = {}
        for config_id, outcome in zip(episode_configs(r), r["outcomes"]):
            (obj,) = task.configuration(config_id).objects
            where = counts.setdefault(f"{obj['color']} {obj['shape']}", {"A": 0, "B": 0, None: 0})
            where[outcome.get("area")] += 1
        forced = _name(r)
        for name, where in counts.items():
            lines.append(f"| {r['label']} | {forced} | {name} | {where['A']} | {where['B']} | {where[None]} |")
    return lines


def _changed(record: dict, base: dict) -> str:
    """How many episodes ended otherwise than the policy left alone (the same episode seeds), as "k of n"."""
    if record is base or not base or len(record.get("outcomes", ())) != len(base.get("outcomes", ())):
        return "-"
    changed = sum(a != b for a, b in zip(record["outcomes"], base["outcomes"]))
    return f"{changed} of {len(base['outcomes'])}"


def plot(records: list[dict], baselines: dict, path: Path) -> None:
    """Followed rate per directed intervention against the unforced policy's would-follow rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in records if r["followed_rate"] is not None]
    if not rows:
        return
    names = [
        f"{r['label']} {r['split']}\n" + ", ".join(f"{k}={v}" for k, v in r["interventions"].items()) for r in rows
    ]
    forced = [r["followed_rate"] for r in rows]
    would = [
        baselines.get((r["label"], r["split"]), {})
        .get("would_follow", {})
        .get(", ".join(f"{k}={v}" for k, v in r["interventions"].items()), 0.0)
        for r in rows
    ]
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(rows)), 4))
    xs = range(len(rows))
    ax.bar([x - 0.2 for x in xs], would, 0.4, label="left alone (would have followed)", color="#bbbbbb")
    ax.bar([x + 0.2 for x in xs], forced, 0.4, label="intervened (followed)", color="#3b75af")
    ax.set_xticks(list(xs), names, fontsize=7)
    ax.set_ylim(0, 1)
    ax.set_ylabel("share of episodes")
    ax.set_title("Does the outcome follow the forced concept?")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
