import logging

import gymnasium as gym
import numpy as np
import pytest

from cogail_lerobot.envs.handover import GYM_ID
from cogail_lerobot.envs.handover.env import HandoverEnv
from cogail_lerobot.envs.handover.state import ACTION_DIM, ACTION_NAMES, STATE_DIM, STATE_NAMES
from cogail_lerobot.envs.handover.task import LIFT_HEIGHT

COLUMN = {name: i for i, name in enumerate(STATE_NAMES)}


@pytest.fixture(scope="module")
def env():
    env = HandoverEnv(hard_reset=False)
    yield env
    env.close()


def test_state_and_action_names_cover_both_agents():
    assert len(STATE_NAMES) == STATE_DIM == 28 and len(set(STATE_NAMES)) == STATE_DIM
    assert all(n.startswith("human_") for n in STATE_NAMES[:14])
    assert [n.replace("human_", "robot_") for n in STATE_NAMES[:14]] == STATE_NAMES[14:]
    assert len(ACTION_NAMES) == ACTION_DIM == 14
    assert ACTION_NAMES[6] == "human_gripper" and ACTION_NAMES[13] == "robot_gripper"


def test_reset_gives_the_documented_frame(env):
    obs, info = env.reset(seed=0, options={"role": 0})
    state = obs["agent_pos"]
    assert state.shape == (STATE_DIM,) and state.dtype == np.float32
    assert info == {"is_success": False, "failure": None, "role": 0}
    for agent in ("human", "robot"):
        # Home pose: the hand ahead of its base, gripper down, half open, holding nothing.
        assert 0.3 < state[COLUMN[f"{agent}_hand_x"]] < 0.6
        assert np.abs(state[[COLUMN[f"{agent}_hand_r{a}"] for a in "xyz"]]).max() < 0.3
        assert 0.03 < state[COLUMN[f"{agent}_gripper_opening"]] < 0.05
        assert state[COLUMN[f"{agent}_grasp"]] == 0
        axis = state[[COLUMN[f"{agent}_handle_axis_{a}"] for a in "xyz"]]
        np.testing.assert_allclose(np.linalg.norm(axis), 1.0, atol=1e-5)


def test_seeded_resets_repeat_and_differ(env):
    first = env.reset(seed=11)[0]["agent_pos"]
    again = env.reset(seed=11)[0]["agent_pos"]
    other = env.reset(seed=12)[0]["agent_pos"]
    np.testing.assert_array_equal(first, again)
    assert np.abs(first - other).max() > 1e-3


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.zeros(7), r"shape \(14,\)"),
        (np.zeros((2, 14)), r"shape \(14,\)"),
        (np.r_[np.zeros(13), np.nan], r"NaN or inf in \['robot_gripper'\]"),
        (np.r_[np.inf, np.zeros(13)], r"NaN or inf in \['human_dx'\]"),
    ],
)
def test_bad_actions_are_clear_errors(env, action, message):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    # The env is still usable: nothing reached MuJoCo.
    env.step(np.zeros(ACTION_DIM))


@pytest.mark.parametrize("role", [2, -1, "giver", True, 0.5])
def test_unknown_roles_are_rejected(env, role):
    with pytest.raises(ValueError, match="Unknown role"):
        env.reset(options={"role": role})
    with pytest.raises(ValueError, match="Unknown role"):
        env.role_setting = role


def test_reset_options_of_others_are_left_alone(env):
    # lerobot-eval's rollout passes its own option to every reset.
    assert env.reset(seed=0, options={"lerobot_new_rollout": True, "role": 1})[1]["role"] == 1


def test_role_none_draws_both_roles(env):
    env.role_setting = None
    try:
        roles = {env.reset(seed=seed)[1]["role"] for seed in range(12)}
    finally:
        env.role_setting = 0
    assert roles == {0, 1}


def test_physics_blow_up_ends_the_episode_as_a_reported_failure(env, caplog):
    before = env.reset(seed=0)[0]["agent_pos"]
    env.step(np.zeros(ACTION_DIM))
    env.sim.sim.data.qvel[:] = 1e12
    with caplog.at_level(logging.WARNING, logger="cogail_lerobot.envs.handover.env"):
        obs, reward, terminated, truncated, info = env.step(np.zeros(ACTION_DIM))
    assert terminated and not truncated and reward == 0.0
    assert info["failure"] == "unstable" and not info["is_success"]
    assert np.isfinite(obs["agent_pos"]).all()
    assert np.abs(obs["agent_pos"] - before).max() < 0.05  # the last sane frame, not MuJoCo's reset pose
    assert "unstable" in caplog.text
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(np.zeros(ACTION_DIM))


def test_a_hammer_off_the_table_is_a_drop(env):
    env.reset(seed=0)
    task = env.sim
    pose = task.sim.data.get_joint_qpos(task.hammer_joint).copy()
    pose[:3] = (0.0, -1.4, 0.1)  # on the floor behind the giver's base
    task.sim.data.set_joint_qpos(task.hammer_joint, pose)
    task.sim.forward()
    *_, terminated, _, info = env.step(np.zeros(ACTION_DIM))
    assert terminated and info["failure"] == "dropped" and not info["is_success"]


def test_success_needs_the_handed_over_state_to_hold(env, monkeypatch):
    env.reset(seed=0, options={"role": 1})
    task = env.sim
    # The receiver (arm 0 in role 1) holds the handle, the giver nothing, the hammer up.
    grasps = np.array([[True, True], [False, False]])
    monkeypatch.setattr(task, "grasps", lambda: grasps)
    monkeypatch.setattr(task, "_hammer_height", LIFT_HEIGHT + 0.1)
    monkeypatch.setattr(task, "_refresh_task_info", lambda: None)
    ends = []
    for _ in range(task.hold_steps):
        *_, terminated, _, info = env.step(np.zeros(ACTION_DIM))
        ends.append((terminated, info["is_success"]))
    assert ends[:-1] == [(False, False)] * (task.hold_steps - 1)
    assert ends[-1] == (True, True)


def test_success_is_checked_on_the_receiver(env, monkeypatch):
    env.reset(seed=0, options={"role": 1})
    task = env.sim
    # Arm 1 holds the handle, but in role 1 arm 1 is the giver.
    monkeypatch.setattr(task, "grasps", lambda: np.array([[False, False], [True, True]]))
    monkeypatch.setattr(task, "_hammer_height", LIFT_HEIGHT + 0.1)
    monkeypatch.setattr(task, "_refresh_task_info", lambda: None)
    assert not task.handed_over()
    assert task.reward() == 0.0


def test_an_upright_hammer_has_a_finite_angle(env):
    env.reset(seed=0)
    task = env.sim
    pose = task.sim.data.get_joint_qpos(task.hammer_joint).copy()
    pose[3:] = (1.0, 0.0, 0.0, 0.0)  # handle along the world's z: robosuite's arccos sees |cos| > 1
    task.sim.data.set_joint_qpos(task.hammer_joint, pose)
    task.sim.forward()
    task._task_info_time = -1.0
    assert np.isfinite(task._hammer_angle)
    assert np.isfinite(task.hammer_height())


def test_registered_id_is_time_limited():
    env = gym.make(GYM_ID, hard_reset=False, max_episode_steps=3)
    try:
        env.reset(seed=0)
        ends = [env.step(np.zeros(ACTION_DIM, np.float32))[2:4] for _ in range(3)]
    finally:
        env.close()
    assert ends == [(False, False), (False, False), (False, True)]
