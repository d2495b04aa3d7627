"""Pre- and post-processing pipelines of the DIAYN baseline: Co-GAIL's."""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from cogail_lerobot.policies.cogail.processor_cogail import make_cogail_pre_post_processors
from cogail_lerobot.policies.cogail_diayn.configuration_cogail_diayn import CogailDiaynConfig


def make_cogail_diayn_pre_post_processors(
    config: CogailDiaynConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Creates the DIAYN baseline's pipelines, which are Co-GAIL's (``make_cogail_pre_post_processors``)."""
    return make_cogail_pre_post_processors(config, dataset_stats)
