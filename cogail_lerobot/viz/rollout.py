"""Policy rollouts in rerun: live episodes of a checkpoint in the batched simulator, frame by frame.

All episodes run together in one batched simulator: ``FetchQuestSim`` for 2D-Fetch-Quest, or
``HandoverVectorSim`` (one worker process per episode) for the robosuite handover. The robot always acts
with the policy mean. Who plays the human is the partner:

- ``self``: the policy plays both halves with one z per episode drawn from its prior U(-1, 1)^d; ψ's
  estimate from the human half it just chose shows how well the code can be read back (what L_z trains).
- ``replay``: the human half replays a held-out demo's actions open-loop and ψ infers z at every step
  from the history and that action (DESIGN §8, the replay evaluation); an episode ends at success, at
  the end of its demo or at the step cap. Fetch-Quest only: replaying handover demos open-loop is not
  wired up yet.
- ``scripted``: not available. The scripted demonstrator (``experts.fetch_quest.demonstrate``) plays
  both agents together: its human waits on gates tied to its own scripted robot, and it has no public
  way to act for the human alone against another robot.

The scene shows the state before every action plus the state the last action reached, so an episode
of L steps has L + 1 scene frames and L frames of actions, codes and reward. A handover episode also
ends when the hammer drops. Its scene draws the table on the side of the fixed ``role``'s giver; the
handover point is left out, as a self-play code is no strategy label. The reward is the GAIL
discriminator's logit, logged when the checkpoint comes with a discriminator (see
``find_discriminator``); without one the reward plot stays empty and the episode's table says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr
import torch
from lerobot.utils.constants import TRAINING_STATE_DIR
from safetensors.torch import load_file
from torch import nn

from cogail_lerobot.envs import handover
from cogail_lerobot.envs.fetch_quest.gym_env import FPS
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, MAX_STEPS, STATE_NAMES
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim, StateHistory
from cogail_lerobot.envs.handover import state as handover_state
from cogail_lerobot.experts.fetch_quest import TASK
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy, uniform_codes
from cogail_lerobot.viz.blueprint import SCENE, episode_layout, episodes_blueprint
from cogail_lerobot.viz.recording import (
    ENTITY_EVENTS,
    ENTITY_INFO,
    Output,
    frame_times,
    log_events,
    log_info,
    log_series,
    open_recording,
)
from cogail_lerobot.viz.scene_handover import TABLE_COLOR, TABLE_HALF_SIZE, table_centre
from cogail_lerobot.viz.scenes import SCENES

if TYPE_CHECKING:
    from cogail_lerobot.envs.handover.vector import HandoverVectorSim

PARTNERS = ("self", "replay", "scripted")
ACTION_GROUP = "action"
LATENT_GROUP = "latent"
REWARD_GROUP = "reward"
ROLLOUT_SERIES = ((ACTION_GROUP, "action"), (LATENT_GROUP, "z and ψ's estimate"), (REWARD_GROUP, "reward"))


@dataclass(frozen=True)
class RolloutEnv:
    """What a rollout needs to know of one task: its sizes, names and rate."""

    title: str
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]
    fps: float
    max_steps: int


ROLLOUT_ENVS: dict[str, RolloutEnv] = {
    "fetch_quest": RolloutEnv("2D-Fetch-Quest", tuple(STATE_NAMES), tuple(ACTION_NAMES), FPS, MAX_STEPS),
    "handover": RolloutEnv(
        "the robosuite handover",
        tuple(handover_state.STATE_NAMES),
        tuple(handover_state.ACTION_NAMES),
        handover.FPS,
        handover.MAX_STEPS,
    ),
}


@dataclass
class RolloutEpisode:
    """One recorded rollout episode of L steps."""

    states: np.ndarray
    """(L + 1, S) states: before each step, then the one the last step reached."""
    actions: np.ndarray
    """(L, A) joint actions played (the human half from the partner)."""
    z: np.ndarray
    """(L, d) code the actor was conditioned on (d = 0 without a latent code)."""
    psi: np.ndarray
    """(L, d) ψ's estimate from the history and the human action played (equal to z in replay)."""
    reward: np.ndarray | None
    """(L,) discriminator logit of each step, None without a discriminator."""
    success: bool
    ended_by: str
    """"success", "step cap", "demo ended" or (handover) "failure"."""
    demo: int | None = None
    """Dataset episode whose human actions were replayed."""
    role: int | None = None
    """Handover: who gave (0 the human, 1 the robot); None in 2D-Fetch-Quest."""

    def __len__(self) -> int:
        return len(self.actions)


