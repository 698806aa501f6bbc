"""A sweep file (TOML): the paper's study as data. Every cell is (task, method, data fraction, seed).

::

    name = "tiny"
    tasks = ["sorting"]                          # sorting | ordering
    methods = ["act", "conceptact",              # a policy type, or a named variant of one:
               {name = "lav-act-generic", policy = "lav-act", overrides = {description_mode = "generic"}},
               {name = "conceptact-lam0.2", policy = "conceptact", overrides = {concept_weight = 0.2},
                tasks = ["sorting"]}]                # optional: the tasks a method runs on (default: all)
    fractions = [0.5, 1.0]                       # default: the paper's 0.33, 0.5, 0.66, 0.83, 1.0
    seeds = [42, 123]                            # default: the paper's 42, 123, 456, 100–106
    preset = "cpu"                               # paper | cpu
    steps = 60
    eval_every = 30                              # evaluations at every multiple and at the last step
    batch_size = 8
    holdout = 0.2                                # hold-out episodes for the validation loss

    [eval]                                       # EvalConfig: episodes, split, max_steps, rule, …
    episodes = 2

    [data]                                       # demonstrations per task, collected once into DIR/datasets/
    episodes_per_config = 1
    noise = 1.0                                  # optional: demonstrator noise in degrees (collect --noise)
    configs = ["cube-red-1", …]                  # optional: a subset of the training configurations
    [data.paths]                                 # optional: an existing dataset per task instead
    sorting = "/data/sorting"

    [policy]                                     # policy overrides for every method
    [train]                                      # other TrainConfig fields (lr_schedule, precision, device, …)
    [per_task.ordering]                          # optional: steps, eval_every, policy, train, eval and
    steps = 12000                                # episodes_per_config (its demonstrations) for one task
    [per_task.ordering.eval]                     # [eval] fields for this task's evaluations (not its rule)
    episodes = 18

Everything but the grid (tasks, methods, fractions, seeds) is the sweep's *protocol*: a sweep directory
keeps the protocol it was started with (``sweep.json``), so cells trained under different settings never
mix in one results table.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from conceptact.choices import Method, Preset, TaskName, check_choice, check_fields, check_noise
from conceptact.evaluation.config import EvalConfig

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

PAPER_FRACTIONS = (0.33, 0.5, 0.66, 0.83, 1.0)
PAPER_SEEDS = (42, 123, 456, 100, 101, 102, 103, 104, 105, 106)
GRID_FIELDS = ("tasks", "methods", "fractions", "seeds")
PER_TASK_KEYS = ("steps", "eval_every", "policy", "train", "eval", "episodes_per_config")
# Decided once for the whole sweep: the rule the demonstrations are collected and scored under, and the task.
SWEEP_WIDE_EVAL = ("task", "rule")


@dataclass(frozen=True)
class MethodSpec:
    name: str  # the label in results and reports
    policy: Method  # the policy type it trains
    overrides: dict[str, Any] = field(default_factory=dict, hash=False)  # policy overrides for this method only
    tasks: tuple[TaskName, ...] | None = field(default=None, hash=False)  # the tasks it runs on; None: every one

    @classmethod
    def parse(cls, item: Any, where: str) -> MethodSpec:
        if isinstance(item, str):
            item = {"name": item, "policy": item}
        if not isinstance(item, dict) or "name" not in item:
            raise ValueError(f"{where}: expected a method name or {{name = ..., policy = ..., overrides = {{...}}}}")
        check_fields(where, item, cls, "key")
        policy = item.get("policy", item["name"])
        check_choice(f"{where}.policy", policy, Method)
        tasks = item.get("tasks")
        if tasks is not None:
            if isinstance(tasks, str) or not tasks:
                raise ValueError(f"{where}.tasks: expected a non-empty list of tasks, got {tasks!r}")
            for i, task in enumerate(tasks):
                check_choice(f"{where}.tasks[{i}]", task, TaskName)
            tasks = tuple(tasks)
        return cls(str(item["name"]), policy, dict(item.get("overrides", {})), tasks)

    def runs_on(self, task: str) -> bool:
        return self.tasks is None or task in self.tasks

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        if self.tasks is None:  # as sweep.json files written before the field existed hold it
            del out["tasks"]
        return out


@dataclass
class DataSpec:
    episodes_per_config: int = 2  # scripted demonstrations per training configuration
    configs: tuple[str, ...] | None = None  # training configurations to collect (None: the whole train split)
    seed: int = 0  # collection seed
    paths: dict[str, str] = field(default_factory=dict)  # task → an existing dataset (not collected)
    # Demonstrator noise in degrees (``conceptact collect --noise``): executed arm targets perturbed, the
    # recorded actions the demonstrator's own. 0: off (sweep.json files from before it hold no such key).
    noise: float = 0.0


@dataclass
class SweepConfig:
    name: str = "sweep"
    tasks: tuple[TaskName, ...] = ("sorting",)
    methods: tuple[MethodSpec, ...] = (MethodSpec("act", "act"), MethodSpec("conceptact", "conceptact"))
    fractions: tuple[float, ...] = PAPER_FRACTIONS
    seeds: tuple[int, ...] = PAPER_SEEDS
    preset: Preset = "cpu"
    steps: int = 1000
    eval_every: int = 250
    batch_size: int = 8
    holdout: float = 0.2
    eval: EvalConfig = field(default_factory=lambda: EvalConfig(episodes=10))
    data: DataSpec = field(default_factory=DataSpec)
    policy: dict[str, Any] = field(default_factory=dict)
    train: dict[str, Any] = field(default_factory=dict)
    # {task: {steps, eval_every, policy, train, eval, episodes_per_config}} over the values above, for a task
    # whose demo learns with settings of its own (e.g. ordering's longer training, its demonstrations per
    # configuration, an evaluation of each of its held-out configurations). Each task's entry is part of that
    # task's protocol: a task added to the grid later brings its entry, an entry of a task already run is kept
    # (``--restart-task`` begins that task again under a changed one).
    per_task: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.tasks = tuple(self.tasks)
        for i, task in enumerate(self.tasks):
            check_choice(f"sweep tasks[{i}]", task, TaskName)
        self.methods = tuple(
            m if isinstance(m, MethodSpec) else MethodSpec.parse(m, f"sweep methods[{i}]")
            for i, m in enumerate(self.methods)
        )
        self.fractions = tuple(float(f) for f in self.fractions)
        self.seeds = tuple(int(s) for s in self.seeds)
        check_choice("sweep preset", self.preset, Preset)
        if isinstance(self.eval, dict):
            self.eval = EvalConfig.from_dict(self.eval, where="sweep [eval]")
        if self.eval.rule is None:  # recorded resolved in sweep.json (ordering has one rule set and ignores it)
            from conceptact.sim.sorting import DEFAULT_RULE

            self.eval = self.eval.replace(rule=DEFAULT_RULE)
        if isinstance(self.data, dict):
            self.data = _data_spec(self.data)
        for name in GRID_FIELDS:
            values = getattr(self, name)
            keys = [m.name for m in values] if name == "methods" else list(values)
            if not keys:
                raise ValueError(f"sweep {name}: empty; a sweep needs at least one")
            if len(set(keys)) != len(keys):
                raise ValueError(f"sweep {name}: {keys} lists a value twice")
        bad = [f for f in self.fractions if not 0.0 < f <= 1.0]
        if bad:
            raise ValueError(f"sweep fractions: {bad} outside (0, 1]")
        if len({f"{f:.2f}" for f in self.fractions}) != len(self.fractions):
            raise ValueError(f"sweep fractions: {list(self.fractions)} are not distinct to two decimals (cell ids)")
        if self.steps < 1 or self.eval_every < 1 or self.batch_size < 1:
            raise ValueError("sweep: steps, eval_every and batch_size must be ≥ 1")
        _check_per_task(self.per_task, self.eval)
        for m in self.methods:
            if m.tasks is not None and not set(m.tasks) <= set(self.tasks):
                raise ValueError(f"sweep method {m.name!r}: tasks {list(m.tasks)} not all among {list(self.tasks)}")
        reserved = {"datasets", "method", "preset", "steps", "seed", "data_fraction", "out", "policy", "eval"}
        for where, train in (
            ("[train]", self.train),
            *((f"[per_task.{t}.train]", v.get("train", {})) for t, v in self.per_task.items()),
        ):
            clash = sorted(reserved & set(train))
            if clash:
                raise ValueError(f"sweep {where}: {clash} are set by the sweep itself (top-level keys or the grid)")
        missing = [t for t in self.data.paths if t not in self.tasks]
        if missing:
            raise ValueError(f"sweep [data.paths]: {missing} are not among the sweep's tasks {list(self.tasks)}")

    def task_settings(self, task: str) -> dict[str, Any]:
        """steps, eval_every, policy, train, eval (an ``EvalConfig``) and episodes_per_config for ``task``'s
        cells: the sweep's, its [per_task] entry over them.
        """
        own = self.per_task.get(task, {})
        return {
            "episodes_per_config": own.get("episodes_per_config", self.data.episodes_per_config),
            "steps": own.get("steps", self.steps),
            "eval_every": own.get("eval_every", self.eval_every),
            "policy": {**self.policy, **own.get("policy", {})},
            "train": {**self.train, **own.get("train", {})},
            "eval": self.eval.replace(**own.get("eval", {})),
        }

    # --- the grid --------------------------------------------------------------------------------------
    def cells(self) -> list[Cell]:
        """Every cell, seeds innermost: an interrupted sweep has whole (task, method, fraction) groups first."""
        return [
            Cell(task, method, fraction, seed)
            for task in self.tasks
            for fraction in sorted(self.fractions, reverse=True)
            for method in self.methods
            if method.runs_on(task)
            for seed in self.seeds
        ]

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["methods"] = [m.to_dict() for m in self.methods]
        if not self.data.noise:  # as sweep.json files written before the key existed hold it
            del out["data"]["noise"]
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "sweep") -> SweepConfig:
        check_fields(where, data, cls, "key")
        try:
            return cls(**data)
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from err


@dataclass(frozen=True)
class Cell:
    task: str
    method: MethodSpec
    fraction: float
    seed: int

    @property
    def id(self) -> str:
        return cell_id(self.task, self.method.name, self.fraction, self.seed)


def cell_id(task: str, method: str, fraction: float, seed: int) -> str:
    """A cell's name in results and its run directory under ``DIR/runs/``."""
    return f"{task}/{method}/f{fraction:.2f}/s{seed}"


