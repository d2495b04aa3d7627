"""Co-GAIL's adversarial training loop, one phase per function, in the order the original runs them.

    BC warm start (z ~ U(-1, 1), or ψ's codes of the demonstrations)
    for each update:
        rollout        N self-play episodes in the batched simulator, z fixed per episode
        discriminator  BCE or least squares + gradient penalty, expert vs. rollout (history, joint action)
        reward         discriminator score (logit or LS output) [+ a baseline's code bonus]
                       / running std of the discounted return
        advantages     GAE; a success or failure ends the return, a truncation bootstraps from its state
        ppo            clipped surrogate + clipped value loss + L_z (rollouts) + L_a, classifier (expert)
                       (the latent baselines: + their code posterior's loss on the rollouts)
        evaluate       replay the held-out demos now and then, keep the best checkpoint
        checkpoint     LeRobot checkpoint dir + everything needed to resume

The simulator is the run's ``--env.type`` (``envs/simulators.py``): the 2D game in-process, or the robosuite
handover in worker processes, which are ended when training stops, however it stops. LeRobot supplies
the config, policy factory, processors and checkpoint layout; ``checkpoint.py`` adds the trainer's own
state to it.
"""

from __future__ import annotations

import logging
import math
import time
from collections import defaultdict
from collections.abc import Callable, Mapping
from contextlib import nullcontext
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.optim import AdamConfig, OptimizerConfig
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK
from lerobot.utils.random_utils import set_seed
from torch import Tensor
from tqdm.auto import tqdm

from cogail_lerobot.data.expert import ExpertData, check_dataset_features, load_expert_data, take_rows
from cogail_lerobot.data.metadata import load_metadata
from cogail_lerobot.data.recipes import build_if_missing, default_root, load_recipe
from cogail_lerobot.envs.simulators import open_simulator, training_env
from cogail_lerobot.evaluation.replay import ReplayDemos, load_replay_demos, replay_evaluate, spread_episodes
from cogail_lerobot.gail.checkpoint import (
    TrainState,
    load_training_checkpoint,
    save_best_checkpoint,
    save_training_checkpoint,
)
from cogail_lerobot.gail.config import GailTrainConfig
from cogail_lerobot.gail.curves import CURVE_FILE, MetricsLog, plot_learning_curve
from cogail_lerobot.gail.discriminator import Discriminator, discriminator_loss
from cogail_lerobot.gail.loop_program import LoopProgram
from cogail_lerobot.gail.losses import strategy_classifier_loss, strategy_reconstruction_loss, warm_start_loss
from cogail_lerobot.gail.normalizer import ReturnScaler
from cogail_lerobot.gail.optim_step import OptimiserStep
from cogail_lerobot.gail.rollout import EpisodeStreams, ExpertCodePrior, Rollout, StreamStep
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.rollouts.engine import run_steps

logger = logging.getLogger(__name__)

