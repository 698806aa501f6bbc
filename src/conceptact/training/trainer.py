"""The training loop: small named steps (build, train_step, validate, checkpoint) around one ``train()``."""

from __future__ import annotations

import contextlib
import json
import math
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import torch
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader
from tqdm import tqdm

from conceptact.machine import record_machine
from conceptact.policies import make_policy
from conceptact.policies.common.pretrained import atomic_write_bytes
from conceptact.run_layout import eval_path, last_pointer
from conceptact.seeding import set_seed
from conceptact.threads import poll_cores
from conceptact.training.checkpoint import (
    last_checkpoint,
    prune_checkpoints,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from conceptact.training.config import TrainConfig, load_run_config
from conceptact.training.distributed import (
    DistInfo,
    average_metrics,
    barrier,
    init_distributed,
    pick_device,
    shutdown,
)
from conceptact.training.ema import EMAWeights
from conceptact.training.logger import MetricsLogger, read_metrics
from conceptact.training.run_dir import prepare_run_dir, restore
from conceptact.training.sampler import StepBatchSampler
from conceptact.training.setup import (
    build_run_data,
    check_compatible,
    check_resumed_rule,
    open_datasets,
    resolve_eval_target,
    resolve_policy_config,
    simulated_task,
)
from conceptact.training.stopping import Interrupted, StopRequest


@dataclass
class TrainResult:
    run_dir: Path
    step: int
    last_metrics: dict
    samples_per_s: float
    checkpoint: Path
    already_complete: bool = False  # a resumed run that had reached its steps: nothing was trained


def train(cfg: TrainConfig, resume: bool = False, policy_config_dict: dict | None = None) -> TrainResult:
    """Train per ``cfg`` into ``cfg.out``; with ``resume`` continue from its last checkpoint exactly."""
    run_dir = Path(cfg.out)
    device = pick_device(cfg.device)
    info = init_distributed(device)
    try:
        return _train(cfg, run_dir, device, info, resume, policy_config_dict)
    finally:
        shutdown(info)


def resume_or_train(cfg: TrainConfig) -> TrainResult:
    """Go on with ``cfg.out``'s run from its last checkpoint (under its saved policy config, as ``conceptact
    train --resume`` does) when it has one, else train it from the start: what a sweep cell or a benchmark
    job runs, so that stopping and starting it again loses at most the steps since its last checkpoint.
    """
    run_dir = Path(cfg.out)
    if last_pointer(run_dir).is_file():
        return train(cfg, resume=True, policy_config_dict=load_run_config(run_dir)[1])
    return train(cfg)


def _train(cfg, run_dir, device, info: DistInfo, resume, policy_config_dict) -> TrainResult:
    set_seed(cfg.seed)
    datasets = open_datasets(cfg.datasets)
    cfg = resolve_eval_target(cfg, datasets)  # the task and rule evaluations use, recorded in config.json
    if resume:
        check_resumed_rule(run_dir, cfg)
    if policy_config_dict is not None:  # resume or --config: the saved, resolved policy config wins
        from conceptact.policies.factory import POLICIES

        policy_config = POLICIES[cfg.method][0].from_dict(policy_config_dict)
        check_compatible(policy_config, datasets, f"policy config of {run_dir}")
    else:
        policy_config = resolve_policy_config(cfg.method, cfg.preset, datasets, cfg.policy, cfg.concept_classes)
    data = build_run_data(datasets, policy_config, cfg.data_fraction, cfg.holdout, cfg.seed, cfg.concept_classes)
    policy = make_policy(policy_config, data.stats).to(device)
    optimizer = make_optimizer(policy, device)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, partial(lr_factor, cfg=cfg))
    ema = EMAWeights(policy, cfg.ema_decay) if cfg.ema_decay else None  # what checkpoints and evaluations use
    run = _Run(cfg, run_dir, device, info, data, policy, optimizer, scheduler, ema)
    if resume:
        run.restore()
        if run.start >= cfg.steps and not run.pending:
            return run.complete()
    elif info.is_main:
        prepare_run_dir(run_dir, cfg, policy_config, data)
    barrier(info)
    if info.is_main:
        record_machine(run_dir, run.start, device)  # where this stretch of training ran (its cost depends on it)
    return run.loop()


