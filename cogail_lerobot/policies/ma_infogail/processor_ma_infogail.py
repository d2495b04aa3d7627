"""Pre- and post-processing pipelines of the MA-InfoGAIL baseline: Co-GAIL's."""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from cogail_lerobot.policies.cogail.processor_cogail import make_cogail_pre_post_processors
from cogail_lerobot.policies.ma_infogail.configuration_ma_infogail import MaInfoGailConfig


def make_ma_infogail_pre_post_processors(
    config: MaInfoGailConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Creates MA-InfoGAIL's pipelines, which are Co-GAIL's (see ``make_cogail_pre_post_processors``)."""
    return make_cogail_pre_post_processors(config, dataset_stats)
