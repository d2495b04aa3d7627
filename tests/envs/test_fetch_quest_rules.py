"""Hand-worked cases for every rule of the game, on the batched simulator and the plain reference."""

from __future__ import annotations

import numpy as np
import pytest

from cogail_lerobot.envs.fetch_quest.layout import MAX_STEPS
from cogail_lerobot.envs.fetch_quest.reference import ReferenceFetchQuest
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim


class Game:
    """The simulator (one episode) and the reference, set to the same state and stepped together."""

    def __init__(self, human=(3, 2), robot=(5, 7), d0=(8, 2), d1=(1, 7), door0=False, door1=False):
        self.sim = FetchQuestSim(1)
        self.ref = ReferenceFetchQuest()
        tenths = lambda p: [round(p[0] * 10), round(p[1] * 10)]  # noqa: E731
        self.sim.agents[:, :, 0] = [tenths(human), tenths(robot)]
        self.sim.diamonds[:, :, 0] = [tenths(d0), tenths(d1)]
        self.sim.door_open[:, 0] = [door0, door1]
        self.ref.agents = [list(map(float, human)), list(map(float, robot))]
        self.ref.diamonds = [list(map(float, d0)), list(map(float, d1))]
        self.ref.door_open = [door0, door1]
        # Holding is decided after each move; start from what the positions imply.
        self.sim._update_contacts()
        self.ref.held = self.sim.held[:, 0].tolist()

    def step(self, human=(0.0, 0.0), robot=(0.0, 0.0)):
        action = np.array([[*human, *robot]], dtype=np.float32)
        result = self.sim.step(action)
        state, success, truncated = self.ref.step(action[0])
        np.testing.assert_array_equal(result.final_states[0], state)
        assert (bool(result.success[0]), bool(result.truncated[0])) == (success, truncated)
        return state, success, truncated


def pos(state, agent):
    return tuple(np.round(state[2 * agent : 2 * agent + 2] * 10, 1))


@pytest.mark.parametrize(
    ("start", "delta", "end"),
    [
        ((1.3, 4.0), (-0.9, 0.0), (1.0, 4.0)),  # left wall (0, 4)
        ((7.5, 4.0), (0.9, 0.0), (8.0, 4.0)),  # right wall (9, 4)
        ((3.0, 1.4), (0.0, -0.9), (3.0, 1.0)),  # top wall (3, 0)
        ((3.0, 7.6), (0.0, 0.9), (3.0, 8.0)),  # bottom wall (3, 9)
        ((1.5, 4.0), (-0.9, 0.0), (1.0, 4.0)),
        ((5.5, 2.5), (0.9, 0.0), (6.0, 2.5)),  # the wall (7, 2) of D0's pocket, from the left
    ],
)
def test_a_move_into_a_wall_stops_flush_against_it(start, delta, end):
    game = Game(human=start)
    state, _, _ = game.step(human=delta)
    assert pos(state, 0) == end


def test_a_diagonal_move_into_a_corner_slides_along_the_free_axis():
    game = Game(human=(1.3, 1.4))
    state, _, _ = game.step(human=(-0.9, -0.9))
    assert pos(state, 0) == (1.0, 1.0)
    game = Game(human=(1.0, 4.0))
    state, _, _ = game.step(human=(-0.5, 0.3))  # pushes into the left wall while moving down
    assert pos(state, 0) == (1.0, 4.3)


def test_a_closed_door_blocks_and_an_open_one_does_not():
    closed = Game(human=(8.0, 4.5))
    state, _, _ = closed.step(human=(0.0, -0.9))
    assert pos(state, 0) == (8.0, 4.0)
    # The robot stands on button (4, 1), so door0 (8, 3) was open at the end of the last step.
    opened = Game(human=(8.0, 4.5), robot=(4.0, 1.0), door0=True)
    state, _, _ = opened.step(human=(0.0, -0.9))
    assert pos(state, 0) == (8.0, 3.6)
    assert state[9] == 1.0  # door0_open


def test_moves_use_the_doors_of_the_previous_step():
    # The robot reaches the button this step; the human still finds door0 closed.
    game = Game(human=(8.0, 4.5), robot=(4.0, 1.5))
    state, _, _ = game.step(human=(0.0, -0.9), robot=(0.0, -0.5))
    assert pos(state, 0) == (8.0, 4.0)
    assert state[9] == 1.0
    state, _, _ = game.step(human=(0.0, -0.9))
    assert pos(state, 0) == (8.0, 3.1)


