import numpy as np
import pytest

from cogail_lerobot.envs.fetch_quest.simulator import StepResult
from cogail_lerobot.envs.handover.state import ACTION_DIM, HISTORY, STATE_DIM, STATE_NAMES
from cogail_lerobot.envs.handover.vector import HandoverVectorSim
from cogail_lerobot.envs.history import StateHistory

MAX_STEPS = 4
GIVER_HANDLE_DZ = {0: STATE_NAMES.index("human_handle_dz"), 1: STATE_NAMES.index("robot_handle_dz")}


@pytest.fixture(scope="module")
def sim():
    sim = HandoverVectorSim(num_envs=2, roles=[0, 1], max_steps=MAX_STEPS, hard_reset=False, seed=0)
    yield sim
    sim.close()


def test_reset_gives_one_state_per_env_with_its_role(sim):
    states = sim.reset()
    assert states.shape == (2, STATE_DIM) and states.dtype == np.float32
    assert sim.roles.tolist() == [0, 1]
    # Each env's giver sees the hammer on the table below its hand.
    assert states[0, GIVER_HANDLE_DZ[0]] < -0.1 and states[1, GIVER_HANDLE_DZ[1]] < -0.1


def test_steps_follow_the_fetch_simulator_interface_and_reset_at_the_cap(sim):
    sim.reset()
    history = StateHistory(sim.num_envs, HISTORY, STATE_DIM)
    history.reset(sim.reset())
    for step in range(1, MAX_STEPS + 1):
        result = sim.step(np.zeros((2, ACTION_DIM), np.float32))
        assert isinstance(result, StepResult)
        history.push(result.states, result.done)
        if step < MAX_STEPS:
            assert not result.done.any() and sim.steps.tolist() == [step, step]
            np.testing.assert_array_equal(result.states, result.final_states)
    assert result.truncated.all() and not result.success.any() and not result.failure.any()
    assert sim.steps.tolist() == [0, 0]
    # The cap's final states end the old episodes; the states already begin new ones.
    assert np.abs(result.final_states - result.states).max() > 1e-4
    assert history.buffer.shape == (2, HISTORY * STATE_DIM)
    np.testing.assert_array_equal(history.buffer[:, :-STATE_DIM], 0.0)


def test_masked_reset_leaves_the_other_episodes_running(sim):
    sim.reset()
    moving = np.zeros((2, ACTION_DIM), np.float32)
    moving[:, 2] = moving[:, 9] = 1.0  # both hands up
    sim.step(moving)
    before = sim.step(moving).states
    after = sim.reset(mask=np.array([True, False]))
    assert sim.steps.tolist() == [0, 2]
    np.testing.assert_array_equal(after[1], before[1])
    assert np.abs(after[0] - before[0]).max() > 1e-3


def test_roles_can_be_changed_per_env(sim):
    sim.set_roles([1, 0])
    try:
        sim.reset()
        assert sim.roles.tolist() == [1, 0]
    finally:
        sim.set_roles([0, 1])
        sim.reset()
    assert sim.roles.tolist() == [0, 1]


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        (np.zeros((2, 7)), r"shape \(2, 14\)"),
        (np.zeros((3, 14)), r"shape \(2, 14\)"),
        (np.where(np.eye(2, 14) > 0, np.nan, 0.0), r"envs \[0, 1\] contain NaN"),
    ],
)
def test_bad_actions_are_clear_errors(sim, actions, message):
    with pytest.raises(ValueError, match=message):
        sim.step(actions)


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="Unknown role"):
        HandoverVectorSim(num_envs=2, roles=[0, 3])
    with pytest.raises(ValueError, match="2 roles for 3 envs"):
        HandoverVectorSim(num_envs=3, roles=[0, 1])
    with pytest.raises(ValueError, match="num_envs"):
        HandoverVectorSim(num_envs=0)