def check_env(env: str) -> RolloutEnv:
    if env not in ROLLOUT_ENVS:
        raise ValueError(f"Unknown env {env!r}; choose one of {tuple(ROLLOUT_ENVS)}.")
    return ROLLOUT_ENVS[env]


def check_policy(policy: nn.Module, where: str, env: str = "fetch_quest") -> CogailPolicy:
    """The policy, after making sure it is a co-policy that reads ``env``'s raw states and actions."""
    task = check_env(env)
    if not isinstance(policy, CogailPolicy):
        raise ValueError(
            f"{where} is a {type(policy).__name__}; rollouts drive Co-GAIL co-policies (types cogail, "
            "cogail_alpha1, ma_gail, cogail_bc)."
        )
    config = policy.config
    sizes = (len(task.state_names), len(task.action_names))
    if (config.state_dim, config.action_dim) != sizes:
        raise ValueError(
            f"{where} reads {config.state_dim}-D states and acts {config.action_dim}-D, but {task.title} "
            f"has {sizes[0]}-D states and {sizes[1]}-D joint actions; pass a checkpoint trained on "
            f"{task.title} data, or the --env it was trained in."
        )
    config.check_raw_units(where)
    return policy


def find_discriminator(policy_path: Path) -> Path | None:
    """The discriminator saved beside a GAIL training checkpoint's ``pretrained_model``, if any."""
    from cogail_lerobot.gail.checkpoint import DISCRIMINATOR_FILE

    path = Path(policy_path).parent / TRAINING_STATE_DIR / DISCRIMINATOR_FILE
    return path if path.is_file() else None


def load_discriminator(path: Path, obs_dim: int, action_dim: int) -> nn.Module:
    """The trainer's discriminator from its safetensors weights; the hidden width is read from them."""
    from cogail_lerobot.gail.discriminator import Discriminator

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"Discriminator weights {path} not found; pass --discriminator PATH or omit it."
        )
    weights = load_file(path)
    first = weights.get("net.0.weight")
    if first is None or first.shape[1] != obs_dim + action_dim:
        shape = None if first is None else tuple(first.shape)
        raise ValueError(
            f"{path} is not a discriminator for this policy: its first layer has shape {shape}, but the "
            f"policy's history and joint action make {obs_dim + action_dim} inputs. Pass the discriminator "
            "saved with this checkpoint."
        )
    disc = Discriminator(obs_dim, action_dim, hidden=first.shape[0])
    disc.load_state_dict(weights)
    return disc.eval()


@torch.no_grad()
def run_rollouts(
    policy: CogailPolicy,
    partner: str,
    num_episodes: int = 4,
    demos: Sequence[np.ndarray] | None = None,
    demo_indices: Sequence[int] | None = None,
    seed: int = 0,
    discriminator: nn.Module | None = None,
    max_steps: int | None = None,
    env: str = "fetch_quest",
    role: int = 0,
    hard_reset: bool = True,
) -> list[RolloutEpisode]:
    """Play ``num_episodes`` self-play episodes, or one replay per demo in ``demos``, all batched.

    ``max_steps`` defaults to the env's episode cap; ``role`` (who gives) and ``hard_reset`` (a new
    hammer size per episode) are the handover's."""
    max_steps = check_env(env).max_steps if max_steps is None else max_steps
    if max_steps < 1:
        raise ValueError(f"--max_steps must be at least 1, got {max_steps}.")
    if partner not in PARTNERS:
        raise ValueError(f"Unknown partner {partner!r}; choose one of {PARTNERS}.")
    if partner == "scripted":
        raise ValueError(
            "--partner scripted is not available: the scripted demonstrator "
            "(cogail_lerobot.experts.fetch_quest.demonstrate) plays both agents together and cannot act "
            "for the human alone against the policy's robot. Use --partner replay (held-out demos as the "
            "human) or --partner self."
        )
    replay = partner == "replay"
    if replay and env == "handover":
        raise ValueError(
            "--partner replay is not available for --env handover yet; use --partner self (the policy "
            "plays both arms)."
        )
    if replay and not demos:
        raise ValueError("--partner replay needs demonstrations to replay: pass --dataset.root=DIR.")
    if not replay and num_episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {num_episodes}.")
    was_training = policy.training
    policy.eval()
    n = len(demos) if replay else num_episodes
    sim = _make_sim(env, n, max_steps, role, hard_reset)
    try:
        return _play(policy, sim, replay, n, demos, demo_indices, seed, discriminator, max_steps)
    finally:
        # The handover's workers are processes that must be ended; FetchQuestSim holds nothing to close.
        if hasattr(sim, "close"):
            sim.close()
        policy.train(was_training)


