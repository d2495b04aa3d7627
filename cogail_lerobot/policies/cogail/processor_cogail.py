"""Pre- and post-processing pipelines of the Co-GAIL policy types."""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from cogail_lerobot.policies.cogail.configuration_cogail import CogailConfig
from cogail_lerobot.policies.labels import with_label_columns


def make_cogail_pre_post_processors(
    config: CogailConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Creates the pre- and post-processing pipelines of a Co-GAIL policy.

    Pre-processing renames (identity by default), adds a batch dimension to single observations, moves
    tensors to ``config.device`` and normalises with ``config.normalization_mapping`` (identity by default:
    the states are already scaled). The label columns ``strategy_label`` / ``role_label`` pass through as
    complementary data (a last step, see ``cogail_lerobot.policies.labels``), so ``forward`` receives them
    while no network reads them. Post-processing unnormalises the action and moves it to the CPU.
    """
    return with_label_columns(
        *make_default_pre_post_processors(config, dataset_stats, normalizer_device=config.device)
    )
