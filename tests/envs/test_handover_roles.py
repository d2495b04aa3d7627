"""The two roles are one task mirrored: same seed, mirror-image scene; state columns keep their meaning."""

import numpy as np
import pytest

from cogail_lerobot.envs.handover.env import HandoverEnv
from cogail_lerobot.envs.handover.state import STATE_NAMES, mirror_actions, mirror_states
from cogail_lerobot.experts.handover import play

COLUMN = {name: i for i, name in enumerate(STATE_NAMES)}


@pytest.fixture(scope="module")
def env():
    env = HandoverEnv(hard_reset=False)
    yield env
    env.close()


def _rollout(env: HandoverEnv, role: int, actions: np.ndarray) -> np.ndarray:
    states = [env.reset(seed=4, options={"role": role})[0]["agent_pos"]]
    for action in actions:
        states.append(env.step(action)[0]["agent_pos"])
    return np.stack(states)


def test_one_seed_gives_mirror_image_scenes_in_the_two_roles(env):
    # Smooth random motions of both arms, opening and closing the grippers.
    rng = np.random.default_rng(0)
    actions = np.repeat(rng.uniform(-0.6, 0.6, (5, 14)), 6, axis=0)
    human_gives = _rollout(env, 0, actions)
    robot_gives = _rollout(env, 1, mirror_actions(actions))
    np.testing.assert_allclose(robot_gives[0], mirror_states(human_gives[0]), atol=1e-6)
    np.testing.assert_allclose(robot_gives, mirror_states(human_gives), atol=2e-3)


def test_columns_say_the_same_thing_whoever_gives(env):
    for role, giver, receiver in ((0, "human", "robot"), (1, "robot", "human")):
        state = env.reset(seed=1, options={"role": role})[0]["agent_pos"]
        # The hammer lies on the giver's side: just below the giver's hand, far from the receiver's.
        assert abs(state[COLUMN[f"{giver}_handle_dx"]]) < 0.2
        assert state[COLUMN[f"{giver}_handle_dz"]] < -0.1
        assert state[COLUMN[f"{receiver}_handle_dx"]] > 0.7
        # Its head points from the giver toward the receiver.
        assert state[COLUMN[f"{giver}_handle_axis_x"]] > 0.8
        assert state[COLUMN[f"{receiver}_handle_axis_x"]] < -0.8


def test_mirroring_twice_changes_nothing():
    rng = np.random.default_rng(1)
    states, actions = rng.normal(size=(5, 28)), rng.normal(size=(5, 14))
    np.testing.assert_array_equal(mirror_states(mirror_states(states)), states)
    np.testing.assert_array_equal(mirror_actions(mirror_actions(actions)), actions)
    # Arms swap; x and y deltas flip with the half turn, z and the gripper keep their sign.
    flipped = mirror_actions(actions)
    np.testing.assert_array_equal(flipped[:, 7:], actions[:, :7] * [-1, -1, 1, -1, -1, 1, 1])


def test_the_same_scripts_hand_over_in_both_roles(env):
    human_gives = play(env, strategy=2, role=0, seed=3)
    robot_gives = play(env, strategy=2, role=1, seed=3)
    assert human_gives.success and robot_gives.success
    assert (human_gives.role, robot_gives.role) == (0, 1)
    # Mirror images of one another, up to the physics' rounding over a whole episode.
    n = min(len(human_gives), len(robot_gives))
    assert abs(len(human_gives) - len(robot_gives)) <= 3
    np.testing.assert_allclose(robot_gives.states[:n], mirror_states(human_gives.states[:n]), atol=0.02)
