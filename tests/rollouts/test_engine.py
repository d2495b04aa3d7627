"""The episode engine's contract: who moves first, when an episode stops counting, what recorders see."""

from __future__ import annotations

import numpy as np
import pytest

from cogail_lerobot.demo import SHIPPED_CHECKPOINT
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.experts.fetch_quest import demonstrate
from cogail_lerobot.gail.rollout import EpisodeStreams
from cogail_lerobot.policies.loading import load_policy
from cogail_lerobot.rollouts.engine import Step, run_episodes, run_steps
from cogail_lerobot.rollouts.seats import PolicySeat, ReplayedHuman


class Replayer:
    """A robot seat replaying planned robot moves; it records what it was shown."""

    def __init__(self, plan: np.ndarray):
        self.plan, self.t, self.seen, self.last = plan, 0, [], {}

    def start(self, states):
        self.t = 0

    def act(self, sim, history, human):
        self.seen.append(None if human is None else human.copy())
        move = self.plan[min(self.t, len(self.plan) - 1)]
        self.t += 1
        return move if human is not None else np.concatenate([np.zeros_like(move), move], axis=1)

    def observe(self, result):
        pass


class Steps:
    def __init__(self):
        self.steps: list[Step] = []

    def record(self, step: Step) -> None:
        self.steps.append(step)


def test_demos_replayed_in_both_seats_are_won_at_their_last_step():
    demos = demonstrate([0, 1, 2, 3], [3, 4, 5, 6])
    sim = FetchQuestSim(4)
    human = ReplayedHuman([d.actions for d in demos], 2)
    plan = np.zeros((max(len(d) for d in demos), 4, 2), np.float32)
    for e, d in enumerate(demos):
        plan[: len(d), e] = d.actions[:, 2:]
    robot, steps = Replayer(plan), Steps()
    outcome = run_episodes(sim, sim.reset(), robot, human, history=10, recorders=[steps])
    assert outcome.success.all() and outcome.ended_by.tolist() == ["success"] * 4
    np.testing.assert_array_equal(outcome.lengths, [len(d) for d in demos])
    # The human moves first: the robot saw the human's move of the same step.
    np.testing.assert_array_equal(robot.seen[0], np.stack([d.actions[0, :2] for d in demos]))
    # Recorders see every step until the last episode ends, with the episodes still counted.
    assert len(steps.steps) == max(len(d) for d in demos)
    last = steps.steps[-1]
    assert last.ended.sum() == 1 and last.active.sum() == 1


def test_an_episode_stops_counting_at_its_own_length_and_an_unplayed_one_is_never_counted():
    sim = FetchQuestSim(3)
    robot = Replayer(np.zeros((1, 3, 2), np.float32))
    human = ReplayedHuman([np.zeros((5, 4), np.float32)] * 3, 2)
    outcome = run_episodes(sim, sim.reset(), robot, human, history=1, lengths=np.array([5, 2, 0]))
    assert outcome.lengths.tolist() == [5, 2, 0]
    assert outcome.ended_by.tolist() == ["length", "length", ""]
    assert not outcome.success.any()


def test_self_play_gives_the_robot_seat_both_halves_and_the_step_cap_ends_it():
    sim = FetchQuestSim(2, max_steps=7)
    robot, calls = Replayer(np.zeros((1, 2, 2), np.float32)), []
    outcome = run_episodes(
        sim, sim.reset(), robot, None, history=10, before_step=lambda t, s, active: calls.append(t)
    )
    assert robot.seen == [None] * 7 and calls == list(range(7))
    assert outcome.lengths.tolist() == [7, 7] and outcome.ended_by.tolist() == ["step cap"] * 2


def test_a_policy_seat_plays_the_policy_select_action_and_keeps_its_code():
    policy = load_policy(SHIPPED_CHECKPOINT)
    configured = policy.config.z_mode
    codes = np.array([[0.5, -0.5], [-0.5, 0.5]], np.float32)
    seat = PolicySeat(policy, codes=codes)
    sim = FetchQuestSim(2, max_steps=5)
    steps = Steps()
    run_episodes(sim, sim.reset(), seat, None, history=10, recorders=[steps])
    assert policy.config.z_mode == configured  # the seat leaves the policy as it found it
    np.testing.assert_array_equal(seat.last["z"], codes)  # self-play plays the given codes
    seat = PolicySeat(policy)
    human = ReplayedHuman([np.full((5, 4), 0.3, np.float32)] * 2, 2)
    run_episodes(sim, sim.reset(), seat, human, history=10)
    assert policy.config.z_mode == configured and seat.last["z"].shape == (2, 2)
    with pytest.raises(AssertionError):
        np.testing.assert_array_equal(seat.last["z"], codes)  # with a human, ψ chose the code


def test_streamed_steps_continue_across_calls_as_one_long_call():
    def play(calls: list[int]) -> tuple[list[int], np.ndarray, np.ndarray]:
        streams = EpisodeStreams(FetchQuestSim(2, max_steps=4), 1, 2, np.random.default_rng(0))
        robot, ts, truncated = Replayer(np.full((1, 2, 2), 0.3, np.float32)), [], []

        def record(t, step):
            ts.append(t)
            truncated.append(step.truncated.copy())

        for steps in calls:
            run_steps(streams, robot, steps, record)
        return ts, np.array(truncated), streams.obs.copy()

    ts, truncated, obs = play([3, 3])
    assert ts == [0, 1, 2, 0, 1, 2]  # each call counts its own steps
    long_ts, long_truncated, long_obs = play([6])
    # The episodes ran on across the calls: the cap (4 steps) fell inside the second call, as in one call.
    np.testing.assert_array_equal(truncated, long_truncated)
    assert truncated[3].all() and not truncated[[0, 1, 2, 4, 5]].any()
    np.testing.assert_array_equal(obs, long_obs)
