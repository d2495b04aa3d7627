"""A trained policy as the robot beside a person, acting through its own ``select_action``.

The person's move of the step is known before the robot acts, as in every evaluation protocol: a
co-policy's ψ infers the code z from the history and that move, a role switch's detector reads it and
picks the role policy. What the robot makes of the person (z, or the detected role) is shown on the panel
and kept per step for the rerun recording.
"""

from __future__ import annotations

import numpy as np
import torch
from lerobot.utils.constants import OBS_STATE

from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.viz.rollout import check_policy

ROLE_NAMES = ("human first", "robot first")
"""Fetch-Quest's roles: who fetches a diamond first."""


class PolicyRobot:
    """A co-policy or a role switch playing the robot (agent 1) with a person as the human."""

    def __init__(self, policy: CogailPolicy | CogailRoleSwitchPolicy, where: str):
        self.policy = check_policy(policy, where, "fetch_quest")
        self.title = f"{policy.name} policy"
        self._device = next(policy.parameters()).device
        self._trace: dict[str, np.ndarray] = {}

    def reset(self) -> None:
        if isinstance(self.policy, CogailPolicy):
            self.policy.config.z_mode = "infer"
        self.policy.reset()
        self._trace = {}

    @torch.no_grad()
    def act(self, state: np.ndarray, human: np.ndarray, moves: np.ndarray) -> np.ndarray:
        batch = {
            OBS_STATE: torch.as_tensor(state, dtype=torch.float32, device=self._device)[None],
            OBS_HUMAN_ACTION: torch.as_tensor(human, dtype=torch.float32, device=self._device)[None],
        }
        action = self.policy.select_action(batch)[0].cpu().numpy()
        if isinstance(self.policy, CogailRoleSwitchPolicy):
            self._trace = {
                "role_probabilities": self.policy.last_probabilities[0].cpu().numpy(),
                "acting_role": self.policy.last_roles[0].cpu().numpy(),
            }
        else:
            self._trace = {"z": self.policy.last_codes[0].cpu().numpy()}
        return action

    def status(self) -> str:
        if "acting_role" in self._trace:
            role = int(self._trace["acting_role"])
            p = float(self._trace["role_probabilities"][role])
            return f"acts as {ROLE_NAMES[role]} (p {p:.2f})"
        if self._trace.get("z") is not None and self._trace["z"].size:
            return "z = (" + ", ".join(f"{v:+.2f}" for v in self._trace["z"]) + ")"
        return ""

    def trace(self) -> dict[str, np.ndarray]:
        return dict(self._trace)
