"""The batched simulator must give exactly the reference's trajectories, float tie-breaks included."""

from __future__ import annotations

import numpy as np
import pytest

from cogail_lerobot.envs.fetch_quest.layout import DEFAULT_LEVEL, MAX_STEPS
from cogail_lerobot.envs.fetch_quest.moves import correct_moves, move_table
from cogail_lerobot.envs.fetch_quest.reference import ReferenceFetchQuest, correct_move
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim

TARGETS = np.array([[4, 1], [6, 8], [8, 3], [1, 6], [8, 2], [1, 7], [1, 1], [8, 8], [4.5, 4.5]])
"""Buttons, doors, diamonds, flags and the middle: places a goal-seeking walker visits."""


def goal_seeking_actions(rng: np.random.Generator, n: int, steps: int) -> np.ndarray:
    """(steps, n, 4) actions of two agents walking noisily between random targets, so that sequences
    press buttons, pass doors, carry diamonds and stand on flags far more often than random ones."""
    sim = FetchQuestSim(n)
    goals = TARGETS[rng.integers(len(TARGETS), size=(n, 2))]
    actions = np.empty((steps, n, 4), dtype=np.float32)
    for t in range(steps):
        pos = sim.agents.transpose(2, 0, 1) / 10.0  # (n, agent, col/row)
        delta = goals - pos
        reached = np.abs(delta).max(axis=-1) < 0.3
        goals = np.where(reached[..., None], TARGETS[rng.integers(len(TARGETS), size=(n, 2))], goals)
        act = np.clip(delta, -0.9, 0.9) * rng.uniform(0.3, 1.0, (n, 2, 1)) + rng.normal(0, 0.25, (n, 2, 2))
        actions[t] = act.reshape(n, 4)
        sim.step(actions[t])
    return actions


def assert_matches_reference(actions: np.ndarray) -> None:
    steps, n, _ = actions.shape
    sim = FetchQuestSim(n)
    refs = [ReferenceFetchQuest() for _ in range(n)]
    expected = np.empty((n, 10), dtype=np.float32)
    expected_done = np.empty((n, 2), dtype=bool)
    for t in range(steps):
        result = sim.step(actions[t])
        for i, ref in enumerate(refs):
            expected[i], *flags = ref.step(actions[t, i])
            expected_done[i] = flags
            if any(flags):
                ref.reset()
        np.testing.assert_array_equal(result.final_states, expected, err_msg=f"step {t}")
        np.testing.assert_array_equal(np.stack([result.success, result.truncated], 1), expected_done)


SIZES = [pytest.param(100, id="100"), pytest.param(2000, id="2000", marks=pytest.mark.slow)]


@pytest.mark.parametrize("n", SIZES)
def test_random_action_sequences_match_the_reference(n):
    rng = np.random.default_rng(n)
    assert_matches_reference(rng.uniform(-1.2, 1.2, (MAX_STEPS + 20, n, 4)).astype(np.float32))


@pytest.mark.parametrize("n", SIZES)
def test_goal_seeking_sequences_match_the_reference(n):
    actions = goal_seeking_actions(np.random.default_rng(n + 1), n=n, steps=MAX_STEPS + 20)
    assert_matches_reference(actions)


def test_the_move_table_equals_the_reference_rule_where_float_ties_decide():
    """Find moves where an exact-tenths rule with the same tie-break would differ; the table must
    still follow the reference there."""
    rng = np.random.default_rng(2)
    n = 200_000
    doors = rng.integers(0, 4, n)
    col, row = rng.integers(10, 81, n), rng.integers(10, 81, n)
    dcol, drow = rng.integers(-9, 10, n), rng.integers(-9, 10, n)
    table = move_table().lookup(doors, np.stack([col, row])[None], np.stack([dcol, drow])[None])[0]
    direct = correct_moves(DEFAULT_LEVEL, doors, col, row, dcol, drow)
    np.testing.assert_array_equal(table, np.stack(direct))
    checked = 0
    for i in rng.choice(n, 3000, replace=False):
        blocking = [tuple(w) for w in DEFAULT_LEVEL.walls]
        blocking += [tuple(d) for k, d in enumerate(DEFAULT_LEVEL.doors) if not (doors[i] >> k) & 1]
        dc = float(np.float32(dcol[i]) / np.float32(10))
        dr = float(np.float32(drow[i]) / np.float32(10))
        got = correct_move(col[i] / 10.0, row[i] / 10.0, dc, dr, blocking)
        assert (round(got[0] * 10), round(got[1] * 10)) == (table[0][i], table[1][i])
        checked += 1
    assert checked == 3000
