"""alpha-2's role detector (the paper's §III-D): which role the human plays, from the start of the episode.

A GRU or LSTM reads the human's action (and optionally the state) one step at a time; a linear head turns
its hidden state into role logits after every step. Inputs are standardised inside the model with the
dataset's statistics, which are saved with the weights: the detector runs inside the role-switching
robot on raw simulator data, where no processor pipeline normalises anything.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from cogail_lerobot.data.schema import ROLE_LABEL
from cogail_lerobot.lerobot_compat import NamedWeightFileErrors
from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION
from cogail_lerobot.policies.cogail_role_detector.configuration_cogail_role_detector import (
    CogailRoleDetectorConfig,
)

ACTION_IS_PAD = ACTION + "_is_pad"
STD_FLOOR = 1e-2
"""Smallest standard deviation an input is divided by: a column (nearly) constant in the data would
otherwise turn any small deviation seen online into a huge input."""


class CogailRoleDetectorPolicy(NamedWeightFileErrors, PreTrainedPolicy):
    """Role detector: per-step role probabilities from the episode so far.

    It is a ``PreTrainedPolicy`` although it never acts, because that is what LeRobot saves, loads,
    pushes and builds by type: ``save_pretrained`` / ``from_pretrained`` (config.json + model.safetensors,
    the input statistics included), ``make_policy(config, ds_meta=...)`` for features and statistics, and
    the plugin registry. ``select_action`` keeps LeRobot's online contract (one call per step, ``reset()``
    per episode) and returns the role probabilities (B, n_roles) after this step instead of an action.
    ``forward`` is the training loss on whole sequences.
    """

    config_class = CogailRoleDetectorConfig
    name = "cogail_role_detector"

    def __init__(
        self,
        config: CogailRoleDetectorConfig,
        dataset_stats: Mapping[str, Mapping[str, np.ndarray | Tensor]] | None = None,
        **kwargs,
    ):
        """
        Args:
            config: Detector configuration; its input/output features must be set (``make_policy`` does it).
            dataset_stats: ``{feature: {"mean", "std"}}`` of the training dataset (``make_policy`` passes
                ``dataset.meta.stats``); without them the detector must be loaded from a checkpoint.
            kwargs: ``dataset_meta`` and the like as passed by ``make_policy``; unused.
        """
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = RoleDetectorModel(config)
        if dataset_stats is not None:
            self.model.set_input_stats(*_input_stats(config, dataset_stats))
        self.reset()

    def get_optim_params(self) -> Iterator[nn.Parameter]:
        return self.parameters()

    def reset(self) -> None:
        """Start a new episode: forget the steps read so far."""
        self._hidden: Tensor | tuple[Tensor, Tensor] | None = None
        self._probabilities: Tensor | None = None
        self._steps = 0

    def inputs(self, human_actions: Tensor, states: Tensor | None) -> Tensor:
        """The (..., input_dim) network input from human actions (..., A_H) and states (..., S)."""
        if not self.config.use_state:
            return human_actions
        if states is None:
            raise ValueError(f"This detector has use_state=True and needs `{OBS_STATE}` at every step.")
        return torch.cat([human_actions, states.to(human_actions.dtype)], dim=-1)

    def sequence_logits(self, human_actions: Tensor, states: Tensor | None = None) -> Tensor:
        """(B, T, n_roles) logits after each step of (B, T, A_H) human actions and (B, T, S) states."""
        return self.model(self.inputs(human_actions, states))[0]

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Cross-entropy of the logits after every real step against the episode's role.

        ``batch``: ``action`` (B, T, A) joint actions from the episode start (the human half is read),
        ``observation.state`` (B, T, S), ``role_label`` (B,) or (B, 1), and ``action_is_pad`` (B, T) marking
        the padding after shorter episodes. Every prefix length is trained, since the robot asks after
        every step.
        """
        actions = batch[ACTION]
        if actions.ndim != 3 or actions.shape[-1] != self.config.action_dim:
            raise ValueError(
                f"forward() needs batch['{ACTION}'] of shape (B, T, {self.config.action_dim}) (sequences "
                f"from the episode start), got {tuple(actions.shape)}."
            )
        logits = self.sequence_logits(actions[..., : self.config.human_action_dim], batch.get(OBS_STATE))
        roles = batch[ROLE_LABEL].reshape(-1).long()
        valid = ~batch[ACTION_IS_PAD].to(torch.bool)
        targets = roles[:, None].expand_as(valid)
        losses = F.cross_entropy(logits.flatten(0, 1), targets.flatten(), reduction="none").view_as(valid)
        loss = (losses * valid).sum() / valid.sum()
        correct = (logits.argmax(-1) == targets) & valid
        return loss, {"loss": loss.item(), "accuracy": (correct.sum() / valid.sum()).item()}

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """Read one step and return the role probabilities (B, n_roles) after it.

        ``batch``: ``observation.human_action`` (B, A_H), the human's action of this step, and (with
        ``use_state``) ``observation.state`` (B, S). After ``sequence_length`` steps the detector stops
        reading and keeps its answer.
        """
        if self._probabilities is not None and self._steps >= self.config.sequence_length:
            return self._probabilities
        human = batch.get(OBS_HUMAN_ACTION)
        if human is None or human.ndim != 2 or human.shape[1] != self.config.human_action_dim:
            shape = None if human is None else tuple(human.shape)
            raise ValueError(
                f"The role detector reads batch['{OBS_HUMAN_ACTION}'] of shape (B, "
                f"{self.config.human_action_dim}), the human's action of this step; got {shape}."
            )
        if self._probabilities is not None and self._probabilities.shape[0] != human.shape[0]:
            raise ValueError(
                f"The batch size changed from {self._probabilities.shape[0]} to {human.shape[0]} within an "
                "episode; call reset() when the environments reset."
            )
        dtype = self.model.head.weight.dtype
        state = batch.get(OBS_STATE)
        step = self.inputs(human.to(dtype), None if state is None else state.to(dtype))[:, None]
        logits, self._hidden = self.model(step, self._hidden)
        self._steps += 1
        self._probabilities = logits[:, -1].softmax(-1)
        return self._probabilities

    @torch.no_grad()
    def prior(self, batch_size: int) -> Tensor:
        """(batch_size, n_roles) role probabilities before any step has been read."""
        weight = self.model.head.weight
        hidden = weight.new_zeros(batch_size, self.config.hidden_dim)
        return self.model.head(hidden).softmax(-1)

    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        raise NotImplementedError(f"{self.name} returns role probabilities; use select_action.")


