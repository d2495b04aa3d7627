"""The one offline history window: K frames up to the current one, zero before the episode start."""

from __future__ import annotations

import numpy as np

from cogail_lerobot.data.history import history_windows


def test_windows_of_concatenated_episodes_are_each_episodes_own():
    rng = np.random.default_rng(0)
    episodes = [rng.normal(size=(length, 3)).astype(np.float32) for length in (5, 2, 7)]
    states = np.concatenate(episodes)
    frame_index = np.concatenate([np.arange(len(e)) for e in episodes])
    windows, pad = history_windows(states, 4, frame_index)
    alone = [history_windows(e, 4) for e in episodes]
    np.testing.assert_array_equal(windows, np.concatenate([w for w, _ in alone]))
    np.testing.assert_array_equal(pad, np.concatenate([p for _, p in alone]))
    assert (windows[pad] == 0).all() and windows.dtype == np.float32


def test_rows_pick_the_windows_of_some_frames_only():
    states = np.arange(1, 21, dtype=np.float32).reshape(10, 2)
    frame_index = np.array([0, 1, 2, 3, 4, 0, 1, 2, 3, 4])
    windows, pad = history_windows(states, 3, frame_index, rows=np.array([1, 5, 9]))
    np.testing.assert_array_equal(windows[0], [[0, 0], [1, 2], [3, 4]])
    np.testing.assert_array_equal(windows[1], [[0, 0], [0, 0], [11, 12]])  # not the previous episode's
    np.testing.assert_array_equal(windows[2], states[7:10])
    np.testing.assert_array_equal(pad, [[True, False, False], [True, True, False], [False, False, False]])
