"""Behaviour-cloning baseline: Co-GAIL's co-policy, trained only by its offline loss."""

from __future__ import annotations

from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_bc.configuration_cogail_bc import CogailBcConfig


class CogailBcPolicy(CogailPolicy):
    """Co-GAIL's networks; ``forward`` is its whole training objective."""

    config_class = CogailBcConfig
    name = "cogail_bc"
