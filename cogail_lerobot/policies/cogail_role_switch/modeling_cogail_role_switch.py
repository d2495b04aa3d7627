"""alpha-2's role-switching robot (the paper's §III-D): a role detector picks which role policy acts.

The parts are trained apart (one Co-GAIL policy per role on that role's demonstrations, the detector on
all of them) and only assembled here; the checkpoint is a directory of their own checkpoints:

    config.json              this policy's config (which sub-folder holds which part, the switch rule)
    detector/                cogail_role_detector checkpoint
    role_0/, role_1/         the role policies' checkpoints (cogail or cogail_alpha1)
    policy_*processor*.json  identity processors, so that lerobot-eval loads it like any policy
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from pathlib import Path

import torch
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import get_policy_class
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_role_detector.modeling_cogail_role_detector import (
    CogailRoleDetectorPolicy,
)
from cogail_lerobot.policies.cogail_role_switch.configuration_cogail_role_switch import CogailRoleSwitchConfig

logger = logging.getLogger(__name__)


class CogailRoleSwitchPolicy(PreTrainedPolicy):
    """Role detector plus one Co-GAIL policy per role; acts with the policy of the detected role.

    Two ways to be driven, fixed for an episode by its first ``select_action`` call:

    - With a partner (``observation.human_action`` in the batch, as in the replay evaluation): the
      detector reads the human's action of this step, the role policies run with ``z_mode="infer"``
      and the robot half of the chosen policy's action is returned (B, A - A_H).
    - Self-play (no human action, as in ``lerobot-eval`` on ``cogail_fetch``): the robot plays both
      agents. The role policies run with ``z_mode="prior"`` and the chosen one's joint action is
      returned (B, A); the detector reads the human half of what was played, so its answer steers the
      next step (the first step uses its prior).

    Every role policy sees every frame, whichever acts, so a policy switched to mid-episode has the
    episode's history. Episodes of a batch choose their roles independently.
    """

    config_class = CogailRoleSwitchConfig
    name = "cogail_role_switch"

    def __init__(
        self,
        config: CogailRoleSwitchConfig,
        detector: CogailRoleDetectorPolicy | None = None,
        role_policies: Sequence[CogailPolicy] | None = None,
        **kwargs,
    ):
        """
        Args:
            config: Role-switch configuration.
            detector: The trained role detector.
            role_policies: The trained policy of each role, in role order.
            kwargs: What ``make_policy`` passes beside the config; unused.
        """
        super().__init__(config)
        if detector is None or role_policies is None:
            raise ValueError(
                "cogail_role_switch is assembled from trained parts, not trained from scratch: build it with "
                "`cogail role-detector recipe ...` (or `cogail role-detector assemble ...`) and load the "
                "result with --policy.path=DIR / CogailRoleSwitchPolicy.from_pretrained(DIR)."
            )
        _check_parts(config, detector, list(role_policies))
        self.config = config
        self.detector = detector
        self.role_policies = nn.ModuleList(role_policies)
        # Each episode sets the role policies' z_mode for its partner mode; reset() puts theirs back.
        self._z_modes = [policy.config.z_mode for policy in role_policies]
        self.reset()

    @classmethod
    def assemble(
        cls, detector: CogailRoleDetectorPolicy, role_policies: Sequence[CogailPolicy], **config_fields
    ) -> CogailRoleSwitchPolicy:
        """A role switch over trained parts; its features are the role policies' own."""
        first = role_policies[0].config
        config_fields.setdefault("device", first.device)
        config = CogailRoleSwitchConfig(
            input_features=dict(first.input_features),
            output_features=dict(first.output_features),
            **config_fields,
        )
        return cls(config, detector, role_policies)

    @classmethod
    def from_pretrained(
        cls,
        pretrained_name_or_path: str | Path,
        *,
        config: CogailRoleSwitchConfig | None = None,
        revision: str | None = None,
        cache_dir: str | Path | None = None,
        force_download: bool = False,
        token: str | bool | None = None,
        local_files_only: bool = False,
        **kwargs,
    ) -> CogailRoleSwitchPolicy:
        """Load the three parts from their sub-folders (a local directory or a Hub repo)."""
        root = _checkpoint_dir(
            pretrained_name_or_path, revision, cache_dir, force_download, token, local_files_only
        )
        if config is None:
            config = PreTrainedConfig.from_pretrained(root)
        if not isinstance(config, CogailRoleSwitchConfig):
            raise ValueError(f"{root} holds a {config.type!r} checkpoint, not a cogail_role_switch one.")
        detector = _load_part(root, config.detector_path, config.device)
        role_policies = [_load_part(root, path, config.device) for path in config.role_policy_paths]
        policy = cls(config, detector, role_policies)
        policy.to(config.device)
        policy.eval()
        return policy

    def _save_pretrained(self, save_directory: Path, state_dict: dict[str, Tensor] | None = None) -> None:
        if state_dict is not None:
            raise NotImplementedError(f"{self.name} saves its parts' own weights; pass no state_dict.")
        self.config._save_pretrained(save_directory)
        self.detector.save_pretrained(save_directory / self.config.detector_path)
        for policy, path in zip(self.role_policies, self.config.role_policy_paths, strict=True):
            policy.save_pretrained(save_directory / path)

    def get_optim_params(self) -> Iterator[nn.Parameter]:
        return self.parameters()

    def reset(self) -> None:
        """Start a new episode in every part; forget the chosen and told roles."""
        self.detector.reset()
        for policy, z_mode in zip(self.role_policies, self._z_modes, strict=True):
            policy.config.z_mode = z_mode
            policy.reset()
        self._partner: bool | None = None
        self._told: Tensor | None = None
        self._committed: Tensor | None = None
        self._next_probabilities: Tensor | None = None
        self.last_probabilities: Tensor | None = None
        """(B, n_roles) detector probabilities the last action was chosen on."""
        self.last_roles: Tensor | None = None
        """(B,) role whose policy played the last action."""

    def tell_roles(self, roles: Tensor | None) -> None:
        """Act with the policies of these (B,) roles until ``reset()``, whatever the detector says (the
        upper bound told the true role, or a robot with one fixed role); None hands back to the detector.
        The detector still runs, so ``last_probabilities`` stays meaningful."""
        if roles is not None:
            roles = torch.as_tensor(roles, dtype=torch.long).reshape(-1)
            bad = roles[(roles < 0) | (roles >= len(self.role_policies))]
            if bad.numel():
                raise ValueError(f"Roles must be 0..{len(self.role_policies) - 1}, got {bad.tolist()}.")
        self._told = roles

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """The chosen role policy's action for this step (see the class docstring for the two modes)."""
        state = batch.get(OBS_STATE)
        if state is None or state.ndim != 2:
            shape = None if state is None else tuple(state.shape)
            raise ValueError(
                f"{self.name} reads one state frame per step, batch['{OBS_STATE}'] of shape (B, S); got "
                f"{shape}. Its role policies keep their own histories."
            )
        partner = OBS_HUMAN_ACTION in batch
        self._set_mode(partner)
        if partner:
            probabilities = self.detector.select_action(batch)
        elif self._next_probabilities is not None:
            probabilities = self._next_probabilities
        else:
            probabilities = self.detector.prior(state.shape[0])
        roles = self._choose(probabilities)
        actions = torch.stack([policy.select_action(batch) for policy in self.role_policies])
        action = actions[roles.to(actions.device), torch.arange(actions.shape[1], device=actions.device)]
        if not partner:
            human = action[:, : self.detector.config.human_action_dim]
            self._next_probabilities = self.detector.select_action(
                {OBS_STATE: state, OBS_HUMAN_ACTION: human}
            )
        self.last_probabilities, self.last_roles = probabilities, roles
        return action

    def _set_mode(self, partner: bool) -> None:
        if self._partner is None:
            self._partner = partner
            for policy in self.role_policies:
                policy.config.z_mode = "infer" if partner else "prior"
        elif self._partner != partner:
            raise ValueError(
                f"batch['{OBS_HUMAN_ACTION}'] must come at every step of an episode or at none (self-play); "
                "it changed mid-episode. Call policy.reset() when the environments reset."
            )

    def _choose(self, probabilities: Tensor) -> Tensor:
        """(B,) role of each episode for this step, by the switch rule (or as told)."""
        if self._told is not None:
            if self._told.shape[0] != probabilities.shape[0]:
                raise ValueError(
                    f"tell_roles() gave {self._told.shape[0]} roles for a batch of {probabilities.shape[0]}."
                )
            return self._told.to(probabilities.device)
        confidence, likely = probabilities.max(-1)
        if self.config.switch_rule == "follow":
            return likely
        if self._committed is None:
            self._committed = torch.full_like(likely, -1)
        sure = (self._committed < 0) & (confidence >= self.config.confidence)
        self._committed = torch.where(sure, likely, self._committed)
        return torch.where(self._committed >= 0, self._committed, likely)

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        raise NotImplementedError(
            f"{self.name} is not trained as a whole: its role policies and detector are trained apart and "
            "assembled (`cogail role-detector recipe ...`)."
        )

    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        raise NotImplementedError(f"{self.name} predicts one action per step; use select_action.")


