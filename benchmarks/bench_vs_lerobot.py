"""ACT training step and control latency, this project against LeRobot's ACT, on identical weights.

    make lerobot-venv                                   # LeRobot in its own Python 3.12 venv (once)
    .venv/bin/python benchmarks/bench_vs_lerobot.py [--rounds 5] [--steps 3] [--calls 5] [--precision fp32]

Shape (the issue's): random-init ResNet-18 with frozen batch norm, width 512, ff 3200, 8 heads, 4 encoder /
1 decoder / 4 VAE-encoder layers, chunk 100, batch 8, two 96×128 cameras, 6-D state and action, dropout
0.1. Each implementation runs in its own worker process, imported the way its users import it (ours: the
package first, which sets the thread policy; LeRobot: as ``lerobot-train`` does), with its own default
thread settings. The parent alternates them round by round (who goes first alternates too; each turn
starts with one untimed call) and prints medians, quartiles and the ratios (paired by round).

What is timed is what each library's trainer and evaluator run:
- training step: ours is ``conceptact.training.trainer.train_step`` (forward with input normalisation,
  backward, clipping, fused AdamW, schedule); LeRobot's is its preprocessor then
  ``lerobot.scripts.lerobot_train.update_policy`` (forward, backward, clipping, its AdamW);
- control step: ``select_action`` on one observation with ``n_action_steps=1``, so every call queries the
  network (ours: the policy; LeRobot: preprocessor, policy, postprocessor, as ``lerobot-eval``): once
  executing the first action (ours decodes only that one; LeRobot the whole chunk), and once with
  temporal ensembling (coefficient 0.01), which needs the whole chunk from both.

Before timing, the two are checked for identical numerics on one batch with dropout off and the same VAE
noise: LeRobot's weights are loaded into ours (``conceptact.policies.act.lerobot_format``), and the loss
terms and every parameter's gradient are compared.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_LEROBOT_PYTHON = ROOT / ".venv-lerobot-0.4.4" / "bin" / "python"
SHAPE = dict(dim_model=512, n_heads=8, dim_feedforward=3200, chunk_size=100, n_action_steps=1)
BATCH, STATE_DIM, IMAGE = 8, 6, (3, 96, 128)
CAMERAS = ("scene", "wrist")
IMAGENET = ((0.485, 0.456, 0.406), (0.229, 0.224, 0.225))


# ==========================================================================================================
# Workers: one per implementation, driven by JSON lines on stdin/stdout.
# ==========================================================================================================
def make_batch(path: Path) -> None:
    """The shared raw batch (images in [0, 1], state/action with zero mean and unit std)."""
    import torch
    from safetensors.torch import save_file

    g = torch.Generator().manual_seed(0)
    batch = {
        "observation.state": torch.randn(BATCH, STATE_DIM, generator=g),
        "action": torch.randn(BATCH, SHAPE["chunk_size"], STATE_DIM, generator=g),
        "action_is_pad": torch.zeros(BATCH, SHAPE["chunk_size"], dtype=torch.bool),
        "vae_noise": torch.randn(BATCH, 32, generator=g),  # latent_dim 32, both libraries' default
    }
    for cam in CAMERAS:
        batch[f"observation.images.{cam}"] = torch.rand(BATCH, *IMAGE, generator=g)
    save_file(batch, path)


class Impl:
    """What both workers offer: build(weights), numerics(batch), train(n), select(n)."""

    def numerics(self, batch_path: str, grads_path: str, float64: bool = False) -> dict:
        """Loss terms and gradients on the shared batch, dropout off, the VAE noise read from the batch file;
        ``float64`` runs a float64 copy of the network (LeRobot's side: the reference both are held to).
        """
        import copy

        import torch
        from safetensors.torch import load_file, save_file

        policy = copy.deepcopy(self.policy)
        for m in policy.modules():
            if isinstance(m, torch.nn.Dropout):
                m.p = 0.0
            if isinstance(getattr(m, "dropout", None), float):  # attention modules (torch's and ours)
                m.dropout = 0.0
        batch = self.load_batch(batch_path)
        noise = load_file(batch_path)["vae_noise"]
        if float64:
            policy.double()
            batch = {k: v.double() if torch.is_tensor(v) and v.is_floating_point() else v for k, v in batch.items()}
        policy.train()
        randn_like = torch.randn_like
        torch.randn_like = lambda like: noise.to(like)  # the reparameterisation's draw, the same for both
        try:
            loss, terms = self.loss(policy, batch)
        finally:
            torch.randn_like = randn_like
        loss.backward()
        grads = {n: p.grad.float().contiguous() for n, p in self.named_parameters(policy) if p.grad is not None}
        save_file(grads, grads_path)
        return {"loss": float(loss.detach()), **terms}

    def time_calls(self, fn, n: int) -> list[float]:
        fn()  # untimed: the first call after the other worker's turn runs slower (caches, wake-up), for both
        times = []
        for _ in range(n):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return times


class Ours(Impl):
    def __init__(self, weights: str, precision: str):
        import torch
        from safetensors.torch import load_file

        from conceptact.policies import make_config, make_policy
        from conceptact.policies.act.lerobot_format import from_lerobot
        from conceptact.training import TrainConfig
        from conceptact.training.trainer import make_optimizer, train_step

        self.torch = torch
        config = make_config("act", "paper", pretrained_backbone=False, **SHAPE)
        self.policy = make_policy(config)
        self.policy.model.load_state_dict(from_lerobot(load_file(weights)), strict=True)
        device = torch.device("cpu")
        optimizer = make_optimizer(self.policy, device)
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: 1.0)
        cfg = TrainConfig(preset="paper", precision=precision)
        self._step = lambda batch: train_step(self.policy, self.policy, optimizer, scheduler, batch, cfg, device)
        self.threads = torch.get_num_threads()

    def named_parameters(self, policy=None):
        return (policy or self.policy).model.named_parameters()

    def load_batch(self, path):
        from safetensors.torch import load_file

        return load_file(path)

    def loss(self, policy, batch):
        loss, metrics = policy(batch)
        return loss, {"l1": metrics["l1_loss"], "kl": metrics["kl_loss"]}

    def train(self, batch, n):
        return self.time_calls(lambda: self._step(batch), n)

    def select(self, obs, n, ensemble):
        self.policy.config.temporal_ensemble_coeff = 0.01 if ensemble else None
        self.policy.reset()

        def call():
            self.policy.reset()
            self.policy.select_action(obs)

        return self.time_calls(call, n)


class LeRobot(Impl):
    def __init__(self, weights_out: str, precision: str):
        import torch
        from accelerate import Accelerator
        from lerobot.configs.types import FeatureType, PolicyFeature
        from lerobot.policies.act.configuration_act import ACTConfig
        from lerobot.policies.act.modeling_act import ACTPolicy
        from lerobot.policies.act.processor_act import make_act_pre_post_processors
        from lerobot.scripts.lerobot_train import update_policy
        from lerobot.utils.logging_utils import AverageMeter, MetricsTracker
        from safetensors.torch import save_file

        self.torch = torch
        visual = PolicyFeature(FeatureType.VISUAL, IMAGE)
        config = ACTConfig(
            input_features={
                "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
                **{f"observation.images.{cam}": visual for cam in CAMERAS},
            },
            output_features={"action": PolicyFeature(FeatureType.ACTION, (STATE_DIM,))},
            pretrained_backbone_weights=None,
            device="cpu",
            use_amp=precision == "bf16",
            **SHAPE,
        )
        torch.manual_seed(0)
        self.policy = ACTPolicy(config)
        save_file({k: v.contiguous() for k, v in self.policy.state_dict().items()}, weights_out)
        stats = {
            "observation.state": {"mean": torch.zeros(STATE_DIM), "std": torch.ones(STATE_DIM)},
            "action": {"mean": torch.zeros(STATE_DIM), "std": torch.ones(STATE_DIM)},
            **{
                f"observation.images.{cam}": {
                    "mean": torch.tensor(IMAGENET[0]).view(3, 1, 1),
                    "std": torch.tensor(IMAGENET[1]).view(3, 1, 1),
                }
                for cam in CAMERAS
            },
        }
        self.pre, self.post = make_act_pre_post_processors(config, dataset_stats=stats)
        optimizer = config.get_optimizer_preset().build(self.policy.get_optim_params())
        accelerator = Accelerator(cpu=True, mixed_precision="bf16" if precision == "bf16" else "no")
        meters = {k: AverageMeter(k, ":.3f") for k in ("loss", "grad_norm", "lr", "update_s")}
        tracker = MetricsTracker(BATCH, 1000, 10, meters, accelerator=accelerator)
        clip = config.get_optimizer_preset().grad_clip_norm
        self._step = lambda batch: update_policy(tracker, self.policy, self.pre(batch), optimizer, clip, accelerator)
        self.threads = torch.get_num_threads()

    def named_parameters(self, policy=None):
        return (policy or self.policy).named_parameters()

    def load_batch(self, path):
        from safetensors.torch import load_file

        return self.pre(load_file(path))

    def loss(self, policy, batch):
        loss, terms = policy(batch)
        return loss, {"l1": terms["l1_loss"], "kl": terms["kld_loss"]}

    def train(self, batch, n):
        return self.time_calls(lambda: self._step(dict(batch)), n)

    def select(self, obs, n, ensemble):
        from lerobot.policies.act.modeling_act import ACTTemporalEnsembler

        self.policy.config.temporal_ensemble_coeff = 0.01 if ensemble else None
        if ensemble:
            self.policy.temporal_ensembler = ACTTemporalEnsembler(0.01, self.policy.config.chunk_size)

        def call():
            self.policy.reset()
            self.post(self.policy.select_action(self.pre(dict(obs))))

        return self.time_calls(call, n)


def worker(kind: str) -> None:
    if kind == "ours":
        import conceptact  # noqa: F401  (before torch, as the CLI imports it: the thread policy)
    impl = batch = obs = None
    for line in sys.stdin:
        cmd = json.loads(line)
        op = cmd["op"]
        if op == "init":
            impl = (Ours if kind == "ours" else LeRobot)(cmd["weights"], cmd["precision"])
            result = {"threads": impl.threads, "torch": impl.torch.__version__}
            result["params"] = sum(p.numel() for _, p in impl.named_parameters())
        elif op == "make_batch":
            make_batch(Path(cmd["path"]))
            result = {}
        elif op == "load":
            from safetensors.torch import load_file

            batch = load_file(cmd["path"])
            obs = {k: v[:1] for k, v in batch.items() if k.startswith("observation.") or k == "task"}
            impl.train(batch, 2)  # warm-up: allocator, first-call dispatch
            impl.select(obs, 2, ensemble=False)
            impl.select(obs, 2, ensemble=True)
            result = {}
        elif op == "numerics":
            result = impl.numerics(cmd["batch"], cmd["grads"], cmd.get("float64", False))
        elif op == "train":
            result = {"times": impl.train(batch, cmd["n"])}
        elif op == "select":
            result = {"times": impl.select(obs, cmd["n"], cmd["ensemble"])}
        elif op == "compare":
            result = compare_gradients(cmd["ours"], cmd["theirs"], cmd["reference"])
        else:
            raise ValueError(f"unknown op {op!r}")
        print(json.dumps(result), flush=True)


def compare_gradients(ours_path: str, theirs_path: str, reference_path: str) -> dict:
    """Each float32 implementation's gradients against LeRobot's in float64, tensor by tensor (error relative
    to the tensor's largest entry): ours should be as close to that reference as LeRobot's own float32 is.
    """
    from safetensors.torch import load_file

    from conceptact.policies.act.lerobot_format import from_lerobot

    ours = load_file(ours_path)
    theirs, reference = from_lerobot(load_file(theirs_path)), from_lerobot(load_file(reference_path))

    def errors(grads):
        return {n: float((grads[n] - g).abs().max()) / max(float(g.abs().max()), 1e-30) for n, g in reference.items()}

    missing = sorted(set(reference) ^ set(ours))
    if missing:
        raise KeyError(f"gradients without a counterpart: {missing}")
    err_ours, err_theirs = errors(ours), errors(theirs)
    return {
        "compared": len(reference),
        "ours_max": max(err_ours.values()),
        "ours_median": statistics.median(err_ours.values()),
        "lerobot_max": max(err_theirs.values()),
        "lerobot_median": statistics.median(err_theirs.values()),
        "ours_worst": max(err_ours, key=err_ours.get),
    }


# ==========================================================================================================
# The parent: start both workers, check numerics, alternate timings.
# ==========================================================================================================
class Worker:
    def __init__(self, python: str, kind: str):
        self.proc = subprocess.Popen(
            [python, __file__, "--worker", kind], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        self.kind = kind

    def __call__(self, op: str, **kwargs) -> dict:
        self.proc.stdin.write(json.dumps({"op": op, **kwargs}) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the {self.kind} worker exited during {op!r} (its error is above)")
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=3, help="training steps per round and implementation")
    parser.add_argument("--calls", type=int, default=5, help="select_action calls per round and implementation")
    parser.add_argument("--precision", choices=("fp32", "bf16"), default="fp32")
    parser.add_argument("--lerobot-python", default=str(DEFAULT_LEROBOT_PYTHON))
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument("--worker", choices=("ours", "lerobot"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        return worker(args.worker)
    if not Path(args.lerobot_python).exists():
        sys.exit(f"{args.lerobot_python}: no LeRobot interpreter; run `make lerobot-venv` first")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        theirs = Worker(args.lerobot_python, "lerobot")
        ours = Worker(sys.executable, "ours")
        try:
            info_theirs = theirs("init", weights=str(tmp / "weights.safetensors"), precision=args.precision)
            info_ours = ours("init", weights=str(tmp / "weights.safetensors"), precision=args.precision)
            ours("make_batch", path=str(tmp / "batch.safetensors"))
            loss_ours = ours("numerics", batch=str(tmp / "batch.safetensors"), grads=str(tmp / "g_ours.safetensors"))
            loss_theirs = theirs("numerics", batch=str(tmp / "batch.safetensors"), grads=str(tmp / "g_lr.safetensors"))
            theirs("numerics", batch=str(tmp / "batch.safetensors"), grads=str(tmp / "g_64.safetensors"), float64=True)
            grads = ours(
                "compare",
                ours=str(tmp / "g_ours.safetensors"),
                theirs=str(tmp / "g_lr.safetensors"),
                reference=str(tmp / "g_64.safetensors"),
            )
            for w in (theirs, ours):
                w("load", path=str(tmp / "batch.safetensors"))
            times = {k: {"train": [], "select": [], "select_ensembled": []} for k in ("ours", "lerobot")}
            for r in range(args.rounds):
                order = (ours, theirs) if r % 2 == 0 else (theirs, ours)
                for w in order:
                    time.sleep(0.5)  # let the other process's OpenMP threads go idle
                    times[w.kind]["train"].append(w("train", n=args.steps)["times"])
                for ensemble, key in ((False, "select"), (True, "select_ensembled")):
                    for w in order:
                        time.sleep(0.5)
                        times[w.kind][key].append(w("select", n=args.calls, ensemble=ensemble)["times"])
        finally:
            theirs.close()
            ours.close()

    # Ratios are paired by round (each round's median against the other's in the same round), so that the
    # machine's drift between rounds, which moves both, cancels; their median is the reported ratio.
    ops = ("train", "select", "select_ensembled")
    flat = {k: {op: [t for r in d[op] for t in r] for op in ops} for k, d in times.items()}
    med = {k: {op: statistics.median(v) for op, v in d.items()} for k, d in flat.items()}
    quartiles = {k: {op: statistics.quantiles(v, n=4)[::2] for op, v in d.items()} for k, d in flat.items()}
    paired = {
        op: [statistics.median(a) / statistics.median(b) for a, b in zip(times["ours"][op], times["lerobot"][op])]
        for op in ops
    }
    summary = {
        "shape": {**SHAPE, "batch": BATCH, "cameras": len(CAMERAS), "image": IMAGE[1:], "backbone": "resnet18"},
        "precision": args.precision,
        "ours": {**info_ours, **med["ours"], "quartiles": quartiles["ours"], "loss": loss_ours},
        "lerobot": {**info_theirs, **med["lerobot"], "quartiles": quartiles["lerobot"], "loss": loss_theirs},
        "gradients": grads,
        **{f"{op}_ratio": statistics.median(paired[op]) for op in ops},
        "ratios_by_round": paired,
    }
    if args.json:
        print(json.dumps(summary))
        return
    print(
        f"parameters: ours {info_ours['params']:,}, LeRobot {info_theirs['params']:,}; torch "
        f"{info_ours['torch']} / {info_theirs['torch']}; threads {info_ours['threads']} / {info_theirs['threads']}"
    )
    lo, lt = loss_ours, loss_theirs
    print(
        f"numerics (dropout off, same weights, batch, noise): loss {lo['loss']:.6f} vs {lt['loss']:.6f} "
        f"(l1 {lo['l1']:.6f} / {lt['l1']:.6f}, kl {lo['kl']:.6f} / {lt['kl']:.6f}); gradients of "
        f"{grads['compared']} gradient tensors against LeRobot in float64 (error / tensor's largest entry): ours "
        f"median {grads['ours_median']:.1e} max {grads['ours_max']:.1e} ({grads['ours_worst']}), LeRobot "
        f"median {grads['lerobot_median']:.1e} max {grads['lerobot_max']:.1e}"
    )
    print(f"{args.rounds} rounds × {args.steps} steps / {args.calls} calls, medians, {args.precision}:")
    print(f"{'':<22}{'ours':>9}{'(quartiles)':>16}{'LeRobot':>9}{'(quartiles)':>16}{'ratio':>7}  (by round)")
    rows = (
        ("train", "training step (s)", 1.0),
        ("select", "select_action (ms)", 1e3),
        ("select_ensembled", "  ensembling (ms)", 1e3),
    )
    for op, label, scale in rows:
        row = f"{label:<22}"
        for kind in ("ours", "lerobot"):
            lo, hi = (q * scale for q in quartiles[kind][op])
            row += f"{med[kind][op] * scale:>9.3g}{f'({lo:.3g}–{hi:.3g})':>16}"
        lo, hi = min(paired[op]), max(paired[op])
        print(row + f"{summary[op + '_ratio']:>7.2f}  ({lo:.2f}–{hi:.2f})")


if __name__ == "__main__":
    main()