def _make_sim(
    env: str, n: int, max_steps: int, role: int, hard_reset: bool
) -> FetchQuestSim | HandoverVectorSim:
    if env == "handover":
        from cogail_lerobot.envs.handover.task import check_role
        from cogail_lerobot.envs.handover.vector import HandoverVectorSim

        return HandoverVectorSim(n, roles=check_role(role), max_steps=max_steps, hard_reset=hard_reset)
    return FetchQuestSim(n, max_steps=max_steps)


def _play(
    policy: CogailPolicy,
    sim: FetchQuestSim | HandoverVectorSim,
    replay: bool,
    n: int,
    demos: Sequence[np.ndarray] | None,
    demo_indices: Sequence[int] | None,
    seed: int,
    discriminator: nn.Module | None,
    max_steps: int,
) -> list[RolloutEpisode]:
    config, model = policy.config, policy.model
    device, a_h = model.log_std.device, config.human_action_dim
    history = StateHistory(n, config.history, config.state_dim)
    history.reset(sim.reset())
    if replay:
        demo_lengths = np.array([len(d) for d in demos])
        horizon = int(min(demo_lengths.max(), max_steps))
        human = np.zeros((horizon, n, a_h), dtype=np.float32)
        for e, demo in enumerate(demos):
            human[: min(len(demo), horizon), e] = demo[:horizon, :a_h]
    else:
        demo_lengths, horizon = np.full(n, max_steps), max_steps
        obs = torch.from_numpy(history.buffer).to(device)
        prior_z = uniform_codes(n, config.latent_dim, obs, torch.Generator().manual_seed(seed))

    d, s = config.latent_dim, config.state_dim
    rec_states = np.zeros((horizon, n, s), dtype=np.float32)
    rec_final = np.zeros((horizon, n, s), dtype=np.float32)
    rec_actions = np.zeros((horizon, n, config.action_dim), dtype=np.float32)
    rec_z, rec_psi = np.zeros((horizon, n, d), np.float32), np.zeros((horizon, n, d), np.float32)
    rec_reward = np.zeros((horizon, n), np.float32)
    lengths, success = np.zeros(n, np.int64), np.zeros(n, bool)
    ended_by = np.full(n, "", dtype=object)
    active = np.ones(n, bool)
    for t in range(horizon):
        obs = torch.from_numpy(history.buffer).to(device)
        if replay:
            human_t = torch.from_numpy(human[t]).to(device)
            z = _psi(model, obs, human_t)
            joint = torch.cat([human_t, model.actor(obs, z)[:, a_h:]], dim=1)
            estimate = z
        else:
            z = prior_z
            joint = model.actor(obs, z)
            estimate = _psi(model, obs, joint[:, :a_h])
        if discriminator is not None:
            rec_reward[t] = discriminator(obs, joint).cpu().numpy()
        actions = joint.cpu().numpy()
        rec_states[t], rec_actions[t] = history.buffer[:, -s:], actions
        rec_z[t], rec_psi[t] = z.cpu().numpy(), estimate.cpu().numpy()
        step = sim.step(actions)
        rec_final[t] = step.final_states
        lengths += active
        success |= step.success & active
        demo_over = t + 1 >= demo_lengths
        ended_now = active & (step.done | demo_over)
        failure = getattr(step, "failure", np.zeros(n, bool))
        ended_by[ended_now] = np.select(
            [step.success[ended_now], step.truncated[ended_now], failure[ended_now]],
            ["success", "step cap", "failure"],
            "demo ended",
        )
        active &= ~ended_now
        # Finished episodes reset inside the simulator and play on unrecorded until all are done.
        if not active.any():
            break
        history.push(step.states, new_episode=step.done)
    roles = getattr(sim, "roles", None)
    return [
        RolloutEpisode(
            states=np.concatenate([rec_states[: lengths[e], e], rec_final[lengths[e] - 1, e][None]]),
            actions=rec_actions[: lengths[e], e].copy(),
            z=rec_z[: lengths[e], e].copy(),
            psi=rec_psi[: lengths[e], e].copy(),
            reward=rec_reward[: lengths[e], e].copy() if discriminator is not None else None,
            success=bool(success[e]),
            ended_by=str(ended_by[e]),
            demo=None if demo_indices is None else int(demo_indices[e]),
            role=None if roles is None else int(roles[e]),
        )
        for e in range(n)
    ]


