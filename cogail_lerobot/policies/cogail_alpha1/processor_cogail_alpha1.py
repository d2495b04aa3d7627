"""Pre- and post-processing pipelines of alpha-1: Co-GAIL's (labels pass through as complementary data)."""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from cogail_lerobot.policies.cogail.processor_cogail import make_cogail_pre_post_processors
from cogail_lerobot.policies.cogail_alpha1.configuration_cogail_alpha1 import CogailAlpha1Config


def make_cogail_alpha1_pre_post_processors(
    config: CogailAlpha1Config,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Creates alpha-1's pipelines, which are Co-GAIL's (see ``make_cogail_pre_post_processors``)."""
    return make_cogail_pre_post_processors(config, dataset_stats)
