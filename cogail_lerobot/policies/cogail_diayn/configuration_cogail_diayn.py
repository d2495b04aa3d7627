"""Configuration of the DIAYN baseline: the co-policy's code is a skill that a discriminator must tell
from the states alone (Eysenbach et al., 2018), its log-probability a reward bonus beside GAIL's."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from cogail_lerobot.policies.ma_infogail.configuration_ma_infogail import MaInfoGailConfig


@PreTrainedConfig.register_subclass("cogail_diayn")
@dataclass
class CogailDiaynConfig(MaInfoGailConfig):
    """Configuration class for the DIAYN baseline (``cogail_diayn``).

    MA-InfoGAIL's posterior reading states only: the skill discriminator q(z | history), a diagonal
    Gaussian over the continuous code, reads the K-frame state history and no action. Each rollout
    sample's reward gains λ·(log q(z | history) − log p(z)), DIAYN's intrinsic reward with the uniform
    prior p on [-1, 1]^d, and q is fitted to the rollouts' codes. With a partner (``z_mode="infer"``) the
    robot acts for q's mean code of the recent states, the history the policy reads anyway. The fields
    are MA-InfoGAIL's (``posterior_*`` configure the skill discriminator).
    """

    @property
    def posterior_action_dim(self) -> int:
        """The skill discriminator reads no action."""
        return 0