class _Run:
    """One run between its steps: the state that a step, an evaluation, a checkpoint and a stop request share."""

    def __init__(
        self, cfg: TrainConfig, run_dir: Path, device, info: DistInfo, data, policy, optimizer, scheduler, ema
    ):
        self.cfg, self.run_dir, self.device, self.info, self.data = cfg, run_dir, device, info, data
        self.policy, self.optimizer, self.scheduler, self.ema = policy, optimizer, scheduler, ema
        self.start, self.train_time, self.pending = 0, 0.0, False  # pending: the start step's rollouts are due
        self.metrics, self.rate, self.ckpt = {}, 0.0, None
        self.reach_obs: dict | bool | None = None  # the fixed observations (False: too few episodes), loaded once
        self.tic, self.window = time.perf_counter(), 0  # the throughput window: training time only
        self.logger = self.stop = None
        self.threads = torch.get_num_threads()  # what machines.jsonl says this stretch trains with

    def averaged(self):
        """The weights that checkpoints and evaluations use (the EMA's, where there is one) put in for a while."""
        return self.ema.applied(self.policy) if self.ema is not None else contextlib.nullcontext()

    def restore(self) -> None:
        self.start, self.train_time = restore(self.run_dir, self.policy, self.optimizer, self.scheduler, self.ema)
        due = eval_due(self.cfg, self.start) and not eval_path(self.run_dir, self.start).is_file()
        self.pending = self.info.is_main and due

    def complete(self) -> TrainResult:
        """A resumed run that had reached its steps: what it ended with."""
        last = [r for r in read_metrics(self.run_dir) if r["split"] == "train"]
        metrics = last[-1] if last else {}
        rate = float(metrics.get("samples_per_s", 0.0))
        return TrainResult(
            self.run_dir, self.start, metrics, rate, last_checkpoint(self.run_dir), already_complete=True
        )

    def loop(self) -> TrainResult:
        cfg, info = self.cfg, self.info
        model = DistributedDataParallel(self.policy) if info.enabled else self.policy
        self.logger = MetricsLogger(self.run_dir, enabled=info.is_main)
        batches = iter(self.loader())
        shown = cfg.progress and info.is_main
        bar = tqdm(total=cfg.steps, initial=self.start, disable=not shown, unit="step", dynamic_ncols=True)
        self.tic, self.window = time.perf_counter(), 0
        with StopRequest(enabled=not info.enabled) as self.stop:
            if self.pending:  # stopped during the rollouts at its checkpoint's step: they come first
                with self.stop.deferred():
                    evaluated = self.evaluate(self.start)
                self.stop_if_asked(self.start, evaluated, saved=True)
            for step in range(self.start, cfg.steps):
                with self.stop.deferred():  # a stop asked for now waits for the step to be kept
                    done = self.step(model, batches, step)
                    bar.update(1)
                    poll_cores()  # other work came to share the cores, or left them
                    if torch.get_num_threads() != self.threads:  # here, or in the rollouts of an evaluation
                        self.threads = torch.get_num_threads()
                        if info.is_main:
                            record_machine(self.run_dir, done, self.device)  # from here on, this many threads
                    reach = self.reach(done)
                    self.metrics.update(reach)
                    if done % cfg.log_every == 0 or done == cfg.steps or "concept_signal" in self.metrics or reach:
                        self.log_train(done, bar)
                    if self.data.val is not None and (done % cfg.val_every == 0 or done == cfg.steps):
                        with self.averaged():
                            val = validate(self.policy, self.data.val, cfg, self.device)
                        self.logger.log(done, "val", {**val, "train_time_s": self.train_time})
                    evaluated = not (eval_due(cfg, done) and info.is_main) or self.evaluate(done)
                    saved = evaluated and (done % cfg.save_every == 0 or done == cfg.steps)
                    if saved:
                        self.ckpt = self.save(done)
                self.stop_if_asked(done, evaluated, saved)
        bar.close()
        self.logger.close()
        return TrainResult(self.run_dir, cfg.steps, self.metrics, self.rate, self.ckpt or last_checkpoint(self.run_dir))

    def loader(self) -> DataLoader:
        cfg, info = self.cfg, self.info
        sampler = StepBatchSampler(
            len(self.data.train), cfg.batch_size, cfg.seed, self.start, info.rank, info.world_size
        )
        loader = DataLoader(
            self.data.train,
            batch_sampler=sampler,
            num_workers=cfg.num_workers,
            generator=torch.Generator().manual_seed(cfg.seed),
            persistent_workers=cfg.num_workers > 0,
        )
        if cfg.num_workers == 0:
            self.data.train.preload()
        return loader

    def step(self, model, batches, step: int) -> int:
        """One optimiser update (``step`` updates done before it); returns the updates done after it."""
        step_start = time.perf_counter()
        policy = self.policy
        policy.training_step = step  # a λ schedule reads it
        batch = next(batches)
        due = concept_signal_due(self.cfg, policy, step + 1)
        signal = measure_concept_signal(policy, batch) if due else None
        metrics = train_step(model, policy, self.optimizer, self.scheduler, batch, self.cfg, self.device)
        if signal is not None:  # measured before the update, on this step's batch
            metrics["concept_signal"] = signal
        if self.ema is not None:
            self.ema.update(policy)
        self.metrics = average_metrics(metrics, self.info)
        self.train_time += time.perf_counter() - step_start  # the x-axis of learning curves: no eval, no saving
        self.window += self.cfg.batch_size
        return step + 1

    def reach(self, done: int) -> dict[str, float]:
        """Where the policy looks after ``done`` updates (``TrainConfig.reach_every``), as ``reach/…`` metrics;
        {} when not due, off rank 0, or on a one-episode dataset (no other episode to swap with).
        """
        every = self.cfg.reach_every
        if not every or not (done % every == 0 or done == self.cfg.steps) or not self.info.is_main:
            return {}
        from conceptact.evaluation.reach import as_metrics, reach_observations, vision_reach

        before = rng_state()  # loading frames and the forward passes should draw nothing; held anyway
        try:
            if self.reach_obs is None:
                self.reach_obs = reach_observations(self.cfg.datasets[0]) or False
            if self.reach_obs is False:
                return {}
            with self.averaged():
                self.policy.eval()
                measured = vision_reach(self.policy, self.reach_obs)
        finally:
            self.policy.train()
            set_rng_state(before)
        return as_metrics(measured)

    def log_train(self, done: int, bar) -> None:
        self.rate = self.window / max(time.perf_counter() - self.tic, 1e-9)
        self.tic, self.window = time.perf_counter(), 0
        lrs = {f"lr/{g.get('name', i)}": g["lr"] for i, g in enumerate(self.optimizer.param_groups)}
        self.logger.log(
            done, "train", {**self.metrics, **lrs, "samples_per_s": self.rate, "train_time_s": self.train_time}
        )
        bar.set_postfix(loss=f"{self.metrics['loss']:.3f}", samples_s=f"{self.rate:.1f}")

    def evaluate(self, done: int) -> bool:
        """The evaluation due at ``done``; False if a stop cut its rollouts short or came before them (a resumed
        run runs them first).
        """
        if self.stop.requested:
            return False
        before = rng_state()
        try:
            with self.stop.interrupting(), self.averaged():
                result = evaluate_in_sim(self.policy, self.cfg, self.data)
        except Interrupted:
            set_rng_state(before)  # as the uninterrupted run's at this point, for the rerun after the resume
            return False
        atomic_write_bytes(eval_path(self.run_dir, done), json.dumps(result.to_dict(), indent=2).encode())
        summary = {**result.summary(), "wall_time_s": result.wall_time_s, "train_time_s": self.train_time}
        self.logger.log(done, "eval", summary)
        self.tic = time.perf_counter()  # the throughput window measures training only
        return True

    def save(self, done: int) -> Path | None:
        path = None
        if self.info.is_main:
            with self.averaged() as raw:  # raw: the copy of the stepped float weights kept while the average is in
                extra = {}
                if self.ema is not None:  # non-float entries are not averaged: the policy's own are the raw ones
                    extra = {"ema": self.ema.state_dict(), "raw_policy": {**self.policy.state_dict(), **raw}}
                state = (self.policy, self.optimizer, self.scheduler)
                path = save_checkpoint(self.run_dir, done, *state, training_data(self.cfg), self.train_time, extra)
            if self.cfg.keep_checkpoints:
                prune_checkpoints(self.run_dir, self.cfg.keep_checkpoints)
        barrier(self.info)
        return path

    def stop_if_asked(self, done: int, evaluated: bool, saved: bool) -> None:
        """Asked to stop during step ``done``: keep it, then stop as asked. A previous handler that lets the run
        go on gets the evaluation that the stop cut short run again.
        """
        while self.stop.requested:
            if not saved:
                self.ckpt, saved = self.save(done), True
            self.logger.flush()
            self.stop.deliver()
            if not evaluated:
                with self.stop.deferred():
                    evaluated = self.evaluate(done)


