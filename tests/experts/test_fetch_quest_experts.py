"""The scripted Fetch-Quest demonstrators: success, labels, determinism and faithfulness to the rules."""

from __future__ import annotations

import numpy as np
import pytest

from cogail_lerobot.envs.fetch_quest.layout import DEFAULT_LEVEL, MAX_STEPS
from cogail_lerobot.envs.fetch_quest.reference import ReferenceFetchQuest
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.experts.fetch_quest import (
    NUM_STRATEGIES,
    POCKET_DIAMOND,
    REGIONS,
    TASK,
    ScriptedHuman,
    ScriptedRobot,
    demonstrate,
    strategy_plans,
)

SEEDS_PER_STRATEGY = 50


@pytest.fixture(scope="module")
def episodes():
    """SEEDS_PER_STRATEGY episodes of every strategy, strategy-major, from one batched call."""
    strategies = [s for s in range(NUM_STRATEGIES) for _ in range(SEEDS_PER_STRATEGY)]
    return demonstrate(strategies, list(range(SEEDS_PER_STRATEGY)) * NUM_STRATEGIES)


def by_strategy(episodes, strategy):
    return episodes[strategy * SEEDS_PER_STRATEGY : (strategy + 1) * SEEDS_PER_STRATEGY]


def replay(episode):
    """Step the plain reference through the recorded actions; returns (states after each step, successes,
    holder of each diamond at the end, the first agent that held a diamond)."""
    ref = ReferenceFetchQuest()
    assert np.array_equal(ref.reset(), episode.states[0])
    states, successes, first_holder = [], [], None
    for action in episode.actions:
        state, success, _ = ref.step(action)
        states.append(state)
        successes.append(success)
        if first_holder is None and max(ref.held) >= 0:
            first_holder = int(np.argmax(ref.held))
    return np.stack(states), np.array(successes), list(ref.held), first_holder


@pytest.mark.parametrize("strategy", range(NUM_STRATEGIES))
def test_every_strategy_succeeds_well_under_the_cap(episodes, strategy):
    eps = by_strategy(episodes, strategy)
    assert np.mean([e.success for e in eps]) >= 0.95
    assert np.mean([len(e) for e in eps]) < 150


def test_episodes_carry_labels_task_and_seed(episodes):
    for i, e in enumerate(episodes):
        strategy = i // SEEDS_PER_STRATEGY
        assert (e.strategy, e.role, e.task) == (strategy, strategy % 2, TASK)
        assert e.source_id == i % SEEDS_PER_STRATEGY
        assert e.states.dtype == e.actions.dtype == np.float32
        assert e.states.shape == (len(e), 10) and e.actions.shape == (len(e), 4)


def test_every_episode_starts_from_the_reset_state(episodes):
    reset = ReferenceFetchQuest().reset()
    assert all(np.array_equal(e.states[0], reset) for e in episodes)


@pytest.mark.parametrize("strategy", range(NUM_STRATEGIES))
def test_reference_replay_reproduces_states_success_and_who_fetches_what(episodes, strategy):
    human_diamond, role = divmod(strategy, 2)
    for e in by_strategy(episodes, strategy)[:3]:
        states, successes, held, first_holder = replay(e)
        assert np.array_equal(states[:-1], e.states[1:])
        assert successes[-1] == e.success and not successes[:-1].any()
        assert held == [human_diamond, 1 - human_diamond]
        assert first_holder == role


def test_same_strategy_and_seed_give_the_same_episode_in_any_batch():
    alone = demonstrate([2], [7])[0]
    batched = demonstrate([0, 2, 3], [7, 7, 1])[1]
    assert np.array_equal(alone.states, batched.states)
    assert np.array_equal(alone.actions, batched.actions)


def test_different_seeds_give_different_trajectories(episodes):
    for strategy in range(NUM_STRATEGIES):
        eps = by_strategy(episodes, strategy)[:10]
        lengths = {len(e) for e in eps}
        paths = {e.states[:, :4].tobytes() for e in eps}
        assert len(paths) == len(eps) and len(lengths) > 3


@pytest.mark.parametrize(("strategy", "human_cell"), [(0, (8, 2)), (1, (6, 8)), (2, (1, 7)), (3, (4, 1))])
def test_strategies_put_the_human_in_different_places_for_the_first_fetch(episodes, strategy, human_cell):
    # Just before the first diamond moves the human is either holding it or pressing the button that
    # opened its pocket: four different corners of the level.
    home = ReferenceFetchQuest().reset()[4:8]
    for e in by_strategy(episodes, strategy):
        before_move = np.flatnonzero((e.states[:, 4:8] != home).any(axis=1))[0] - 1
        assert np.abs(e.states[before_move, :2] * 10 - human_cell).max() < 0.5 + 1e-6


def test_an_episode_stops_at_the_step_cap():
    (e,) = demonstrate([1], [0], max_steps=12)
    assert len(e) == 12 and not e.success