class RoleDetectorModel(nn.Module):
    """Standardisation, the recurrent cell and the linear head."""

    def __init__(self, config: CogailRoleDetectorConfig):
        super().__init__()
        rnn = nn.GRU if config.rnn == "gru" else nn.LSTM
        self.rnn = rnn(config.input_dim, config.hidden_dim, batch_first=True)
        self.head = nn.Linear(config.hidden_dim, config.n_roles)
        # Infinite until set, so a detector that never saw its data's statistics cannot run unnoticed.
        self.register_buffer("input_mean", torch.full((config.input_dim,), torch.inf))
        self.register_buffer("input_std", torch.full((config.input_dim,), torch.inf))

    def set_input_stats(self, mean: Tensor, std: Tensor) -> None:
        self.input_mean.copy_(mean)
        self.input_std.copy_(std.clamp_min(STD_FLOOR))

    def forward(
        self, inputs: Tensor, hidden: Tensor | tuple[Tensor, Tensor] | None = None
    ) -> tuple[Tensor, Tensor | tuple[Tensor, Tensor]]:
        """Logits (B, T, n_roles) after each of the (B, T, input_dim) raw inputs, and the final state."""
        if not torch.isfinite(self.input_mean).all():
            raise ValueError(
                "The role detector has no input statistics: build it with make_policy(config, "
                "ds_meta=dataset.meta) or CogailRoleDetectorPolicy(config, dataset_stats=...), or load a "
                "trained one with from_pretrained."
            )
        outputs, hidden = self.rnn((inputs - self.input_mean) / self.input_std, hidden)
        return self.head(outputs), hidden


def _input_stats(
    config: CogailRoleDetectorConfig, stats: Mapping[str, Mapping[str, np.ndarray | Tensor]]
) -> tuple[Tensor, Tensor]:
    """Mean and std of the detector's input columns: the human half of ``action``, then the state."""
    needed = [ACTION] + ([OBS_STATE] if config.use_state else [])
    missing = [key for key in needed if key not in stats or not {"mean", "std"} <= set(stats[key])]
    if missing:
        raise ValueError(
            f"The dataset statistics lack mean/std of {missing}; the role detector standardises its inputs "
            "with them. Recompute the dataset's meta/stats.json (LeRobot writes it when a dataset is "
            "finalised)."
        )

    def column(key: str, name: str, size: int) -> Tensor:
        return torch.as_tensor(np.asarray(stats[key][name], dtype=np.float32).reshape(-1)[:size])

    mean = [column(ACTION, "mean", config.human_action_dim)]
    std = [column(ACTION, "std", config.human_action_dim)]
    if config.use_state:
        mean.append(column(OBS_STATE, "mean", config.state_dim))
        std.append(column(OBS_STATE, "std", config.state_dim))
    return torch.cat(mean), torch.cat(std)
