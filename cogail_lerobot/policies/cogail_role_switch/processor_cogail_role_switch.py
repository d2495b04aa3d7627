"""Pre- and post-processing pipelines of the role-switching robot: LeRobot's defaults, identity by default."""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from cogail_lerobot.policies.cogail_role_switch.configuration_cogail_role_switch import CogailRoleSwitchConfig
from cogail_lerobot.policies.labels import with_label_columns


def make_cogail_role_switch_pre_post_processors(
    config: CogailRoleSwitchConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Creates the role switch's pipelines: batch, device and (identity) normalisation.

    The parts read raw states and actions, as the role policies were trained on them, and the detector
    standardises its own inputs with the statistics saved in its checkpoint. The label columns pass
    through as in the role policies' pipelines.
    """
    return with_label_columns(
        *make_default_pre_post_processors(config, dataset_stats, normalizer_device=config.device)
    )
