"""Configuration of alpha-2's role-switching robot: a role detector choosing a per-role Co-GAIL policy."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig
from lerobot.utils.constants import ACTION, OBS_STATE

SWITCH_RULES = ("follow", "commit")


@PreTrainedConfig.register_subclass("cogail_role_switch")
@dataclass
class CogailRoleSwitchConfig(PreTrainedConfig):
    """Configuration class for the role-switching robot of alpha-2 (the paper's §III-D).

    One checkpoint directory holds three parts, each a LeRobot checkpoint of its own in a sub-folder: a
    ``cogail_role_detector`` and one Co-GAIL policy (``cogail`` or ``cogail_alpha1``) per role, trained on
    that role's demonstrations. At every step the detector reads the human's action and the robot acts
    with the policy of the role it settles on.

    What the robot does before the detector is sure is the ``switch_rule`` (the paper leaves it open):

    - "follow" (default): act with the policy of the currently most likely role at every step, switching
      whenever the detector changes its mind.
    - "commit": act like "follow" until the most likely role's probability reaches ``confidence``, then
      keep that role for the rest of the episode.

    Measured by replaying the 60 held-out Fetch-Quest demos (``cogail eval role-switch``; share of
    episodes that end in the true role, share of steps played in it). With the default detector, which
    reads the human's actions only, "follow" was never worse: 93% / 91% for both rules with one detector
    seed, 98% / 95% against 93% / 91% ("commit" at 0.9) and 97% / 94% (at 0.99) with another, since an
    early confident guess is sometimes revised and "commit" cannot follow the revision. "commit" wins only
    with a detector that also reads the state (``use_state``): that detector's answer then depends on
    what the robot does, "follow" let the robot talk it out of the true role (55% / 62%) and "commit" at
    0.9 held it (88% / 87%). The success rates could not decide it: the role policies of that run
    (cogail_alpha1, 600k env steps per role) succeeded in none of the replays, told the true role or not.

    ``input_features`` / ``output_features`` are those of the role policies (``observation.state`` in,
    the joint ``action`` out); the parts must agree on them, which loading checks.

    Args:
        detector_path: Sub-folder of the detector checkpoint.
        role_policy_paths: Sub-folder of the policy of each role, in role order (index = role label).
        switch_rule: "follow" or "commit" (see above).
        confidence: Probability at which "commit" locks the role (unused by "follow").
        normalization_mapping: Identity: the parts are run on raw simulator states and actions and the
            detector standardises its own inputs.
    """

    detector_path: str = "detector"
    role_policy_paths: tuple[str, ...] = ("role_0", "role_1")
    switch_rule: str = "follow"
    confidence: float = 0.9

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        self.role_policy_paths = tuple(self.role_policy_paths)
        if self.switch_rule not in SWITCH_RULES:
            raise ValueError(f"`switch_rule` must be one of {SWITCH_RULES}, got {self.switch_rule!r}.")
        if not 0.5 <= self.confidence <= 1.0:
            raise ValueError(f"`confidence` must lie in [0.5, 1], got {self.confidence}.")
        if len(self.role_policy_paths) < 2:
            raise ValueError(
                f"`role_policy_paths` needs one sub-folder per role (at least 2), got "
                f"{self.role_policy_paths}."
            )
        parts = [self.detector_path, *self.role_policy_paths]
        if len(set(parts)) != len(parts):
            raise ValueError(f"The parts need distinct sub-folders, got detector and roles {parts}.")

    def get_optimizer_preset(self) -> AdamConfig:
        # Never used to train the whole: each part is trained on its own (`cogail role-detector recipe`).
        return AdamConfig()

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        state, action = self.robot_state_feature, self.action_feature
        if state is None or state.type is not FeatureType.STATE or action is None:
            raise ValueError(
                f"{self.type} needs `{OBS_STATE}` and `{ACTION}` features (those of its role policies); got "
                f"input features {sorted(self.input_features or {})}, output features "
                f"{sorted(self.output_features or {})}."
            )

    @property
    def observation_delta_indices(self) -> None:
        # Single frames: every role policy keeps its own history.
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None
