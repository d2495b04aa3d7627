"""The K-frame state history the policies read: one definition for every reader of it.

A policy reads the K frames up to and including the current one, oldest first, with the frames that
lie before the episode start zeroed: what LeRobot's delta indices (``observation_delta_indices``) give a
policy's ``history_from_batch``. ``history_windows`` builds those windows, from recorded episodes (the
trainer's expert samples, ψ's codes of demonstrations) and from the last K frames the policy's own
history keeps in ``select_action``, in numpy or torch alike. The batched simulators' ``StateHistory``
rolls the same windows along one frame a step (tested against ``history_windows``).
"""

from __future__ import annotations

import numpy as np


def history_windows[Array](
    states: Array,
    history: int,
    frame_index: Array | None = None,
    rows: Array | None = None,
) -> tuple[Array, Array]:
    """(N, K, S) windows of ``history`` frames ending at each of ``rows`` of ``states``, oldest first,
    and the (N, K) mask of the frames before the episode start (zeroed in the windows); numpy arrays or
    torch tensors alike.

    ``states``: (T, S) frames, the frames of an episode consecutive and in order. ``frame_index``: (T,)
    each frame's index in its episode (default ``0..T-1``: one episode). ``rows``: the frames whose
    windows are wanted (default all).
    """
    arange = np.arange if isinstance(states, np.ndarray) else _torch_arange(states)
    frame_index = arange(len(states)) if frame_index is None else frame_index
    rows = arange(len(states)) if rows is None else rows
    # Frame j of a window lies `history-1-j` frames back; it exists only that far into the episode.
    back = arange(history - 1, -1, -1)
    pad = back[None, :] > frame_index[rows][:, None]
    windows = states[(rows[:, None] - back).clip(min=0)]
    windows[pad] = 0
    return windows, pad


def _torch_arange(like):
    import torch

    return lambda *bounds: torch.arange(*bounds, device=like.device)


class StateHistory:
    """The K-frame histories of N batched episodes, newest frame last: (N, K*S), zero before each
    episode's start. Each frame shifts the windows by one frame in place, a restarted episode's older
    frames zeroed: at every step of a rollout, about a tenth of building them anew."""

    def __init__(self, num_envs: int, history: int, state_dim: int):
        self.state_dim, self.history = state_dim, history
        self.buffer = np.zeros((num_envs, history * state_dim), dtype=np.float32)
        """(N, K*S) the windows (a live buffer, rewritten in place at every frame: copy to keep)."""

    def reset(self, states: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Start the history of all episodes (or the masked ones) from their first state."""
        rows = slice(None) if mask is None else mask
        self.buffer[rows] = 0
        self.buffer[rows, -self.state_dim :] = states[rows]
        return self.buffer

    def push(self, states: np.ndarray, new_episode: np.ndarray | None = None) -> np.ndarray:
        """Append one frame; rows where ``new_episode`` is True restart from ``states``."""
        d = self.state_dim
        self.buffer[:, :-d] = self.buffer[:, d:]
        self.buffer[:, -d:] = states
        if new_episode is not None:
            self.buffer[new_episode, :-d] = 0
        return self.buffer

    def restore(self, buffer: np.ndarray) -> None:
        """Continue from windows saved off ``buffer``; their zeros before an episode start roll on as
        frames, which gives the same windows from here on."""
        self.buffer[...] = buffer
