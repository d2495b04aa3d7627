"""alpha-1 (the paper's §III-C): Co-GAIL whose strategy codes are also trained to predict the strategy label.

A classifier φ reads ψ's code for an expert history and the human's expert action; its cross-entropy
against the demonstration's strategy label is added to the offline objective with weight λ3, so ψ learns
codes that separate the strategies. The labels come from the dataset only: no network reads them.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

from cogail_lerobot.data.schema import STRATEGY_LABEL
from cogail_lerobot.policies.cogail.modeling_cogail import CogailModel, CogailPolicy, ConcatMLP
from cogail_lerobot.policies.cogail_alpha1.configuration_cogail_alpha1 import CogailAlpha1Config
from cogail_lerobot.policies.labels import LABEL_COLUMNS_STEP

LABELLED_DATASET_RECIPE = "cogail dataset build fetch_quest"


class CogailAlpha1Policy(CogailPolicy):
    """Co-GAIL plus the strategy classifier φ (``policy.model.classifier(z) -> logits``)."""

    config_class = CogailAlpha1Config
    name = "cogail_alpha1"

    def __init__(self, config: CogailAlpha1Config, dataset_meta=None, **kwargs):
        """
        Args:
            config: Policy configuration.
            dataset_meta: The training dataset's ``LeRobotDatasetMetadata`` (``make_policy`` passes it);
                checked for strategy labels that fit ``config.n_strategies`` before any training starts.
        """
        if dataset_meta is not None:
            _check_strategy_labels(dataset_meta, config.n_strategies)
        super().__init__(config, **kwargs)

    def _build_model(self) -> CogailAlpha1Model:
        return CogailAlpha1Model(self.config)

    @property
    def _reads_expert_codes(self) -> bool:
        return bool(self.config.lambda_classifier) or super()._reads_expert_codes

    def _code_terms(
        self, codes: Tensor | None, labels: Tensor | None, batch_size: int
    ) -> dict[str, tuple[float, Tensor]]:
        if not self.config.lambda_classifier:
            return {}
        targets = self._strategy_targets(labels, batch_size)
        return {
            "classifier_loss": (
                self.config.lambda_classifier,
                F.cross_entropy(self.model.classifier(codes), targets),
            )
        }

    def _strategy_targets(self, labels: Tensor | None, batch_size: int) -> Tensor:
        if labels is None:
            raise ValueError(
                f"{self.name} trains its strategy classifier on the demonstrations' `{STRATEGY_LABEL}`, but "
                f"the batch has none. Train on a dataset with that feature: the recipe "
                f"`{LABELLED_DATASET_RECIPE}` builds one. A preprocessor keeps the feature only if it ends "
                f"with the `{LABEL_COLUMNS_STEP}` step (policy_preprocessor.json): one saved by an older "
                "cogail_lerobot lacks it; build the processors afresh (make_pre_post_processors(config, "
                "dataset_stats=...)) instead of loading those."
            )
        targets = labels.reshape(-1).long()
        if targets.shape[0] != batch_size:
            raise ValueError(
                f"`{STRATEGY_LABEL}` has shape {tuple(labels.shape)}; expected one label per sample "
                f"({batch_size},) or ({batch_size}, 1)."
            )
        low, high = targets.min().item(), targets.max().item()
        if low < 0 or high >= self.config.n_strategies:
            raise ValueError(
                f"`{STRATEGY_LABEL}` values span [{low}, {high}], outside the classifier's "
                f"0..{self.config.n_strategies - 1}; set `n_strategies` (--policy.n_strategies) to the "
                f"dataset's number of strategies."
            )
        return targets


def _check_strategy_labels(dataset_meta, n_strategies: int) -> None:
    """Fail before training when the dataset lacks strategy labels or has more strategies than φ outputs."""
    if STRATEGY_LABEL not in dataset_meta.features:
        raise ValueError(
            f"cogail_alpha1 trains its strategy classifier on a `{STRATEGY_LABEL}` feature, which dataset "
            f"{dataset_meta.repo_id!r} lacks (its features: {sorted(dataset_meta.features)}). Build a "
            f"labelled dataset with the recipe `{LABELLED_DATASET_RECIPE}`."
        )
    stats = (dataset_meta.stats or {}).get(STRATEGY_LABEL, {})
    highest = int(np.asarray(stats["max"]).max()) if "max" in stats else -1
    if highest >= n_strategies:
        raise ValueError(
            f"Dataset {dataset_meta.repo_id!r} has `{STRATEGY_LABEL}` values up to {highest}, but the "
            f"classifier has n_strategies={n_strategies}; set --policy.n_strategies to the dataset's number "
            f"of strategies."
        )


ANCHOR_RADIUS = 0.7
"""Radius of the anchors' circle: for 4 strategies in 2 dimensions they sit at (±0.49, ±0.49), the centres
of z's four quadrants, well inside ψ's tanh range."""


def strategy_anchors(n_strategies: int, latent_dim: int) -> torch.Tensor:
    """(n_strategies, latent_dim) anchors evenly spaced on a circle in the first two dimensions."""
    angles = 2 * math.pi * (torch.arange(n_strategies) + 0.5) / n_strategies
    anchors = torch.zeros(n_strategies, latent_dim)
    anchors[:, 0], anchors[:, 1] = ANCHOR_RADIUS * angles.cos(), ANCHOR_RADIUS * angles.sin()
    return anchors


class AnchorClassifier(nn.Module):
    """φ without weights: logits -‖z - c_k‖² / temperature for fixed anchors c_k."""

    def __init__(self, anchors: torch.Tensor, temperature: float):
        super().__init__()
        self.register_buffer("anchors", anchors, persistent=False)  # rebuilt from the config
        self.temperature = temperature

    def forward(self, z: Tensor) -> Tensor:
        return -(z.unsqueeze(1) - self.anchors).square().sum(dim=-1) / self.temperature


class CogailAlpha1Model(CogailModel):
    """Co-GAIL's networks plus φ: an MLP latent_dim -> h -> h -> n_strategies (ReLU), or fixed anchors."""

    def __init__(self, config: CogailAlpha1Config):
        super().__init__(config)
        if config.classifier == "anchors":
            anchors = strategy_anchors(config.n_strategies, config.latent_dim)
            self.classifier = AnchorClassifier(anchors, config.anchor_temperature)
        else:
            hidden = (config.classifier_hidden, config.classifier_hidden)
            self.classifier = ConcatMLP(config.latent_dim, hidden, config.n_strategies, nn.ReLU)