def _checkpoint_dir(
    name: str | Path,
    revision: str | None,
    cache_dir: str | Path | None,
    force_download: bool,
    token: str | bool | None,
    local_files_only: bool,
) -> Path:
    """A local checkpoint directory as is; a Hub repo id downloaded whole (the parts are sub-folders)."""
    if Path(name).is_dir():
        return Path(name)
    from huggingface_hub import snapshot_download

    return Path(
        snapshot_download(
            repo_id=str(name),
            revision=revision,
            cache_dir=cache_dir,
            force_download=force_download,
            token=token,
            local_files_only=local_files_only,
        )
    )


def _load_part(root: Path, sub_folder: str, device: str | None) -> PreTrainedPolicy:
    path = root / sub_folder
    if not (path / "config.json").is_file():
        raise FileNotFoundError(
            f"The cogail_role_switch checkpoint {root} lacks its part {sub_folder!r} ({path / 'config.json'} "
            "not found); assemble it again with `cogail role-detector assemble ...`."
        )
    config = PreTrainedConfig.from_pretrained(path)
    config.device = device
    return get_policy_class(config.type).from_pretrained(path, config=config, strict=True)


def _features(config: PreTrainedConfig) -> dict[str, tuple[int, ...] | None]:
    state, action = config.robot_state_feature, config.action_feature
    return {
        OBS_STATE: None if state is None else tuple(state.shape),
        ACTION: None if action is None else tuple(action.shape),
    }


