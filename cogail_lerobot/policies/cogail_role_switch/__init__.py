"""alpha-2's role-switching robot (``cogail_role_switch``); modeling and processors load when it is built."""

from cogail_lerobot.policies.cogail_role_switch.configuration_cogail_role_switch import CogailRoleSwitchConfig

__all__ = ["CogailRoleSwitchConfig"]
