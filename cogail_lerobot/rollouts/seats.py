"""Who plays in an episode: the robot seat (a policy, the role switch, the scripted robot) and the human
seat (a replayed demo, the scripted or BC human; none in self-play).

A policy in the robot seat acts through its own ``select_action``, one state frame per step, exactly as
``lerobot-eval`` drives it: the policy keeps its history and infers z itself, so every protocol
evaluates the object a user loads, not a re-implementation of its forward pass.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
import torch
from lerobot.utils.constants import OBS_STATE

from cogail_lerobot.envs.fetch_quest.simulator import StepResult
from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy

if TYPE_CHECKING:
    from cogail_lerobot.envs.simulators import Simulator, TrainingEnv


class RobotSeat(Protocol):
    """Plays the robot of N batched episodes."""

    last: dict[str, np.ndarray]
    """What the seat made of the last step, per episode (e.g. "z": (N, d) codes), for recorders."""

    def start(self, states: np.ndarray) -> None:
        """The episodes start from these (N, S) states."""

    def act(self, sim: Simulator, history: np.ndarray, human: np.ndarray | None) -> np.ndarray:
        """(N, A_R) robot moves given the human's (N, A_H) moves of the step, or (N, A) joint moves in
        self-play (``human`` None); ``history`` is the (N, K*S) state history, newest frame last."""

    def observe(self, result: StepResult) -> None:
        """The step's outcome (the simulator has restarted the episodes that ended)."""


class HumanSeat(Protocol):
    """Plays the human of N batched episodes, reading the game before each step."""

    def act(self, sim: Simulator, history: np.ndarray) -> np.ndarray:
        """(N, A_H) human moves for the sim's current state."""


class PolicySeat:
    """A co-policy, or a role switch over co-policies, in the robot seat (or in both, for self-play).

    Self-play plays the full joint action for one code per episode: ``codes`` (N, d) when given, else
    the policy's own draws from its prior. With a human the policy reads the human's move of the step
    (ψ infers z; a role switch's detector picks the role).
    """

    def __init__(
        self,
        policy: CogailPolicy | CogailRoleSwitchPolicy,
        codes: np.ndarray | torch.Tensor | None = None,
        told_roles: np.ndarray | None = None,
    ):
        self.policy, self.codes, self.told_roles = policy, codes, told_roles
        self.device = next(policy.parameters()).device
        self.switch = isinstance(policy, CogailRoleSwitchPolicy)
        self.last: dict[str, np.ndarray] = {}

    def start(self, states: np.ndarray) -> None:
        self.policy.reset()
        if self.switch:
            if self.told_roles is not None:
                self.policy.tell_roles(torch.as_tensor(self.told_roles, device=self.device))
        elif self.codes is not None:
            self.policy.fix_codes(torch.as_tensor(self.codes, dtype=torch.float32, device=self.device))

    @torch.no_grad()
    def act(self, sim: Simulator, history: np.ndarray, human: np.ndarray | None) -> np.ndarray:
        state_dim = self.policy.detector.config.state_dim if self.switch else self.policy.config.state_dim
        batch = {OBS_STATE: torch.from_numpy(history[:, -state_dim:]).to(self.device)}
        if human is not None:
            batch[OBS_HUMAN_ACTION] = torch.from_numpy(human).to(self.device)
        if self.switch:  # it sets its role policies' modes itself, from the batch
            action = self.policy.select_action(batch)
            acting = self.policy.last_roles
            codes = torch.stack([p.last_codes for p in self.policy.role_policies])
            rows = torch.arange(len(acting), device=codes.device)
            self.last = {
                "z": codes[acting.to(codes.device), rows].cpu().numpy(),
                "role_probabilities": self.policy.last_probabilities.cpu().numpy(),
                "acting_role": acting.cpu().numpy(),
            }
        else:
            action = self._co_policy_action(batch, self_play=human is None)
            self.last = {"z": self.policy.last_codes.cpu().numpy()}
        return action.cpu().numpy()

    def _co_policy_action(self, batch: dict[str, torch.Tensor], self_play: bool) -> torch.Tensor:
        """A co-policy plays "prior" (both halves) in self-play and "infer" (the robot half) with a human;
        its configured mode is restored at once, so the seat leaves the policy as it found it."""
        config = self.policy.config
        configured, config.z_mode = config.z_mode, "prior" if self_play else "infer"
        try:
            return self.policy.select_action(batch)
        finally:
            config.z_mode = configured

    def observe(self, result: StepResult) -> None:
        pass


class ScriptedRobotSeat:
    """The scripted demonstrator's robot (the env's ``experts.<env>.ScriptedRobot``): it reads the game."""

    reads_simulation = True
    """A handover simulator must keep its scenes in this process for it."""

    def __init__(self, robot):
        self.robot = robot
        self.last: dict[str, np.ndarray] = {}

    @classmethod
    def of(cls, env: TrainingEnv, strategies: np.ndarray, seeds: np.ndarray) -> ScriptedRobotSeat:
        """``env``'s scripted robot, episode e playing ``strategies[e]`` with noise seed ``seeds[e]``."""
        experts = importlib.import_module(env.experts)
        return cls(experts.ScriptedRobot(np.asarray(strategies, np.int64), np.asarray(seeds, np.int64)))

    def start(self, states: np.ndarray) -> None:
        pass

    def act(self, sim: Simulator, history: np.ndarray, human: np.ndarray | None) -> np.ndarray:
        return self.robot.act(sim)

    def observe(self, result: StepResult) -> None:
        if result.done.any():  # the simulator restarted these episodes; the script starts over too
            self.robot.reset(mask=result.done)


class ReplayedHuman:
    """The human half of recorded demos, open-loop: step t of episode e plays demo e's move t.

    After its demo a human holds still for ``hold_steps`` steps: zero moves, except the ``hold_columns``
    (a gripper command), which keep their last value.
    """

    def __init__(
        self,
        demos: Sequence[np.ndarray],
        human_dim: int,
        strategies: Sequence[int] | None = None,
        hold_steps: int = 0,
        hold_columns: Sequence[int] = (),
        horizon: int | None = None,
    ):
        demo_lengths = np.array([len(d) for d in demos], dtype=np.int64)
        steps = int(demo_lengths.max()) + hold_steps
        steps = steps if horizon is None else min(steps, horizon)
        self.actions = np.zeros((steps, len(demos), human_dim), dtype=np.float32)
        keep = list(hold_columns)
        for e, demo in enumerate(demos):
            demo = np.asarray(demo)[:steps, :human_dim]
            self.actions[: len(demo), e] = demo
            self.actions[len(demo) :, e, keep] = demo[-1, keep]
        self.lengths = np.minimum(demo_lengths + hold_steps, steps)
        """(N,) steps each episode plays: its demo and the hold."""
        self.strategies = None if strategies is None else np.asarray(strategies, dtype=np.int64)
        """(N,) each demo's strategy label, when known."""
        self._t = 0

    def act(self, sim: Simulator, history: np.ndarray) -> np.ndarray:
        t, self._t = min(self._t, len(self.actions) - 1), self._t + 1
        return self.actions[t]
