"""The batched simulators behind ``cogail train`` and the replay evaluation, one per LeRobot env type.

Both envs offer one interface: ``reset(mask) -> (N, S)`` states and ``step(actions (N, A)) -> StepResult``,
where a finished episode resets itself inside ``step``; ``FetchQuestSim`` runs in-process,
``HandoverVectorSim`` one worker process per episode. A ``TrainingEnv`` builds one from the run's env
config and says what else differs between the envs: the dataset's feature names and rate, how a
replayed demo's first scene is set up again, how many episodes replay at once, and who its scripted
demonstrators are. The LeRobot env configs (``envs/configs.py``) take their sizes, rate and step cap
from it, and the viz draws each env's episodes with the scene it names, so a new env is one new
``TrainingEnv``. (Whether the episodes in flight can be saved for an exact resume is
``EpisodeStreams.resumes_exactly``.) ``ENVS`` names every env by its short name.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from lerobot.envs.configs import EnvConfig

from cogail_lerobot.envs import handover
from cogail_lerobot.envs.fetch_quest import gym_env as fetch_gym_env
from cogail_lerobot.envs.fetch_quest import layout as fetch_layout
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim, StepResult
from cogail_lerobot.envs.handover import state as handover_state

if TYPE_CHECKING:
    from cogail_lerobot.envs.handover.vector import HandoverVectorSim

FETCH_QUEST_ENV = "cogail_fetch"
HANDOVER_ENV = "cogail_handover"


class Simulator(Protocol):
    """N episodes advancing together; finished ones reset themselves inside ``step``."""

    num_envs: int
    max_steps: int

    def reset(self, mask: np.ndarray | None = None) -> np.ndarray: ...

    def step(self, actions: np.ndarray) -> StepResult: ...


@dataclass(frozen=True)
class TrainingEnv:
    """One env as the trainer, the evaluation protocols and the rollout recordings see it."""

    name: str
    """Short name (``env=<name>`` of ``cogail train``, ``--env`` of ``cogail viz rollout``)."""
    title: str
    """What reports and recordings call it."""
    env_type: str
    """LeRobot env type (``--env.type``)."""
    gym_id: str
    """gymnasium id that LeRobot's ``make_env`` builds (``cogail/<name>-v0``)."""
    robot_type: str
    """``robot_type`` of the datasets the project's recipes write for this env."""
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]
    """Names of the per-frame state and of the joint action (the human's half first)."""
    fps: int
    """Control rate, and so the rate of its datasets and recordings."""
    max_steps: int
    """Default episode cap."""
    task: str
    """Task text of its datasets."""
    recipe: str
    """Recipe of the env's default dataset, named in error messages."""
    make: Callable[[EnvConfig | None, int, int | None, bool, bool], Simulator]
    """(env config, or None for the env's defaults; number of episodes; seed; for replay; in process) ->
    a simulator. A replay simulator draws each scene from the seed ``start_scenes`` gives it and nothing
    else; an in-process one keeps its scenes at hand for scripted agents that read them."""
    start_scenes: Callable[[Simulator, np.ndarray, np.ndarray], np.ndarray]
    """(simulator, (N,) scene seeds, (N,) roles) -> the (N, S) first states of those demos' scenes."""
    scenes_from_seeds: bool
    """A demo's first scene is drawn from its seed (its ``source_id``), so a replay needs the seed;
    otherwise every episode starts from one layout."""
    workers_per_episode: bool
    """Each episode runs in its own process, so batches are kept to the number of cores."""
    experts: str
    """Module of the env's scripted demonstrator: ``ScriptedHuman``, ``ScriptedRobot`` (one agent each,
    closed-loop on the simulation) and ``NUM_STRATEGIES``."""
    strategy_sets_role: bool
    """The role is part of the strategy (Fetch-Quest: who fetches first), not of the scene (the
    handover: who gives, which every strategy is played in)."""
    end_tells_strategy: bool
    """An episode's end says which strategy the robot played (Fetch-Quest: which diamond each agent
    held, and who first); the handover's end says only whether the hammer dropped."""
    role_meaning: str
    """What a role label says, for reports."""
    strategy_meaning: str
    """What a strategy label says, for reports."""
    scene: str
    """``module:class`` of the rerun scene that draws its episodes (``viz.scenes.scene_of``); named, not
    imported, so that envs/ never loads the viz."""
    episode_picture: str | None = None
    """``module:function`` drawing a whole episode's (T, S) states to a PNG file (``states, path ->
    path``), or None where the env has none."""
    human_hold_columns: tuple[int, ...] = ()
    """Columns of the human action that keep their last value while the human holds still (the gripper
    command: a zero would half-open a closed hand); the others are zero."""
    for_dataset: Callable[[EnvConfig | None, Mapping[str, Any], str], EnvConfig | None] = (
        lambda env_cfg, _provenance, _where: env_cfg
    )
    """(env config or None, a dataset's provenance (``DatasetMetadata.provenance``), the dataset named for
    errors) -> the env config to play that dataset's episodes in: the handover's takes the dataset's
    controller and refuses another; Fetch-Quest has nothing to match."""

    @property
    def state_dim(self) -> int:
        return len(self.state_names)

    @property
    def action_dim(self) -> int:
        return len(self.action_names)


