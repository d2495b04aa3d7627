"""Co-GAIL co-policy (``--policy.type=cogail``); modeling and processors load when the policy is built."""

from cogail_lerobot.policies.cogail.configuration_cogail import CogailConfig

__all__ = ["CogailConfig"]
