"""The GAIL discriminator: tells expert (history, joint action) pairs from the co-policy's own.

The original's never sees the strategy code z: the reward judges behaviour, not which code produced it,
so every z is pushed towards some expert-like behaviour, and nothing stops all codes from settling on
the same one. With ``code_dim`` it also reads the code (``GailTrainConfig.disc_code``), and judges each
code's behaviour against the demonstrations ψ gives that code. Its raw output is the (unnormalised)
reward, in either of the original's two forms:

- ``bce`` (2D-Fetch-Quest): Tanh layers to an unbounded logit trained by binary cross-entropy; the
  reward is the logit, log D/(1-D).
- ``ls`` (handover): least squares, ReLU layers to a Tanh output pulled to +1 on expert and -1 on
  policy samples; the reward is that output itself, bounded in [-1, 1].
"""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

DISC_LOSSES = ("bce", "ls")


class Discriminator(nn.Module):
    """MLP over [history; joint action] to one score per sample (PyTorch's init).

    ``loss="bce"``: Linear-Tanh-Linear-Tanh-Linear to a logit. ``loss="ls"``: Linear-ReLU-Linear-ReLU-
    Linear-Tanh, the original's least-squares network. Positive scores mean "looks like the expert".
    """

    def __init__(self, obs_dim: int, action_dim: int, hidden: int = 64, loss: str = "bce", code_dim: int = 0):
        """``code_dim``: the strategy code's size when the discriminator reads it (0: it does not); the
        code then follows the history in ``obs``, which is (B, obs_dim + code_dim)."""
        super().__init__()
        if loss not in DISC_LOSSES:
            raise ValueError(f"Unknown discriminator loss {loss!r}; choose one of {DISC_LOSSES}.")
        self.loss, self.code_dim = loss, code_dim
        activation = nn.Tanh if loss == "bce" else nn.ReLU
        layers = [
            nn.Linear(obs_dim + code_dim + action_dim, hidden),
            activation(),
            nn.Linear(hidden, hidden),
            activation(),
            nn.Linear(hidden, 1),
        ]
        self.net = nn.Sequential(*layers, *([nn.Tanh()] if loss == "ls" else []))

    def forward(self, obs: Tensor, actions: Tensor) -> Tensor:
        """(B,) scores: the logit (``bce``) or the bounded least-squares output (``ls``)."""
        return self.net(torch.cat([obs, actions], dim=-1)).squeeze(-1)

    def logits_and_input_gradient(self, inputs: Tensor) -> tuple[Tensor, Tensor]:
        """(B,) scores of (B, obs + action) inputs and their gradient with respect to the inputs.

        The chain rule written out over the three layers: it stays differentiable in the weights, as
        autograd's ``create_graph=True`` would, without building and replaying a second graph.
        """
        first, second, last = self.net[0], self.net[2], self.net[4]
        hidden1 = self.net[1](first(inputs))
        hidden2 = self.net[3](second(hidden1))
        scores = last(hidden2)
        upstream = last.weight.expand(inputs.shape[0], -1)
        if self.loss == "ls":
            scores = torch.tanh(scores)
            upstream = upstream * (1 - scores.pow(2))
        upstream = (upstream * self._slope(hidden2)) @ second.weight
        grad = (upstream * self._slope(hidden1)) @ first.weight
        return scores.squeeze(-1), grad

    def _slope(self, activated: Tensor) -> Tensor:
        """Derivative of the hidden activation, from its output."""
        if self.loss == "ls":
            return (activated > 0).to(activated.dtype)
        return 1 - activated.pow(2)


def discriminator_loss(
    disc: Discriminator,
    expert_obs: Tensor,
    expert_actions: Tensor,
    policy_obs: Tensor,
    policy_actions: Tensor,
    penalty_weight: float,
    alpha: Tensor | None = None,
) -> tuple[Tensor, dict[str, Tensor]]:
    """The discriminator's loss (``disc.loss``: BCE with expert = 1 and policy = 0, or least squares to +1
    and -1) plus the gradient penalty; the terms are returned detached for logging.

    The penalty pulls ‖∇D‖ towards 1 on random interpolates of paired expert and policy samples, which
    keeps the score (and so the reward) smooth where the two distributions meet. ``alpha`` (B, 1) are the
    interpolation weights, drawn from U(0, 1) when not given; the trainer draws them itself, which keeps
    this function free of random draws and so compilable.
    """
    n = expert_obs.shape[0]
    # One pass over both sides: for networks this small the call overhead outweighs the arithmetic.
    scores = disc(torch.cat([expert_obs, policy_obs]), torch.cat([expert_actions, policy_actions]))
    expert_scores, policy_scores = scores[:n], scores[n:]
    if disc.loss == "ls":
        fit = F.mse_loss(expert_scores, torch.ones_like(expert_scores)) + F.mse_loss(
            policy_scores, -torch.ones_like(policy_scores)
        )
    else:
        fit = F.binary_cross_entropy_with_logits(
            expert_scores, torch.ones_like(expert_scores)
        ) + F.binary_cross_entropy_with_logits(policy_scores, torch.zeros_like(policy_scores))
    expert = torch.cat([expert_obs, expert_actions], dim=-1)
    policy = torch.cat([policy_obs, policy_actions], dim=-1)
    if alpha is None:
        alpha = torch.rand(n, 1, device=expert.device)
    _, grad = disc.logits_and_input_gradient(alpha * expert + (1 - alpha) * policy)
    penalty = penalty_weight * (grad.norm(dim=1) - 1).pow(2).mean()
    accuracy = 0.5 * ((expert_scores > 0).float().mean() + (policy_scores < 0).float().mean())
    info = {"disc_loss": fit.detach(), "grad_penalty": penalty.detach(), "disc_accuracy": accuracy}
    return fit + penalty, info