@contextmanager
def open_simulator(
    env: TrainingEnv,
    env_cfg: EnvConfig | None,
    num_envs: int,
    seed: int | None,
    replay: bool = False,
    in_process: bool = False,
) -> Iterator[Simulator]:
    """``env.make(...)``, whose worker processes end with the block, however it ends (``FetchQuestSim``
    has none)."""
    sim = env.make(env_cfg, num_envs, seed, replay, in_process)
    try:
        yield sim
    finally:
        close = getattr(sim, "close", None)
        if close is not None:
            close()


def _fetch_sim(
    env_cfg: EnvConfig | None, num_envs: int, seed: int | None, replay: bool, in_process: bool
) -> FetchQuestSim:
    # The game has no randomness of its own and runs in-process: the seed, a replay and in_process have
    # nothing to decide.
    max_steps = fetch_layout.MAX_STEPS if env_cfg is None else env_cfg.episode_length
    return FetchQuestSim(num_envs, max_steps=max_steps)


def _fetch_scenes(sim: FetchQuestSim, seeds: np.ndarray, roles: np.ndarray) -> np.ndarray:
    # One fixed layout; which agent fetches first lives in the demo's actions, not in the scene.
    return sim.reset()


def _handover_sim(
    env_cfg: EnvConfig | None, num_envs: int, seed: int | None, replay: bool, in_process: bool
) -> HandoverVectorSim:
    # Imported here: the vector sim loads robosuite, which a Fetch-Quest run never needs.
    from cogail_lerobot.envs.handover.vector import HandoverVectorSim

    # The registered config class, since envs/configs.py takes its sizes from this module.
    cfg = EnvConfig.get_choice_class(HANDOVER_ENV)(role=None) if env_cfg is None else env_cfg
    # Every reset, soft or hard, draws its scene (the hammer included) from the episode's seed.
    return HandoverVectorSim(
        num_envs,
        roles=cfg.role,
        max_steps=cfg.episode_length,
        hard_reset=cfg.hard_reset,
        controller=cfg.controller or handover.DEFAULT_CONTROLLER,
        seed=seed,
        backend="process" if in_process else cfg.backend,  # in-process players step no workers
        ray_address=cfg.ray_address,
        in_process=in_process,
    )


def _handover_for_dataset(env_cfg: EnvConfig | None, provenance: Mapping[str, Any], where: str) -> EnvConfig:
    """The env config with the arms' controller the dataset was made with (``handover.dataset_controller``);
    an explicit other controller is refused."""
    made_with = handover.dataset_controller(provenance, where)
    cfg = EnvConfig.get_choice_class(HANDOVER_ENV)(role=None) if env_cfg is None else env_cfg
    if cfg.controller is None:
        return dataclasses.replace(cfg, controller=made_with)
    if cfg.controller != made_with:
        raise ValueError(
            f"{where} was recorded with the arms' controller {made_with!r}, but the env asks for "
            f"{cfg.controller!r}: its actions would move the arms differently. Leave env.controller unset "
            f"to take the dataset's (or set --env.controller={made_with}), or rebuild the dataset with "
            f"`controller: {cfg.controller}` in its recipe."
        )
    return cfg


def _handover_scenes(sim: HandoverVectorSim, seeds: np.ndarray, roles: np.ndarray) -> np.ndarray:
    """The scenes the demonstrators started from: each demo's role and its seed (its ``source_id``),
    which draws the hammer, its pose and the arms' joint noise (``experts.handover.play``)."""
    return sim.reset_to_scenes(seeds, roles)


