"""One demonstration episode in memory, the unit passed from demonstrators and converters to the writer."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Episode:
    """A recorded two-agent episode.

    Frame t pairs the state observed before acting (``states[t]``) with the joint action applied from
    it (``actions[t]``), which is how LeRobot stores ``observation.state`` and ``action`` per frame.
    """

    states: np.ndarray
    """(T, state_dim) float32 per-frame states."""
    actions: np.ndarray
    """(T, action_dim) float32 joint actions, human half first."""
    success: bool
    """Whether the last action completed the task."""
    strategy: int
    """Strategy label of the demonstration (0-based)."""
    role: int
    """Role label: for Fetch-Quest 0 = human fetches first, 1 = robot fetches first."""
    task: str
    """Natural-language task string stored per episode."""
    source_id: int = -1
    """Id of the demonstration in its source (seed index, or the original file id)."""
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.states.ndim != 2 or self.actions.ndim != 2 or len(self.states) != len(self.actions):
            raise ValueError(
                f"Episode needs states (T, S) and actions (T, A) with the same T; got "
                f"{self.states.shape} and {self.actions.shape}."
            )
        if len(self.states) == 0:
            raise ValueError("Episode has no frames.")

    def __len__(self) -> int:
        return len(self.states)
