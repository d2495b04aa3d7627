"""Load any of the project's policies from a ``pretrained_model`` folder, whatever its type, and check
that a loaded one can play a given env."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.factory import get_policy_class
from lerobot.policies.pretrained import PreTrainedPolicy

from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy

if TYPE_CHECKING:
    from cogail_lerobot.envs.simulators import TrainingEnv


def load_policy(path: str | Path, device: str = "cpu") -> PreTrainedPolicy:
    """The policy saved at ``path`` (its ``config.json`` names the type), on ``device``."""
    import cogail_lerobot  # noqa: F401  (registers the policy types)

    path = Path(path).expanduser()
    if not (path / "config.json").is_file():
        raise FileNotFoundError(
            f"{path} is not a policy checkpoint (no config.json); pass a pretrained_model folder, e.g. "
            "OUTPUT_DIR/checkpoints/last/pretrained_model or pretrained/fetch_quest/cogail_alpha1."
        )
    config = PreTrainedConfig.from_pretrained(path)
    config.device = device
    return get_policy_class(config.type).from_pretrained(path, config=config)


def check_co_policy(
    policy: object, env: TrainingEnv, where: str, role_switch: bool = False
) -> CogailPolicy | CogailRoleSwitchPolicy:
    """The policy, after making sure it is a co-policy (or, with ``role_switch``, a role switch over
    co-policies) that reads ``env``'s raw states and actions; ``where`` names it in errors."""
    if role_switch and isinstance(policy, CogailRoleSwitchPolicy):
        for role, part in enumerate(policy.role_policies):
            check_co_policy(part, env, f"{where} (role policy {role})")
        return policy
    if not isinstance(policy, CogailPolicy):
        switches = " and role switches over them (cogail_role_switch)" if role_switch else ""
        raise ValueError(
            f"{where} is a {type(policy).__name__}; this command drives Co-GAIL co-policies (types cogail, "
            f"cogail_alpha1, ma_gail, cogail_bc, ma_infogail, cogail_diayn){switches}."
        )
    config = policy.config
    if (config.state_dim, config.action_dim) != (env.state_dim, env.action_dim):
        raise ValueError(
            f"{where} reads {config.state_dim}-D states and acts {config.action_dim}-D, but {env.title} has "
            f"{env.state_dim}-D states and {env.action_dim}-D joint actions; pass a checkpoint trained on "
            f"{env.title} data, or name the env it was trained in (--env, --env.type)."
        )
    config.check_raw_units(where)
    return policy
