"""Configuration of the GAIL trainer: LeRobot's ``TrainPipelineConfig`` plus the adversarial loop's fields.

Everything lerobot-train understands keeps its meaning (``--policy.*``, ``--dataset.*``, ``--env.type``,
``--output_dir``, ``--seed``, ``--resume``, ``--wandb.*``, plugins). Where a LeRobot field has a natural
GAIL reading it is reused rather than duplicated: ``batch_size`` is the expert minibatch, ``save_freq``,
``log_freq`` and ``env_eval_freq`` count GAIL updates, ``steps`` becomes the number of updates, and PPO's
Adam is the policy's optimiser preset (``--policy.optimizer_lr`` / ``optimizer_eps`` /
``optimizer_grad_clip_norm``: 3e-4, 1e-5 and 0.5 by default). ``--env.type`` picks the simulator
(``cogail_fetch``, the default, or ``cogail_handover``). Defaults are those of Co-GAIL's 2D-Fetch-Quest
experiment; ``cogail train ... env=handover`` sets the handover's (see ``presets.py``).
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass

from lerobot.configs.default import DatasetConfig
from lerobot.configs.train import TrainPipelineConfig

from cogail_lerobot.envs.simulators import training_env
from cogail_lerobot.gail.discriminator import DISC_LOSSES

GAIL_POLICY_TYPES = ("cogail", "cogail_alpha1", "ma_gail", "cogail_bc", "ma_infogail", "cogail_diayn")
"""Policy types this trainer knows; ``cogail_bc`` stops after the behaviour-cloning phase."""

Z_PRIORS = ("stratified", "expert")
"""Where self-play codes come from (``GailTrainConfig.z_prior``)."""

COMPILE_MIN_UPDATES = 100
"""Runs this long compile their optimiser steps by default: each update then saves about a second, and
the ~30 s compilation pays back."""


def cpp_compiler() -> str | None:
    """The C++ compiler torch.compile's CPU backend would call (``$CXX``, else g++), if installed."""
    return shutil.which(os.environ.get("CXX", "g++"))


@dataclass
class StateDatasetConfig(DatasetConfig):
    """LeRobot's dataset config with pyav as the video backend.

    The trainer's datasets hold no video; LeRobot's default backend probe loads torchcodec, which prints
    long tracebacks on machines without FFmpeg's shared libraries.
    """

    video_backend: str = "pyav"