# Frames never enter the datasets' video decoder here; naming pyav keeps torchcodec from probing FFmpeg.
_VIDEO_BACKEND = "pyav"


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; the last checkpoint on disk is the last good one."""


@dataclass
class TrainResult:
    """What a finished run reports (also what the benchmark reads)."""

    output_dir: Path
    updates: int
    env_steps: int
    last_checkpoint: Path | None
    best_success: float | None
    seconds: dict[str, float] = field(default_factory=dict)
    """Wall time per phase: bc, rollout, discriminator, ppo, evaluate, checkpoint."""
    last_metrics: dict[str, float] = field(default_factory=dict)


# ---------------------------------------------------------------------------------------------------
# Phases.


@dataclass
class CloningResult:
    """How behaviour cloning went: epochs run, the last epoch's train loss and, with early stopping, the
    best held-out loss and the epoch whose weights were kept."""

    epochs: int
    train_loss: float
    best_val_loss: float | None = None
    best_epoch: int | None = None


def bc_warm_start(
    policy: CogailPolicy,
    optimizer: torch.optim.Optimizer,
    expert: ExpertData,
    epochs: int,
    batch_size: int,
    generator: torch.Generator,
    validation: ExpertData | None = None,
    patience: int = 0,
) -> CloningResult:
    """Behaviour cloning on the expert data.

    GAIL types with ``bc_code="prior"`` use the original's warm start (MSE of the mean for random z).
    Otherwise the whole offline objective (``policy.offline_losses``) is cloned: ``cogail_bc``'s, which
    is trained by nothing else, or the cloning with ψ's codes of ``bc_code="psi"``, whose codes only mean
    a strategy when L_a and alpha-1's classifier shape ψ at the same time.

    With ``validation`` samples and ``patience`` > 0, cloning stops once the cloning term (``bc_loss``)
    on ``validation`` has not improved for ``patience`` epochs (``epochs`` is then a cap), and the policy
    is left with the weights of its best epoch: a clone's closed-loop behaviour degrades as it overfits
    the train demos. (A type without a cloning term is judged on its whole offline loss.)
    """
    original = policy.config.uses_gail and policy.config.bc_code == "prior"

    def loss_of(batch: ExpertData, codes: torch.Generator) -> Tensor:
        if original:
            return warm_start_loss(policy, batch.obs, batch.actions, codes)
        return policy.offline_losses(batch.obs, batch.actions, batch.labels, codes)[0]

    def cloning_loss_of(batch: ExpertData, codes: torch.Generator) -> float:
        # What stops cloning is how well the mean plays the held-out actions: alpha-1's classifier and
        # L_a share the objective, and a classifier that starts to overfit must not stop the clone.
        if original:
            return warm_start_loss(policy, batch.obs, batch.actions, codes).item()
        _, info = policy.offline_losses(batch.obs, batch.actions, batch.labels, codes)
        return info.get("bc_loss", info["loss"])

    early_stopping = validation is not None and patience > 0
    result = CloningResult(epochs=0, train_loss=float("nan"))
    best_state: dict[str, Tensor] | None = None
    for epoch in range(1, epochs + 1):
        losses = []
        for idx in _shuffled_batches(len(expert), batch_size, generator):
            loss = loss_of(expert[idx], generator)
            _stop_if_not_finite(loss, {"bc_loss": loss}, "the behaviour-cloning warm start")
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.detach())
        result.epochs, result.train_loss = epoch, torch.stack(losses).mean().item()
        if not early_stopping:
            continue
        with torch.no_grad():
            # The same codes every epoch, so that epochs are compared on the same draws.
            val_loss = cloning_loss_of(validation, torch.Generator().manual_seed(0))
        if result.best_val_loss is None or val_loss < result.best_val_loss:
            result.best_val_loss, result.best_epoch = val_loss, epoch
            best_state = {k: v.detach().clone() for k, v in policy.state_dict().items()}
        elif epoch - result.best_epoch >= patience:
            break
    if best_state is not None:
        policy.load_state_dict(best_state)
    return result


def split_for_cloning(episodes: list[int], fraction: float) -> tuple[list[int], list[int]]:
    """The train episodes to clone on and the ones held out to stop cloning early (at least one, evenly
    spread so that every role and strategy of the recipe's ordering is among them)."""
    count = max(1, round(fraction * len(episodes)))
    if count >= len(episodes):
        raise ValueError(
            f"bc_val_fraction={fraction} holds out all {len(episodes)} train episodes; lower it, or set "
            "bc_patience=0 to clone on all of them for bc_epochs."
        )
    held = set(spread_episodes(episodes, count))
    return [e for e in episodes if e not in held], sorted(held)


@torch.no_grad()
def collect_rollout(
    policy: CogailPolicy,
    streams: EpisodeStreams,
    steps: int,
    generator: torch.Generator,
    act: Callable[..., tuple[Tensor, Tensor, Tensor]] | None = None,
) -> Rollout:
    """``steps`` steps of all N streams, actions sampled from the co-policy for each episode's z.

    ``act`` is ``sample_actions`` (the default) or its compiled form (``LoopSteps``), whose calls are one
    loop: the policy does not change during a rollout.
    """
    device = policy.model.log_std.device
    n, obs_dim = streams.obs.shape
    rollout = Rollout.empty(steps, n, obs_dim, streams.z.shape[1], policy.config.action_dim, device)
    truncations: list[tuple[int, np.ndarray, np.ndarray]] = []

    def record(t: int, step: StreamStep) -> None:
        rollout.success[t] = torch.from_numpy(step.success)
        rollout.failure[t] = torch.from_numpy(step.failure)
        rollout.truncated[t] = torch.from_numpy(step.truncated)
        if step.truncated.any():
            truncations.append((t, np.flatnonzero(step.truncated), step.final_obs))

    act = act or sample_actions
    with act.loop() if isinstance(act, LoopProgram) else nullcontext():
        run_steps(streams, SamplingSeat(policy, streams, rollout, generator, act), steps, record)
    obs, z = torch.from_numpy(streams.obs).to(device), torch.from_numpy(streams.z).to(device)
    rollout.last_value = policy.model.critic(obs, z).squeeze(-1)
    if truncations:
        # Values of every truncated episode's last state in one batch: its return would have gone on.
        t_index = torch.from_numpy(np.concatenate([np.full(len(rows), t) for t, rows, _ in truncations]))
        rows = torch.from_numpy(np.concatenate([rows for _, rows, _ in truncations]))
        final_obs = torch.from_numpy(np.concatenate([obs for _, _, obs in truncations])).to(device)
        final_z = rollout.z[t_index, rows]
        rollout.bootstrap[t_index, rows] = policy.model.critic(final_obs, final_z).squeeze(-1)
    return rollout


class SamplingSeat:
    """The co-policy in training, in the engine's robot seat for self-play: both halves sampled around
    the policy mean for each stream's z, written into the rollout step by step with their
    log-probabilities and the critic's values."""

    def __init__(
        self,
        policy: CogailPolicy,
        streams: EpisodeStreams,
        rollout: Rollout,
        generator: torch.Generator,
        act: Callable[..., tuple[Tensor, Tensor, Tensor]],
    ):
        self.policy, self.streams, self.rollout, self.generator = policy, streams, rollout, generator
        self.sample = act
        self.device = rollout.obs.device
        self.t = 0

    def act(self, sim, history: np.ndarray, human: np.ndarray | None) -> np.ndarray:
        t, rollout = self.t, self.rollout
        obs, z = rollout.obs[t], rollout.z[t]
        obs.copy_(torch.from_numpy(history))
        z.copy_(torch.from_numpy(self.streams.z))
        noise = torch.randn(rollout.actions.shape[1:], generator=self.generator).to(self.device)
        rollout.actions[t], rollout.log_probs[t], rollout.values[t] = self.sample(self.policy, obs, z, noise)
        self.t += 1
        return rollout.actions[t].cpu().numpy()


def sample_actions(
    policy: CogailPolicy, obs: Tensor, z: Tensor, noise: Tensor
) -> tuple[Tensor, Tensor, Tensor]:
    """The policy's part of a rollout step: actions mean + std * noise for (obs, z), their log-probability
    and the critic's value."""
    dist = policy.distribution(obs, z)
    actions = dist.loc + dist.scale * noise
    return actions, dist.log_prob(actions).sum(-1), policy.model.critic(obs, z).squeeze(-1)


def update_discriminator(
    step: OptimiserStep,
    rollout: Rollout,
    expert: ExpertData,
    epochs: int,
    batch_size: int,
    generator: torch.Generator,
    expert_codes: Tensor | None = None,
) -> dict[str, float]:
    """``epochs`` passes of paired expert / rollout minibatches (as many pairs as the smaller side has).

    ``step`` is the discriminator's optimiser step (``LoopSteps``). ``expert_codes`` (M, d) are given to
    a discriminator that reads the strategy code (``disc_code``): ψ's codes of the expert samples, while
    each rollout sample carries its episode's z.
    """
    obs, actions = discriminator_obs(rollout, expert_codes is not None), rollout.flat("actions")
    if expert_codes is not None:
        expert = ExpertData(torch.cat([expert.obs, expert_codes], dim=1), expert.actions, expert.labels)
    size = min(batch_size, len(obs), len(expert))
    pairs = min(len(obs), len(expert)) // size
    logs = defaultdict(list)
    with step.loop():
        for _ in range(epochs):
            policy_idx = torch.randperm(len(obs), generator=generator)[: pairs * size].view(pairs, size)
            expert_idx = torch.randperm(len(expert), generator=generator)[: pairs * size].view(pairs, size)
            policy_batches = zip(take_rows(obs, policy_idx), take_rows(actions, policy_idx), strict=True)
            expert_batch = expert[expert_idx]
            expert_batches = zip(expert_batch.obs, expert_batch.actions, strict=True)
            batches = zip(policy_batches, expert_batches, strict=True)
            for (policy_obs, policy_actions), (expert_obs, expert_actions) in batches:
                alpha = torch.rand(size, 1, generator=generator).to(policy_obs.device)
                loss, info = step(expert_obs, expert_actions, policy_obs, policy_actions, alpha=alpha)
                _stop_if_not_finite(loss, info, "the discriminator update")
                for name, value in info.items():
                    logs[name].append(value)
    return {name: torch.stack(values).mean().item() for name, values in logs.items()}


def discriminator_obs(rollout: Rollout, with_codes: bool) -> Tensor:
    """(T*N, K*S [+ d]) what the discriminator reads of the rollout besides the action: the histories,
    followed by each episode's z when it reads the strategy code."""
    obs = rollout.flat("obs")
    return torch.cat([obs, rollout.flat("z")], dim=1) if with_codes else obs


@torch.no_grad()
def expert_codes(policy: CogailPolicy, expert: ExpertData) -> Tensor:
    """(M, d) ψ's codes of the expert samples, as a code-reading discriminator pairs them with the data."""
    return policy.model.psi(expert.obs, expert.actions[:, : policy.config.human_action_dim])


@torch.no_grad()
def discriminator_reward(
    disc: Discriminator,
    rollout: Rollout,
    scaler: ReturnScaler,
    with_codes: bool = False,
    policy: CogailPolicy | None = None,
) -> Tensor:
    """(T, N) rewards: the discriminator's raw score of every rollout sample (the logit log D/(1-D) of
    the BCE discriminator, the bounded output of the least-squares one), plus the ``policy``'s code
    bonus where it has one (the latent baselines' log-likelihood of the episode's code), scaled by the
    return's spread."""
    steps, n = rollout.values.shape
    actions = rollout.flat("actions")
    scores = disc(discriminator_obs(rollout, with_codes), actions).view(steps, n)
    bonus = None if policy is None else policy.code_reward(rollout.flat("obs"), rollout.flat("z"), actions)
    if bonus is not None:
        scores = scores + bonus.view(steps, n)
    scaled = scaler(scores.cpu().double().numpy(), rollout.done.cpu().numpy())
    return torch.from_numpy(scaled).to(rollout.values.device)


def compute_advantages(rollout: Rollout, gamma: float, gae_lambda: float) -> tuple[Tensor, Tensor]:
    """GAE advantages and value targets (T, N).

    A success or a failure (the handover's dropped hammer) ends its return: nothing follows it. A
    truncation is only the step cap, so its return goes on from the value of the state it stopped in.
    None lets the next episode's advantage leak back across the boundary.
    """
    next_values = torch.cat([rollout.values[1:], rollout.last_value[None]])
    next_values = torch.where(rollout.truncated, rollout.bootstrap, next_values)
    next_values = next_values.masked_fill(rollout.terminated, 0.0)
    deltas = rollout.rewards + gamma * next_values - rollout.values
    carry = (~rollout.done).float() * gamma * gae_lambda
    advantages = torch.zeros_like(deltas)
    running = torch.zeros_like(deltas[0])
    for t in reversed(range(deltas.shape[0])):
        running = deltas[t] + carry[t] * running
        advantages[t] = running
    return advantages, advantages + rollout.values


def ppo_update(
    policy: CogailPolicy,
    step: OptimiserStep,
    rollout: Rollout,
    advantages: Tensor,
    returns: Tensor,
    expert: ExpertData,
    cfg: GailTrainConfig,
    generator: torch.Generator,
) -> dict[str, float]:
    """PPO epochs over the rollout, each minibatch paired with an expert minibatch for L_a / classifier.

    ``step`` is the policy's optimiser step on ``ppo_minibatch_loss`` (``LoopSteps``).
    """
    samples = {name: rollout.flat(name) for name in ("obs", "z", "actions", "log_probs", "values")}
    samples["returns"] = returns.reshape(-1)
    flat_adv = advantages.reshape(-1)
    samples["advantages"] = (flat_adv - flat_adv.mean()) / (flat_adv.std() + 1e-5)
    count = cfg.num_minibatches
    size = len(flat_adv) // count
    logs = defaultdict(list)
    with step.loop():
        for _ in range(cfg.ppo_epochs):
            # One gather per field and epoch, cut into the minibatches at once.
            perm = torch.randperm(len(flat_adv), generator=generator)[: count * size].view(count, size)
            shuffled = zip(*(take_rows(value, perm).unbind() for value in samples.values()), strict=True)
            minibatches = [dict(zip(samples, fields, strict=True)) for fields in shuffled]
            expert_batches = expert[_expert_batches(count, len(expert), cfg.batch_size, generator)]
            for k, mb in enumerate(minibatches):
                loss, terms = step(mb, expert_batches[k])
                _stop_if_not_finite(loss, terms, "the PPO update")
                for name, value in terms.items():
                    logs[name].append(value)
    info = {name: torch.stack(values).mean().item() for name, values in logs.items()}
    info["action_std"] = policy.model.log_std.exp().mean().item()
    return info


def ppo_minibatch_loss(
    policy: CogailPolicy, mb: dict[str, Tensor], expert: ExpertData, cfg: GailTrainConfig
) -> tuple[Tensor, dict[str, Tensor]]:
    """The weighted loss of one rollout minibatch and its paired expert minibatch, and every unweighted
    term, detached (for the logs, and to name the term that went bad)."""
    terms, mean = ppo_losses(policy, mb, cfg)
    terms |= co_gail_losses(policy, mb, mean, expert)
    terms |= policy.rollout_code_terms(mb["obs"], mb["z"], mb["actions"])
    loss = sum(weight * value for weight, value in terms.values())
    return loss, {name: value.detach() for name, (_, value) in terms.items()}


@dataclass
class LoopSteps:
    """One step of each of an update's inner loops, as written or compiled with Inductor: the
    rollout's action sampling, and the discriminator's and PPO's optimiser steps, each one program
    (``optim_step.py``).

    Compiled, a whole update runs about 2x faster, after a one-off compilation of about 30 s: worth it
    for long runs only (``GailTrainConfig.compile_losses``).
    """

    rollout: Callable[..., tuple[Tensor, Tensor, Tensor]]
    discriminator: OptimiserStep
    ppo: OptimiserStep

    @classmethod
    def build(
        cls,
        cfg: GailTrainConfig,
        policy: CogailPolicy,
        disc: Discriminator,
        optimizers: dict[str, torch.optim.Optimizer],
        compiled: bool,
    ) -> LoopSteps:
        act = sample_actions
        if compiled:
            logger.info("Compiling the rollout, PPO and discriminator steps with Inductor (once, ~30 s)")
            # Its C++ toolchain probe warns about a missing CUDA runtime, which a CPU build never uses.
            logging.getLogger("torch.utils.cpp_extension").setLevel(logging.ERROR)
            act = LoopProgram(sample_actions, modules=[policy])
        ppo_loss = partial(ppo_minibatch_loss, cfg=cfg)
        disc_loss = partial(discriminator_loss, penalty_weight=cfg.grad_penalty)
        return cls(
            act,
            OptimiserStep(disc, optimizers["discriminator"], disc_loss, compiled=compiled),
            OptimiserStep(policy, optimizers["policy"], ppo_loss, cfg.optimizer.grad_clip_norm, compiled),
        )


def ppo_losses(
    policy: CogailPolicy, mb: dict[str, Tensor], cfg: GailTrainConfig
) -> tuple[dict[str, tuple[float, Tensor]], Tensor]:
    """(weight, value) of PPO's terms on a rollout minibatch, and the policy mean (for L_z)."""
    clip = cfg.clip_param
    dist = policy.distribution(mb["obs"], mb["z"])
    ratio = (dist.log_prob(mb["actions"]).sum(-1) - mb["log_probs"]).exp()
    adv = mb["advantages"]
    policy_loss = -torch.min(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean()
    values = policy.model.critic(mb["obs"], mb["z"]).squeeze(-1)
    value_error = (values - mb["returns"]).pow(2)
    if cfg.clip_value_loss:
        clipped = mb["values"] + (values - mb["values"]).clamp(-clip, clip)
        value_error = torch.max(value_error, (clipped - mb["returns"]).pow(2))
    terms = {"policy_loss": (1.0, policy_loss), "value_loss": (cfg.value_coef, 0.5 * value_error.mean())}
    if cfg.entropy_coef:
        terms["entropy"] = (-cfg.entropy_coef, dist.entropy().sum(-1).mean())
    return terms, dist.loc


def co_gail_losses(
    policy: CogailPolicy, mb: dict[str, Tensor], mean: Tensor, expert: ExpertData
) -> dict[str, tuple[float, Tensor]]:
    """(weight, value) of L_z (rollout minibatch), L_a, the cloning term and alpha-1's classifier loss
    (expert minibatch).

    Terms whose weight is 0, or that need a strategy code the policy does not have, are left out.
    """
    config, terms = policy.config, {}
    if policy.model.psi is None:
        return terms
    obs, actions = expert.obs, expert.actions
    if config.lambda_z:
        terms["lz_loss"] = (config.lambda_z, strategy_reconstruction_loss(policy, mb["obs"], mb["z"], mean))
    lambda_classifier = getattr(config, "lambda_classifier", 0.0)
    if not (config.lambda_a or config.lambda_bc or lambda_classifier):
        return terms
    # ψ's codes of the expert samples, shared by L_a, the cloning term and the classifier.
    codes = policy.model.psi(obs, actions[:, : config.human_action_dim])
    if config.lambda_a:
        terms["la_loss"] = (config.lambda_a, policy.model.human_reconstruction_error(obs, actions, codes))
    if config.lambda_bc:
        terms["bc_loss"] = (
            config.lambda_bc,
            policy.model.cloning_error(policy.model.actor(obs, codes), actions),
        )
    if lambda_classifier:
        terms["classifier_loss"] = (lambda_classifier, strategy_classifier_loss(policy, codes, expert.labels))
    return terms


# ---------------------------------------------------------------------------------------------------
# The loop.


def train(cfg: GailTrainConfig) -> TrainResult:
    """Run (or resume) the training run described by a validated ``cfg``."""
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.torch_threads)
    try:
        return _train(cfg)
    finally:
        torch.set_num_threads(threads)


def _train(cfg: GailTrainConfig) -> TrainResult:
    if cfg.seed is not None:
        set_seed(cfg.seed)
    seconds: dict[str, float] = defaultdict(float)
    env = training_env(cfg.env)
    dataset = prepare_dataset(cfg)
    # The rollouts run the env the dataset was made in (the handover: its arms' controller).
    cfg.env = env.for_dataset(
        cfg.env, _dataset_provenance(dataset), f"Dataset {dataset.repo_id!r} at {dataset.root}"
    )
    needs_labels = bool(getattr(cfg.policy, "lambda_classifier", 0.0))
    check_dataset_features(dataset, needs_labels, cfg.policy.type, cfg.dataset_recipe or env.recipe, env)
    split = _dataset_split(dataset, getattr(cfg.env, "role", None))

    policy = make_policy(cfg.policy, ds_meta=dataset.meta)
    policy.config.check_raw_units(f"The {policy.config.type} policy")
    policy.model.check_data_stats()
    preprocessor, postprocessor = _make_processors(cfg, dataset)
    history, device = policy.config.history, policy.model.log_std.device
    expert = load_expert_data(dataset, split["train"], history, needs_labels).to(device)
    heldout = spread_episodes(split.get("heldout", []), cfg.eval_episodes)
    demos = load_replay_demos(dataset, heldout, env) if heldout else None
    logger.info(
        "%s on %s in %s: %d expert samples from %d train episodes, %d held-out episodes for replay",
        cfg.policy.type,
        dataset.repo_id,
        env.name,
        len(expert),
        len(split["train"]),
        len(demos or ()),
    )

    seed = cfg.seed if cfg.seed is not None else int(np.random.SeedSequence().entropy % 2**63)
    generator = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    disc, optimizers = build_discriminator_and_optimizers(cfg, policy)
    scaler = ReturnScaler(cfg.num_envs, cfg.gamma)

    with open_simulator(env, cfg.env, cfg.num_envs, seed) as sim:
        streams = EpisodeStreams(
            sim, history, policy.config.latent_dim, rng, _code_prior(cfg, policy, expert, rng)
        )
        state = TrainState(policy, disc, optimizers, streams, scaler, generator, rng)
        if cfg.resume:
            load_training_checkpoint(cfg.checkpoint_path, state)
            logger.info("Resumed from %s at update %d/%d", cfg.checkpoint_path, state.update, cfg.steps)
        else:
            if cfg.policy.pretrained_path is not None:
                logger.info("Warm start from %s", cfg.policy.pretrained_path)
            if cfg.bc_epochs:
                clock = time.perf_counter()
                _clone(cfg, dataset, split["train"], expert, policy, optimizers["policy"], generator)
                seconds["bc"] += time.perf_counter() - clock
                if cfg.z_prior == "expert":
                    streams.redraw_codes()  # the first episodes' codes came from ψ before cloning
            else:
                logger.info("Behaviour cloning skipped (bc_epochs=0)")

        result = TrainResult(cfg.output_dir, state.update, state.update * cfg.steps_per_update, None, None)
        if policy.config.uses_gail:
            _gail_updates(cfg, state, expert, demos, (preprocessor, postprocessor), seconds, result)
        else:
            state.update = cfg.steps
            _evaluate(cfg, state, demos, preprocessor, postprocessor, seconds)
            result.last_checkpoint = _checkpoint(cfg, state, preprocessor, postprocessor, seconds)
    if cfg.policy.push_to_hub:
        policy.push_model_to_hub(cfg)
        preprocessor.push_to_hub(cfg.policy.repo_id)
        postprocessor.push_to_hub(cfg.policy.repo_id)
    result.updates, result.env_steps = state.update, state.update * cfg.steps_per_update
    result.best_success = state.best_success if state.best_success >= 0 else None
    result.seconds = dict(seconds)
    return result


def _clone(cfg, dataset, train, expert, policy, optimizer, generator) -> None:
    """The behaviour-cloning phase: ``bc_epochs`` on all train demos, or with ``bc_patience`` until a held
    out slice of them stops improving."""
    validation = None
    if cfg.bc_patience:
        history, labels = policy.config.history, expert.labels is not None
        cloned, held = split_for_cloning(train, cfg.bc_val_fraction)
        device = expert.obs.device
        validation = load_expert_data(dataset, held, history, labels).to(device)
        expert = load_expert_data(dataset, cloned, history, labels).to(device)
    result = bc_warm_start(
        policy, optimizer, expert, cfg.bc_epochs, cfg.batch_size, generator, validation, cfg.bc_patience
    )
    if validation is None:
        logger.info("Behaviour cloning: %d epochs, final loss %.4f", result.epochs, result.train_loss)
    else:
        logger.info(
            "Behaviour cloning: stopped after %d epochs (cap %d, patience %d); kept epoch %d, held-out "
            "cloning loss %.4f on %d samples; last epoch's train loss %.4f",
            result.epochs,
            cfg.bc_epochs,
            cfg.bc_patience,
            result.best_epoch,
            result.best_val_loss,
            len(validation),
            result.train_loss,
        )


def _gail_updates(cfg, state: TrainState, expert, demos, processors, seconds, result: TrainResult) -> None:
    """Updates until ``cfg.steps``, with logging, periodic replay evaluation and checkpoints."""
    wandb = _wandb_logger(cfg)
    metrics_log = MetricsLog(cfg.output_dir, resume_from_update=state.update)
    steps = LoopSteps.build(cfg, state.policy, state.disc, state.optimizers, cfg.compiles_losses)
    progress = tqdm(total=cfg.steps, initial=state.update, desc="GAIL updates", unit="update")
    while state.update < cfg.steps:
        clock = time.perf_counter()
        try:
            metrics = _one_update(cfg, state, expert, steps, seconds)
        except TrainingDiverged as error:
            last = Path(cfg.output_dir) / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK
            kept = (
                f"the last good checkpoint, {last.resolve()}, is kept"
                if last.exists()
                else "no checkpoint yet"
            )
            raise TrainingDiverged(
                f"{error} of update {state.update + 1}; stopping ({kept}). Lower the learning rates or check "
                "the data."
            ) from None
        state.update += 1
        metrics["env_steps_per_s"] = cfg.steps_per_update / (time.perf_counter() - clock)
        final = state.update == cfg.steps
        if cfg.env_eval_freq and (state.update % cfg.env_eval_freq == 0 or final):
            replay = _evaluate(cfg, state, demos, *processors, seconds)
            if replay is not None:
                metrics["replay_success"] = replay
        metrics_log.append(state.update, state.update * cfg.steps_per_update, metrics)
        if final or (cfg.save_freq > 0 and state.update % cfg.save_freq == 0):
            result.last_checkpoint = _checkpoint(cfg, state, *processors, seconds)
        progress.update(1)
        progress.set_postfix(
            success=f"{metrics['selfplay_success']:.2f}", disc_acc=f"{metrics['disc_accuracy']:.2f}"
        )
        if cfg.log_freq > 0 and (state.update % cfg.log_freq == 0 or final):
            progress.write(_log_line(state.update, cfg, metrics))
            if wandb is not None:
                wandb.log_dict(metrics, state.update)
        result.last_metrics = metrics
    progress.close()
    curve = plot_learning_curve(metrics_log.path, Path(cfg.output_dir) / CURVE_FILE, title=cfg.policy.type)
    logger.info("Learning curve: %s", curve)


def _one_update(
    cfg: GailTrainConfig,
    state: TrainState,
    expert: ExpertData,
    steps: LoopSteps,
    seconds: dict[str, float],
) -> dict[str, float]:
    """Rollout, discriminator, reward, advantages and PPO for update number ``state.update``.

    Each phase's seconds are added to ``seconds`` and reported in the metrics as ``<phase>_s``.
    """
    policy, optimizers, generator = state.policy, state.optimizers, state.generator
    took: dict[str, float] = {}
    if cfg.linear_lr_decay:
        for group in optimizers["policy"].param_groups:
            group["lr"] = cfg.optimizer.lr * (1 - state.update / cfg.steps)

    clock = time.perf_counter()
    rollout = collect_rollout(policy, state.streams, cfg.steps_per_env, generator, steps.rollout)
    took["rollout"] = time.perf_counter() - clock

    clock = time.perf_counter()
    warmup = state.update < cfg.disc_warmup_updates
    epochs = cfg.disc_warmup_epochs if warmup else cfg.disc_epochs
    codes = expert_codes(policy, expert) if cfg.disc_code else None
    disc_info = update_discriminator(
        steps.discriminator, rollout, expert, epochs, cfg.batch_size, generator, codes
    )
    rollout.rewards = discriminator_reward(state.disc, rollout, state.scaler, cfg.disc_code, policy)
    took["discriminator"] = time.perf_counter() - clock

    clock = time.perf_counter()
    advantages, returns = compute_advantages(rollout, cfg.gamma, cfg.gae_lambda)
    ppo_info = ppo_update(policy, steps.ppo, rollout, advantages, returns, expert, cfg, generator)
    took["ppo"] = time.perf_counter() - clock
    for phase, spent in took.items():
        seconds[phase] += spent

    ended = rollout.done.sum().item()
    return {
        "selfplay_success": rollout.success.sum().item() / ended if ended else 0.0,
        "selfplay_failure": rollout.failure.sum().item() / ended if ended else 0.0,
        "selfplay_episodes": float(ended),
        "reward": rollout.rewards.mean().item(),
        **disc_info,
        **ppo_info,
        **{f"{phase}_s": spent for phase, spent in took.items()},
    }


# ---------------------------------------------------------------------------------------------------
# Setup and bookkeeping.


def prepare_dataset(cfg: GailTrainConfig) -> LeRobotDataset:
    """Open the configured dataset, building it from ``cfg.dataset_recipe`` first if it is missing."""
    repo_id = cfg.dataset.repo_id
    root = Path(cfg.dataset.root).expanduser() if cfg.dataset.root else default_root(repo_id)
    if not (root / "meta" / "info.json").is_file():
        if cfg.dataset_recipe is None:
            name = training_env(cfg.env).recipe
            raise FileNotFoundError(
                f"Dataset {repo_id!r} not found at {root}. Build it first (`cogail dataset build {name} "
                f"--root {root}`), or name a recipe with dataset_recipe=<name> so that `cogail train` builds "
                "it."
            )
        build_if_missing(load_recipe(cfg.dataset_recipe), root, repo_id)
    return LeRobotDataset(repo_id, root=root, video_backend=_VIDEO_BACKEND)


def _dataset_provenance(dataset: LeRobotDataset) -> Mapping[str, Any]:
    """How the dataset was made; nothing known for a dataset without cogail metadata."""
    try:
        return load_metadata(dataset.root).provenance
    except FileNotFoundError:
        return {}


def _dataset_split(dataset: LeRobotDataset, role: int | None) -> dict[str, list[int]]:
    """The dataset's split; with a fixed ``role`` (the handover's ``--env.role``) only the episodes of that
    role, since the rollouts never play the other one."""
    try:
        metadata = load_metadata(dataset.root)
    except FileNotFoundError:
        logger.warning(
            "%s has no cogail split (meta/cogail.json): training on all %d episodes, no replay evaluation.",
            dataset.repo_id,
            dataset.meta.total_episodes,
        )
        return {"train": list(range(dataset.meta.total_episodes))}
    split = {name: list(episodes) for name, episodes in metadata.split.items()}
    where = f"Dataset {dataset.repo_id!r} at {dataset.root}"
    if role is not None:
        in_role = {record.episode_index for record in metadata.episodes if record.role == role}
        split = {name: [e for e in episodes if e in in_role] for name, episodes in split.items()}
        if not split.get("train"):
            raise ValueError(
                f"{where} has no train episodes of role {role}; train both roles with --env.role=null, or "
                f"use a dataset that demonstrates role {role}."
            )
        logger.info("--env.role=%d: training on and replaying the episodes of that role only", role)
    if not split.get("train"):
        raise ValueError(f"{where} has no episodes in its train split.")
    return split


def _code_prior(
    cfg: GailTrainConfig, policy: CogailPolicy, expert: ExpertData, rng: np.random.Generator
) -> ExpertCodePrior | None:
    """The ``z_prior`` of the run; None for the streams' default, the original's stratified grid."""
    if cfg.z_prior != "expert":
        return None
    return ExpertCodePrior(
        policy.model.psi, expert.obs, expert.actions[:, : policy.config.human_action_dim], rng
    )


def _make_processors(cfg: GailTrainConfig, dataset: LeRobotDataset):
    if cfg.resume and cfg.policy.pretrained_path is not None:
        return make_pre_post_processors(cfg.policy, pretrained_path=cfg.policy.pretrained_path)
    return make_pre_post_processors(cfg.policy, dataset_stats=dataset.meta.stats)


def _evaluate(
    cfg, state: TrainState, demos: ReplayDemos | None, preprocessor, postprocessor, seconds
) -> float | None:
    """Replay the held-out demos; a new best success rate also becomes ``checkpoints/best``."""
    if not demos:
        return None
    clock = time.perf_counter()
    success = replay_evaluate(state.policy, demos, env_config=cfg.env).success_rate
    if success > state.best_success:
        state.best_success = success
        save_best_checkpoint(cfg, state, success, preprocessor, postprocessor)
    seconds["evaluate"] += time.perf_counter() - clock
    return success


def _checkpoint(cfg, state: TrainState, preprocessor, postprocessor, seconds) -> Path:
    clock = time.perf_counter()
    path = save_training_checkpoint(cfg, state, preprocessor, postprocessor)
    seconds["checkpoint"] += time.perf_counter() - clock
    return path


def build_discriminator_and_optimizers(
    cfg: GailTrainConfig, policy: CogailPolicy
) -> tuple[Discriminator, dict[str, torch.optim.Optimizer]]:
    """The discriminator on the policy's device, and the ``policy`` and ``discriminator`` optimisers."""
    config = policy.config
    code_dim = config.latent_dim if cfg.disc_code else 0
    obs_dim = config.history * config.state_dim
    disc = Discriminator(obs_dim, config.action_dim, cfg.disc_hidden, cfg.disc_loss, code_dim)
    disc.to(policy.model.log_std.device)
    optimizers = {
        "policy": _build_optimizer(cfg.optimizer, policy.get_optim_params()),
        "discriminator": torch.optim.Adam(disc.parameters(), lr=cfg.disc_lr, fused=True),
    }
    return disc, optimizers


def _build_optimizer(optimizer_cfg: OptimizerConfig, params) -> torch.optim.Optimizer:
    """The preset's optimiser; Adam runs fused: for networks this small the per-parameter Python loop of
    the default implementation costs more than the arithmetic (about a quarter of PPO's time)."""
    if isinstance(optimizer_cfg, AdamConfig):
        hyper = {k: v for k, v in vars(optimizer_cfg).items() if k != "grad_clip_norm"}
        return torch.optim.Adam(params, **hyper, fused=True)
    return optimizer_cfg.build(params)


def _wandb_logger(cfg: GailTrainConfig):
    if not (cfg.wandb.enable and cfg.wandb.project):
        return None
    from lerobot.common.wandb_utils import WandBLogger

    return WandBLogger(cfg)


def _stop_if_not_finite(loss: Tensor, terms: dict[str, Tensor], phase: str) -> None:
    """Stop before a NaN or infinite loss reaches the weights, naming the terms that went bad."""
    if not math.isfinite(loss.item()):  # a tenth of the cost of torch.isfinite, once per step
        bad = [name for name, value in terms.items() if not torch.isfinite(value).all()] or ["the total loss"]
        raise TrainingDiverged(f"{', '.join(bad)} became {loss.item()} in {phase}")


def _log_line(update: int, cfg: GailTrainConfig, m: dict[str, float]) -> str:
    parts = [
        f"update {update}/{cfg.steps}",
        f"env steps {update * cfg.steps_per_update}",
        f"{m['env_steps_per_s']:.0f} steps/s",
        f"self-play success {m['selfplay_success']:.2f} ({m['selfplay_episodes']:.0f} ep)",
        f"disc acc {m['disc_accuracy']:.2f}",
    ]
    losses = (
        "disc_loss",
        "grad_penalty",
        "policy_loss",
        "value_loss",
        "lz_loss",
        "la_loss",
        "bc_loss",
        "classifier_loss",
        "posterior_loss",
    )
    parts += [f"{name} {m[name]:.4f}" for name in losses if name in m]
    if "replay_success" in m:
        parts.append(f"replay success {m['replay_success']:.2f}")
    return " | ".join(parts)


def _shuffled_batches(n: int, batch_size: int, generator: torch.Generator) -> list[Tensor]:
    """Index batches of one shuffled epoch; the last, short batch is dropped unless it is the only one."""
    perm = torch.randperm(n, generator=generator)
    if n <= batch_size:
        return [perm]
    return list(perm[: n - n % batch_size].view(-1, batch_size))


def _expert_batches(count: int, n: int, batch_size: int, generator: torch.Generator) -> Tensor:
    """(count, min(batch_size, n)) expert indices: consecutive shuffles of the n samples, cut into batches."""
    size = min(batch_size, n)
    repeats = -(-count * size // n)
    order = torch.cat([torch.randperm(n, generator=generator) for _ in range(repeats)])
    return order[: count * size].view(count, size)
