"""Policy rollouts in rerun: live episodes of a checkpoint in the batched simulator, frame by frame.

All episodes run together in one batched simulator: ``FetchQuestSim`` for 2D-Fetch-Quest, or
``HandoverVectorSim`` (one worker process per episode) for the robosuite handover. The robot always acts
with the policy mean. Who plays the human is the partner (``play_rollouts`` takes any ``Partner``):

- ``self``: the policy plays both halves with one z per episode drawn from its prior U(-1, 1)^d; ψ's
  estimate from the human half it just chose shows how well the code can be read back (what L_z trains).
- ``replay``: the human half replays a held-out demo's actions open-loop and ψ infers z at every step
  from the history and that action (DESIGN §8, the replay evaluation); an episode ends at success, at
  the end of its demo or at the step cap. A handover replay starts from its demo's own scene, set up
  again from the demo's role and seed, as the replay evaluation does.
- ``scripted``: the scripted demonstrator's human plays alone (``experts.<env>.ScriptedHuman``),
  closed-loop on the game, and ψ infers z from its action as in replay; its strategy is recorded as a
  time series beside the codes. Episode e's partner draws its variation from seed ``seed + e``. The
  handover's scripted arm reads its simulation (contacts, the hammer's size), so those episodes run in
  this process, one after the other, each scene drawn from its partner's seed as in the demonstrations.

The scene shows the state before every action plus the state the last action reached, so an episode
of L steps has L + 1 scene frames and L frames of actions, codes and reward. A handover episode also
ends when the hammer drops. Its scene draws the table on the side of the episode's giver, and the
strategy's handover point where the partner has a strategy (a replayed demo's label); a self-play code
is no strategy label. The reward is the GAIL discriminator's score (the logit of a ``bce`` one, the
bounded output of an ``ls`` one, as the checkpoint's ``train_config.json`` says), logged when the
checkpoint comes with a discriminator (see ``find_discriminator``); without one the reward plot stays
empty and the episode's table says so.

An alpha-2 role switch (``cogail_role_switch``) plays with a partner (replay or scripted): it acts
through its own ``select_action``, and every step records the detector's role probabilities, the role
whose policy acted and the partner's true role (a replayed demo's role label, the handover's giver, or
a scripted Fetch-Quest human's strategy % 2).
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import rerun as rr
import torch
from lerobot.configs.train import TRAIN_CONFIG_NAME
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import TRAINING_STATE_DIR
from safetensors.torch import load_file
from torch import nn

from cogail_lerobot.envs.fetch_quest.layout import MAX_STEPS
from cogail_lerobot.envs.simulators import TrainingEnv, env_named, open_simulator
from cogail_lerobot.experts.fetch_quest import ScriptedHuman
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy, uniform_codes
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.policies.loading import check_co_policy
from cogail_lerobot.rollouts.engine import Outcome, Step, run_episodes
from cogail_lerobot.rollouts.seats import PolicySeat, ReplayedHuman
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
from cogail_lerobot.viz.scenes import LabelledScene, scene_of

if TYPE_CHECKING:
    from cogail_lerobot.envs.simulators import Simulator
    from cogail_lerobot.experts.handover import ScriptedHuman as HandoverScriptedHuman

PARTNERS = ("self", "replay", "scripted")
ACTION_GROUP = "action"
LATENT_GROUP = "latent"
REWARD_GROUP = "reward"
PARTNER_GROUP = "partner"
ROLE_GROUP = "role_detector"
ROLLOUT_SERIES = ((ACTION_GROUP, "action"), (LATENT_GROUP, "z and ψ's estimate"), (REWARD_GROUP, "reward"))
PARTNER_SERIES = (PARTNER_GROUP, "partner's strategy")
ROLE_SERIES = (ROLE_GROUP, "role detector: p(role), acting and true role")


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
    partner_strategy: np.ndarray | None = None
    """(L,) strategy the partner played at each step (the scripted human's, a replayed demo's label);
    None in self-play."""
    partner_seed: int | None = None
    """Seed of the scripted partner's variation (and of its handover scene)."""
    role_probabilities: np.ndarray | None = None
    """(L, R) a role switch's detector probabilities each action was chosen on; None for a co-policy."""
    acting_role: np.ndarray | None = None
    """(L,) the role whose policy acted at each step (a role switch's)."""
    true_role: np.ndarray | None = None
    """(L,) the partner's true role at each step, beside a role switch's: a replayed demo's role label,
    the handover's giver, or a scripted Fetch-Quest human's strategy % 2."""

    def __len__(self) -> int:
        return len(self.actions)


