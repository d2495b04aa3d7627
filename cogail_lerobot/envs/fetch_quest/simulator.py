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
    HISTORY,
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
        self._start = np.array([level.human_start, level.robot_start], dtype=np.intp)[:, :, None] * 10
        self._diamond_home = level.diamonds.astype(np.intp)[:, :, None] * 10
        self._buttons = level.buttons.astype(np.intp)[:, :, None] * 10
        self._flags = level.flags.astype(np.intp)[:, :, None] * 10
        n = num_envs
        self.agents = np.empty((2, 2, n), dtype=np.intp)
        """(agent, col/row, N) positions in tenths; agent 0 is the human."""
        self.diamonds = np.empty((2, 2, n), dtype=np.intp)
        """(diamond, col/row, N) positions in tenths; diamond 0 is D0 at (8, 2)."""
        self.door_open = np.empty((2, n), dtype=bool)
        self.held = np.empty((2, n), dtype=np.intp)
        """(agent, N) index of the diamond each agent holds, -1 for none."""
        self.steps = np.empty(n, dtype=np.int64)
        self.reset()

    def reset(self, mask: np.ndarray | None = None) -> np.ndarray:
        """Reset all episodes (or those where ``mask`` is True); returns the (N, 10) states."""
        idx = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self.agents[..., idx] = self._start
        self.diamonds[..., idx] = self._diamond_home
        self.door_open[:, idx] = False
        self.held[:, idx] = -1
        self.steps[idx] = 0
        return self.states()

    def states(self) -> np.ndarray:
        """(N, 10) float32 states in the original order: agents, D1, D0 (each /10), door1, door0."""
        positions = np.concatenate([self.agents.reshape(4, -1), self.diamonds[::-1].reshape(4, -1)])
        out = np.empty((self.num_envs, STATE_DIM), dtype=np.float32)
        out[:, :8] = (positions / 10.0 / 10.0).T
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
        clipped = np.clip(actions.astype(np.float32), -ACTION_LIMIT, ACTION_LIMIT)
        tenths = np.rint(clipped * np.float32(10)).astype(np.intp).T
        doors = door_code(self.door_open)  # both agents move against the previous step's doors
        for agent in range(2):
            pos = self.agents[agent]
            dcol, drow = self.table.lookup(doors, pos[0], pos[1], tenths[2 * agent], tenths[2 * agent + 1])
            pos[0] += dcol
            pos[1] += drow
            for diamond in range(2):
                carried = self.held[agent] == diamond
                self.diamonds[diamond, 0] += dcol * carried
                self.diamonds[diamond, 1] += drow * carried
        self._update_contacts()
        success = self._success()
        self.steps += 1
        truncated = ~success & (self.steps >= self.max_steps)
        final_states = self.states()
        done = success | truncated
        states = self.reset(done) if done.any() else final_states
        return StepResult(states, success, truncated, final_states)

    def _near(self, targets: np.ndarray, radius: int) -> np.ndarray:
        """(agent, target, N) bool: agent within ``radius`` tenths of each target on both axes."""
        diff = np.abs(self.agents[:, None] - targets[None])
        return (diff[:, :, 0] <= radius) & (diff[:, :, 1] <= radius)

    def _update_contacts(self) -> None:
        self.door_open[:] = self._near(self._buttons, _BUTTON_TENTHS).any(axis=0)
        near_diamond = self._near(self.diamonds, _PICK_TENTHS)
        # The first diamond in the level's order wins when an agent is near both.
        self.held[:] = np.where(near_diamond[:, 0], 0, np.where(near_diamond[:, 1], 1, -1))

    def _success(self) -> np.ndarray:
        on_flag = self._near(self._flags, _PICK_TENTHS).any(axis=1)
        apart = np.abs(self.agents[0] - self.agents[1]) > _SEPARATION_TENTHS
        return on_flag.all(axis=0) & (self.held >= 0).all(axis=0) & apart.all(axis=0)


class StateHistory:
    """The last K frames of state per episode, zero-padded at episode start, newest last: (N, K*10)."""

    def __init__(self, num_envs: int, history: int = HISTORY, state_dim: int = STATE_DIM):
        self.state_dim = state_dim
        self.buffer = np.zeros((num_envs, history * state_dim), dtype=np.float32)

    def reset(self, states: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Start the history of all episodes (or the masked ones) from their first state."""
        if mask is None:
            self.buffer[:] = 0.0
            self.buffer[:, -self.state_dim :] = states
        else:
            self.buffer[mask] = 0.0
            self.buffer[mask, -self.state_dim :] = states[mask]
        return self.buffer

    def push(self, states: np.ndarray, new_episode: np.ndarray | None = None) -> np.ndarray:
        """Append one frame; rows where ``new_episode`` is True restart from ``states``."""
        d = self.state_dim
        self.buffer[:, :-d] = self.buffer[:, d:]
        self.buffer[:, -d:] = states
        if new_episode is not None and new_episode.any():
            self.reset(states, new_episode)
        return self.buffer
