"""An exponential moving average of the policy's weights (``TrainConfig.ema_decay``), as Diffusion Policy and
LeRobot's diffusion policy evaluate with.

The last steps of a short run move the weights in a random walk around a good point; the average sits near
its centre, so a closing error a single draw happens to end on is averaged away. The average is what
checkpoints save as the policy (so evaluation, ``conceptact eval`` and the sweeps load it without knowing) and
what periodic evaluations and validation run; the raw weights the optimiser steps stay in the training state
so that a resumed run continues exactly.

The decay warms up as ``min(decay, (1 + t) / (10 + t))`` after ``t`` updates, so the first weights, still far
from any good point, are forgotten within the run (the schedule of TensorFlow's ``ExponentialMovingAverage``
with ``num_updates``).
"""

from __future__ import annotations

from contextlib import contextmanager

import torch
from torch import nn


def ema_decay_at(decay: float, updates: int) -> float:
    """The decay applied at the update after ``updates`` earlier ones."""
    return min(decay, (1.0 + updates) / (10.0 + updates))


class EMAWeights:
    """The average of every floating-point entry of ``module.state_dict()`` (parameters and float buffers)."""

    def __init__(self, module: nn.Module, decay: float):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"ema_decay={decay}: expected 0 < decay < 1 (0 turns the average off)")
        self.decay = decay
        self.updates = 0
        self.names = [k for k, v in module.state_dict().items() if v.is_floating_point()]
        self.shadow = [module.state_dict()[k].detach().clone() for k in self.names]

    @torch.no_grad()
    def update(self, module: nn.Module) -> None:
        """Fold in the module's current weights (call after each optimiser step)."""
        d = ema_decay_at(self.decay, self.updates)
        state = module.state_dict()
        current = [state[k].detach() for k in self.names]
        torch._foreach_mul_(self.shadow, d)
        torch._foreach_add_(self.shadow, current, alpha=1.0 - d)
        self.updates += 1

    @contextmanager
    def applied(self, module: nn.Module):
        """The module holds the averaged weights inside the block, its own ones again after it. The block gets
        the copy of its own float entries kept meanwhile ({name: tensor}), so that a checkpoint can save them
        without copying them again.
        """
        state = module.state_dict()
        raw = [state[k].detach().clone() for k in self.names]
        self._copy_into(module, self.shadow)
        try:
            yield dict(zip(self.names, raw))
        finally:
            self._copy_into(module, raw)

    def state_dict(self) -> dict:
        """What the training state keeps to resume the average exactly (the averaged weights themselves are
        the checkpoint's policy).
        """
        return {"decay": self.decay, "updates": self.updates}

    def load(self, averaged: nn.Module, state: dict) -> None:
        """Resume from a checkpoint: ``averaged`` is the policy it saved (the average), ``state`` its entry."""
        weights = averaged.state_dict()
        missing = [k for k in self.names if k not in weights]
        if missing:
            raise KeyError(f"the checkpoint's policy lacks {missing[:3]} for the weight average")
        self.shadow = [weights[k].detach().clone().to(s.device, s.dtype) for k, s in zip(self.names, self.shadow)]
        self.updates = int(state["updates"])

    @torch.no_grad()
    def _copy_into(self, module: nn.Module, tensors: list[torch.Tensor]) -> None:
        state = module.state_dict()
        for name, value in zip(self.names, tensors):
            state[name].copy_(value)