def _psi(model: nn.Module, obs: torch.Tensor, human: torch.Tensor) -> torch.Tensor:
    return model.psi(obs, human) if model.psi is not None else obs.new_zeros(obs.shape[0], 0)


def rollout_prefix(index: int) -> str:
    return f"rollout_{index}"


def log_rollout(
    rec: rr.RecordingStream,
    index: int,
    episode: RolloutEpisode,
    info: dict[str, object],
    title: str,
    fps: float,
    env: str = "fetch_quest",
) -> None:
    """Everything of one rollout episode under ``rollout_<index>/``."""
    scene, action_names = SCENES[env], check_env(env).action_names
    prefix = rollout_prefix(index)
    frames = np.arange(len(episode.states))
    scene_times = frame_times(frames, frames / fps)
    step_times = frame_times(frames[:-1], frames[:-1] / fps)
    scene.log_static(rec, f"{prefix}/{SCENE}")
    if episode.role is not None:
        log_table(rec, f"{prefix}/{SCENE}", episode.role)
    scene.log_frames(rec, f"{prefix}/{SCENE}", scene_times, episode.states)
    log_series(rec, f"{prefix}/{ACTION_GROUP}", step_times, episode.actions, action_names)
    latent_dim = episode.z.shape[1]
    if latent_dim:
        codes = np.concatenate([episode.z, episode.psi], axis=1)
        names = [f"z_{i}" for i in range(latent_dim)] + [f"psi_{i}" for i in range(latent_dim)]
        log_series(rec, f"{prefix}/{LATENT_GROUP}", step_times, codes, names)
    if episode.reward is not None:
        log_series(
            rec, f"{prefix}/{REWARD_GROUP}", step_times, episode.reward[:, None], ["discriminator_logit"]
        )
    log_info(rec, f"{prefix}/{ENTITY_INFO}", title, info)
    end = frames[-1:]
    log_events(rec, f"{prefix}/{ENTITY_EVENTS}", end, end / fps, [f"episode ends: {episode.ended_by}"])


def log_table(rec: rr.RecordingStream, path: str, role: int) -> None:
    """The handover table on the giver's side; unlike ``HandoverScene.log_labels`` no handover point, as
    a self-play code has no strategy label to place it by."""
    rec.log(
        f"{path}/table",
        rr.Boxes3D(
            centers=[table_centre(role)], half_sizes=[TABLE_HALF_SIZE], colors=TABLE_COLOR, fill_mode="solid"
        ),
        static=True,
    )


def _task_text(env: str) -> str:
    if env == "handover":
        # Imported here: the handover env module loads robosuite.
        from cogail_lerobot.envs.handover.env import TASK_DESCRIPTION

        return TASK_DESCRIPTION
    return TASK


def record_rollouts(
    episodes: Sequence[RolloutEpisode],
    output: Output,
    application_id: str,
    describe: dict[str, object],
    fps: float | None = None,
    env: str = "fetch_quest",
) -> None:
    """Record ``episodes`` of ``env`` to ``output``; ``describe`` (policy, partner, ...) heads every
    episode's table. ``fps`` defaults to the env's control rate."""
    fps = check_env(env).fps if fps is None else fps
    scene, task = SCENES[env], _task_text(env)
    titles = [
        f"rollout {i}" + (f" (replay of episode {e.demo})" if e.demo is not None else "")
        for i, e in enumerate(episodes)
    ]
    tabs = [episode_layout(rollout_prefix(i), title, scene, ROLLOUT_SERIES) for i, title in enumerate(titles)]
    with open_recording(application_id, episodes_blueprint(tabs, fps), output) as rec:
        for i, (episode, title) in enumerate(zip(episodes, titles, strict=True)):
            info = {
                **describe,
                "task": task,
                "success": episode.success,
                "length": len(episode),
                "ended by": episode.ended_by,
            }
            if episode.role is not None:
                info["giver"] = "human (role 0)" if episode.role == 0 else "robot (role 1)"
            if episode.demo is not None:
                info["replayed demo"] = episode.demo
            elif episode.z.shape[1]:
                info["z"] = "(" + ", ".join(f"{v:.3f}" for v in episode.z[0]) + ")"
            log_rollout(rec, i, episode, info, title, fps, env)
