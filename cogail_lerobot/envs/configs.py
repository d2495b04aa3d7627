"""LeRobot env configs of the project, so ``--env.type=cogail_fetch`` / ``cogail_handover`` work in
lerobot-eval and training."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.envs.fetch_quest.gym_env import FPS, GYM_ID
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, MAX_STEPS, STATE_DIM
from cogail_lerobot.envs.handover import BACKENDS as HANDOVER_BACKENDS
from cogail_lerobot.envs.handover import FPS as HANDOVER_FPS
from cogail_lerobot.envs.handover import GYM_ID as HANDOVER_GYM_ID
from cogail_lerobot.envs.handover import MAX_STEPS as HANDOVER_MAX_STEPS
from cogail_lerobot.envs.handover.state import ACTION_NAMES as HANDOVER_ACTION_NAMES
from cogail_lerobot.envs.handover.state import STATE_DIM as HANDOVER_STATE_DIM

_NAMESPACE, _TASK = GYM_ID.split("/")
_HANDOVER_TASK = HANDOVER_GYM_ID.removeprefix(f"{_NAMESPACE}/")  # both envs live in the cogail namespace


@dataclass
class _CogailEnvConfig(EnvConfig):
    """What the project's env configs share: validation, the package that registers the gym ids, and
    gym kwargs for the step cap and rendering. Subclasses set ``task``, ``fps``, ``episode_length`` and
    the features."""

    episode_length: int = 300
    render_mode: str | None = "rgb_array"

    def __post_init__(self):
        if self.episode_length < 1:
            raise ValueError(f"episode_length must be at least 1 step, got {self.episode_length}.")
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}.")
        if self.render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be 'rgb_array' or null, got {self.render_mode!r}.")

    @property
    def package_name(self) -> str:
        # Imported by LeRobot when the gym id is missing; importing it registers the id.
        return "cogail_lerobot.envs"

    @property
    def gym_id(self) -> str:
        return f"{_NAMESPACE}/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {"render_mode": self.render_mode, "max_episode_steps": self.episode_length}


@EnvConfig.register_subclass("cogail_fetch")
@dataclass
class FetchQuestEnvConfig(_CogailEnvConfig):
    """Co-GAIL's 2D-Fetch-Quest (``cogail/FetchQuest-v0``): joint 4-D action, 10-D state, 300-step cap.

    Args:
        task: gymnasium env name inside the ``cogail`` namespace.
        fps: playback rate of rendered rollouts (eval videos).
        episode_length: step cap applied by gymnasium's ``TimeLimit``; the original game's is 300.
        render_mode: ``"rgb_array"`` for eval videos, or ``None`` to never draw.
    """

    task: str | None = _TASK
    fps: int = FPS
    episode_length: int = MAX_STEPS
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(len(ACTION_NAMES),)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,)),
        }
    )
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION, "agent_pos": OBS_STATE})


@EnvConfig.register_subclass("cogail_handover")
@dataclass
class HandoverEnvConfig(_CogailEnvConfig):
    """robosuite two-arm handover (``cogail/Handover-v0``): joint 14-D action, 28-D state, 300-step cap.

    Args:
        task: gymnasium env name inside the ``cogail`` namespace.
        fps: playback rate of rendered rollouts (eval videos); the arms always run at 20 Hz.
        episode_length: step cap applied by gymnasium's ``TimeLimit``.
        role: who gives, 0 = the human (arm 0), 1 = the robot (arm 1), or null to draw it per episode.
        hard_reset: rebuild the MuJoCo model at every reset, drawing a new hammer size (~0.4 s a reset).
        render_mode: ``"rgb_array"`` for eval videos (headless: ``MUJOCO_GL=egl``), or ``None``.
        backend: the trainer's simulator workers: "process" (one process per episode on this machine) or
            "ray" (one Ray actor per episode, anywhere in a Ray cluster; needs the ``ray`` extra).
        ray_address: with ``backend=ray``, the cluster to join (default: ``$RAY_ADDRESS``, else the cluster
            started on this node, else a new local Ray instance).
    """

    task: str | None = _HANDOVER_TASK
    fps: int = HANDOVER_FPS
    episode_length: int = HANDOVER_MAX_STEPS
    role: int | None = 0
    hard_reset: bool = True
    backend: str = "process"
    ray_address: str | None = None
    features: dict[str, PolicyFeature] = field(
        default_factory=lambda: {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(len(HANDOVER_ACTION_NAMES),)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(HANDOVER_STATE_DIM,)),
        }
    )
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION, "agent_pos": OBS_STATE})

    def __post_init__(self):
        super().__post_init__()
        if self.role not in (None, 0, 1):
            raise ValueError(
                f"role must be 0 (the human gives), 1 (the robot gives) or null, got {self.role!r}."
            )
        if self.backend not in HANDOVER_BACKENDS:
            raise ValueError(
                f"backend must be one of {HANDOVER_BACKENDS} (the simulator workers), got {self.backend!r}."
            )

    @property
    def gym_kwargs(self) -> dict:
        return {**super().gym_kwargs, "role": self.role, "hard_reset": self.hard_reset}
