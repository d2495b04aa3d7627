"""Gymnasium face of the handover: one ``HandoverTask`` (``env.sim``) each, its 28-D frame as ``agent_pos``.

``lerobot-eval`` builds a vector of these through ``gymnasium.make`` (see ``envs/configs.py``); the GAIL
trainer drives several at once through ``vector.HandoverVectorSim``. An episode ends with success
(``info["is_success"]``), with a failure (the hammer dropped, or the physics blew up: ``info["failure"]``
says which), or at the ``TimeLimit`` the registered id carries.
"""

from __future__ import annotations

import logging
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from robosuite.utils.binding_utils import MjRenderContextOffscreen

from cogail_lerobot.envs.handover import DEFAULT_CONTROLLER, FPS, TASK_DESCRIPTION
from cogail_lerobot.envs.handover.state import ACTION_DIM, ACTION_NAMES, STATE_DIM, frame_state
from cogail_lerobot.envs.handover.task import HOLD_STEPS, ROLES, HandoverTask, check_role

RENDER_SIZE = (480, 640)
RENDER_CAMERA = "frontview"

logger = logging.getLogger(__name__)


class HandoverEnv(gym.Env):
    """Two Panda arms, arm 0 driven by the human half of the joint 14-D action, arm 1 by the robot half.

    Args:
        role: who gives (0 = the human, 1 = the robot) in every episode, or ``None`` to draw it per
            episode from the env's generator. ``reset(options={"role": r})`` overrides it for one
            episode; setting ``role_setting`` changes it for the following ones.
        render_mode: ``"rgb_array"`` for videos (needs ``MUJOCO_GL=egl`` or ``osmesa`` headless), or None.
        hold_steps: steps the handed-over state must last to succeed.
        hard_reset: rebuild the MuJoCo model at every reset (~0.6 s); ``False`` (the default) swaps each
            episode's hammer into the compiled scene (~15 ms), which gives the same episode for a seed.
        controller: the arms' controller, ``"osc"`` (robosuite's OSC_POSE) or ``"osc_held"`` (the same
            law with its matrices held over each control step, about twice as fast).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}
    task = task_description = TASK_DESCRIPTION

    def __init__(
        self,
        role: int | None = 0,
        render_mode: str | None = None,
        hold_steps: int = HOLD_STEPS,
        hard_reset: bool = False,
        controller: str = DEFAULT_CONTROLLER,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}."
            )
        self.render_mode = render_mode
        self.role_setting = role
        self.sim = HandoverTask(
            role=0 if role is None else role,
            hold_steps=hold_steps,
            hard_reset=hard_reset,
            controller=controller,
        )
        """The robosuite environment behind this face."""
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {"agent_pos": spaces.Box(-np.inf, np.inf, shape=(STATE_DIM,), dtype=np.float32)}
        )
        self._state = frame_state(self.sim)
        self._ended = True

    @property
    def role(self) -> int:
        """Who gives in the current episode."""
        return self.sim.giver

    @property
    def role_setting(self) -> int | None:
        """Role of the episodes started from now on (``None``: drawn per episode)."""
        return self._role_setting

    @role_setting.setter
    def role_setting(self, role: int | None) -> None:
        self._role_setting = self.check_role_setting(role)

    @staticmethod
    def check_role_setting(role: int | None) -> int | None:
        return None if role is None else check_role(role)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        # Other options (LeRobot's rollout passes its own) are not ours to judge.
        role = (options or {}).get("role", self._role_setting)
        if role is None:
            role = int(self.np_random.integers(len(ROLES)))
        self.sim.role = check_role(role)
        self.sim.scene_rng = self.np_random
        self.sim.reset()
        self._state = frame_state(self.sim)
        self._ended = False
        return self._observation(), {"is_success": False, "failure": None, "role": self.sim.giver}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._ended:
            raise RuntimeError("The handover episode has ended (or never started); call reset() first.")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACTION_DIM,):
            raise ValueError(
                f"HandoverEnv takes one joint action of shape ({ACTION_DIM},) = [{', '.join(ACTION_NAMES)}], "
                f"got shape {action.shape}; batch episodes with a gymnasium vector env or HandoverVectorSim."
            )
        if not np.isfinite(action).all():
            bad = [ACTION_NAMES[i] for i in np.flatnonzero(~np.isfinite(action))]
            raise ValueError(f"Action has NaN or inf in {bad}; the arms need finite deltas in [-1, 1].")
        _, _, _, task_info = self.sim.step(action)
        state = frame_state(self.sim)
        failure = task_info["failure"]
        if failure is None and not np.isfinite(state).all():
            failure = "unstable"
        if failure == "unstable":
            logger.warning(
                "The handover physics became unstable at step %d (MuJoCo reset its state); the episode "
                "ends as a failure.",
                self.sim.timestep,
            )
            # MuJoCo has already reset the simulation; the last finite frame is the honest final state.
            state = self._state
        success = bool(task_info["is_success"]) and failure is None
        self._state = state
        self._ended = success or failure is not None
        info = {"is_success": success, "failure": failure, "role": self.sim.giver}
        return self._observation(), float(success), self._ended, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        sim = self.sim.sim
        # Made on first use (and again after a hard reset's new simulation), so that an env which never
        # draws needs no OpenGL at all.
        if sim._render_context_offscreen is None:
            try:
                MjRenderContextOffscreen(sim, device_id=-1)
            except Exception as error:
                raise RuntimeError(
                    f"Rendering the handover needs an OpenGL backend and none could start ({error!r}); "
                    "headless, set MUJOCO_GL=egl (with a GPU) or MUJOCO_GL=osmesa (with libosmesa6) before "
                    "starting Python, or use render_mode=None."
                ) from error
        height, width = RENDER_SIZE
        # MuJoCo's image rows start at the bottom.
        return sim.render(camera_name=RENDER_CAMERA, width=width, height=height)[::-1]

    def close(self) -> None:
        self.sim.close()

    def _observation(self) -> dict[str, np.ndarray]:
        return {"agent_pos": self._state.copy()}
