"""Episode beginnings as padded sequences: what the role detector trains and is evaluated on.

A split is read once, column-wise, and scattered into (E, T, ·) arrays, episode e's frame t at [e, t];
every minibatch afterwards is an index into those tensors.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor

from cogail_lerobot.data.schema import ROLE_LABEL
from cogail_lerobot.policies.cogail_role_detector.modeling_cogail_role_detector import ACTION_IS_PAD


@dataclass
class RoleSequences:
    """The first steps of E episodes, zero-padded after each episode's end."""

    actions: Tensor
    """(E, T, A) joint actions."""
    states: Tensor
    """(E, T, S) state frames."""
    lengths: Tensor
    """(E,) real steps of each row (at most T)."""
    roles: Tensor
    """(E,) int64 role label of each episode."""
    episodes: list[int]
    """Dataset episode index of each row."""

    def __len__(self) -> int:
        return self.actions.shape[0]

    @property
    def pad(self) -> Tensor:
        """(E, T) True after an episode's end."""
        steps = torch.arange(self.actions.shape[1], device=self.lengths.device)
        return steps[None] >= self.lengths[:, None]

    def batch(self, index: Tensor | slice = slice(None)) -> dict[str, Tensor]:
        """The rows at ``index`` as the detector's ``forward`` batch."""
        return {
            ACTION: self.actions[index],
            OBS_STATE: self.states[index],
            ROLE_LABEL: self.roles[index],
            ACTION_IS_PAD: self.pad[index],
        }

    def to(self, device: torch.device | str) -> RoleSequences:
        return RoleSequences(
            self.actions.to(device),
            self.states.to(device),
            self.lengths.to(device),
            self.roles.to(device),
            self.episodes,
        )


def load_role_sequences(dataset: LeRobotDataset, episodes: Sequence[int], max_steps: int) -> RoleSequences:
    """The first ``max_steps`` steps of each of ``episodes`` (in that order) with its role label."""
    episodes = [int(e) for e in episodes]
    if not episodes:
        raise ValueError(f"No episodes given to read from dataset {dataset.repo_id!r}.")
    if ROLE_LABEL not in dataset.meta.features:
        raise ValueError(
            f"Dataset {dataset.repo_id!r} at {dataset.root} has no `{ROLE_LABEL}` feature, which the role "
            "detector learns from. Build a role-labelled dataset, e.g. `cogail dataset build fetch_quest` or "
            "`cogail dataset build handover`."
        )
    keys = [OBS_STATE, ACTION, ROLE_LABEL, "episode_index", "frame_index"]
    columns = dataset.hf_dataset.with_format("numpy", columns=keys)[:]
    owner, frame = columns["episode_index"], columns["frame_index"]
    row_of = np.full(max(int(owner.max()), max(episodes)) + 1, -1)
    row_of[episodes] = np.arange(len(episodes))
    row = row_of[owner]
    keep = (row >= 0) & (frame < max_steps)
    lengths = np.bincount(row[keep], minlength=len(episodes))
    if (lengths == 0).any():
        absent = [episodes[i] for i in np.flatnonzero(lengths == 0)]
        raise ValueError(f"Dataset {dataset.repo_id!r} has no frames for episodes {absent[:10]}.")

    labels = columns[ROLE_LABEL].reshape(-1)
    roles = np.zeros(len(episodes), dtype=np.int64)
    roles[row[keep & (frame == 0)]] = labels[keep & (frame == 0)]
    mixed = np.flatnonzero(labels[keep] != roles[row[keep]])
    if mixed.size:
        bad = sorted({episodes[r] for r in row[keep][mixed]})
        raise ValueError(
            f"Episodes {bad[:10]} of dataset {dataset.repo_id!r} change `{ROLE_LABEL}` within the episode; "
            "the role detector expects one role per episode."
        )

    horizon = int(lengths.max())
    target = (row[keep], frame[keep])

    def padded(values: np.ndarray) -> Tensor:
        out = np.zeros((len(episodes), horizon, values.shape[1]), dtype=np.float32)
        out[target] = values[keep]
        return torch.from_numpy(out)

    return RoleSequences(
        actions=padded(columns[ACTION]),
        states=padded(columns[OBS_STATE]),
        lengths=torch.from_numpy(lengths),
        roles=torch.from_numpy(roles),
        episodes=episodes,
    )