def test_regions_are_free_of_walls_and_doors():
    blocking = np.concatenate([DEFAULT_LEVEL.walls, DEFAULT_LEVEL.doors]) * 10
    for lo, hi in REGIONS.values():
        # A box at p overlaps cell c iff |p - c| < 10 tenths on both axes.
        overlaps = ((np.array(lo) < blocking + 10) & (np.array(hi) > blocking - 10)).all(axis=1)
        assert not overlaps.any()


@pytest.mark.parametrize("strategy", range(NUM_STRATEGIES))
def test_consecutive_waypoints_share_a_region_outside_the_pockets(strategy):
    for plan in strategy_plans(strategy):
        spots = [wp.spot for wp in plan]
        for a, b in zip(spots, spots[1:], strict=False):
            if b in POCKET_DIAMOND or a in POCKET_DIAMOND:
                assert a.lo[0] == a.hi[0] == b.lo[0] == b.hi[0]  # straight along the corridor
            else:
                assert a.regions & b.regions


@pytest.mark.parametrize(
    ("strategies", "seeds", "message"),
    [
        ([0, 4], [0, 1], "Unknown Fetch-Quest strategies \\[4\\]"),
        ([0, 1], [0], "one seed per episode"),
        ([0.5], [0], "integer labels"),
        ([-1], [0], "strategies \\[-1\\]"),
    ],
)
def test_bad_input_is_rejected_with_the_problem_named(strategies, seeds, message):
    with pytest.raises(ValueError, match=message):
        demonstrate(strategies, seeds)


# --- The scripted human (and robot) alone, reacting to the game state ---------------------------------

PAIR_SEEDS = 200
HELD_OUT_SEED = 5_000_000
"""Above every seed the default recipes draw, as an evaluation partner's seeds would be."""


def play_pair(human, robot, steps=MAX_STEPS, switch=None):
    """Step ``human`` and ``robot`` (anything with ``act(sim) -> (N, 2)``) in one simulator until every
    episode ended; ``switch(t, sim)`` runs before the actions of step t. Returns per episode: success, the
    agent that first held a diamond, the diamonds held just before the end, and the human's actions."""
    n = human.num_envs
    sim = FetchQuestSim(n)
    running, success = np.ones(n, bool), np.zeros(n, bool)
    first_holder, held = np.full(n, -1), np.full((n, 2), -1)
    human_actions = []
    for t in range(steps):
        if switch is not None:
            switch(t, sim)
        action = human.act(sim)
        human_actions.append(action)
        result = sim.step(np.concatenate([action, robot.act(sim)], axis=1))
        now = sim.held.T
        newly = running & ~result.done & (first_holder < 0) & (now >= 0).any(axis=1)
        first_holder[newly] = np.argmax(now[newly] >= 0, axis=1)
        on = running & ~result.done
        held[on] = now[on]
        success |= running & result.success
        running &= ~result.done
        if not running.any():
            break
    return success, first_holder, held, np.stack(human_actions)


@pytest.fixture(scope="module")
def pairs():
    strategies = np.repeat(np.arange(NUM_STRATEGIES), PAIR_SEEDS)
    seeds = HELD_OUT_SEED + np.tile(np.arange(PAIR_SEEDS), NUM_STRATEGIES)
    return strategies, play_pair(ScriptedHuman(strategies, seeds), ScriptedRobot(strategies, seeds))


@pytest.mark.parametrize("strategy", range(NUM_STRATEGIES))
def test_scripted_human_beside_the_scripted_robot_succeeds_and_plays_its_strategy(pairs, strategy):
    strategies, (success, first_holder, held, _) = pairs
    mine = strategies == strategy
    human_diamond, role = divmod(strategy, 2)
    assert success[mine].mean() >= 0.9
    # The partner's state says it: the human carries D(s // 2), the robot the other, role s % 2 first.
    assert (held[mine] == (human_diamond, 1 - human_diamond)).all(axis=1).mean() >= 0.9
    assert (first_holder[mine] == role).mean() >= 0.9


@pytest.mark.parametrize("strategy", [0, 2])
def test_scripted_human_walks_the_demonstrators_plan_until_its_first_partner_gate(strategy):
    # Fetching first, the human waits on nothing but its door until it holds its diamond: beside the
    # demonstration's own robot it repeats the demonstration's human actions move for move until then.
    for seed, episode in enumerate(demonstrate([strategy] * 10, list(range(10)))):
        human, sim = ScriptedHuman([strategy], [seed]), FetchQuestSim(1)
        for action in episode.actions:
            np.testing.assert_array_equal(human.act(sim)[0], action[:2])
            sim.step(action[None])
            if sim.held[0, 0] >= 0:
                break
        else:
            raise AssertionError(f"the human of seed {seed} never picked its diamond up")


def test_scripted_human_waits_for_a_partner_that_never_comes():
    human = ScriptedHuman([1, 3], [0, 1])  # the robot fetches first, so the human presses and waits
    _, first_holder, _, actions = play_pair(human, _Still(2), steps=120)
    assert (first_holder == -1).all()
    assert not actions[-20:].any()  # standing by (or on) the button


