"""A plain, one-episode Python statement of the Fetch-Quest rules, as the original game computes them.

This is the specification the batched simulator is tested against (and from which its move table is
built): readable, slow, and faithful to the original's floating point. Positions are float64 values
on the 0.1 grid; a delta that came from an action is the action's float32 value widened to float64
(the original feeds float32 actions through numpy 1.x, which promotes to float64), and a delta the
correction produced is the float64 ``round(limit - pos, 1)``. Ties between the two correction
candidates are then broken by rounding error exactly as in the original.
"""

from __future__ import annotations

import numpy as np

from cogail_lerobot.envs.fetch_quest.layout import (
    ACTION_LIMIT,
    BUTTON_RADIUS,
    DEFAULT_LEVEL,
    FLAG_SEPARATION,
    MAX_CORRECTIONS,
    MAX_STEPS,
    PICK_RADIUS,
    Level,
)


def round1(x: float) -> float:
    """numpy's ``round(x, 1)`` (rint(10 x) / 10), which the original applies to float64 scalars."""
    return float(np.round(np.float64(x), 1))


def quantise_action(action: np.ndarray) -> np.ndarray:
    """Clip to [-0.9, 0.9] and round to 0.1 in float32, as the original does to its float32 actions."""
    a = np.clip(np.asarray(action, dtype=np.float32), -ACTION_LIMIT, ACTION_LIMIT).astype(np.float32)
    return np.round(a, 1).astype(np.float32)


def _overlaps(col: float, row: float, cell: tuple[int, int]) -> bool:
    # pygame.Rect overlap of two 1x1 boxes at 50 px per cell: open intervals on both axes. Positions
    # are on the 0.1 grid, so comparing integer tenths is exact.
    return abs(round(col * 10) - 10 * cell[0]) < 10 and abs(round(row * 10) - 10 * cell[1]) < 10


def first_blocking(col: float, row: float, blocking: list[tuple[int, int]]) -> tuple[int, int] | None:
    for cell in blocking:
        if _overlaps(col, row, cell):
            return cell
    return None


def _limit_axis(block: int, pos: float, delta: float) -> tuple[float, float]:
    """Shorten a delta along one axis so the box stops flush against the block; returns (delta, change)."""
    before, after = block - 1, block + 1
    if pos <= before < pos + delta:
        new = round1(before - pos)
    elif pos >= after > pos + delta:
        new = round1(after - pos)
    else:
        return delta, 0.0
    return new, abs(new - delta)


def correct_move(
    col: float, row: float, dcol: float, drow: float, blocking: list[tuple[int, int]]
) -> tuple[float, float]:
    """The original's collision correction of one agent's move (at most 10 passes)."""
    for _ in range(MAX_CORRECTIONS):
        block = first_blocking(round1(col + dcol), round1(row + drow), blocking)
        if block is None:
            break
        drow_a, change_a = _limit_axis(block[1], row, drow)
        dcol_b, change_b = _limit_axis(block[0], col, dcol)
        free_a = first_blocking(round1(col + dcol), round1(row + drow_a), blocking) is None
        free_b = first_blocking(round1(col + dcol_b), round1(row + drow), blocking) is None
        if free_a and free_b:
            if change_a < change_b:
                drow = drow_a
            else:
                dcol = dcol_b
        elif free_a:
            drow = drow_a
        elif free_b:
            dcol = dcol_b
        else:
            dcol, drow = dcol_b, drow_a
    return dcol, drow


class ReferenceFetchQuest:
    """One episode of Fetch-Quest, stepped one joint action at a time."""

    def __init__(self, level: Level = DEFAULT_LEVEL):
        self.level = level
        self.reset()

    def reset(self) -> np.ndarray:
        lv = self.level
        self.agents = [list(map(float, lv.human_start)), list(map(float, lv.robot_start))]
        self.diamonds = [list(map(float, d)) for d in lv.diamonds]
        self.door_open = [False] * len(lv.doors)
        self.held = [-1, -1]
        self.steps = 0
        return self.state()

    def blocking(self) -> list[tuple[int, int]]:
        walls = [tuple(w) for w in self.level.walls]
        return walls + [
            tuple(d) for d, is_open in zip(self.level.doors, self.door_open, strict=True) if not is_open
        ]

    def state(self) -> np.ndarray:
        (hc, hr), (rc, rr) = self.agents
        d0, d1 = self.diamonds
        values = [hc, hr, rc, rr, d1[0], d1[1], d0[0], d0[1]]
        doors = [float(self.door_open[1]), float(self.door_open[0])]
        return np.array([v / 10.0 for v in values] + doors, dtype=np.float32)

    def _near(self, pos: list[float], cells, radius: float) -> int:
        for i, cell in enumerate(cells):
            if abs(cell[0] - pos[0]) < radius and abs(cell[1] - pos[1]) < radius:
                return i
        return -1

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool, bool]:
        """Apply one joint action; returns (state after the move, success, truncated)."""
        a = quantise_action(action)
        blocking = self.blocking()  # door state from the end of the previous step, for both agents
        for agent in range(2):
            pos = self.agents[agent]
            dcol, drow = correct_move(pos[0], pos[1], float(a[2 * agent]), float(a[2 * agent + 1]), blocking)
            # The corrected delta is stored back into the float32 action before it is applied.
            dcol, drow = float(np.float32(dcol)), float(np.float32(drow))
            pos[0], pos[1] = round1(pos[0] + dcol), round1(pos[1] + drow)
            if self.held[agent] >= 0:
                diamond = self.diamonds[self.held[agent]]
                diamond[0], diamond[1] = round1(diamond[0] + dcol), round1(diamond[1] + drow)
        lv = self.level
        self.door_open = [False] * len(lv.doors)
        for pos in self.agents:
            button = self._near(pos, lv.buttons, BUTTON_RADIUS)
            if button >= 0:
                self.door_open[button] = True
        self.held = [self._near(pos, self.diamonds, PICK_RADIUS) for pos in self.agents]
        (hc, hr), (rc, rr) = self.agents
        on_flags = all(self._near(pos, lv.flags, PICK_RADIUS) >= 0 for pos in self.agents)
        success = (
            on_flags
            and min(self.held) >= 0
            and abs(hc - rc) > FLAG_SEPARATION
            and abs(hr - rr) > FLAG_SEPARATION
        )
        self.steps += 1
        truncated = not success and self.steps >= MAX_STEPS
        return self.state(), success, truncated
