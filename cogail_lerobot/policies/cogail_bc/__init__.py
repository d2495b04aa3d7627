"""Behaviour-cloning baseline on Co-GAIL's network (``--policy.type=cogail_bc``)."""

from cogail_lerobot.policies.cogail_bc.configuration_cogail_bc import CogailBcConfig

__all__ = ["CogailBcConfig"]
