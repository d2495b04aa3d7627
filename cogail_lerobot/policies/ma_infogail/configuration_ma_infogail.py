"""Configuration of the MA-InfoGAIL baseline: Co-GAIL's co-policy whose code is recovered by a posterior
network from the joint state-action (Li et al., 2017), instead of by ψ from the human's action."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from cogail_lerobot.policies.cogail.configuration_cogail import CogailConfig


@PreTrainedConfig.register_subclass("ma_infogail")
@dataclass
class MaInfoGailConfig(CogailConfig):
    """Configuration class for MA-InfoGAIL, a two-agent InfoGAIL.

    A posterior network Q(z | history, joint action), a diagonal Gaussian, recovers the episode's code z
    from the joint state-action of the rollouts. Its log-likelihood enters the reward (InfoGAIL's
    surrogate reward, ``lambda_info``), and Q is fitted to the rollouts by maximising it
    (``lambda_posterior``). There is no ψ, so no L_z and no L_a, and the warm start clones with random z.
    Every other field is Co-GAIL's (see ``CogailConfig``).

    With a partner (``z_mode="infer"``) the robot cannot see the joint action of the current step, which
    includes its own move; it asks Q about the last complete step instead: the history before the last
    move and the joint move then played (the partner's and its own). The first step of an episode, with
    no step behind it, gets z = 0, the centre of the prior.

    Args:
        posterior_hidden: Width of Q's two hidden ReLU layers; its mean is tanh-squashed into z's range.
        posterior_min_std: Floor of Q's state-independent standard deviation, which keeps the
            log-likelihood bounded once the codes are told apart perfectly.
        lambda_info: Weight of λ·(log Q(z | ·) − log p(z)) added to the discriminator's score of every
            rollout sample before the return scaling; p is z's uniform prior on [-1, 1]^d, so the bonus is
            the sample's estimate of the mutual-information bound InfoGAIL maximises.
        lambda_posterior: Weight of Q's negative log-likelihood of the rollout codes in the PPO loss.
    """

    posterior_hidden: int = 64
    posterior_min_std: float = 0.05
    lambda_info: float = 1.0
    lambda_posterior: float = 1.0
    lambda_z: float = 0.0
    lambda_a: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.latent_dim < 1:
            raise ValueError(
                f"{self.type} recovers a latent code, so `latent_dim` must be >= 1, got {self.latent_dim}; "
                "use --policy.type=ma_gail for the baseline without one."
            )
        psi_terms = {"lambda_z": self.lambda_z, "lambda_a": self.lambda_a, "lambda_bc": self.lambda_bc}
        if any(psi_terms.values()) or self.bc_code != "prior":
            raise ValueError(
                f"{self.type} has no ψ, so L_z, L_a and the cloning with ψ's codes do not exist: set "
                f"lambda_z, lambda_a and lambda_bc to 0 and bc_code to 'prior' (got {psi_terms}, "
                f"bc_code={self.bc_code!r})."
            )
        if self.posterior_hidden < 1 or self.posterior_min_std <= 0:
            raise ValueError(
                f"`posterior_hidden` and `posterior_min_std` must be positive, got {self.posterior_hidden} "
                f"and {self.posterior_min_std}."
            )
        if self.lambda_info < 0 or self.lambda_posterior <= 0:
            raise ValueError(
                f"`lambda_info` must be >= 0 (0 drops the code bonus) and `lambda_posterior` > 0 (the "
                f"posterior must be fitted for the bonus to mean anything); got {self.lambda_info} and "
                f"{self.lambda_posterior}."
            )

    @property
    def has_psi(self) -> bool:
        return False

    @property
    def posterior_action_dim(self) -> int:
        """Size of the action part of Q's input: the joint action."""
        return self.action_dim