def _check_parts(
    config: CogailRoleSwitchConfig, detector: PreTrainedPolicy, role_policies: list[PreTrainedPolicy]
) -> None:
    """Refuse parts that are not a detector and Co-GAIL policies over one and the same state and action."""
    if not isinstance(detector, CogailRoleDetectorPolicy):
        raise ValueError(
            f"The detector of a cogail_role_switch must be a cogail_role_detector, got {detector.name!r}."
        )
    for role, policy in enumerate(role_policies):
        if not isinstance(policy, CogailPolicy):
            raise ValueError(
                f"Role policy {role} must be a Co-GAIL policy (cogail, cogail_alpha1, ...), got "
                f"{policy.name!r}."
            )
    counts = {
        "role policies": len(role_policies),
        "role_policy_paths": len(config.role_policy_paths),
        "detector roles (n_roles)": detector.config.n_roles,
    }
    if len(set(counts.values())) != 1:
        raise ValueError(f"cogail_role_switch parts disagree on the number of roles: {counts}.")
    parts = {
        f"role policy {role} ({path!r})": _features(policy.config)
        for role, (policy, path) in enumerate(zip(role_policies, config.role_policy_paths, strict=True))
    }
    parts[f"the detector ({config.detector_path!r})"] = _features(detector.config)
    if config.input_features or config.output_features:
        parts["the role switch's own config"] = _features(config)
    reference_name, reference = next(iter(parts.items()))
    for name, features in parts.items():
        for key, shape in features.items():
            if shape != reference[key]:
                raise ValueError(
                    f"cogail_role_switch parts disagree on `{key}`: {name} has shape {shape}, "
                    f"{reference_name} has {reference[key]}. All parts must be trained on datasets of the "
                    "same task (same state and joint action)."
                )
