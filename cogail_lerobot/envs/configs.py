"""LeRobot env configs of the project, so ``--env.type=cogail_fetch`` / ``cogail_handover`` work in
lerobot-eval and training. Their gym ids, rates, step caps and feature sizes are the env specs'
(``envs.simulators``); only the settings a user may change live here."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.envs.handover import BACKENDS as HANDOVER_BACKENDS
from cogail_lerobot.envs.handover import CONTROLLERS as HANDOVER_CONTROLLERS
from cogail_lerobot.envs.handover import DEFAULT_CONTROLLER as HANDOVER_DEFAULT_CONTROLLER
from cogail_lerobot.envs.simulators import FETCH_QUEST, HANDOVER, TrainingEnv

_NAMESPACE = FETCH_QUEST.gym_id.partition("/")[0]  # every env of the project lives in the cogail namespace


def _task(env: TrainingEnv) -> str:
    """The gym env name of ``env`` inside the namespace."""
    return env.gym_id.removeprefix(f"{_NAMESPACE}/")


def _features(env: TrainingEnv) -> dict[str, PolicyFeature]:
    """The joint action and the state ``env``'s gym env returns as ``agent_pos``."""
    return {
        ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(env.action_dim,)),
        "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(env.state_dim,)),
    }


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


@EnvConfig.register_subclass(FETCH_QUEST.env_type)
@dataclass
class FetchQuestEnvConfig(_CogailEnvConfig):
    """Co-GAIL's 2D-Fetch-Quest (``cogail/FetchQuest-v0``): joint 4-D action, 10-D state, 300-step cap.

    Args:
        task: gymnasium env name inside the ``cogail`` namespace.
        fps: playback rate of rendered rollouts (eval videos).
        episode_length: step cap applied by gymnasium's ``TimeLimit``; the original game's is 300.
        render_mode: ``"rgb_array"`` for eval videos, or ``None`` to never draw.
    """

    task: str | None = _task(FETCH_QUEST)
    fps: int = FETCH_QUEST.fps
    episode_length: int = FETCH_QUEST.max_steps
    features: dict[str, PolicyFeature] = field(default_factory=lambda: _features(FETCH_QUEST))
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION, "agent_pos": OBS_STATE})


@EnvConfig.register_subclass(HANDOVER.env_type)
@dataclass
class HandoverEnvConfig(_CogailEnvConfig):
    """robosuite two-arm handover (``cogail/Handover-v0``): joint 14-D action, 28-D state, 300-step cap.

    Args:
        task: gymnasium env name inside the ``cogail`` namespace.
        fps: playback rate of rendered rollouts (eval videos); the arms always run at 20 Hz.
        episode_length: step cap applied by gymnasium's ``TimeLimit``.
        role: who gives, 0 = the human (arm 0), 1 = the robot (arm 1), or null to draw it per episode.
        hard_reset: rebuild the MuJoCo model at every reset (~0.6 s) instead of swapping the seed's hammer
            into the compiled scene (~15 ms); both give the same episodes.
        controller: the arms' controller, "osc" (robosuite's OSC_POSE) or "osc_held" (its matrices held
            over each control step, about twice as fast), or null: the dataset's in training and replay
            (a dataset records which controller made it), else "osc_held".
        render_mode: ``"rgb_array"`` for eval videos (headless: ``MUJOCO_GL=egl``), or ``None``.
        backend: the trainer's simulator workers: "process" (one process per episode on this machine) or
            "ray" (one Ray actor per episode, anywhere in a Ray cluster; needs the ``ray`` extra).
        ray_address: with ``backend=ray``, the cluster to join (default: ``$RAY_ADDRESS``, else the cluster
            started on this node, else a new local Ray instance).
    """

    task: str | None = _task(HANDOVER)
    fps: int = HANDOVER.fps
    episode_length: int = HANDOVER.max_steps
    role: int | None = 0
    hard_reset: bool = False
    controller: str | None = None
    backend: str = "process"
    ray_address: str | None = None
    features: dict[str, PolicyFeature] = field(default_factory=lambda: _features(HANDOVER))
    features_map: dict[str, str] = field(default_factory=lambda: {ACTION: ACTION, "agent_pos": OBS_STATE})

    def __post_init__(self):
        super().__post_init__()
        if self.role not in (None, 0, 1):
            raise ValueError(
                f"role must be 0 (the human gives), 1 (the robot gives) or null, got {self.role!r}."
            )
        if self.controller not in (None, *HANDOVER_CONTROLLERS):
            raise ValueError(
                f"controller must be one of {HANDOVER_CONTROLLERS} or null (the dataset's), got "
                f"{self.controller!r}."
            )
        if self.backend not in HANDOVER_BACKENDS:
            raise ValueError(
                f"backend must be one of {HANDOVER_BACKENDS} (the simulator workers), got {self.backend!r}."
            )

    @property
    def gym_kwargs(self) -> dict:
        return {
            **super().gym_kwargs,
            "role": self.role,
            "hard_reset": self.hard_reset,
            "controller": self.controller or HANDOVER_DEFAULT_CONTROLLER,
        }
