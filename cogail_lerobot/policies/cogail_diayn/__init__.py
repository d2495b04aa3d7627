"""Co-GAIL with a DIAYN-style skill discriminator (``--policy.type=cogail_diayn``)."""

from cogail_lerobot.policies.cogail_diayn.configuration_cogail_diayn import CogailDiaynConfig

__all__ = ["CogailDiaynConfig"]
