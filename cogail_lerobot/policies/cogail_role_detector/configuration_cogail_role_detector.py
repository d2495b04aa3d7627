"""Configuration of alpha-2's role detector: an RNN telling the human's role from an episode's start."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig
from lerobot.optim import AdamConfig

from cogail_lerobot.policies.cogail.configuration_cogail import validate_joint_features

RNN_TYPES = ("gru", "lstm")


@PreTrainedConfig.register_subclass("cogail_role_detector")
@dataclass
class CogailRoleDetectorConfig(PreTrainedConfig):
    """Configuration class for the role detector of alpha-2 (the paper's §III-D).

    A recurrent network reads the human's action (and, with ``use_state``, the state) step by step from
    the start of an episode; one linear layer turns its hidden state into role logits after every step, so
    one network answers for every prefix length. It is trained with cross-entropy against the episodes'
    ``role_label`` (``cogail role-detector train``).

    ``input_features`` / ``output_features`` come from the dataset as for the Co-GAIL policies
    (``observation.state`` (S,) in, the joint ``action`` (A,) out): the detector reads the human half, the
    first A/2 entries, of that action. Its own output is role probabilities, not an action.

    Args:
        n_roles: Number of role labels (0 .. n_roles-1); 2 in both tasks (Fetch-Quest: who fetches first,
            handover: who gives).
        rnn: Recurrent cell, "gru" or "lstm".
        hidden_dim: Width of the recurrent state (the paper's 64).
        use_state: Also feed the state frame beside the human action. Off by default, as in the paper
            ("the initial sequence of actions"): the state also shows what the robot did. On Fetch-Quest's
            held-out demos the state lifted accuracy from 93-98% (5 seeds) to 98%, but replayed with a
            trained robot instead of the demo's, the same detector ended only 55-90% of the episodes in
            the true role, while the action-only one gives exactly its offline answers (a replayed
            human's actions do not depend on the robot).
        sequence_length: Steps of each episode the detector reads, in training and online: the "initial
            sequence". Online, later steps leave its answer unchanged.
        optimizer_lr: Adam learning rate of the preset.
        optimizer_weight_decay: Adam's L2 weight decay. 0 by default: on Fetch-Quest, whose roles show in
            small differences of the human's path, 0.03 already collapses the detector to chance; on the
            tiny handover set (one train episode per role) 0.03 is what keeps it from memorising them.
    """

    # Input / output structure.
    n_roles: int = 2
    use_state: bool = False
    sequence_length: int = 100

    # Architecture.
    rnn: str = "gru"
    hidden_dim: int = 64

    # Optimiser preset.
    optimizer_lr: float = 1e-3
    optimizer_weight_decay: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_roles < 2:
            raise ValueError(f"`n_roles` must be at least 2, got {self.n_roles}.")
        if self.rnn not in RNN_TYPES:
            raise ValueError(f"`rnn` must be one of {RNN_TYPES}, got {self.rnn!r}.")
        if self.hidden_dim < 1:
            raise ValueError(f"`hidden_dim` must be positive, got {self.hidden_dim}.")
        if self.optimizer_weight_decay < 0:
            raise ValueError(f"`optimizer_weight_decay` must be >= 0, got {self.optimizer_weight_decay}.")
        if self.sequence_length < 1:
            raise ValueError(f"`sequence_length` must be at least 1 step, got {self.sequence_length}.")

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
        """A_H, the human half of the joint action: what the detector reads."""
        return self.action_dim // 2

    @property
    def input_dim(self) -> int:
        """Size of one step's input: A_H, plus S with ``use_state``."""
        return self.human_action_dim + (self.state_dim if self.use_state else 0)

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        validate_joint_features(self)

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None
