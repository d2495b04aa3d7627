"""The project's LeRobot policy types: ``cogail``, ``cogail_alpha1``, baselines ``ma_gail``, ``cogail_bc``,
``ma_infogail`` and ``cogail_diayn``, and alpha-2's ``cogail_role_detector`` and ``cogail_role_switch``.

Importing this package registers their configs with LeRobot (the modeling and processor modules load
when a policy is asked for) and the processor step that carries the dataset's label columns through
their pipelines (``labels``), which LeRobot must know before it loads a saved pipeline.
"""

from cogail_lerobot.policies import labels  # noqa: F401  (registers the label-columns step)
from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION, CogailConfig
from cogail_lerobot.policies.cogail_alpha1.configuration_cogail_alpha1 import CogailAlpha1Config
from cogail_lerobot.policies.cogail_bc.configuration_cogail_bc import CogailBcConfig
from cogail_lerobot.policies.cogail_diayn.configuration_cogail_diayn import CogailDiaynConfig
from cogail_lerobot.policies.cogail_role_detector.configuration_cogail_role_detector import (
    CogailRoleDetectorConfig,
)
from cogail_lerobot.policies.cogail_role_switch.configuration_cogail_role_switch import CogailRoleSwitchConfig
from cogail_lerobot.policies.ma_gail.configuration_ma_gail import MaGailConfig
from cogail_lerobot.policies.ma_infogail.configuration_ma_infogail import MaInfoGailConfig

__all__ = [
    "OBS_HUMAN_ACTION",
    "CogailAlpha1Config",
    "CogailBcConfig",
    "CogailConfig",
    "CogailDiaynConfig",
    "CogailRoleDetectorConfig",
    "CogailRoleSwitchConfig",
    "MaGailConfig",
    "MaInfoGailConfig",
]
