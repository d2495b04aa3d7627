"""Policy rollouts in rerun: live episodes of a checkpoint in the batched simulator, frame by frame.

All episodes run together in one ``FetchQuestSim``; the robot always acts with the policy mean. Who
plays the human is the partner:

- ``self``: the policy plays both halves with one z per episode drawn from its prior U(-1, 1)^d; ψ's
  estimate from the human half it just chose shows how well the code can be read back (what L_z trains).
- ``replay``: the human half replays a held-out demo's actions open-loop and ψ infers z at every step
  from the history and that action (DESIGN §8, the replay evaluation); an episode ends at success, at
  the end of its demo or at the step cap.
- ``scripted``: not available. The scripted demonstrator (``experts.fetch_quest.demonstrate``) plays
  both agents together: its human waits on gates tied to its own scripted robot, and it has no public
  way to act for the human alone against another robot.

The scene shows the state before every action plus the state the last action reached, so an episode
of L steps has L + 1 scene frames and L frames of actions, codes and reward. The reward is the GAIL
discriminator's logit, logged when the checkpoint comes with a discriminator (see
``find_discriminator``); without one the reward plot stays empty and the episode's table says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import torch
from lerobot.configs import FeatureType, NormalizationMode
from lerobot.utils.constants import TRAINING_STATE_DIR
from safetensors.torch import load_file
from torch import nn

from cogail_lerobot.envs.fetch_quest.gym_env import FPS
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, MAX_STEPS, STATE_NAMES
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim, StateHistory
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
from cogail_lerobot.viz.scenes import SCENES

PARTNERS = ("self", "replay", "scripted")
ACTION_GROUP = "action"
LATENT_GROUP = "latent"
REWARD_GROUP = "reward"
ROLLOUT_SERIES = ((ACTION_GROUP, "action"), (LATENT_GROUP, "z and ψ's estimate"), (REWARD_GROUP, "reward"))


@dataclass
class RolloutEpisode:
    """One recorded rollout episode of L steps."""

    states: np.ndarray
    """(L + 1, 10) states: before each step, then the one the last step reached."""
    actions: np.ndarray
    """(L, 4) joint actions played (the human half from the partner)."""
    z: np.ndarray
    """(L, d) code the actor was conditioned on (d = 0 without a latent code)."""
    psi: np.ndarray
    """(L, d) ψ's estimate from the history and the human action played (equal to z in replay)."""
    reward: np.ndarray | None
    """(L,) discriminator logit of each step, None without a discriminator."""
    success: bool
    ended_by: str
    """"success", "step cap" or "demo ended"."""
    demo: int | None = None
    """Dataset episode whose human actions were replayed."""

    def __len__(self) -> int:
        return len(self.actions)


def check_policy(policy: nn.Module, where: str) -> CogailPolicy:
    """The policy, after making sure it is a co-policy that reads Fetch-Quest's raw states and actions."""
    if not isinstance(policy, CogailPolicy):
        raise ValueError(
            f"{where} is a {type(policy).__name__}; rollouts drive Co-GAIL co-policies (types cogail, "
            "cogail_alpha1, ma_gail, cogail_bc)."
        )
    config = policy.config
    if (config.state_dim, config.action_dim) != (len(STATE_NAMES), len(ACTION_NAMES)):
        raise ValueError(
            f"{where} reads {config.state_dim}-D states and acts {config.action_dim}-D, but 2D-Fetch-Quest "
            f"has {len(STATE_NAMES)}-D states and {len(ACTION_NAMES)}-D joint actions; pass a checkpoint "
            "trained on a Fetch-Quest dataset."
        )
    for kind in (FeatureType.STATE, FeatureType.ACTION):
        mode = config.normalization_mapping.get(kind.value, NormalizationMode.IDENTITY)
        if mode is not NormalizationMode.IDENTITY:
            raise ValueError(
                f"{where} normalises {kind.value} with {mode}, but rollouts feed the networks raw simulator "
                "states and actions (as the GAIL trainer and the replay evaluation do); use a checkpoint "
                "with IDENTITY normalisation (the Co-GAIL presets have it)."
            )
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
    max_steps: int = MAX_STEPS,
) -> list[RolloutEpisode]:
    """Play ``num_episodes`` self-play episodes, or one replay per demo in ``demos``, all batched."""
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
    if replay and not demos:
        raise ValueError("--partner replay needs demonstrations to replay: pass --dataset.root=DIR.")
    if not replay and num_episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {num_episodes}.")
    was_training = policy.training
    policy.eval()
    config, model = policy.config, policy.model
    device, a_h = model.log_std.device, config.human_action_dim
    n = len(demos) if replay else num_episodes
    sim = FetchQuestSim(n, max_steps=max_steps)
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
        ended_by[ended_now] = np.where(
            step.success[ended_now], "success", np.where(step.truncated[ended_now], "step cap", "demo ended")
        )
        active &= ~ended_now
        # Finished episodes reset inside the simulator and play on unrecorded until all are done.
        if not active.any():
            break
        history.push(step.states, new_episode=step.done)
    policy.train(was_training)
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
) -> None:
    """Everything of one rollout episode under ``rollout_<index>/``."""
    scene = SCENES["fetch_quest"]
    prefix = rollout_prefix(index)
    frames = np.arange(len(episode.states))
    scene_times = frame_times(frames, frames / fps)
    step_times = frame_times(frames[:-1], frames[:-1] / fps)
    scene.log_static(rec, f"{prefix}/{SCENE}")
    scene.log_frames(rec, f"{prefix}/{SCENE}", scene_times, episode.states)
    log_series(rec, f"{prefix}/{ACTION_GROUP}", step_times, episode.actions, ACTION_NAMES)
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


def record_rollouts(
    episodes: Sequence[RolloutEpisode],
    output: Output,
    application_id: str,
    describe: dict[str, object],
    fps: float = FPS,
) -> None:
    """Record ``episodes`` to ``output``; ``describe`` (policy, partner, ...) heads every episode's table."""
    scene = SCENES["fetch_quest"]
    titles = [
        f"rollout {i}" + (f" (replay of episode {e.demo})" if e.demo is not None else "")
        for i, e in enumerate(episodes)
    ]
    tabs = [episode_layout(rollout_prefix(i), title, scene, ROLLOUT_SERIES) for i, title in enumerate(titles)]
    with open_recording(application_id, episodes_blueprint(tabs, fps), output) as rec:
        for i, (episode, title) in enumerate(zip(episodes, titles, strict=True)):
            info = {
                **describe,
                "task": TASK,
                "success": episode.success,
                "length": len(episode),
                "ended by": episode.ended_by,
            }
            if episode.demo is not None:
                info["replayed demo"] = episode.demo
            elif episode.z.shape[1]:
                info["z"] = "(" + ", ".join(f"{v:.3f}" for v in episode.z[0]) + ")"
            log_rollout(rec, i, episode, info, title, fps)
