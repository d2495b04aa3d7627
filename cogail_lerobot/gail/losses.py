"""The Co-GAIL terms added to PPO's loss, and the behaviour-cloning warm start's loss.

Each function returns unweighted values; the trainer applies the policy config's weights (``lambda_z``,
``lambda_a``, alpha-1's ``lambda_classifier``), so a term with weight 0 is never computed.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor

from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy, uniform_codes


def strategy_reconstruction_loss(policy: CogailPolicy, obs: Tensor, z: Tensor, mean: Tensor) -> Tensor:
    """L_z on rollout samples: mean ‖ψ(obs, μ_H(obs, z)) − z‖₂.

    ``mean`` is the current policy mean for (obs, z), not detached: the gradient reaches the actor, so
    different codes must lead to human behaviour ψ can tell apart.
    """
    human = mean[:, : policy.config.human_action_dim]
    return torch.linalg.vector_norm(policy.model.psi(obs, human) - z, dim=1).mean()


def strategy_classifier_loss(policy: CogailPolicy, codes: Tensor, labels: Tensor) -> Tensor:
    """alpha-1's cross-entropy of φ(codes) against the demonstrations' strategy labels, where ``codes`` are
    ψ(obs, a_H) of the expert samples."""
    return F.cross_entropy(policy.model.classifier(codes), labels)


def warm_start_loss(
    policy: CogailPolicy, obs: Tensor, actions: Tensor, generator: torch.Generator | None = None
) -> Tensor:
    """MSE of the policy mean, for codes z ~ U(-1, 1), to the expert's joint action (the original's BC;
    ``cloning_error`` says in which units)."""
    z = uniform_codes(obs.shape[0], policy.config.latent_dim, obs, generator)
    return policy.model.cloning_error(policy.model.actor(obs, z), actions)
