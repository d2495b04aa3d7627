"""Interactive episodes: which strategy the robot played and why a failed episode failed."""

from __future__ import annotations

import numpy as np

from cogail_lerobot.evaluation.interactive import (
    NOT_AT_FLAGS,
    PARTNER_NO_DIAMOND,
    ROBOT_NO_DIAMOND,
    SAME_DIAMOND,
    WRONG_DIAMOND,
    InteractiveResult,
    failure_causes,
)


def test_played_strategy_reads_the_robots_diamond_and_who_held_one_first():
    # Robot on D1 after the human (strategy 0), robot on D1 first (1), robot on D0 after the human (2),
    # robot on D0 first (3), robot never held one (-1).
    first_pick = np.array([[10, 40], [40, 10], [10, 40], [-1, 5], [12, -1]])
    robot_diamond = np.array([1, 1, 0, 0, -1])
    result = InteractiveResult(
        success=np.zeros(5, dtype=bool),
        lengths=np.full(5, 300),
        failures=np.full(5, NOT_AT_FLAGS),
        robot_diamond=robot_diamond,
        human_diamond=np.array([0, 0, 1, -1, 0]),
        first_pick=first_pick,
    )
    assert result.played_strategy.tolist() == [0, 1, 2, 3, -1]


def test_failure_causes_name_the_first_thing_left_undone():
    success = np.array([True, False, False, False, False, False])
    human = np.array([0, -1, 0, 1, 1, 1])
    robot = np.array([1, -1, -1, 1, 0, 0])
    strategies = np.array([0, 0, 0, 2, 0, 2])  # strategy 2: the human fetches D1, the robot D0
    causes = failure_causes(success, human, robot, strategies)
    expected = ["", PARTNER_NO_DIAMOND, ROBOT_NO_DIAMOND, SAME_DIAMOND, WRONG_DIAMOND, NOT_AT_FLAGS]
    assert causes.tolist() == expected
    # Without the partner's strategy (self-play), a robot on the "wrong" diamond is not a cause.
    assert failure_causes(success, human, robot, None)[4] == NOT_AT_FLAGS