@dataclass
class GailTrainConfig(TrainPipelineConfig):
    """Co-GAIL's adversarial training loop: BC warm start, then rollouts, discriminator, PPO.

    Args:
        num_envs: Episodes the batched simulator advances together; each update collects
            ``steps_per_update // num_envs`` steps from each of them. The default, 20 x 300 steps, gives
            every update whole 300-step episodes, as the original's single env did: with shorter slices
            the episodes, which all start together, would put only one phase of an episode in each
            update, and the discriminator could tell the policy from the expert by the phase alone.
            The handover runs one worker process per episode, so there it is about the number of cores.
        steps_per_update: Environment steps collected per update (the original's 6000).
        total_env_steps: Environment steps of the whole run (6M in the original); it sets the number of
            updates, ``steps = total_env_steps // steps_per_update``.
        z_prior: Where each self-play episode's code z comes from. "stratified": the original's 5x5
            grid of jittered pivots over [-1, 1]^2. "expert": ψ's code of a random expert sample (ψ as it
            is then), the codes the robot is given when ψ reads a partner at evaluation.
        bc_epochs: Epochs of behaviour cloning (policy mean to the expert joint action, for the codes
            the policy's ``bc_code`` names) before the first update. 0 skips it: a run warm-started
            (``--policy.path``) from a GAIL checkpoint keeps that checkpoint's z-conditioned behaviour,
            which random-z cloning washes out (a self-play success of 0.99 fell to 0 after 30 epochs).
        bc_patience: Epochs without a lower held-out cloning loss (the ``bc_loss`` term alone, not alpha-1's
            classifier or L_a) after which behaviour cloning stops, keeping the weights of its best epoch
            (``bc_epochs`` is then the cap); the held-out slice is
            ``bc_val_fraction`` of the train episodes, kept out of cloning (GAIL still reads them). 0 (the
            default, the original's) clones on all train episodes for exactly ``bc_epochs``.
        bc_val_fraction: Share of the train episodes held out to stop cloning early (at least one).
        disc_epochs: Discriminator epochs per update.
        disc_warmup_epochs: Discriminator epochs in each of the first ``disc_warmup_updates`` updates.
        disc_warmup_updates: Updates that use ``disc_warmup_epochs``.
        disc_hidden: Width of the discriminator's two hidden layers.
        disc_loss: "bce" (binary cross-entropy, reward = logit; the 2D task) or "ls" (least squares to
            +1 / -1 with a Tanh output, reward = that output; the original's handover).
        disc_code: The discriminator also reads the strategy code: ψ's code of each expert sample, the
            episode's z of each rollout sample (the original's reads none). It then judges each code's
            behaviour against the demonstrations ψ gives that code, so a co-policy that plays one
            strategy for every code is told apart; pair it with ``z_prior=expert``, whose codes are the
            ones ψ gives the demonstrations.
        disc_lr: Adam learning rate of the discriminator.
        grad_penalty: Weight of the gradient penalty (‖∇D‖ - 1)² on expert/policy interpolates.
        gamma: Discount of returns, of GAE and of the running return that scales the reward.
        gae_lambda: GAE λ.
        linear_lr_decay: Decay the PPO learning rate linearly to 0 over the updates.
        clip_param: PPO ratio clip, also used to clip the value update.
        clip_value_loss: Use the clipped value loss.
        ppo_epochs: PPO epochs per update.
        num_minibatches: PPO minibatches per epoch.
        value_coef: Weight of the value loss.
        entropy_coef: Weight of the entropy bonus.
        batch_size: Expert minibatch size of BC, the discriminator, L_a and the classifier loss (also the
            discriminator's policy minibatch).
        dataset_recipe: Recipe (``datasets_cfg/<name>.yaml`` or a path) that builds the dataset when it
            is missing; without one, a missing dataset is an error.
        eval_episodes: Held-out episodes replayed at each evaluation, evenly spaced over the split so
            that every role and strategy is in it (0 = all of them).
        compile_losses: Compile each PPO and discriminator optimiser step whole (loss, gradients,
            clipping and Adam; ``optim_step.py``) with Inductor: about 2x faster updates after
            a one-off compilation of about 30 s, which needs a C++ compiler (``$CXX`` or g++). None (the
            default) compiles for runs of at least ``COMPILE_MIN_UPDATES`` updates when a compiler is
            found; short runs (tests, ``budget=tiny``) stay eager.
        torch_threads: Torch intra-op threads; the networks are small, so more threads mostly add
            synchronisation (the original also ran on one).
        log_freq: Log every N updates. save_freq: checkpoint every N updates (and at the end).
        env_eval_freq: Replay-evaluate on the held-out split every N updates and keep the best
            checkpoint in ``checkpoints/best`` (0 = never).
    """

    dataset: StateDatasetConfig

    # Rollouts.
    num_envs: int = 20
    steps_per_update: int = 6000
    total_env_steps: int = 6_000_000
    z_prior: str = "stratified"

    # Behaviour-cloning warm start.
    bc_epochs: int = 30
    bc_patience: int = 0
    bc_val_fraction: float = 0.1

    # Discriminator.
    disc_epochs: int = 5
    disc_warmup_epochs: int = 50
    disc_warmup_updates: int = 10
    disc_hidden: int = 64
    disc_loss: str = "bce"
    disc_code: bool = False
    disc_lr: float = 1e-3
    grad_penalty: float = 10.0

    # Returns and advantages.
    gamma: float = 0.99
    gae_lambda: float = 0.95

    # PPO (its Adam is the policy's optimiser preset).
    linear_lr_decay: bool = True
    clip_param: float = 0.2
    clip_value_loss: bool = True
    ppo_epochs: int = 10
    num_minibatches: int = 32
    value_coef: float = 0.5
    entropy_coef: float = 0.0

    # Expert data.
    batch_size: int = 128
    dataset_recipe: str | None = None

    # Evaluation, checkpoints, logging (in updates), compute.
    eval_episodes: int = 0
    compile_losses: bool | None = None
    torch_threads: int = 1
    log_freq: int = 1
    save_freq: int = 100
    env_eval_freq: int = 30
    num_workers: int = 0

    @property
    def steps_per_env(self) -> int:
        """Steps each simulated episode stream contributes to one update."""
        return self.steps_per_update // self.num_envs

    @property
    def num_updates(self) -> int:
        return self.total_env_steps // self.steps_per_update

    @property
    def compiles_losses(self) -> bool:
        """Whether this run compiles its optimiser steps (``compile_losses``, resolved)."""
        if self.compile_losses is not None:
            return self.compile_losses
        return self.num_updates >= COMPILE_MIN_UPDATES and cpp_compiler() is not None

    def validate(self) -> None:
        super().validate()
        if self.policy.type not in GAIL_POLICY_TYPES:
            raise ValueError(
                f"`cogail train` trains the policy types {GAIL_POLICY_TYPES}, got {self.policy.type!r}; "
                "use lerobot-train for other policies."
            )
        training_env(self.env)  # an env type the trainer cannot simulate stops here
        if self.z_prior not in Z_PRIORS:
            raise ValueError(f"`z_prior` must be one of {Z_PRIORS}, got {self.z_prior!r}.")
        for option, name in ((self.z_prior == "expert", "z_prior='expert'"), (self.disc_code, "disc_code")):
            if option and not getattr(self.policy, "has_psi", False):
                raise ValueError(
                    f"{name} reads ψ's codes, but the {self.policy.type} policy has no ψ (no strategy code, "
                    "or a baseline's own code posterior); leave it at its default."
                )
        if self.compile_losses and cpp_compiler() is None:
            raise ValueError(
                "compile_losses=true needs a C++ compiler for torch.compile, and none was found (set $CXX or "
                "install g++); or train eager with compile_losses=false."
            )
        if self.disc_loss not in DISC_LOSSES:
            raise ValueError(f"`disc_loss` must be one of {DISC_LOSSES}, got {self.disc_loss!r}.")
        positive = {
            "num_envs": self.num_envs,
            "steps_per_update": self.steps_per_update,
            "ppo_epochs": self.ppo_epochs,
            "num_minibatches": self.num_minibatches,
            "batch_size": self.batch_size,
            "torch_threads": self.torch_threads,
        }
        for name, value in positive.items():
            if value < 1:
                raise ValueError(f"`{name}` must be at least 1, got {value}.")
        if self.steps_per_update % self.num_envs:
            raise ValueError(
                f"steps_per_update ({self.steps_per_update}) must be a multiple of num_envs "
                f"({self.num_envs}): every update takes the same number of steps from each episode stream."
            )
        if self.num_updates < 1 and self.policy.uses_gail:
            raise ValueError(
                f"total_env_steps ({self.total_env_steps}) is below one update of steps_per_update "
                f"({self.steps_per_update}) steps; raise total_env_steps."
            )
        if self.steps_per_update < self.num_minibatches:
            raise ValueError(
                f"steps_per_update ({self.steps_per_update}) must be at least num_minibatches "
                f"({self.num_minibatches}) so that no PPO minibatch is empty."
            )
        for name in (
            "bc_epochs",
            "bc_patience",
            "disc_epochs",
            "disc_warmup_epochs",
            "disc_warmup_updates",
            "eval_episodes",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"`{name}` must be >= 0, got {getattr(self, name)}.")
        if not 0 < self.bc_val_fraction < 1:
            raise ValueError(f"`bc_val_fraction` must lie in (0, 1), got {self.bc_val_fraction}.")
        if not 0 < self.gamma <= 1 or not 0 <= self.gae_lambda <= 1:
            raise ValueError(
                f"Need 0 < gamma <= 1 and 0 <= gae_lambda <= 1, got {self.gamma}, {self.gae_lambda}."
            )
        # LeRobot's checkpoint names use `steps`: here one GAIL update, or one epoch of a BC-only run.
        self.steps = self.num_updates if self.policy.uses_gail else self.bc_epochs
