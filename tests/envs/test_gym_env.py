import importlib
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cogail_lerobot.envs
from cogail_lerobot.envs.fetch_quest.gym_env import GYM_ID, FetchQuestEnv, register_gym_env
from cogail_lerobot.envs.fetch_quest.render import render_state
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim

STILL = np.zeros(4, dtype=np.float32)


def test_env_passes_gymnasium_env_checker():
    env = gym.make(GYM_ID, render_mode="rgb_array").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)


def test_reset_returns_the_start_frame_as_agent_pos():
    env = FetchQuestEnv()
    env.step(np.array([0.5, 0.5, -0.5, -0.5], dtype=np.float32))
    obs, info = env.reset(seed=3)
    assert set(obs) == {"agent_pos"}
    assert obs["agent_pos"].dtype == np.float32
    np.testing.assert_array_equal(obs["agent_pos"], FetchQuestSim(num_envs=1).states()[0])
    assert info == {"is_success": False}


def test_step_moves_both_agents_by_the_joint_action():
    env = FetchQuestEnv()
    env.reset()
    obs, reward, terminated, truncated, info = env.step(np.array([0.3, 0.0, 0.0, -0.2], dtype=np.float32))
    np.testing.assert_allclose(obs["agent_pos"][:4], [0.33, 0.2, 0.5, 0.68], atol=1e-6)
    assert (reward, terminated, truncated, info["is_success"]) == (0.0, False, False, False)


def place_one_step_from_success(env: FetchQuestEnv) -> None:
    """Human 0.2 below flag (1,1) holding D0, robot 0.2 above flag (8,8) holding D1."""
    sim = env.sim
    sim.agents[:, :, 0] = [[10, 12], [80, 78]]
    sim.diamonds[:, :, 0] = [[10, 12], [80, 78]]
    sim.held[:, 0] = [0, 1]


TO_FLAGS = np.array([0.0, -0.2, 0.0, 0.2], dtype=np.float32)


def test_reaching_opposite_flags_with_both_diamonds_terminates_with_success():
    env = FetchQuestEnv(render_mode="rgb_array")
    env.reset()
    place_one_step_from_success(env)
    obs, reward, terminated, truncated, info = env.step(TO_FLAGS)
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert info["is_success"] is True
    # The observation is where the episode ended (both on flags), not the simulator's auto-reset start.
    np.testing.assert_allclose(obs["agent_pos"][:8], [0.1, 0.1, 0.8, 0.8, 0.8, 0.8, 0.1, 0.1], atol=1e-6)
    np.testing.assert_array_equal(env.render(), render_state(obs["agent_pos"]))

    obs, info = env.reset()
    np.testing.assert_array_equal(obs["agent_pos"], FetchQuestSim(num_envs=1).states()[0])


def test_success_is_reported_through_the_registered_time_limit_wrapper():
    env = gym.make(GYM_ID)
    env.reset()
    place_one_step_from_success(env.unwrapped)
    _, reward, terminated, truncated, info = env.step(TO_FLAGS)
    assert (reward, terminated, truncated, info["is_success"]) == (1.0, True, False, True)


def test_time_limit_truncates_after_300_steps():
    env = gym.make(GYM_ID)
    assert env.spec.max_episode_steps == 300
    env.reset()
    for _ in range(299):
        _, _, terminated, truncated, _ = env.step(STILL)
        assert not (terminated or truncated)
    _, reward, terminated, truncated, info = env.step(STILL)
    assert (reward, terminated, truncated, info["is_success"]) == (0.0, False, True, False)


def test_episode_length_can_be_overridden_at_make():
    env = gym.make(GYM_ID, max_episode_steps=3)
    env.reset()
    truncations = [env.step(STILL)[3] for _ in range(3)]
    assert truncations == [False, False, True]


def test_render_returns_the_current_frame_only_in_rgb_array_mode():
    env = FetchQuestEnv(render_mode="rgb_array")
    obs, _ = env.reset()
    frame = env.render()
    assert frame.shape == (500, 500, 3) and frame.dtype == np.uint8
    np.testing.assert_array_equal(frame, render_state(obs["agent_pos"]))
    obs, *_ = env.step(np.array([0.5, 0.5, 0.5, -0.5], dtype=np.float32))
    np.testing.assert_array_equal(env.render(), render_state(obs["agent_pos"]))
    assert FetchQuestEnv().render() is None
    assert FetchQuestEnv.metadata["render_fps"] > 0


def test_unknown_render_mode_is_rejected():
    with pytest.raises(ValueError, match="rgb_array"):
        FetchQuestEnv(render_mode="human")


@pytest.mark.parametrize("action", [np.zeros(2), np.zeros((1, 4))])
def test_step_rejects_actions_that_are_not_one_joint_action(action):
    env = FetchQuestEnv()
    env.reset()
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        env.step(action)


def test_registration_is_idempotent():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register_gym_env()
        importlib.reload(cogail_lerobot.envs)
    assert gym.spec(GYM_ID).max_episode_steps == 300