class _Still:
    """A robot that never moves."""

    def __init__(self, n):
        self.num_envs = n

    def act(self, sim):
        return np.zeros((self.num_envs, 2), np.float32)


@pytest.mark.parametrize("step", [2, 4])
def test_set_strategy_before_any_fetch_changes_the_diamond_the_human_fetches(step):
    strategies = np.repeat(np.arange(NUM_STRATEGIES), 25)
    seeds = HELD_OUT_SEED + np.arange(len(strategies))
    new = (strategies + 2) % NUM_STRATEGIES  # the other diamond, same order
    human, robot = ScriptedHuman(strategies, seeds), ScriptedRobot(strategies, seeds)

    def switch(t, sim):
        if t == step:
            human.set_strategy(np.ones(len(strategies), bool), new)
            robot.set_strategy(np.ones(len(strategies), bool), new)

    success, first_holder, held, _ = play_pair(human, robot, switch=switch)
    assert (human.strategies == new).all()
    assert success.mean() >= 0.9
    assert (held[success, 0] == new[success] // 2).all() and (first_holder[success] == new[success] % 2).all()


def test_set_strategy_alone_sends_the_human_to_the_other_pocket():
    # Strategy 0 fetches D0 behind door0 (8, 3); switched to 2 the human fetches D1 behind door1 (1, 6).
    # With a robot that never presses, each waits in front of its door.
    human, sim = ScriptedHuman([0, 0], [4, 4]), FetchQuestSim(2)
    human.set_strategy(np.array([False, True]), [2])
    for _ in range(80):
        sim.step(np.concatenate([human.act(sim), np.zeros((2, 2), np.float32)], axis=1))
    assert list(human.strategies) == [0, 2]
    door = DEFAULT_LEVEL.doors * 10  # door0, door1 in tenths
    human_pos = sim.agents[0].T
    assert np.abs(human_pos[0] - door[0]).max() <= 30 and np.abs(human_pos[1] - door[1]).max() <= 30


def test_a_switch_once_a_diamond_is_held_changes_nothing():
    strategies, seeds = np.array([0, 0]), np.array([3, 3])
    human, robot = ScriptedHuman(strategies, seeds), ScriptedRobot(strategies, seeds)

    def switch(t, sim):
        if sim.held[0, 0] >= 0:
            human.set_strategy(np.array([True, False]), [2])

    success, _, _, actions = play_pair(human, robot, switch=switch)
    assert success.all() and (human.strategies == 0).all()
    np.testing.assert_array_equal(actions[:, 0], actions[:, 1])


def test_reset_restarts_the_masked_episodes_as_fresh_ones():
    human, robot = ScriptedHuman([0, 1], [5, 6]), ScriptedRobot([0, 1], [5, 6])
    sim = FetchQuestSim(2)
    for _ in range(20):
        sim.step(np.concatenate([human.act(sim), robot.act(sim)], axis=1))
    mask = np.array([True, False])
    human.reset(mask, strategies=[3], seeds=[9])
    robot.reset(mask, strategies=np.array([3, 1]), seeds=np.array([9, 6]))  # per-episode values work too
    sim.reset(mask)
    fresh_human, fresh_robot, fresh_sim = ScriptedHuman([3], [9]), ScriptedRobot([3], [9]), FetchQuestSim(1)
    for _ in range(40):
        action = np.concatenate([human.act(sim), robot.act(sim)], axis=1)
        fresh = np.concatenate([fresh_human.act(fresh_sim), fresh_robot.act(fresh_sim)], axis=1)
        np.testing.assert_array_equal(action[0], fresh[0])
        sim.step(action)
        fresh_sim.step(fresh)
    assert list(human.strategies) == [3, 1] and list(human.seeds) == [9, 6]


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: ScriptedHuman([0, 4], [0, 1]), "Unknown Fetch-Quest strategies \\[4\\]"),
        (lambda: ScriptedHuman([0, 1], [0]), "one seed per episode"),
        (lambda: ScriptedHuman([], []), "at least one episode"),
        (lambda: ScriptedHuman([0, 1], [0, 1]).act(FetchQuestSim(3)), "simulator runs 3"),
        (lambda: ScriptedHuman([0, 1], [0, 1]).reset(np.array([1, 0])), "bool array of shape \\(2,\\)"),
        (
            lambda: ScriptedHuman([0, 1, 2], [0, 1, 2]).reset(np.array([True, True, False]), seeds=[1]),
            "masked",
        ),
        (
            lambda: ScriptedHuman([0, 1], [0, 1]).set_strategy(np.array([True, False]), [7]),
            "strategies \\[7\\]",
        ),
    ],
)
def test_bad_partner_input_is_rejected_with_the_problem_named(call, message):
    with pytest.raises(ValueError, match=message):
        call()
