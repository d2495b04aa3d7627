"""MA-InfoGAIL baseline, a two-agent InfoGAIL (``--policy.type=ma_infogail``)."""

from cogail_lerobot.policies.ma_infogail.configuration_ma_infogail import MaInfoGailConfig

__all__ = ["MaInfoGailConfig"]
