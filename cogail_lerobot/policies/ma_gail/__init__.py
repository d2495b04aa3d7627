"""MA-GAIL baseline, Co-GAIL without a strategy code (``--policy.type=ma_gail``)."""

from cogail_lerobot.policies.ma_gail.configuration_ma_gail import MaGailConfig

__all__ = ["MaGailConfig"]
