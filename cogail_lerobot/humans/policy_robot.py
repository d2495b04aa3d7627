"""A trained policy as the robot beside a person, acting through its own ``select_action``.

The person's move of the step is known before the robot acts, as in every evaluation protocol: a
co-policy's ψ infers the code z from the history and that move, a role switch's detector reads it and
picks the role policy. What the robot makes of the person (z, or the detected role) is shown on the panel
and kept per step for the rerun recording.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.rollouts.seats import PolicySeat
from cogail_lerobot.viz.rollout import check_policy

if TYPE_CHECKING:
    from cogail_lerobot.envs.simulators import Simulator

ROLE_NAMES = {"fetch_quest": ("human first", "robot first"), "handover": ("human gives", "robot gives")}
"""Each game's roles: who fetches a diamond first, who hands the hammer over."""


class PolicyRobot:
    """A co-policy or a role switch playing the robot (agent 1) of ``env`` with a person as the human:
    the episode engine's ``PolicySeat`` for one episode, stepped by the window's ticks."""

    def __init__(self, policy: CogailPolicy | CogailRoleSwitchPolicy, where: str, env: str = "fetch_quest"):
        self.seat = PolicySeat(check_policy(policy, where, env))
        self.title = f"{policy.name} policy"
        self.role_names = ROLE_NAMES[env]

    def reset(self, strategy: int, sim: Simulator) -> None:
        self.seat.start(np.zeros((1, 0), np.float32))

    def act(self, state: np.ndarray, human: np.ndarray, moves: np.ndarray) -> np.ndarray:
        history = np.asarray(state, np.float32)[None]
        return self.seat.act(None, history, np.asarray(human, np.float32)[None])[0]

    def status(self) -> str:
        last = self.trace()
        if "acting_role" in last:
            role = int(last["acting_role"])
            return f"acts as {self.role_names[role]} (p {float(last['role_probabilities'][role]):.2f})"
        if last.get("z") is not None and last["z"].size:
            return "z = (" + ", ".join(f"{v:+.2f}" for v in last["z"]) + ")"
        return ""

    def trace(self) -> dict[str, np.ndarray]:
        return {key: value[0] for key, value in self.seat.last.items()}
