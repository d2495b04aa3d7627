"""The scripted Fetch-Quest demonstrators: success, labels, determinism and faithfulness to the rules."""

from __future__ import annotations

import numpy as np
import pytest

from cogail_lerobot.envs.fetch_quest.layout import DEFAULT_LEVEL
from cogail_lerobot.envs.fetch_quest.reference import ReferenceFetchQuest
from cogail_lerobot.experts.fetch_quest import (
    NUM_STRATEGIES,
    POCKET_DIAMOND,
    REGIONS,
    TASK,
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