def test_a_door_closes_when_its_presser_leaves():
    game = Game(robot=(4.0, 1.0), door0=True)
    state, _, _ = game.step(robot=(0.4, 0.0))
    assert state[9] == 1.0  # 0.4 from the button: still pressing
    state, _, _ = game.step(robot=(0.1, 0.0))
    assert state[9] == 0.0  # 0.5 away: released


def test_the_bottom_button_opens_door1_only():
    game = Game(robot=(6.3, 8.0))
    state, _, _ = game.step()
    assert (state[8], state[9]) == (1.0, 0.0)


@pytest.mark.parametrize(("offset", "held"), [(0.0, True), (0.1, True), (0.2, False)])
def test_an_agent_picks_up_a_diamond_within_015(offset, held):
    game = Game(human=(5.0, 5.0), d1=(5.0 + offset, 5.0))
    state, _, _ = game.step()
    state, _, _ = game.step(human=(-0.5, 0.0))
    d1 = tuple(np.round(state[4:6] * 10, 1))
    assert d1 == ((4.5 + offset, 5.0) if held else (5.0 + offset, 5.0))


def test_a_held_diamond_follows_the_corrected_delta():
    game = Game(human=(1.3, 4.0), d1=(1.3, 4.1))
    game.step()
    state, _, _ = game.step(human=(-0.9, 0.5))  # the wall cuts the column move to -0.3
    assert pos(state, 0) == (1.0, 4.5)
    assert tuple(np.round(state[4:6] * 10, 1)) == (1.0, 4.6)


def test_a_diamond_held_by_both_agents_moves_by_both_deltas():
    game = Game(human=(5.0, 5.0), robot=(5.0, 5.0), d1=(5.0, 5.0))
    game.step()
    state, _, _ = game.step(human=(0.5, 0.0), robot=(0.0, 0.3))
    assert tuple(np.round(state[4:6] * 10, 1)) == (5.5, 5.3)


def test_agents_do_not_block_each_other():
    game = Game(human=(5.0, 5.0), robot=(5.8, 5.0))
    state, _, _ = game.step(human=(0.8, 0.0))
    assert pos(state, 0) == pos(state, 1) == (5.8, 5.0)


def test_actions_are_clipped_to_09_and_rounded_to_01():
    game = Game(human=(4.0, 4.0))
    state, _, _ = game.step(human=(3.0, 0.26))
    assert pos(state, 0) == (4.9, 4.3)


@pytest.mark.parametrize(
    ("human", "robot", "with_diamonds", "success"),
    [
        ((1.0, 1.0), (8.0, 8.0), True, True),
        ((8.0, 7.9), (1.0, 1.1), True, True),
        ((1.0, 1.0), (8.0, 8.0), False, False),  # no diamonds
        ((8.0, 8.0), (8.0, 8.0), True, False),  # the same flag
        ((1.0, 1.2), (8.0, 8.0), True, False),  # 0.2 off the flag
    ],
)
def test_success_needs_opposite_flags_and_both_diamonds(human, robot, with_diamonds, success):
    kwargs = {"d0": human, "d1": robot} if with_diamonds else {}
    game = Game(human=human, robot=robot, **kwargs)
    _, succeeded, _ = game.step()
    assert succeeded == success


def test_success_ends_the_episode_and_resets_it():
    sim = FetchQuestSim(2)
    sim.agents[:, :, 0] = [[10, 10], [80, 80]]
    sim.diamonds[:, :, 0] = [[10, 10], [80, 80]]
    first = sim.states()[1]
    result = sim.step(np.zeros((2, 4), dtype=np.float32))
    assert result.success.tolist() == [True, False]
    np.testing.assert_array_equal(result.states[0], first)  # episode 0 restarted
    assert result.final_states[0, 0] == np.float32(0.1)
    assert sim.steps.tolist() == [0, 1]


def test_the_episode_is_truncated_after_300_steps():
    sim, ref = FetchQuestSim(1), ReferenceFetchQuest()
    still = np.zeros((1, 4), dtype=np.float32)
    for t in range(1, MAX_STEPS + 1):
        result = sim.step(still)
        _, _, truncated = ref.step(still[0])
        assert bool(result.truncated[0]) == truncated == (t == MAX_STEPS)
    assert sim.steps[0] == 0


def test_the_state_has_the_original_order_and_units():
    state = FetchQuestSim(1).states()[0]
    np.testing.assert_array_equal(state, np.float32([0.3, 0.2, 0.5, 0.7, 0.1, 0.7, 0.8, 0.2, 0.0, 0.0]))


def test_bad_actions_are_refused_with_a_clear_error():
    sim = FetchQuestSim(2)
    with pytest.raises(ValueError, match=r"shape \(2, 4\)"):
        sim.step(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="NaN"):
        sim.step(np.full((2, 4), np.nan))