def make_optimizer(policy, device: torch.device) -> torch.optim.AdamW:
    """AdamW over the policy's parameter groups; the fused kernel (one pass over all parameters) where torch
    has one: on 2 CPU cores it steps 2.8× faster than the default per-parameter loop (same arithmetic).
    """
    fused = device.type in ("cpu", "cuda")
    return torch.optim.AdamW(policy.get_optim_params(), weight_decay=policy.config.weight_decay, fused=fused)


def lr_factor(step: int, cfg: TrainConfig) -> float:
    """Learning-rate multiplier after ``step`` optimiser steps: linear warm-up, then constant or cosine to 0."""
    if step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    if cfg.lr_schedule == "constant":
        return 1.0
    progress = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def autocast_context(cfg: TrainConfig, device: torch.device):
    """bf16 autocast where ``cfg.precision`` asks for it (``auto``: on CUDA only), else a no-op context."""
    bf16 = cfg.precision == "bf16" or (cfg.precision == "auto" and device.type == "cuda")
    return torch.autocast(device.type, dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()


def train_step(model, policy, optimizer, scheduler, batch, cfg: TrainConfig, device: torch.device) -> dict:
    model.train()
    with autocast_context(cfg, device):
        loss, metrics = model(batch)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    grad_norm = clip_gradients(policy, cfg.grad_clip_norm, device)
    optimizer.step()
    scheduler.step()
    metrics["grad_norm"] = float(grad_norm)
    return metrics


def concept_signal_due(cfg: TrainConfig, policy, done: int) -> bool:
    return bool(cfg.concept_signal_every) and done % cfg.concept_signal_every == 0 and hasattr(policy, "concept_signal")


def measure_concept_signal(policy, batch) -> float:
    """``policy.concept_signal`` on this step's batch, before its update, with the RNG states put back: the
    run trains exactly as it would without the measurement.
    """
    with torch.random.fork_rng(devices=[policy.device] if policy.device.type == "cuda" else []):
        policy.train()
        return policy.concept_signal(batch)


def clip_gradients(policy, max_norm: float, device: torch.device) -> torch.Tensor:
    """``clip_grad_norm_``, bit for bit, minus its pass over every gradient when nothing needs clipping:
    it scales by min(1, max_norm / (norm + 1e-6)), and a factor of exactly 1 changes nothing. On CUDA the
    check would stall the stream, so there the gradients are always scaled, as torch does.
    """
    params = [p for p in policy.parameters() if p.grad is not None]
    norm = torch.nn.utils.get_total_norm([p.grad for p in params])
    if device.type == "cuda" or float(norm) + 1e-6 > max_norm:
        torch.nn.utils.clip_grads_with_norm_(params, max_norm, norm)
    return norm


@torch.no_grad()
def validate(policy, dataset, cfg: TrainConfig, device: torch.device) -> dict:
    """Mean losses on the held-out episodes in eval mode (z = 0, no dropout): the deployment-time error.

    A fixed, evenly spaced subset of frames keeps it cheap and comparable across steps.
    """
    n = len(dataset)
    count = min(n, cfg.val_batches * cfg.batch_size)
    indices = [int(i * n / count) for i in range(count)]
    was_training = policy.training
    policy.eval()
    sums: dict[str, float] = {}
    batches = 0
    for start in range(0, count, cfg.batch_size):
        samples = [dataset[i] for i in indices[start : start + cfg.batch_size]]
        batch = torch.utils.data.default_collate(samples)
        _, metrics = policy(batch)
        for k, v in metrics.items():
            if not math.isnan(v):
                sums[k] = sums.get(k, 0.0) + v
        batches += 1
    policy.train(was_training)
    return {k: v / batches for k, v in sums.items()}


def eval_due(cfg: TrainConfig, done: int) -> bool:
    return bool(cfg.eval_every) and done > 0 and (done % cfg.eval_every == 0 or done == cfg.steps)


def evaluate_in_sim(policy, cfg: TrainConfig, data):
    """One periodic evaluation per ``cfg.eval`` (an ``EvalResult``)."""
    from conceptact.evaluation import evaluate_policy

    config = cfg.eval.replace(
        task=cfg.eval.task or infer_task(data.schema),
        seed=cfg.seed if cfg.eval.seed is None else cfg.eval.seed,
    )
    return evaluate_policy(policy, config, progress=False)


def training_data(cfg: TrainConfig) -> dict:
    """What the policy learnt from, saved beside its weights: an evaluation elsewhere can check its rule."""
    return {"datasets": list(cfg.datasets), "task": cfg.eval.task, "rule": cfg.eval.rule}


def infer_task(schema) -> str:
    task = simulated_task(schema)
    if task is None:
        raise ValueError(
            "cannot tell the simulated task from the dataset's concepts; pass --eval-task sorting|ordering "
            "(TrainConfig.eval.task)"
        )
    return task
