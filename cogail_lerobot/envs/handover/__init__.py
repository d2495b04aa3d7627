"""Robosuite two-arm handover with swappable giver/receiver roles: task, per-frame state, gym env, batch.

This module stays free of robosuite so that registering the env costs nothing; robosuite is imported
when an env is made.
"""

from collections.abc import Mapping
from typing import Any

import gymnasium as gym

GYM_ID = "cogail/Handover-v0"
FPS = 20
"""Control rate of the arms (robosuite's default), and so the dataset and video rate."""
MAX_STEPS = 300
"""Default episode cap: 15 s at 20 Hz."""
BACKENDS = ("process", "ray")
"""What the simulator workers of a batch can be (``HandoverVectorSim(backend=...)``, ``env.backend``)."""
CONTROLLERS = ("osc", "osc_held")
"""The arms' controllers (``envs.handover.controller``): ``osc`` is robosuite's OSC_POSE, everything
recomputed every physics substep; ``osc_held`` the same law with its matrices held over each control step
(about twice the env steps/s, tracking robosuite's within a few mm)."""
DEFAULT_CONTROLLER = "osc_held"
"""The controller of new handover datasets and of envs no dataset constrains."""
DATASET_CONTROLLER_BEFORE_OPTION = "osc"
"""The controller of data whose provenance names none: it was made before the option existed."""
TASK_DESCRIPTION = (
    "Hand the hammer over: the giver lifts it off the table and the receiver takes it by the handle."
)


def dataset_controller(provenance: Mapping[str, Any], where: str) -> str:
    """The arms' controller a handover dataset was made with, from its ``meta/cogail.json`` provenance:
    its recipe's and those of the recorded sessions appended to it (each naming none: ``osc``).

    Raises ValueError when its episodes come from more than one controller."""
    parts = [provenance["recipe"]] if "recipe" in provenance else []
    parts += list(provenance.get("sessions", []))
    named = {part.get("controller") or DATASET_CONTROLLER_BEFORE_OPTION for part in parts}
    if len(named) > 1:
        raise ValueError(
            f"{where} holds episodes of the arms' controllers {sorted(named)}; no env can replay both. "
            "Keep the episodes of one controller in a dataset of their own."
        )
    return named.pop() if named else DATASET_CONTROLLER_BEFORE_OPTION


def register_gym_env() -> None:
    """Register ``GYM_ID`` unless it already is, so repeated imports or reloads never warn."""
    if GYM_ID not in gym.registry:
        gym.register(
            id=GYM_ID, entry_point="cogail_lerobot.envs.handover.env:HandoverEnv", max_episode_steps=MAX_STEPS
        )
