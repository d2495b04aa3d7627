"""MA-InfoGAIL (a two-agent InfoGAIL, Li et al. 2017): Co-GAIL's co-policy whose code is recovered from
the joint state-action by a posterior network Q, whose log-likelihood is a reward bonus.

The co-policy, critic and warm start are Co-GAIL's; ψ, L_z and L_a are gone. The GAIL trainer asks the
policy for the bonus (``code_reward``) and for Q's loss on each rollout minibatch
(``rollout_code_terms``), so the same trainer runs Co-GAIL and both latent baselines.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.distributions import Normal

from cogail_lerobot.policies.cogail.modeling_cogail import CogailModel, CogailPolicy, ConcatMLP
from cogail_lerobot.policies.ma_infogail.configuration_ma_infogail import MaInfoGailConfig


class MaInfoGailPolicy(CogailPolicy):
    """Co-GAIL's networks without ψ, plus the code posterior ``policy.model.posterior``.

    ``select_action`` in "infer" mode returns the robot half of the mean for the code Q gives the last
    complete step (history before the last move, the joint move played), z = 0 on an episode's first step.
    """

    config_class = MaInfoGailConfig
    name = "ma_infogail"

    def _build_model(self) -> MaInfoGailModel:
        return MaInfoGailModel(self.config)

    def reset(self) -> None:
        super().reset()
        self._last_step: tuple[Tensor, Tensor] | None = None
        """(history, joint action) of the last complete step with a partner."""
        self._pending: tuple[Tensor, Tensor] | None = None
        """(history, partner's action) of the step being chosen."""

    @property
    def recognises_codes(self) -> bool:
        return True

    def posterior_inputs(self, obs: Tensor, actions: Tensor | None) -> tuple[Tensor, ...]:
        """What Q reads of a sample: the (B, K*S) history and the (B, A) joint action."""
        if actions is None:
            raise ValueError(f"{self.name}'s posterior reads the joint action of the step; got none.")
        return obs, actions.to(obs.dtype)

    def code_log_likelihood(self, obs: Tensor, z: Tensor, actions: Tensor | None) -> Tensor:
        """(B,) log Q(z | sample)."""
        return self.model.posterior.log_prob(z, *self.posterior_inputs(obs, actions))

    def frame_codes(self, obs: Tensor, actions: Tensor) -> Tensor:
        """Q's mean code of each frame."""
        return self.model.posterior(*self.posterior_inputs(obs, actions))

    def infer_codes(self, obs: Tensor, human: Tensor) -> Tensor:
        raise ValueError(
            f"{self.name} has no ψ: its posterior reads the joint action, not the human's alone; call "
            "frame_codes(obs, joint_actions) instead."
        )

    def code_reward(self, obs: Tensor, z: Tensor, actions: Tensor) -> Tensor | None:
        """λ·(log Q(z | sample) − log p(z)), with p the uniform prior on [-1, 1]^d (log p = −d·log 2)."""
        if not self.config.lambda_info:
            return None
        log_prior = -self.config.latent_dim * math.log(2.0)
        return self.config.lambda_info * (self.code_log_likelihood(obs, z, actions) - log_prior)

    def rollout_code_terms(self, obs: Tensor, z: Tensor, actions: Tensor) -> dict[str, tuple[float, Tensor]]:
        """Q's negative log-likelihood of the rollout codes (the actions are data: no gradient reaches the
        actor through Q, the bonus is how the code shapes the policy)."""
        nll = -self.code_log_likelihood(obs, z, actions.detach()).mean()
        return {"posterior_loss": (self.config.lambda_posterior, nll)}

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        action = super().select_action(batch)
        if self.config.z_mode == "infer":
            self._remember_step(action)
        return action

    def _inferred_z(self, batch: dict[str, Tensor], obs: Tensor) -> Tensor:
        self._pending = (obs, self._partner_action(batch, obs))
        if self._last_step is None:
            return obs.new_zeros(obs.shape[0], self.config.latent_dim)
        return self.frame_codes(*self._last_step)

    def _remember_step(self, robot: Tensor) -> None:
        obs, human = self._pending
        self._last_step = (obs, torch.cat([human.to(robot.dtype), robot], dim=1))


class CodePosterior(nn.Module):
    """Q(z | inputs): a diagonal Gaussian whose mean is an MLP of the inputs (tanh, in z's range) and whose
    standard deviation is learned, state-independent and floored."""

    def __init__(self, in_dim: int, hidden: int, latent_dim: int, min_std: float):
        super().__init__()
        self.mean = ConcatMLP(in_dim, (hidden, hidden), latent_dim, nn.ReLU, out_activation=nn.Tanh)
        self.log_std = nn.Parameter(torch.full((latent_dim,), math.log(0.5)))
        self.min_log_std = math.log(min_std)

    def forward(self, *inputs: Tensor) -> Tensor:
        """(B, d) the mean code."""
        return self.mean(*inputs)

    def log_prob(self, z: Tensor, *inputs: Tensor) -> Tensor:
        """(B,) log-density of the codes ``z`` (B, d)."""
        std = self.log_std.clamp(min=self.min_log_std).exp()
        mean = self.mean(*inputs)
        return Normal(mean, std.expand_as(mean), validate_args=False).log_prob(z).sum(-1)


class MaInfoGailModel(CogailModel):
    """Co-GAIL's actor, critic and log-std (no ψ) and the posterior Q over the history and an action part
    of ``config.posterior_action_dim`` (the joint action; none for DIAYN's skill discriminator)."""

    def __init__(self, config: MaInfoGailConfig):
        super().__init__(config)
        in_dim = config.history * config.state_dim + config.posterior_action_dim
        self.posterior = CodePosterior(
            in_dim, config.posterior_hidden, config.latent_dim, config.posterior_min_std
        )
