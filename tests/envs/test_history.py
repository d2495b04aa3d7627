"""The one history window, K frames up to the current one, zero before the episode start: of recorded
episodes, and rolled along online by the simulators' history."""

from __future__ import annotations

import numpy as np

from cogail_lerobot.envs.history import StateHistory, history_windows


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


def test_the_simulators_rolling_history_is_the_recorded_episodes_window_at_every_step():
    rng = np.random.default_rng(1)
    lengths = [(3, 6), (7, 2)]  # two envs, each plays two episodes back to back
    frames = {e: [rng.normal(size=(n, 2)).astype(np.float32) for n in ls] for e, ls in enumerate(lengths)}
    streams = {e: np.concatenate(f) for e, f in frames.items()}
    index = {e: np.concatenate([np.arange(n) for n in ls]) for e, ls in enumerate(lengths)}
    expected = {e: history_windows(streams[e], 4, index[e])[0].reshape(9, 8) for e in frames}
    history = StateHistory(2, history=4, state_dim=2)
    history.reset(np.stack([streams[0][0], streams[1][0]]))
    for t in range(1, 9):
        history.push(
            np.stack([streams[0][t], streams[1][t]]), new_episode=np.array([index[0][t], index[1][t]]) == 0
        )
        np.testing.assert_array_equal(history.buffer, np.stack([expected[0][t], expected[1][t]]))
        if t == 4:  # a resume from the saved windows goes on with the same windows
            restored = StateHistory(2, history=4, state_dim=2)
            restored.restore(history.buffer.copy())
            history = restored


def test_torch_tensors_get_the_windows_numpy_arrays_get():
    import torch

    states = torch.arange(12, dtype=torch.float32).reshape(6, 2)
    windows, _ = history_windows(states, 3)
    assert windows.dtype == torch.float32
    np.testing.assert_array_equal(windows.numpy(), history_windows(states.numpy(), 3)[0])