def check_policy(
    policy: nn.Module, where: str, env: str = "fetch_quest"
) -> CogailPolicy | CogailRoleSwitchPolicy:
    """The policy, after making sure it is a co-policy (or a role switch over co-policies) that reads
    ``env``'s raw states and actions."""
    return check_co_policy(policy, env_named(env), where, role_switch=True)


def find_discriminator(policy_path: Path) -> Path | None:
    """The discriminator saved beside a GAIL training checkpoint's ``pretrained_model``, if any."""
    from cogail_lerobot.gail.checkpoint import DISCRIMINATOR_FILE

    path = Path(policy_path).parent / TRAINING_STATE_DIR / DISCRIMINATOR_FILE
    return path if path.is_file() else None


def discriminator_config(policy_path: Path) -> tuple[str, int | None]:
    """(``disc_loss``, ``disc_hidden``) of the run that trained the checkpoint at ``policy_path``, from its
    ``train_config.json``; ("bce", None) without one. The weights of both losses have the same names, so
    only the run's config tells which network they belong to."""
    path = Path(policy_path) / TRAIN_CONFIG_NAME
    if not path.is_file():
        return "bce", None
    config = json.loads(path.read_text())
    return config.get("disc_loss", "bce"), config.get("disc_hidden")


def discriminator_reads_code(policy_path: Path) -> bool:
    """Whether the run's discriminator also reads the strategy code (its ``disc_code``)."""
    path = Path(policy_path) / TRAIN_CONFIG_NAME
    return path.is_file() and bool(json.loads(path.read_text()).get("disc_code", False))


def load_discriminator(
    path: Path,
    obs_dim: int,
    action_dim: int,
    loss: str = "bce",
    hidden: int | None = None,
    code_dim: int = 0,
) -> nn.Module:
    """The trainer's discriminator of ``loss`` from its safetensors weights; the hidden width is read from
    them and must match ``hidden`` (the run's ``disc_hidden``) when given."""
    from cogail_lerobot.gail.discriminator import Discriminator

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"Discriminator weights {path} not found; pass --discriminator PATH or omit it."
        )
    weights = load_file(path)
    first = weights.get("net.0.weight")
    if first is None or first.shape[1] != obs_dim + code_dim + action_dim:
        shape = None if first is None else tuple(first.shape)
        code = f", strategy code ({code_dim})" if code_dim else ""
        raise ValueError(
            f"{path} is not a discriminator for this policy: its first layer has shape {shape}, but the "
            f"policy's history{code} and joint action make {obs_dim + code_dim + action_dim} inputs. Pass "
            "the discriminator saved with this checkpoint."
        )
    if hidden is not None and first.shape[0] != hidden:
        raise ValueError(
            f"{path} has {first.shape[0]} hidden units, but the run's train_config.json says disc_hidden="
            f"{hidden}. Pass the discriminator saved with this checkpoint."
        )
    disc = Discriminator(obs_dim, action_dim, hidden=first.shape[0], loss=loss, code_dim=code_dim)
    disc.load_state_dict(weights)
    return disc.eval()


class Partner(Protocol):
    """Plays the human half of N batched episodes, reading the game before each step.

    The protocol of ``evaluation.interactive.Partner``, over either simulator. A partner may also have
    ``strategies`` ((N,) the strategy each episode plays now, recorded every step) and ``lengths`` ((N,)
    steps it has actions for; an episode ends there)."""

    def act(self, sim: Simulator, obs: np.ndarray) -> np.ndarray:
        """(N, A_H) human actions for the sim's current state; ``obs`` is the (N, K*S) history."""
        ...


class ScriptedPartner:
    """A scripted human, either env's ``experts.<env>.ScriptedHuman``, as a ``Partner``: closed-loop on
    the game, reading only the state of the simulation."""

    def __init__(self, human: ScriptedHuman | HandoverScriptedHuman):
        self.human = human

    @property
    def strategies(self) -> np.ndarray:
        return np.asarray(self.human.strategies)

    def act(self, sim: Simulator, obs: np.ndarray) -> np.ndarray:
        return self.human.act(sim)


@dataclass(frozen=True)
class ReplayDemo:
    """One dataset episode whose human half is replayed."""

    index: int
    actions: np.ndarray
    """(T, A) recorded joint actions."""
    strategy: int
    role: int
    seed: int
    """The demonstration's ``source_id``: the seed its handover scene was drawn from."""


