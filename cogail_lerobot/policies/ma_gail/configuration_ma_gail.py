"""Configuration of the MA-GAIL baseline: Co-GAIL's co-policy without a strategy code."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from cogail_lerobot.policies.cogail.configuration_cogail import CogailConfig


@PreTrainedConfig.register_subclass("ma_gail")
@dataclass
class MaGailConfig(CogailConfig):
    """Configuration class for MA-GAIL: one joint-action policy on the state history, no latent code.

    With ``latent_dim = 0`` there is no ψ, so no L_z and no L_a; the offline part of the objective is
    behaviour cloning only, and the GAIL trainer adds the adversarial part. Other fields are Co-GAIL's.
    """

    latent_dim: int = 0
    lambda_z: float = 0.0
    lambda_a: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.latent_dim != 0:
            raise ValueError(
                f"ma_gail has no strategy code, so `latent_dim` must be 0 (got {self.latent_dim}); use "
                f"--policy.type=cogail for a policy with one."
            )
        if self.lambda_z or self.lambda_a:
            raise ValueError(
                f"ma_gail has no strategy code, so L_z and L_a do not exist: set lambda_z and lambda_a to 0 "
                f"(got {self.lambda_z}, {self.lambda_a})."
            )