def _check_per_task(per_task: dict[str, Any], sweep_eval: EvalConfig) -> None:
    for task, settings in per_task.items():
        check_choice(f"sweep [per_task] {task!r}", task, TaskName)
        if not isinstance(settings, dict):
            raise ValueError(f"sweep [per_task.{task}]: expected a table of {list(PER_TASK_KEYS)}")
        unknown = sorted(set(settings) - set(PER_TASK_KEYS))
        if unknown:
            raise ValueError(f"sweep [per_task.{task}]: unknown key(s) {unknown}; allowed: {list(PER_TASK_KEYS)}")
        for key in ("steps", "eval_every", "episodes_per_config"):
            if key in settings and (not isinstance(settings[key], int) or settings[key] < 1):
                raise ValueError(f"sweep [per_task.{task}] {key}={settings[key]!r}: expected a whole number ≥ 1")
        own_eval = settings.get("eval", {})
        if not isinstance(own_eval, dict):
            raise ValueError(f"sweep [per_task.{task}.eval]: expected a table of evaluation fields")
        wide = sorted(set(own_eval) & set(SWEEP_WIDE_EVAL))
        if wide:
            raise ValueError(
                f"sweep [per_task.{task}.eval]: {wide} are the whole sweep's (its [eval] table): the demonstrations "
                "are collected under its rule, and a cell's task is its own"
            )
        where = f"sweep [per_task.{task}.eval]"
        check_fields(where, own_eval, EvalConfig, "evaluation field")
        try:
            sweep_eval.replace(**own_eval)  # as task_settings builds it
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from err


