"""MA-GAIL baseline: Co-GAIL's co-policy with ``latent_dim = 0`` (no ψ, so z is an empty tensor)."""

from __future__ import annotations

from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.ma_gail.configuration_ma_gail import MaGailConfig


class MaGailPolicy(CogailPolicy):
    """Co-GAIL's networks without ψ; ``select_action`` in "infer" mode returns the robot half of the mean."""

    config_class = MaGailConfig
    name = "ma_gail"
