"""ψ's strategy codes of demonstration frames, the input of the separability metrics and of Fig. 2 / Fig. 6.

At each frame ψ reads what it reads during training and replay: the K-frame history ending at that frame
(zero-padded before the episode start) and the human's recorded action of that frame. The latent
baselines' recognition nets read what theirs read in training: MA-InfoGAIL's posterior the history and
the recorded joint action, DIAYN's skill discriminator the history alone. The rerun view
(``cogail viz latent``) and the evaluation protocols share these functions, so a plot and a number
always come from the same codes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.schema import STRATEGY_LABEL
from cogail_lerobot.envs.history import history_windows
from cogail_lerobot.policies.cogail.modeling_cogail import OBS_STATE_IS_PAD, CogailPolicy


class Frames(Protocol):
    """What ψ's codes are computed from: one episode's states and joint actions."""

    states: np.ndarray
    """(T, S) float32 states."""
    actions: np.ndarray
    """(T, A) float32 joint actions, human half first."""

    def __len__(self) -> int: ...


@dataclass
class DemoFrames:
    """One demonstration's frames with its strategy label."""

    index: int
    states: np.ndarray
    actions: np.ndarray
    strategy: int

    def __len__(self) -> int:
        return len(self.states)


@torch.no_grad()
def psi_codes(policy: CogailPolicy, episodes: Sequence[Frames]) -> list[np.ndarray]:
    """(T_e, d) ψ codes of every frame of each episode, all frames in one batch (a latent baseline's own
    recognition instead where it has no ψ: ``CogailPolicy.frame_codes``)."""
    config = policy.config
    was_training = policy.training
    policy.eval()
    windows, pads = zip(*(history_windows(e.states, config.history) for e in episodes), strict=True)
    device = policy.model.log_std.device
    batch = {
        OBS_STATE: torch.from_numpy(np.concatenate(windows)).to(device),
        OBS_STATE_IS_PAD: torch.from_numpy(np.concatenate(pads)).to(device),
    }
    obs = policy.history_from_batch(batch)
    joint = torch.from_numpy(np.concatenate([e.actions for e in episodes])).to(device)
    codes = policy.frame_codes(obs, joint).cpu().numpy()
    policy.train(was_training)
    return np.split(codes, np.cumsum([len(e) for e in episodes])[:-1])


def load_demo_frames(dataset: LeRobotDataset, episodes: Sequence[int]) -> list[DemoFrames]:
    """The states, actions and strategy label of each of ``episodes``, in that order (one column read)."""
    if STRATEGY_LABEL not in dataset.features:
        raise ValueError(
            f"Dataset {dataset.repo_id!r} has no `{STRATEGY_LABEL}` column, so ψ's codes cannot be scored "
            "against strategies; build a labelled dataset with `cogail dataset build <recipe>`."
        )
    keys = [OBS_STATE, ACTION, STRATEGY_LABEL, "episode_index"]
    columns = dataset.hf_dataset.with_format("numpy", columns=keys)[:]
    owner = columns["episode_index"]
    demos = []
    for episode in episodes:
        rows = np.flatnonzero(owner == episode)
        if rows.size == 0:
            raise ValueError(f"Dataset {dataset.repo_id!r} has no episode {episode}.")
        demos.append(
            DemoFrames(
                index=int(episode),
                states=columns[OBS_STATE][rows].astype(np.float32),
                actions=columns[ACTION][rows].astype(np.float32),
                strategy=int(columns[STRATEGY_LABEL][rows[0]].reshape(-1)[0]),
            )
        )
    return demos


def demo_codes(policy: CogailPolicy, demos: Sequence[DemoFrames]) -> tuple[np.ndarray, np.ndarray]:
    """(M, d) codes of every frame of ``demos`` and the (M,) strategy label of each frame."""
    codes = psi_codes(policy, demos)
    labels = np.concatenate([np.full(len(d), d.strategy, dtype=np.int64) for d in demos])
    return np.concatenate(codes), labels
