"""Batch mechanics of the simulator: resets, input handling, and the K-frame history."""

from __future__ import annotations

import numpy as np
import pytest

from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.envs.history import StateHistory


def test_step_leaves_the_callers_actions_untouched():
    sim = FetchQuestSim(1)
    actions = np.array([[0.34, -0.5, 2.0, 0.0]], dtype=np.float32)
    before = actions.copy()
    sim.step(actions)
    np.testing.assert_array_equal(actions, before)


def test_episodes_in_a_batch_are_independent():
    sim = FetchQuestSim(3)
    actions = np.zeros((3, 4), dtype=np.float32)
    actions[1] = [0.5, 0.0, 0.0, -0.5]
    states = sim.step(actions).states
    np.testing.assert_array_equal(states[0], states[2])
    assert states[1, 0] == np.float32(0.35) and states[1, 3] == np.float32(0.65)


def test_reset_with_a_mask_resets_only_those_episodes():
    sim = FetchQuestSim(2)
    sim.step(np.full((2, 4), 0.5, dtype=np.float32))
    moved = sim.states()[1].copy()
    states = sim.reset(np.array([True, False]))
    np.testing.assert_array_equal(states[0], FetchQuestSim(1).states()[0])
    np.testing.assert_array_equal(states[1], moved)
    assert sim.steps.tolist() == [0, 1]


def test_num_envs_must_be_positive():
    with pytest.raises(ValueError, match="num_envs"):
        FetchQuestSim(0)


def test_history_is_zero_padded_newest_last_and_restarts_on_a_new_episode():
    history = StateHistory(2, history=3, state_dim=2)
    first = np.array([[1, 1], [2, 2]], dtype=np.float32)
    np.testing.assert_array_equal(history.reset(first)[0], [0, 0, 0, 0, 1, 1])
    second = np.array([[3, 3], [4, 4]], dtype=np.float32)
    buffer = history.push(second, new_episode=np.array([False, True]))
    np.testing.assert_array_equal(buffer[0], [0, 0, 1, 1, 3, 3])
    np.testing.assert_array_equal(buffer[1], [0, 0, 0, 0, 4, 4])
    buffer = history.push(first * 5)
    np.testing.assert_array_equal(buffer[0], [1, 1, 3, 3, 5, 5])
