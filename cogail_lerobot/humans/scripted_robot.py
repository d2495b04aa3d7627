"""The scripted handover robot beside a person: something to play with before any checkpoint is trained.

It is the demonstrator's robot arm (``experts.handover.ScriptedArm``): it plays the giver or the receiver
as the episode's role says, reads the simulation (its hand, the hammer, the person's hand and grasps)
and knows the strategy the person chose, as two people who have agreed on a handover do. As a receiver
it waits until the person lifts the hammer; as a giver it holds the hammer out until the person has it.
"""

from __future__ import annotations

import numpy as np

from cogail_lerobot.envs.handover import MAX_STEPS
from cogail_lerobot.envs.handover.task import ROBOT_ARM
from cogail_lerobot.envs.handover.vector import HandoverVectorSim
from cogail_lerobot.experts.handover import ScriptedArm, episode_style


class ScriptedHandoverRobot:
    """The scripted robot arm as a session's ``Teammate``; episode i draws its variation from
    ``seed + i``."""

    title = "scripted robot"

    def __init__(self, seed: int = 0):
        self.seed, self.episodes = seed, 0
        self.arm: ScriptedArm | None = None
        self.sim: HandoverVectorSim | None = None

    def reset(self, strategy: int, sim: HandoverVectorSim) -> None:
        envs = getattr(sim.envs, "envs", None)
        if envs is None or len(envs) != 1:
            raise ValueError(
                "The scripted robot reads its simulation: play it in a one-episode "
                "HandoverVectorSim(1, in_process=True)."
            )
        style, noise = episode_style(self.seed + self.episodes, max(MAX_STEPS, sim.max_steps))
        self.arm = ScriptedArm(envs[0].unwrapped.sim, ROBOT_ARM, strategy, style, noise)
        self.sim, self.episodes = sim, self.episodes + 1

    def act(self, state: np.ndarray, human: np.ndarray, moves: np.ndarray) -> np.ndarray:
        if self.arm is None:
            raise RuntimeError("The scripted robot has no episode; call reset(strategy, sim) first.")
        return self.arm.act(int(self.sim.steps[0])).astype(np.float32)

    def status(self) -> str:
        if self.arm is None:
            return ""
        role = "gives" if self.arm.arm == self.arm.task.giver else "receives"
        return f"{role}, {self.arm.script.phase}"

    def trace(self) -> dict[str, np.ndarray]:
        return {}
