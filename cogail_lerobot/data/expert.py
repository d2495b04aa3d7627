"""Expert samples for the trainer: the dataset's episodes as (history, joint action, label) tensors.

The whole split fits in memory (the default dataset is ~25k frames), so it is read once, column-wise,
and every minibatch afterwards is an index into tensors. Histories are built the way LeRobot's delta
indices plus the policy's ``history_from_batch`` build them (``envs.history``): the K frames up to
and including the current one, frames before the episode start zeroed, oldest first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor

from cogail_lerobot.data.schema import STRATEGY_LABEL
from cogail_lerobot.envs.history import history_windows
from cogail_lerobot.envs.simulators import TRAINING_ENVS, TrainingEnv


@dataclass
class ExpertData:
    """M expert samples; ``labels`` is None when the policy reads no labels."""

    obs: Tensor
    """(M, K*S) flattened histories."""
    actions: Tensor
    """(M, A) joint actions, human half first."""
    labels: Tensor | None
    """(M,) int64 strategy labels."""

    def __len__(self) -> int:
        return self.obs.shape[0]

    def __getitem__(self, index) -> ExpertData:
        """The samples at ``index`` (any tensor index: a batch of indices, a (count, size) grid, ...)."""
        take = take_rows if isinstance(index, Tensor) and index.dtype == torch.int64 else Tensor.__getitem__
        labels = None if self.labels is None else take(self.labels, index)
        return ExpertData(take(self.obs, index), take(self.actions, index), labels)

    def to(self, device: torch.device) -> ExpertData:
        labels = None if self.labels is None else self.labels.to(device)
        return ExpertData(self.obs.to(device), self.actions.to(device), labels)


def take_rows(values: Tensor, index: Tensor) -> Tensor:
    """``values[index]`` for an int64 ``index`` of any shape: rows of ``values`` gathered by
    ``index_select``, about three times as fast on the CPU as the indexing operator."""
    return values.index_select(0, index.reshape(-1)).view(*index.shape, *values.shape[1:])


def check_dataset_features(
    dataset: LeRobotDataset, needs_labels: bool, policy_type: str, recipe: str, env: TrainingEnv
) -> None:
    """Stop before training when the dataset cannot feed this policy in this environment.

    ``recipe`` names the recipe that builds a suitable dataset, for the error messages.
    """
    features = dataset.meta.features
    where = f"Dataset {dataset.repo_id!r} at {dataset.root}"
    fix = (
        f"Build a suitable one with `cogail dataset build {recipe}` (recipe datasets_cfg/{recipe}.yaml), "
        f"or, for another env's dataset, name that env (--env.type={' | '.join(TRAINING_ENVS)})."
    )
    expected = {OBS_STATE: (env.state_dim,), ACTION: (env.action_dim,)}
    for key, shape in expected.items():
        if key not in features:
            raise ValueError(f"{where} has no `{key}` feature, which {policy_type} needs. {fix}")
        if tuple(features[key]["shape"]) != shape:
            raise ValueError(
                f"{where} has `{key}` of shape {tuple(features[key]['shape'])}, but the {env.name} "
                f"simulator the trainer runs uses {shape}. {fix}"
            )
    if needs_labels and STRATEGY_LABEL not in features:
        raise ValueError(
            f"{where} has no `{STRATEGY_LABEL}` feature, which {policy_type}'s strategy classifier trains "
            f"on. {fix}"
        )


def load_expert_data(
    dataset: LeRobotDataset, episodes: list[int], history: int, with_labels: bool
) -> ExpertData:
    """The samples of ``episodes`` with their ``history``-frame histories."""
    keys = [OBS_STATE, ACTION, "episode_index", "frame_index"] + ([STRATEGY_LABEL] if with_labels else [])
    columns = dataset.hf_dataset.with_format("numpy", columns=keys)[:]
    rows = np.flatnonzero(np.isin(columns["episode_index"], episodes))
    if rows.size == 0:
        raise ValueError(f"Dataset {dataset.repo_id!r} has no frames in episodes {episodes[:10]}.")
    obs, _ = history_windows(columns[OBS_STATE].astype(np.float32), history, columns["frame_index"], rows)
    labels = None
    if with_labels:
        labels = torch.from_numpy(columns[STRATEGY_LABEL][rows].reshape(-1).astype(np.int64))
    return ExpertData(
        obs=torch.from_numpy(obs.reshape(rows.size, -1).astype(np.float32)),
        actions=torch.from_numpy(columns[ACTION][rows].astype(np.float32)),
        labels=labels,
    )
