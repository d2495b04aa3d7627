"""alpha-2's role detector (``cogail_role_detector``); its modeling module loads when it is built."""

from cogail_lerobot.policies.cogail_role_detector.configuration_cogail_role_detector import (
    CogailRoleDetectorConfig,
)

__all__ = ["CogailRoleDetectorConfig"]
