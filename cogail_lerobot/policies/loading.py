"""Load any of the project's policies from a ``pretrained_model`` folder, whatever its type."""

from __future__ import annotations

from pathlib import Path

from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.factory import get_policy_class
from lerobot.policies.pretrained import PreTrainedPolicy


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