@torch.no_grad()
def run_rollouts(
    policy: CogailPolicy | CogailRoleSwitchPolicy,
    partner: str,
    num_episodes: int = 4,
    demos: Sequence[ReplayDemo] | None = None,
    seed: int = 0,
    discriminator: nn.Module | None = None,
    max_steps: int | None = None,
    env: str = "fetch_quest",
    role: int = 0,
    hard_reset: bool = False,
    strategies: Sequence[int] | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> list[RolloutEpisode]:
    """Play the rollouts of ``partner``, all batched: ``num_episodes`` of self-play or with the scripted
    human, or one replay per demo in ``demos``.

    ``seed`` seeds the self-play codes, or is the first scripted partner's noise seed (episode e plays
    ``seed + e``, strategy ``strategies[e % len(strategies)]``, default cycling over all four).
    ``max_steps`` defaults to the env's episode cap; ``role`` (who gives, except in replays, which take
    each demo's) and ``hard_reset`` (rebuild the model at every reset; the default swaps each episode's
    hammer in, which draws the same scenes) are the handover's. ``provenance``: how the replayed demos'
    dataset was made, whose settings the replay then plays in (``TrainingEnv.for_dataset``: the
    handover's arms' controller)."""
    spec = env_named(env)
    max_steps = spec.max_steps if max_steps is None else max_steps
    if max_steps < 1:
        raise ValueError(f"--max_steps must be at least 1, got {max_steps}.")
    if partner not in PARTNERS:
        raise ValueError(f"Unknown partner {partner!r}; choose one of {PARTNERS}.")
    if partner == "replay" and not demos:
        raise ValueError("--partner replay needs demonstrations to replay: pass --dataset.root=DIR.")
    if partner != "replay" and num_episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {num_episodes}.")
    n = len(demos) if partner == "replay" else num_episodes
    players: Partner | None = None
    # Each partner's seed also draws its handover scene; self-play has none.
    seeds, roles = None, np.full(n, role, dtype=np.int64)
    if partner == "replay":
        players = ReplayedHuman(
            [d.actions for d in demos], co_policy(policy).config.human_action_dim, [d.strategy for d in demos]
        )
        roles = np.array([d.role for d in demos], dtype=np.int64)
        seeds = np.array([d.seed for d in demos], dtype=np.int64)
    elif partner == "scripted":
        seeds = seed + np.arange(n)
        players = _scripted_partner(env, n, seeds, strategies)
    env_config = _env_config(spec, max_steps, role=role, hard_reset=hard_reset)
    if provenance is not None:
        env_config = spec.for_dataset(env_config, provenance, "The replayed dataset")
    was_training = policy.training
    policy.eval()
    try:
        # The scripted handover human reads the simulations, so they run in this process.
        with open_simulator(spec, env_config, n, None, partner == "replay", partner == "scripted") as sim:
            # A handover episode with a partner starts from the scene of the partner's seed, as the
            # demonstrations did (a replayed demo: its own scene); Fetch-Quest has one layout.
            first = sim.reset() if seeds is None else spec.start_scenes(sim, seeds, roles)
            episodes = play_rollouts(policy, sim, players, first, seed, discriminator, max_steps)
    finally:
        policy.train(was_training)
    for e, episode in enumerate(episodes):
        if partner == "replay":
            episode.demo = demos[e].index
        elif partner == "scripted":
            episode.partner_seed = seed + e
        if episode.acting_role is not None:
            episode.true_role = _true_role(episode, demos[e].role if partner == "replay" else None)
    return episodes


def _true_role(episode: RolloutEpisode, demo_role: int | None) -> np.ndarray:
    """(L,) the partner's role: a replayed demo's label, else the handover's giver, else (a scripted
    Fetch-Quest human) its strategy % 2, as its demonstrations are labelled."""
    known = demo_role if demo_role is not None else episode.role
    if known is not None:
        return np.full(len(episode), known, dtype=np.int64)
    return episode.partner_strategy % 2


def _scripted_partner(
    env: str, n: int, seeds: np.ndarray, strategies: Sequence[int] | None
) -> ScriptedPartner:
    """The env's scripted human for ``n`` episodes, strategies cycled over ``strategies`` (default: all)."""
    # Imported here: the handover's demonstrators load robosuite.
    experts = importlib.import_module(env_named(env).experts)
    chosen = list(range(experts.NUM_STRATEGIES)) if strategies is None else list(strategies)
    return ScriptedPartner(
        experts.ScriptedHuman(np.array([chosen[e % len(chosen)] for e in range(n)]), seeds)
    )


def _env_config(spec: TrainingEnv, max_steps: int, **settings: object) -> EnvConfig:
    """``spec``'s LeRobot env config capped at ``max_steps``, with those of ``settings`` it has (the
    handover's giver and hammer redraws; Fetch-Quest has neither)."""
    config_class = EnvConfig.get_choice_class(spec.env_type)
    fields = {field.name for field in dataclasses.fields(config_class)}
    return config_class(episode_length=max_steps, **{k: v for k, v in settings.items() if k in fields})


def co_policy(policy: CogailPolicy | CogailRoleSwitchPolicy) -> CogailPolicy:
    """The co-policy whose sizes and history a rollout keeps: a role switch's parts share them."""
    return policy.role_policies[0] if isinstance(policy, CogailRoleSwitchPolicy) else policy


def play_rollouts(
    policy: CogailPolicy | CogailRoleSwitchPolicy,
    sim: Simulator,
    partner: Partner | None,
    first_states: np.ndarray,
    seed: int = 0,
    discriminator: nn.Module | None = None,
    max_steps: int = MAX_STEPS,
) -> list[RolloutEpisode]:
    """Record one episode per simulated env, from ``first_states``, with ``partner`` as the human.

    Whatever plays the human moves first: ψ infers z from the history and the partner's action of the
    step, and the robot plays the actor's mean for that z. Without a partner the policy plays both halves
    for one z per episode from its prior U(-1, 1)^d (drawn from ``seed``) and ψ's estimate is read back
    from the human half it chose. An episode ends at success, failure, the step cap, or the end of the
    partner's ``lengths``. A role switch acts through its ``select_action`` (detector, switch rule, the
    chosen role's policy), so it needs a partner; z and ψ's estimate are then the acting policy's.
    """
    switch = policy if isinstance(policy, CogailRoleSwitchPolicy) else None
    if switch is not None and partner is None:
        raise ValueError(
            "A cogail_role_switch rollout needs a partner whose role it detects: pass --partner replay "
            "(with --dataset.root=DIR) or --partner scripted."
        )
    co = co_policy(policy)
    n = sim.num_envs
    lengths = np.full(n, max_steps, np.int64)
    partner_lengths = getattr(partner, "lengths", None)
    if partner_lengths is not None:
        lengths = np.minimum(partner_lengths, max_steps)
    codes = None
    if partner is None:
        like = torch.zeros((), device=co.model.log_std.device)
        codes = uniform_codes(n, co.config.latent_dim, like, torch.Generator().manual_seed(seed))
    frames = _FramesRecorder(co, n, int(lengths.max()), partner, discriminator, switch is not None)
    outcome = run_episodes(
        sim, first_states, PolicySeat(policy, codes=codes), partner, co.config.history, lengths, [frames]
    )
    ended_by = np.where(outcome.ended_by == "length", "demo ended", outcome.ended_by)
    roles = getattr(sim, "roles", None)
    return [
        frames.episode(e, outcome, ended_by[e], None if roles is None else int(roles[e])) for e in range(n)
    ]


class _FramesRecorder:
    """Everything ``RolloutEpisode`` holds, step by step: frames, actions, codes, ψ's estimate, the
    discriminator's reward, the partner's strategy and a role switch's choices."""

    def __init__(
        self,
        policy: CogailPolicy,
        n: int,
        horizon: int,
        partner: Partner | None,
        discriminator: nn.Module | None,
        switch: bool,
    ):
        config = policy.config
        self.policy, self.partner, self.discriminator, self.switch = policy, partner, discriminator, switch
        self.device = policy.model.log_std.device
        s, d = config.state_dim, config.latent_dim
        self.states, self.final = np.zeros((2, horizon, n, s), np.float32)
        self.actions = np.zeros((horizon, n, config.action_dim), np.float32)
        self.z, self.psi = np.zeros((2, horizon, n, d), np.float32)
        self.reward = np.zeros((horizon, n), np.float32)
        self.strategy = np.zeros((horizon, n), np.int64)
        self.has_strategies = getattr(partner, "strategies", None) is not None
        self.probabilities: np.ndarray | None = None
        self.acting = np.zeros((horizon, n), np.int64)

    def record(self, step: Step) -> None:
        t = step.t
        obs = torch.from_numpy(step.history).to(self.device)
        joint = torch.from_numpy(step.joint).to(self.device)
        z = step.robot.last["z"]
        if step.human is None:  # ψ's (or a baseline's posterior's) reading of the move the policy chose
            estimate = self.policy.frame_codes(obs, joint).cpu().numpy()
        else:
            estimate = z
            if self.has_strategies:
                self.strategy[t] = self.partner.strategies
        if self.discriminator is not None:
            z_t = torch.from_numpy(z).to(self.device)
            seen = torch.cat([obs, z_t], dim=1) if getattr(self.discriminator, "code_dim", 0) else obs
            self.reward[t] = self.discriminator(seen, joint).cpu().numpy()
        if self.switch:
            p = step.robot.last["role_probabilities"]
            if self.probabilities is None:
                self.probabilities = np.zeros((*self.acting.shape, p.shape[1]), np.float32)
            self.probabilities[t], self.acting[t] = p, step.robot.last["acting_role"]
        self.states[t] = step.history[:, -self.states.shape[2] :]
        self.final[t], self.actions[t] = step.result.final_states, step.joint
        self.z[t], self.psi[t] = z, estimate

    def episode(self, e: int, outcome: Outcome, ended_by: str, role: int | None) -> RolloutEpisode:
        steps = int(outcome.lengths[e])
        return RolloutEpisode(
            states=np.concatenate([self.states[:steps, e], self.final[steps - 1, e][None]]),
            actions=self.actions[:steps, e].copy(),
            z=self.z[:steps, e].copy(),
            psi=self.psi[:steps, e].copy(),
            reward=self.reward[:steps, e].copy() if self.discriminator is not None else None,
            success=bool(outcome.success[e]),
            ended_by=str(ended_by),
            role=role,
            partner_strategy=self.strategy[:steps, e].copy() if self.has_strategies else None,
            role_probabilities=None if self.probabilities is None else self.probabilities[:steps, e].copy(),
            acting_role=self.acting[:steps, e].copy() if self.switch else None,
        )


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
    scene, action_names = scene_of(env_named(env)), env_named(env).action_names
    prefix = rollout_prefix(index)
    frames = np.arange(len(episode.states))
    scene_times = frame_times(frames, frames / fps)
    step_times = frame_times(frames[:-1], frames[:-1] / fps)
    scene.log_static(rec, f"{prefix}/{SCENE}")
    if episode.role is not None and isinstance(scene, LabelledScene):
        # A self-play code is no strategy label: its episode's scene shows only the giver's table.
        strategy = None if episode.partner_strategy is None else int(episode.partner_strategy[0])
        scene.log_labels(rec, f"{prefix}/{SCENE}", strategy, episode.role)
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
    if episode.partner_strategy is not None:
        log_series(
            rec, f"{prefix}/{PARTNER_GROUP}", step_times, episode.partner_strategy[:, None], ["strategy"]
        )
    if episode.role_probabilities is not None:
        roles = [episode.role_probabilities, episode.acting_role[:, None]]
        names = [f"p_role_{r}" for r in range(episode.role_probabilities.shape[1])] + ["acting_role"]
        if episode.true_role is not None:
            roles.append(episode.true_role[:, None])
            names.append("true_role")
        log_series(rec, f"{prefix}/{ROLE_GROUP}", step_times, np.concatenate(roles, axis=1), names)
    log_info(rec, f"{prefix}/{ENTITY_INFO}", title, info)
    end = frames[-1:]
    log_events(rec, f"{prefix}/{ENTITY_EVENTS}", end, end / fps, [f"episode ends: {episode.ended_by}"])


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
    fps = env_named(env).fps if fps is None else fps
    scene, task = scene_of(env_named(env)), env_named(env).task
    titles = [f"rollout {i}{_partner_title(e)}" for i, e in enumerate(episodes)]
    tabs = [
        episode_layout(rollout_prefix(i), title, scene, _series(e))
        for i, (e, title) in enumerate(zip(episodes, titles, strict=True))
    ]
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
            if episode.partner_seed is not None:
                info["partner seed"] = episode.partner_seed
            if episode.partner_strategy is not None:
                info["partner strategy"] = int(episode.partner_strategy[0])
            elif episode.z.shape[1]:
                info["z"] = "(" + ", ".join(f"{v:.3f}" for v in episode.z[0]) + ")"
            log_rollout(rec, i, episode, info, title, fps, env)


def _series(episode: RolloutEpisode) -> tuple[tuple[str, str], ...]:
    """The plots of an episode's tab: those it has data for beyond the common ones."""
    partner = () if episode.partner_strategy is None else (PARTNER_SERIES,)
    roles = () if episode.role_probabilities is None else (ROLE_SERIES,)
    return (*ROLLOUT_SERIES, *partner, *roles)


def _partner_title(episode: RolloutEpisode) -> str:
    if episode.demo is not None:
        return f" (replay of episode {episode.demo})"
    if episode.partner_seed is not None:
        return f" (scripted human, strategy {int(episode.partner_strategy[0])})"
    return ""
