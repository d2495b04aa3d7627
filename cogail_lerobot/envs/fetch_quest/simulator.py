"""Batched 2D-Fetch-Quest: N episodes advance in one vectorised numpy step.

Positions are integer tenths of a cell (the game lives on the 0.1 grid), stored with the episode axis
last so every operation runs over contiguous length-N rows. Collision correction is one lookup in the
precomputed ``MoveTable``; everything else is a handful of array comparisons. The rules and their
order are those of ``reference.ReferenceFetchQuest``, which the tests hold this simulator to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cogail_lerobot.envs.fetch_quest.layout import (
    ACTION_LIMIT,
    DEFAULT_LEVEL,
    MAX_STEPS,
    STATE_DIM,
    Level,
)
from cogail_lerobot.envs.fetch_quest.moves import door_code, move_table

# Radii of the rules in tenths: |diff| < 0.15 means within one tenth, |diff| < 0.5 within four.
_PICK_TENTHS = 1
_BUTTON_TENTHS = 4
_SEPARATION_TENTHS = 50


@dataclass
class StepResult:
    """What one batched step returns; arrays have a leading episode axis."""

    states: np.ndarray
    """(N, 10) float32: state after the step, or the first state of the next episode where one ended."""
    success: np.ndarray
    """(N,) bool: the episode was completed by this step."""
    truncated: np.ndarray
    """(N,) bool: the episode hit the step cap without success."""
    final_states: np.ndarray
    """(N, 10) float32: the state reached by this step, before any reset (for bootstrapping)."""

    @property
    def done(self) -> np.ndarray:
        return self.success | self.truncated


class FetchQuestSim:
    """N independent Fetch-Quest episodes; finished ones reset themselves inside ``step``."""

    def __init__(self, num_envs: int, level: Level = DEFAULT_LEVEL, max_steps: int = MAX_STEPS):
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}.")
        self.num_envs, self.level, self.max_steps = num_envs, level, max_steps
        self.table = move_table(level)
        self._zones = _zone_table(level, self.table.lo, self.table.hi)
        self._zone_origin = self.table.lo * (self._zones.shape[1] + 1)
        n = num_envs
        # One (8, N) array in the state's order: human, robot, D1, D0 (col, row each).
        self._pos = np.empty((8, n), dtype=np.int32)
        self.agents = self._pos[0:4].reshape(2, 2, n)
        """(agent, col/row, N) positions in tenths; agent 0 is the human. A view of the state array."""
        self.diamonds = self._pos[4:8].reshape(2, 2, n)[::-1]
        """(diamond, col/row, N) positions in tenths; diamond 0 is D0 at (8, 2). A view."""
        self.door_open = np.empty((2, n), dtype=bool)
        self.held = np.empty((2, n), dtype=np.int32)
        """(agent, N) index of the diamond each agent holds, -1 for none."""
        self.steps = np.empty(n, dtype=np.int64)
        self._start = np.array([*level.human_start, *level.robot_start], dtype=np.int32)
        self._diamond_home = level.diamonds.astype(np.int32)
        self._diamond_ids = np.arange(len(level.diamonds))[:, None]
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> np.ndarray:
        """Reset all episodes (or those where ``mask`` is True); returns the (N, 10) states."""
        idx = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self._pos[0:4, idx] = self._start[:, None] * 10
        self.diamonds[..., idx] = self._diamond_home[:, :, None] * 10
        self.door_open[:, idx] = False
        self.held[:, idx] = -1
        self.steps[idx] = 0
        return self.states()

    def states(self) -> np.ndarray:
        """(N, 10) float32 states in the original order: agents, D1, D0 (each /10), door1, door0."""
        out = np.empty((self.num_envs, STATE_DIM), dtype=np.float32)
        out[:, :8] = _STATE_OF_TENTHS.take(self._pos + _TENTHS_OFFSET).T
        out[:, 8] = self.door_open[1]
        out[:, 9] = self.door_open[0]
        return out

    def step(self, actions: np.ndarray) -> StepResult:
        """Advance every episode by one joint action (N, 4) = [h_dcol, h_drow, r_dcol, r_drow]."""
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, 4):
            raise ValueError(f"actions must have shape ({self.num_envs}, 4), got {actions.shape}.")
        if not np.isfinite(actions).all():
            raise ValueError("actions contain NaN or inf; the game needs finite deltas.")
        # Clip, then round to 0.1 in float32 as the original does; keep the tenths as integers.
        scaled = np.array(actions.T, dtype=np.float32, order="C")  # a copy: never edit the caller's array
        np.clip(scaled, -ACTION_LIMIT, ACTION_LIMIT, out=scaled)
        scaled *= np.float32(10)
        tenths = np.rint(scaled, out=scaled).reshape(2, 2, -1)
        # Agents never block each other and both move against the previous step's doors, so the two
        # corrections are independent lookups done together; human-then-robot order only matters for
        # a diamond both hold, whose two moves add up either way.
        moved = self.table.lookup(door_code(self.door_open), self.agents, tenths)
        self.agents += moved
        # A held diamond moves with its holder (by both agents' moves if both hold it).
        carried = self.held[:, None] == self._diamond_ids  # (agent, diamond, N)
        self.diamonds += carried[0][:, None] * moved[0] + carried[1][:, None] * moved[1]
        self._update_contacts()
        success = self._success()
        self.steps += 1
        truncated = self.steps >= self.max_steps
        if success.any():
            truncated &= ~success
        final_states = self.states()
        done = success | truncated
        states = self.reset(done) if done.any() else final_states
        return StepResult(states, success, truncated, final_states)

    def _update_contacts(self) -> None:
        zones = self._zones.take(
            self.agents[:, 0] * self._zones.shape[1] + self.agents[:, 1] - self._zone_origin
        )
        self._agent_zones = zones
        pressed = zones[0] | zones[1]
        np.bitwise_and(pressed, _ON_BUTTON0, out=self.door_open[0], casting="unsafe")
        np.greater(pressed & _ON_BUTTON1, 0, out=self.door_open[1])
        # Within 0.15 of a diamond on both axes (|gap| <= r as one unsigned comparison: gap + r wraps
        # to a huge number when gap < -r); the first diamond in the level's order (D0) wins.
        gap = self.agents[:, None] - self._pos[4:8].reshape(1, 2, 2, -1)  # (agent, D1/D0, col/row, N)
        gap += _PICK_TENTHS
        close = gap.view(np.uint32) <= 2 * _PICK_TENTHS
        near = (close[:, :, 0] & close[:, :, 1]).view(np.uint8)
        self.held[:] = _HELD_OF_NEAR.take(near[:, 0] + (near[:, 1] << 1))

    def _success(self) -> np.ndarray:
        on_flags = (self._agent_zones[0] & self._agent_zones[1] & _ON_FLAG).astype(bool)
        if not on_flags.any():  # by far the common case: skip the rest of the test
            return on_flags
        apart = (np.abs(self.agents[0] - self.agents[1]) > _SEPARATION_TENTHS).all(axis=0)
        return on_flags & apart & (self.held >= 0).all(axis=0)


_ON_BUTTON0, _ON_BUTTON1, _ON_FLAG = 1, 2, 4
_HELD_OF_NEAR = np.array([-1, 1, 0, 0], dtype=np.int32)
"""Held diamond by (near D1) + 2 (near D0): D0, first in the level's order, wins when both are near."""

