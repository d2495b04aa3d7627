"""Configuration of the behaviour-cloning baseline: Co-GAIL's network trained offline only."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from cogail_lerobot.policies.cogail.configuration_cogail import CogailConfig


@PreTrainedConfig.register_subclass("cogail_bc")
@dataclass
class CogailBcConfig(CogailConfig):
    """Configuration class for the BC baseline: Co-GAIL's co-policy fitted by behaviour cloning alone.

    The networks are Co-GAIL's (z ~ U(-1, 1) during training, as in Co-GAIL's BC warm start), but nothing
    is adversarial, so ``lerobot-train`` optimises the whole objective and the GAIL trainer is not needed.
    L_a is off by default (``lambda_a = 0``), so the objective is the plain MSE of the policy mean.
    """

    lambda_z: float = 0.0
    lambda_a: float = 0.0

    @property
    def uses_gail(self) -> bool:
        return False
