"""FiLM (Perez et al. 2018): a feature map scaled and shifted per channel by functions of a condition.

LAV-ACT conditions the backbone's feature map on the description's embedding: γ(e), β(e) from two MLPs
(hidden 512 in the paper's table). The last layer of each starts at zero and γ is 1 + the MLP's output,
so at initialisation the modulation is the identity and the policy starts as plain ACT.
"""

from __future__ import annotations

from torch import Tensor, nn


class FiLM(nn.Module):
    def __init__(self, cond_dim: int, channels: int, hidden: int = 512):
        super().__init__()
        self.gamma = nn.Sequential(nn.Linear(cond_dim, hidden), nn.ReLU(), nn.Linear(hidden, channels))
        self.beta = nn.Sequential(nn.Linear(cond_dim, hidden), nn.ReLU(), nn.Linear(hidden, channels))
        for mlp in (self.gamma, self.beta):
            nn.init.zeros_(mlp[-1].weight)
            nn.init.zeros_(mlp[-1].bias)

    def forward(self, features: Tensor, cond: Tensor) -> Tensor:
        # features (B, C, h, w); cond (B, E) → (B, C, h, w)
        gamma = 1.0 + self.gamma(cond)[:, :, None, None]
        beta = self.beta(cond)[:, :, None, None]
        return features * gamma + beta
