"""Two players who only press keys: a closed-loop plan that wins every strategy at the keyboard's speed.

Tests drive the record and play windows with it, through synthetic pygame events or real key strokes
(xdotool under Xvfb), so a whole won episode goes through the same input path a person's does. Each
agent walks a waypoint list, one key per axis, and waits where the game makes it wait: at a door until
the partner stands on its button, on a button until the partner has its diamond and is out of the pocket.
The waits read the game, not the partner's plan, so one agent of the bot also plays beside a policy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HUB = (5.0, 4.0)
"""A cell every route passes through, so no straight leg grazes a wall."""
APPROACH = {0: (8.0, 4.0), 1: (1.0, 5.0)}
"""The cell in front of each diamond's door."""
POCKET = {0: (8.0, 2.0), 1: (1.0, 7.0)}
BUTTON = {0: (4.0, 1.0), 1: (6.0, 8.0)}
"""The button that opens the door of each diamond (button i opens door i)."""
FLAG = {0: (8.0, 8.0), 1: (1.0, 1.0)}
"""The flag the holder of each diamond ends on (opposite corners)."""
DIRECTIONS = ("up", "left", "down", "right")


@dataclass
class Leg:
    target: tuple[float, float]
    wait_for: str = ""
    """Before leaving ``target``: "door" (its door open) or "partner" (the partner holds a diamond outside
    the pockets)."""


def plan(diamond: int, first: bool) -> list[Leg]:
    """One agent's legs: fetch ``diamond``; ``first`` says whether it fetches before its partner."""
    other = 1 - diamond
    fetch = [
        Leg(HUB),
        Leg(APPROACH[diamond], wait_for="door"),
        Leg(POCKET[diamond]),
        Leg(APPROACH[diamond]),
    ]
    if first:
        # Straight on to the button, not through the hub the partner crosses: an agent that passes a
        # carried diamond takes hold of it too.
        return [*fetch, Leg(BUTTON[other], wait_for="partner"), Leg(FLAG[diamond])]
    return [Leg(HUB), Leg(BUTTON[other], wait_for="partner"), *fetch, Leg(FLAG[diamond])]


class KeyBot:
    """Both players of strategy s (the human fetches D(s // 2), s % 2 == 0: the human first)."""

    def __init__(self, strategy: int):
        self.strategy = strategy
        human_diamond = strategy // 2
        human_first = strategy % 2 == 0
        self.plans = [plan(human_diamond, human_first), plan(1 - human_diamond, not human_first)]
        self.legs = [0, 0]

    def keys(self, state: np.ndarray) -> list[set[str]]:
        """The directions each agent holds for the next step of ``state`` (10,)."""
        cells = np.asarray(state[:8], np.float64).reshape(4, 2) * 10.0
        agents, diamonds = cells[:2], {1: cells[2], 0: cells[3]}  # the state lists D1 before D0
        doors_open = {0: state[9] > 0.5, 1: state[8] > 0.5}
        done = [_holds_outside(agents[a], diamonds) for a in (0, 1)]
        return [self._agent_keys(a, agents[a], doors_open, done[1 - a]) for a in (0, 1)]

    def _agent_keys(self, agent: int, position: np.ndarray, doors_open: dict[int, bool], partner_done: bool):
        legs = self.plans[agent]
        while self.legs[agent] < len(legs):
            leg = legs[self.legs[agent]]
            gap = np.asarray(leg.target) - position
            if np.abs(gap).max() > 0.05:
                return _towards(gap)
            if (
                leg.wait_for == "door"
                and not doors_open[next(d for d in APPROACH if APPROACH[d] == leg.target)]
            ):
                return set()
            if leg.wait_for == "partner" and not partner_done:
                return set()
            self.legs[agent] += 1
        return set()


def _holds_outside(position: np.ndarray, diamonds: dict[int, np.ndarray]) -> bool:
    """Whether an agent at ``position`` holds a diamond (within 0.15 of it) and is past its pocket's door."""
    holds = any(np.abs(position - d).max() < 0.15 for d in diamonds.values())
    outside = all(np.abs(position - np.asarray(p)).max() > 1.05 for p in POCKET.values())
    return holds and outside


def _towards(gap: np.ndarray) -> set[str]:
    keys = set()
    if gap[0] > 0.05:
        keys.add("right")
    elif gap[0] < -0.05:
        keys.add("left")
    if gap[1] > 0.05:
        keys.add("down")
    elif gap[1] < -0.05:
        keys.add("up")
    return keys