# State entry of every position in tenths, computed once as the original does — float(col) / 10.0 with
# col = tenths / 10 as a float64, then float32 — so a state costs one lookup. Agents stay inside the
# level; a diamond only leaves it by a few cells when both agents hold it, far inside this range.
_TENTHS_OFFSET = 2**15
_STATE_OF_TENTHS = (np.arange(-_TENTHS_OFFSET, _TENTHS_OFFSET) / 10.0 / 10.0).astype(np.float32)


def _zone_table(level: Level, lo: int, hi: int) -> np.ndarray:
    """zones[col - lo, row - lo]: bits for standing on button 0, button 1, or any flag, per position."""
    grid = np.arange(lo, hi + 1)
    col, row = np.meshgrid(grid, grid, indexing="ij")

    def near(cells: np.ndarray, radius: int) -> np.ndarray:
        cells = cells[:, :, None, None] * 10
        return (np.abs(col - cells[:, 0]) <= radius) & (np.abs(row - cells[:, 1]) <= radius)

    buttons = near(level.buttons, _BUTTON_TENTHS)
    zones = (
        buttons[0] * _ON_BUTTON0
        + buttons[1] * _ON_BUTTON1
        + near(level.flags, _PICK_TENTHS).any(0) * _ON_FLAG
    )
    return zones.astype(np.uint8)
