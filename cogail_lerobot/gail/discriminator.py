"""The GAIL discriminator: tells expert (history, joint action) pairs from the co-policy's own.

It never sees the strategy code z: the reward must judge behaviour, not which code produced it, so every
z is pushed towards some expert-like behaviour. Its logit, log D/(1-D), is the (unnormalised) reward.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn


class Discriminator(nn.Module):
    """MLP over [history; joint action]: Linear-Tanh-Linear-Tanh-Linear to one logit (PyTorch's init)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: int = 64):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(obs_dim + action_dim, hidden),
            nn.Tanh(),
            nn.Linear(hidden, hidden),
            nn.Tanh(),
            nn.Linear(hidden, 1),
        )

    def forward(self, obs: Tensor, actions: Tensor) -> Tensor:
        """(B,) logits; positive means "looks like the expert"."""
        return self.net(torch.cat([obs, actions], dim=-1)).squeeze(-1)


def discriminator_loss(
    disc: Discriminator,
    expert_obs: Tensor,
    expert_actions: Tensor,
    policy_obs: Tensor,
    policy_actions: Tensor,
    penalty_weight: float,
    generator: torch.Generator | None = None,
) -> tuple[Tensor, dict[str, Tensor]]:
    """BCE (expert = 1, policy = 0) plus the gradient penalty; the terms are returned detached for logging.

    The penalty pulls ‖∇D‖ towards 1 on random interpolates of paired expert and policy samples, which
    keeps the logit (and so the reward) smooth where the two distributions meet.
    """
    n = expert_obs.shape[0]
    # One pass over both sides: for networks this small the call overhead outweighs the arithmetic.
    logits = disc(torch.cat([expert_obs, policy_obs]), torch.cat([expert_actions, policy_actions]))
    expert_logits, policy_logits = logits[:n], logits[n:]
    bce = F.binary_cross_entropy_with_logits(
        expert_logits, torch.ones_like(expert_logits)
    ) + F.binary_cross_entropy_with_logits(policy_logits, torch.zeros_like(policy_logits))
    expert = torch.cat([expert_obs, expert_actions], dim=-1)
    policy = torch.cat([policy_obs, policy_actions], dim=-1)
    alpha = torch.rand(n, 1, generator=generator).to(expert.device)
    mixed = (alpha * expert + (1 - alpha) * policy).requires_grad_(True)
    (grad,) = torch.autograd.grad(disc.net(mixed).sum(), mixed, create_graph=True)
    penalty = penalty_weight * (grad.norm(dim=1) - 1).pow(2).mean()
    accuracy = 0.5 * ((expert_logits > 0).float().mean() + (policy_logits < 0).float().mean())
    info = {"disc_loss": bce.detach(), "grad_penalty": penalty.detach(), "disc_accuracy": accuracy}
    return bce + penalty, info