FETCH_QUEST = TrainingEnv(
    name="fetch_quest",
    title="2D-Fetch-Quest",
    env_type=FETCH_QUEST_ENV,
    gym_id=fetch_gym_env.GYM_ID,
    robot_type="cogail_fetch_quest",
    state_names=tuple(fetch_layout.STATE_NAMES),
    action_names=tuple(fetch_layout.ACTION_NAMES),
    fps=fetch_gym_env.FPS,
    max_steps=fetch_layout.MAX_STEPS,
    task=fetch_layout.TASK,
    recipe="fetch_quest",
    make=_fetch_sim,
    start_scenes=_fetch_scenes,
    scenes_from_seeds=False,
    workers_per_episode=False,
    experts="cogail_lerobot.experts.fetch_quest",
    strategy_sets_role=True,
    end_tells_strategy=True,
    role_meaning="who fetches first (0 = the human)",
    strategy_meaning="strategy s: the human fetches D(s // 2), role s % 2",
    scene="cogail_lerobot.viz.scene_fetch:FetchQuestScene",
    episode_picture="cogail_lerobot.envs.fetch_quest.render:render_episode_png",
)
HANDOVER = TrainingEnv(
    name="handover",
    title="the robosuite handover",
    env_type=HANDOVER_ENV,
    gym_id=handover.GYM_ID,
    robot_type="cogail_handover_panda",
    state_names=tuple(handover_state.STATE_NAMES),
    action_names=tuple(handover_state.ACTION_NAMES),
    fps=handover.FPS,
    max_steps=handover.MAX_STEPS,
    task=handover.TASK_DESCRIPTION,
    recipe="handover",
    make=_handover_sim,
    start_scenes=_handover_scenes,
    scenes_from_seeds=True,
    workers_per_episode=True,
    experts="cogail_lerobot.experts.handover",
    strategy_sets_role=False,
    end_tells_strategy=False,
    role_meaning="who gives (0 = the human)",
    strategy_meaning="strategy s: where the giver offers the hammer, 0-3 = low left, low right, high left, "
    "high right",
    scene="cogail_lerobot.viz.scene_handover:HandoverScene",
    human_hold_columns=(handover_state.ARM_ACTIONS.index("gripper"),),
    for_dataset=_handover_for_dataset,
)
ENVS = {env.name: env for env in (FETCH_QUEST, HANDOVER)}
"""The project's envs, by short name."""
TRAINING_ENVS = {env.env_type: env for env in ENVS.values()}
"""The envs the trainer simulates, by LeRobot env type."""


def env_named(name: str) -> TrainingEnv:
    """The env of short name ``name`` (``--env`` of the viz commands)."""
    if name not in ENVS:
        raise ValueError(f"Unknown env {name!r}; choose one of {tuple(ENVS)}.")
    return ENVS[name]


def training_env(env_cfg: EnvConfig | None) -> TrainingEnv:
    """The env of a run's ``--env.type`` (none given: 2D-Fetch-Quest)."""
    if env_cfg is None:
        return FETCH_QUEST
    if env_cfg.type not in TRAINING_ENVS:
        raise ValueError(
            f"The GAIL trainer simulates the env types {sorted(TRAINING_ENVS)}; --env.type={env_cfg.type} "
            "is not one of them."
        )
    return TRAINING_ENVS[env_cfg.type]


def dataset_env(robot_type: str | None, where: str) -> TrainingEnv:
    """The env whose recipes write datasets of ``robot_type`` (``meta/info.json``)."""
    for env in TRAINING_ENVS.values():
        if env.robot_type == robot_type:
            return env
    known = ", ".join(f"{env.robot_type} ({env.name})" for env in TRAINING_ENVS.values())
    raise ValueError(
        f"{where} has robot_type {robot_type!r}, which is none of the project's envs ({known}); name the "
        "env explicitly (--env.type=cogail_fetch or cogail_handover)."
    )


def replay_batch_size(env: TrainingEnv, num_demos: int, workers: int | None = None) -> int:
    """Episodes replayed at once: all of them in-process, else one per worker process (default: one per
    core), spread evenly over the batches."""
    if not env.workers_per_episode:
        return num_demos
    workers = max(1, min(num_demos, workers or os.cpu_count() or 1))
    batches = -(-num_demos // workers)
    return -(-num_demos // batches)
