"""The K-frame state history of dataset frames, as the policies read it.

A policy reads the K frames up to and including the current one, oldest first, with the frames that
lie before the episode start zeroed: what LeRobot's delta indices (``observation_delta_indices``) give a
policy's ``history_from_batch``, and what the online buffers build step by step. Every offline reader
of histories (the trainer's expert samples, ψ's codes of demonstrations) builds them here.
"""

from __future__ import annotations

import numpy as np


def history_windows(
    states: np.ndarray,
    history: int,
    frame_index: np.ndarray | None = None,
    rows: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(N, K, S) windows of ``history`` frames ending at each of ``rows`` of ``states``, oldest first,
    and the (N, K) mask of the frames before the episode start (zeroed in the windows).

    ``states``: (T, S) frames, the frames of an episode consecutive and in order. ``frame_index``: (T,)
    each frame's index in its episode (default ``0..T-1``: one episode). ``rows``: the frames whose
    windows are wanted (default all).
    """
    frame_index = np.arange(len(states)) if frame_index is None else np.asarray(frame_index)
    rows = np.arange(len(states)) if rows is None else np.asarray(rows)
    # Frame j of a window lies `history-1-j` frames back; it exists only that far into the episode.
    back = np.arange(history - 1, -1, -1)
    pad = back[None, :] > frame_index[rows][:, None]
    windows = states[np.clip(rows[:, None] - back, 0, None)] * ~pad[..., None]
    return windows, pad