def _data_spec(data: dict[str, Any]) -> DataSpec:
    check_fields("sweep [data]", data, DataSpec, "key")
    spec = DataSpec(**data)
    if spec.configs is not None:
        spec.configs = tuple(spec.configs)
    if spec.episodes_per_config < 1:
        raise ValueError(f"sweep [data] episodes_per_config={spec.episodes_per_config}: must be ≥ 1")
    spec.noise = check_noise("sweep [data] noise=", spec.noise)
    return spec


# --- files and shipped sweeps --------------------------------------------------------------------------
def shipped_sweeps() -> list[str]:
    return sorted(
        p.name.removesuffix(".toml")
        for p in resources.files(__package__).joinpath("sweeps").iterdir()
        if p.name.endswith(".toml")
    )


def load_sweep(spec: str | Path) -> SweepConfig:
    """A sweep from a TOML file, or a shipped sweep by name (``shipped_sweeps()``)."""
    path = Path(spec)
    if path.is_file():
        text, where = path.read_text(), str(path)
    elif str(spec) in shipped_sweeps():
        text = resources.files(__package__).joinpath("sweeps", f"{spec}.toml").read_text()
        where = f"shipped sweep {spec!r}"
    else:
        raise FileNotFoundError(f"{spec}: no such sweep file, and not a shipped sweep ({', '.join(shipped_sweeps())})")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{where}: not valid TOML ({err})") from err
    return SweepConfig.from_dict(data, where=where)
