"""Configuration of the Co-GAIL co-policy (Wang et al., CoRL 2021) as a LeRobot policy type."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig
from lerobot.utils.constants import ACTION, OBS_PREFIX, OBS_STATE

OBS_HUMAN_ACTION = OBS_PREFIX + "human_action"
"""Key of the partner's current action (B, A_H) that ``z_mode="infer"`` reads in ``select_action``."""

Z_MODES = ("prior", "infer")
BC_CODES = ("prior", "psi")


@PreTrainedConfig.register_subclass("cogail")
@dataclass
class CogailConfig(PreTrainedConfig):
    """Configuration class for the Co-GAIL co-policy.

    One Gaussian policy acts for both agents: its joint action is ``[a_H; a_R]`` (human half first), and it
    reads the last ``history`` state frames plus a latent strategy code z. The strategy recognition net ψ
    infers z from the history and the human's current action. Defaults are those of the original
    2D-Fetch-Quest experiment.

    The parameters you will most likely change are the ones that depend on the task: ``history``,
    ``latent_dim`` and the hidden sizes. ``input_features`` / ``output_features`` come from the dataset
    (``observation.state`` (S,) in, ``action`` (A,) out, with A even).

    Args:
        history: K, number of state frames the networks read (the current one and K-1 before it),
            zero-padded at episode start, newest last; the input is flattened to (B, K*S).
        latent_dim: Size of the strategy code z (0 removes z and ψ, as in MA-GAIL).
        z_mode: What ``select_action`` does with z. "prior": z is drawn once per episode from
            U(-1, 1)^latent_dim and the full joint action (the policy mean) is returned, as in self-play.
            "infer": ψ re-infers z at every step from the history and ``observation.human_action``, and only
            the robot half of the mean is returned, as in Co-GAIL's replay evaluation.
        z_seed: Seed of the generator that draws z in "prior" mode (and the ``unstick_noise``); None seeds
            it from torch's global RNG when the policy is built, so LeRobot's ``--seed`` decides it.
        unstick_noise: Where the newest state frame equals the one before it, nothing moved on the last
            step, and in a deterministic game the policy mean would repeat its move (one the game rounds to
            nothing, or one into a wall) until the episode ends. ``select_action`` then adds Gaussian noise
            of this many learned standard deviations to the action it returns, until something moves. 0
            (the paper's evaluation) always returns the mean.
        unstick_lookback: How many frames back ``unstick_noise`` looks for the newest frame: 1, a frozen
            game (the frame before); up to ``history`` - 1, also a game that came back to a state of its
            last few frames, a loop the mean would play again and again (an agent pacing in front of an
            open door).
        action_gain: ``select_action`` multiplies the robot's part of the mean by this (1.0, the paper's
            evaluation, returns it as fitted). A mean fitted to demonstrators whose pace varies from
            episode to episode (Fetch-Quest's scripted ones walk 0.3 to 0.9 cells a step) moves at their
            average pace; above 1 it moves at a faster one's, which a partner who keeps its own timing
            (a replayed demo) needs of the robot. It acts at evaluation only: training and the loss
            never see it, and the gripper commands of ``gripper_dims`` keep their value.
        normalization_mapping: Identity for states and actions: Co-GAIL's states are already scaled to about
            [0, 1] and its actions are cell deltas, and the networks were tuned on those units.
        actor_hidden: Hidden sizes of the actor MLP (Tanh), input K*S + latent_dim.
        critic_hidden: Hidden sizes of the critic MLP (Tanh), input K*S + latent_dim.
        psi_hidden: Width of ψ's two hidden ReLU layers; ψ's input is K*S + A_H, its output tanh-squashed.
        log_std_init: Initial value of the state-independent log standard deviation (every dimension).
        std_from_data: When set, the initial standard deviation of each action dimension is this factor
            times the dataset's standard deviation of that dimension (the ``action`` stats the policy is
            built with), instead of ``exp(log_std_init)``: exploration then starts on the scale of the
            demonstrations, whose dimensions can differ by 40x (the handover's 0.01-0.39). None (the
            default, the original's) uses ``log_std_init``. A policy loaded from a checkpoint keeps the
            log standard deviation it saved.
        gripper_dims: Action dimensions that are gripper commands (the handover's 6 and 13: +1 closes, -1
            opens). Their mean is squashed into (-1, 1) by a tanh, the command's range, and their
            initial standard deviation is ``gripper_std``, so sampled actions rarely flip the command
            where the mean is decided; () (the default) treats every dimension alike.
        gripper_std: Initial standard deviation of the ``gripper_dims``.
        state_norm_from_data: Standardise every state column the actor, critic and ψ read (and ψ's human
            action) with the dataset's mean and std, kept as buffers in the checkpoint, so a column in
            metres, one in radians and a finger gap of at most 0.08 m reach the first layer on the same
            scale. False (the default, the original's) feeds them raw; the processors stay identity
            either way, since rollouts and evaluations feed the networks raw simulator states.
        bc_norm_from_data: Measure the behaviour-cloning MSE of each action dimension in units of the
            dataset's std of that dimension (every cloning loss: the warm start, ``cogail_bc``,
            ``lambda_bc``), so that a command the demonstrations move by 0.01 weighs as much as one they
            move by 0.4. False (the default, the original's) takes the MSE in raw action units.
        bc_weight: Weight of the behaviour-cloning MSE between the mean and the expert action.
        bc_code: The code behaviour cloning conditions the mean on. "prior": z ~ U(-1, 1), independent of
            the demonstration (the original's warm start): z then carries nothing and the clone averages
            the strategies. "psi": z = ψ(history, expert human action), so the clone learns which code
            plays which strategy and ψ learns codes that tell the strategies apart.
        lambda_bc: Weight of the behaviour-cloning MSE, with ψ's codes, on the expert minibatch of every
            PPO update (0 in the original). L_a holds the human half of each strategy to its
            demonstrations; this holds the whole joint action, so the robot's half of a strategy the
            discriminator stops rewarding is not lost. Needs ``bc_code="psi"``.
        lambda_z: Weight of L_z, the strategy reconstruction loss on rollouts (used by the GAIL trainer).
        lambda_a: Weight of L_a, the human behaviour reconstruction loss on expert samples.
        optimizer_lr: Adam learning rate of the optimiser preset (lerobot-train and the GAIL trainer).
        optimizer_eps: Adam epsilon.
        optimizer_grad_clip_norm: Gradient norm clip of the preset (the original clips PPO updates at 0.5).
    """

    # Input / output structure.
    history: int = 10
    latent_dim: int = 2
    z_mode: str = "prior"
    z_seed: int | None = None
    unstick_noise: float = 0.0
    unstick_lookback: int = 1
    action_gain: float = 1.0

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    # Architecture.
    actor_hidden: tuple[int, ...] = (64, 64)
    critic_hidden: tuple[int, ...] = (64, 64)
    psi_hidden: int = 64
    log_std_init: float = 0.0
    std_from_data: float | None = None
    gripper_dims: tuple[int, ...] = ()
    gripper_std: float = 0.1
    state_norm_from_data: bool = False
    bc_norm_from_data: bool = False

    # Losses.
    bc_weight: float = 1.0
    bc_code: str = "prior"
    lambda_bc: float = 0.0
    lambda_z: float = 0.1
    lambda_a: float = 0.1

    # Optimiser preset.
    optimizer_lr: float = 3e-4
    optimizer_eps: float = 1e-5
    optimizer_grad_clip_norm: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        self.actor_hidden = tuple(self.actor_hidden)
        self.critic_hidden = tuple(self.critic_hidden)
        self.gripper_dims = tuple(int(d) for d in self.gripper_dims)
        if self.history < 1:
            raise ValueError(f"`history` must be at least 1 frame, got {self.history}.")
        if self.latent_dim < 0:
            raise ValueError(f"`latent_dim` must be >= 0, got {self.latent_dim}.")
        if self.z_mode not in Z_MODES:
            raise ValueError(f"`z_mode` must be one of {Z_MODES}, got {self.z_mode!r}.")
        if self.unstick_noise < 0 or (self.unstick_noise and self.history < 2):
            raise ValueError(
                f"`unstick_noise` must be >= 0 and needs `history` >= 2 (it compares the last two frames); "
                f"got unstick_noise={self.unstick_noise}, history={self.history}."
            )
        if not 1 <= self.unstick_lookback <= max(1, self.history - 1):
            raise ValueError(
                f"`unstick_lookback` must be between 1 and history - 1 ({self.history - 1}) frames, got "
                f"{self.unstick_lookback}."
            )
        if not math.isfinite(self.action_gain) or self.action_gain <= 0:
            raise ValueError(
                f"`action_gain` must be a positive number (1.0: the mean as fitted), got {self.action_gain}."
            )
        if self.bc_code not in BC_CODES:
            raise ValueError(f"`bc_code` must be one of {BC_CODES}, got {self.bc_code!r}.")
        if self.bc_code == "psi" and not self.latent_dim:
            raise ValueError("`bc_code='psi'` clones with ψ's codes, which needs `latent_dim` >= 1.")
        if self.lambda_bc and self.bc_code != "psi":
            raise ValueError(
                f"`lambda_bc` ({self.lambda_bc}) clones with ψ's codes during GAIL; set `bc_code='psi'` too."
            )
        sizes = {"actor_hidden": self.actor_hidden, "critic_hidden": self.critic_hidden}
        for name, hidden in sizes.items():
            if not hidden or min(hidden) < 1:
                raise ValueError(f"`{name}` needs at least one positive layer width, got {hidden}.")
        if self.psi_hidden < 1:
            raise ValueError(f"`psi_hidden` must be positive, got {self.psi_hidden}.")
        if self.std_from_data is not None and self.std_from_data <= 0:
            raise ValueError(f"`std_from_data` must be positive (or null), got {self.std_from_data}.")
        if self.gripper_std <= 0:
            raise ValueError(f"`gripper_std` must be positive, got {self.gripper_std}.")
        if len(set(self.gripper_dims)) != len(self.gripper_dims) or min(self.gripper_dims, default=0) < 0:
            raise ValueError(
                f"`gripper_dims` must list distinct action dimensions >= 0, got {self.gripper_dims}."
            )

    @property
    def uses_gail(self) -> bool:
        """Whether the full objective needs the adversarial trainer (`cogail train`) beyond lerobot-train."""
        return True

    @property
    def has_psi(self) -> bool:
        """Whether the policy has ψ, which reads the human's action (baselines with a code may not)."""
        return self.latent_dim > 0

    @property
    def state_dim(self) -> int:
        """S, the size of one state frame."""
        return self.robot_state_feature.shape[0]

    @property
    def action_dim(self) -> int:
        """A, the size of the joint action."""
        return self.action_feature.shape[0]

    @property
    def human_action_dim(self) -> int:
        """A_H, the size of the human half (the first half) of the joint action."""
        return self.action_dim // 2

    def check_raw_units(self, who: str) -> None:
        """Refuse a normalising config where the networks are fed raw simulator states and actions (GAIL
        rollouts, replay evaluation, rerun rollouts bypass the processors)."""
        mapping = self.normalization_mapping
        for kind in (FeatureType.STATE, FeatureType.ACTION):
            mode = mapping.get(kind.value, mapping.get(kind))
            if mode not in (None, NormalizationMode.IDENTITY):
                raise ValueError(
                    f"{who} normalises {kind.value} with {mode}, but its networks are run on raw simulator "
                    "states and actions; set --policy.normalization_mapping to IDENTITY for STATE and ACTION "
                    "(the Co-GAIL presets do)."
                )

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(
            lr=self.optimizer_lr, eps=self.optimizer_eps, grad_clip_norm=self.optimizer_grad_clip_norm
        )

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        validate_joint_features(self)
        beyond = [d for d in self.gripper_dims if d >= self.action_dim]
        if beyond:
            raise ValueError(
                f"`gripper_dims` {beyond} lie beyond the {self.action_dim}-D action; name gripper command "
                f"dimensions between 0 and {self.action_dim - 1} (the handover's: 6 13)."
            )

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(1 - self.history, 1))

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None


def validate_joint_features(config: PreTrainedConfig) -> None:
    """Refuse features that are not one 1-D state frame and a 1-D joint action (human half, robot half)."""
    state = config.robot_state_feature
    if state is None or state.type is not FeatureType.STATE or len(state.shape) != 1:
        raise ValueError(
            f"{config.type} needs a 1-D `{OBS_STATE}` input feature (one state frame); got input features "
            f"{ {k: tuple(f.shape) for k, f in (config.input_features or {}).items()} }."
        )
    action = config.action_feature
    if action is None or len(action.shape) != 1 or action.shape[0] % 2:
        raise ValueError(
            f"{config.type} needs a 1-D `{ACTION}` output feature of even size (human half, then robot "
            f"half); got output features "
            f"{ {k: tuple(f.shape) for k, f in (config.output_features or {}).items()} }."
        )
