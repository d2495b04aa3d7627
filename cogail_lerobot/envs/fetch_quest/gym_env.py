"""Gymnasium face of 2D-Fetch-Quest: one episode of the batched simulator per env, for LeRobot.

``lerobot-eval`` builds a vector of these through ``gymnasium.make`` (see ``envs/configs.py``). The action
is the joint ``[h_dcol, h_drow, r_dcol, r_drow]``; the observation's ``agent_pos`` is the 10-D frame that
LeRobot maps to ``observation.state``. Training rollouts drive ``FetchQuestSim`` directly, batched.
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cogail_lerobot.envs.fetch_quest.layout import DEFAULT_LEVEL, MAX_STEPS, STATE_DIM, Level
from cogail_lerobot.envs.fetch_quest.render import render_state
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim

GYM_ID = "cogail/FetchQuest-v0"
FPS = 10
"""Playback rate of rendered episodes; the game itself has no clock, one step is one frame."""
TASK_DESCRIPTION = "Fetch both diamonds, opening each other's doors, and carry them to opposite flags."


class FetchQuestEnv(gym.Env):
    """Co-GAIL's two-agent Fetch-Quest as a gymnasium env; reward 1 and termination on success.

    The step cap is not enforced here: ``GYM_ID`` is registered with ``max_episode_steps=300`` so that
    gymnasium's ``TimeLimit`` truncates, as LeRobot expects (``lerobot-eval`` reads its cap).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}
    task = task_description = TASK_DESCRIPTION

    def __init__(self, render_mode: str | None = None, level: Level = DEFAULT_LEVEL):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}."
            )
        self.render_mode = render_mode
        self.sim = FetchQuestSim(num_envs=1, level=level, max_steps=sys.maxsize)
        """The one-episode simulator; its own cap is out of reach since TimeLimit owns truncation."""
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        # Agents stay inside the outer walls (cells 1..8) and a diamond moves at most one extra delta
        # beyond its carriers, so every entry (positions / 10, door flags) lies in [0, 1].
        self.observation_space = spaces.Dict(
            {"agent_pos": spaces.Box(0.0, 1.0, shape=(STATE_DIM,), dtype=np.float32)}
        )
        self._state = self.sim.states()[0]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        # The layout is deterministic: the seed only seeds ``np_random`` for callers that use it.
        super().reset(seed=seed)
        self._state = self.sim.reset()[0]
        return self._observation(), {"is_success": False}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (4,):
            raise ValueError(
                f"FetchQuestEnv takes one joint action of shape (4,) = [h_dcol, h_drow, r_dcol, r_drow], "
                f"got shape {action.shape}; batch episodes with a gymnasium vector env or FetchQuestSim."
            )
        result = self.sim.step(action[None])
        # The simulator has already reset a finished episode; the caller must see where it ended.
        self._state = result.final_states[0]
        success = bool(result.success[0])
        return self._observation(), float(success), success, False, {"is_success": success}

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        return render_state(self._state, self.sim.level)

    def _observation(self) -> dict[str, np.ndarray]:
        return {"agent_pos": self._state.copy()}


def register_gym_env() -> None:
    """Register ``GYM_ID`` unless it already is, so repeated imports or reloads never warn."""
    if GYM_ID not in gym.registry:
        gym.register(id=GYM_ID, entry_point=f"{__name__}:FetchQuestEnv", max_episode_steps=MAX_STEPS)
