"""alpha-1, Co-GAIL with a strategy classifier (``--policy.type=cogail_alpha1``)."""

from cogail_lerobot.policies.cogail_alpha1.configuration_cogail_alpha1 import CogailAlpha1Config

__all__ = ["CogailAlpha1Config"]
