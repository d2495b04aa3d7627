"""The choose / play / review session in the robosuite handover: the person drives the human arm (arm 0).

Everything but the game's hooks is ``Session``'s. The scene is one in-process ``HandoverVectorSim``
episode (the scripted robot reads its simulation), drawn by robosuite's front camera; the person's
arm is robosuite's keyboard device (``ArmKeyboard``). The giver is the ``role`` asked for, or drawn
per episode, and the panel says which it is. Enter starts an episode of a fixed strategy and q restarts
one (robosuite's reset key): Space and r belong to the arm's gripper and roll.

The episode's last frame cannot be drawn after it ends (the simulator has already started the next
scene), so the review shows the frame before the last step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cogail_lerobot.envs.handover import FPS, MAX_STEPS
from cogail_lerobot.envs.handover.env import RENDER_SIZE, TASK_DESCRIPTION
from cogail_lerobot.envs.handover.state import AGENT_COLUMNS, AGENT_DIM
from cogail_lerobot.envs.handover.vector import HandoverStepResult, HandoverVectorSim
from cogail_lerobot.experts.handover import NUM_STRATEGIES, STRATEGIES
from cogail_lerobot.humans.arm_keyboard import SHORT_KEY_HELP, ArmKeyboard
from cogail_lerobot.humans.session import PlayedEpisode, Session, SessionConfig, Teammate
from cogail_lerobot.humans.window import AGENT_COLORS, GameWindow, image_surface, pygame

BOARD_SIZE = (RENDER_SIZE[1], RENDER_SIZE[0])
"""(width, height) of the camera frame the window shows."""
_GRASP = AGENT_COLUMNS.index("grasp")
_OPENING = AGENT_COLUMNS.index("gripper_opening")


def open_scene(
    role: int | None = None, max_steps: int = MAX_STEPS, seed: int | None = None
) -> HandoverVectorSim:
    """The one-episode simulator of a session; ``role`` is who gives (0 the human, 1 the robot, None
    drawn per episode), ``seed`` seeds the first scene. Its camera draws a first frame now, so that a
    missing OpenGL backend is refused before any window opens."""
    sim = HandoverVectorSim(
        1,
        roles=role,
        max_steps=max_steps,
        seed=seed,
        in_process=True,
        render_mode="rgb_array",
    )
    sim.envs.envs[0].render()
    return sim


def describe_strategy(strategy: int) -> str:
    plan = STRATEGIES[strategy]
    side = "left" if plan.side > 0 else "right"
    return f"{plan.name}: the giver offers the hammer at {plan.height:.2f} m, to its {side}"


@dataclass
class PlayedHandover(PlayedEpisode):
    """One handover episode as it was played; its role is who gave, set before it started."""

    giver: int = 0
    """0: the human gave, 1: the robot."""
    failure: bool = False
    """The episode ended because the hammer dropped or the physics blew up."""

    @property
    def role(self) -> int:
        return self.giver

    @property
    def true_role(self) -> int:
        return self.giver

    @property
    def scene_role(self) -> int:
        return self.giver

    @property
    def ended_by(self) -> str:
        return "failure" if self.failure else super().ended_by

    @property
    def outcome(self) -> str:
        if self.failure:
            return f"The hammer fell after {len(self.actions)} steps"
        return super().outcome

    @property
    def task(self) -> str:
        return TASK_DESCRIPTION


class HandoverSession(Session):
    """``Session`` in the handover scene ``sim`` (from ``open_scene``; default: an ``open_scene()`` of the
    config's episode cap); the other args are ``Session``'s."""

    game_fps = FPS
    num_strategies = NUM_STRATEGIES
    start_key = pygame.K_RETURN
    restart_key = pygame.K_q

    def __init__(
        self,
        window: GameWindow,
        controls: ArmKeyboard,
        teammate: Teammate,
        config: SessionConfig,
        events: Callable[[], list[pygame.event.Event]] | None = None,
        sim: HandoverVectorSim | None = None,
    ):
        self._scene = open_scene(max_steps=config.max_steps) if sim is None else sim
        self._frame: pygame.Surface | None = None
        super().__init__(window, controls, teammate, config, events)
        self._giver = int(self.sim.roles[0])
        controls.attach(self._env.unwrapped.sim)

    @property
    def _env(self):
        """The gym env of the session's one episode."""
        return self.sim.envs.envs[0]

    def _make_sim(self) -> HandoverVectorSim:
        return self._scene

    def _reset_scene(self) -> np.ndarray:
        state = self.sim.reset()[0]
        self._giver, self._frame = int(self.sim.roles[0]), None
        self.controls.release_all()
        return state

    def _robot_move(self, move: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(move, np.float32), -1.0, 1.0)

    def _played(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        result: HandoverStepResult,
        trace: dict[str, np.ndarray],
    ) -> PlayedHandover:
        # The simulator has started the next scene, perhaps with another giver: the episode's is kept.
        success, failure = bool(result.success[0]), bool(result.failure[0])
        return PlayedHandover(
            states, actions, self._strategy, success, trace, giver=self._giver, failure=failure
        )

    def _describe(self, strategy: int) -> str:
        return describe_strategy(strategy)

    def _status_lines(self, state: np.ndarray, robot_status: str) -> list[tuple[str, tuple[int, int, int]]]:
        agents = np.asarray(state).reshape(2, AGENT_DIM)
        holds = ["holds the hammer" if a[_GRASP] > 0.5 else "holds nothing" for a in agents]
        you = "give" if self._giver == 0 else "receive"
        if self._phase == "choose" and self._env.unwrapped.role_setting is None:
            you = "give or receive (drawn)"
        opening = agents[0, _OPENING]
        return [
            (f"you (the left arm) {you}: your hand {holds[0]}, open {opening:.3f} m", AGENT_COLORS[0]),
            (f"robot ({self.teammate.title}) {holds[1]}   {robot_status}", AGENT_COLORS[1]),
        ]

    def _hint(self) -> str:
        hint = super()._hint()
        return f"{SHORT_KEY_HELP}   {hint}" if self._phase == "play" else hint

    def _board(self, state: np.ndarray) -> pygame.Surface:
        # Drawn while the scene moves; a still scene keeps its last frame (a frame costs ~0.1 s on a CPU).
        if self._phase == "play" or self._frame is None:
            self._frame = image_surface(self._env.render())
        return self._frame

    def close(self) -> None:
        self.controls.close()
        self.sim.close()
