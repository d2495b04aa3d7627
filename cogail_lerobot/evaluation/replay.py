"""Co-GAIL's replay evaluation: the human replays a held-out demo open-loop, the robot must cooperate.

For each held-out episode the human half of the joint action is the demo's recorded human action,
step by step, whatever happens; ψ re-infers the strategy code at every step from the history and that
action (the human moves first, so its current action is known), and the robot plays the policy mean for
that code. An episode succeeds if the game is won before the demo's actions run out (the original ends a
replay when the demo file ends) or the 300-step cap. All episodes run in one batched simulator.

``hold_steps`` relaxes the end: once the demo's actions run out the human stands still for up to that
many more steps (within the cap) and the robot may still finish. The original's recordings carry idle
frames (repeated lines) that its replay plays back, giving the robot such slack; demonstrations that
end on their success frame have none, so the relaxed reading is reported beside the strict one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION

from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim, StateHistory
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy


@dataclass
class ReplayResult:
    """Per-episode outcomes of one replay evaluation."""

    success: np.ndarray
    """(E,) bool: the episode was won."""
    lengths: np.ndarray
    """(E,) steps played: up to the success, else the demo's length (or the step cap)."""
    demo_lengths: np.ndarray
    """(E,) length of each replayed demo."""

    @property
    def success_rate(self) -> float:
        return float(self.success.mean()) if self.success.size else 0.0

    def to_dict(self, episode_indices: Sequence[int] | None = None) -> dict:
        indices = list(range(len(self.success))) if episode_indices is None else list(episode_indices)
        episodes = [
            {"episode_index": int(i), "success": bool(s), "length": int(n), "demo_length": int(d)}
            for i, s, n, d in zip(indices, self.success, self.lengths, self.demo_lengths, strict=True)
        ]
        return {"success_rate": self.success_rate, "num_episodes": len(episodes), "episodes": episodes}


def load_demo_actions(dataset: LeRobotDataset, episodes: Sequence[int]) -> list[np.ndarray]:
    """The recorded (T_e, A) joint actions of each of ``episodes``, in that order."""
    columns = dataset.hf_dataset.with_format("numpy", columns=[ACTION, "episode_index"])[:]
    actions, owner = columns[ACTION].astype(np.float32), columns["episode_index"]
    demos = []
    for episode in episodes:
        rows = np.flatnonzero(owner == episode)
        if rows.size == 0:
            raise ValueError(f"Dataset {dataset.repo_id!r} has no episode {episode}.")
        demos.append(actions[rows])
    return demos


@torch.no_grad()
def replay_evaluate(policy: CogailPolicy, demos: Sequence[np.ndarray], hold_steps: int = 0) -> ReplayResult:
    """Replay every demo's human actions against the policy's robot, all episodes batched.

    ``hold_steps``: steps the human stands still after its demo ends (0: the episode ends with the demo).
    """
    if hold_steps < 0:
        raise ValueError(f"hold_steps must be >= 0, got {hold_steps}.")
    was_training = policy.training
    policy.eval()
    config, model = policy.config, policy.model
    a_h, device = config.human_action_dim, model.log_std.device
    n = len(demos)
    demo_lengths = np.array([len(d) for d in demos])
    sim = FetchQuestSim(n)
    play_lengths = np.minimum(demo_lengths + hold_steps, sim.max_steps)
    horizon = int(play_lengths.max())
    human = np.zeros((horizon, n, a_h), dtype=np.float32)
    for e, demo in enumerate(demos):
        human[: min(len(demo), horizon), e] = demo[:horizon, :a_h]
    history = StateHistory(n, config.history, config.state_dim)
    history.reset(sim.reset())
    active = np.ones(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    lengths = np.zeros(n, dtype=np.int64)
    for t in range(horizon):
        obs = torch.from_numpy(history.buffer).to(device)
        human_t = torch.from_numpy(human[t]).to(device)
        z = model.psi(obs, human_t) if model.psi is not None else obs.new_zeros(n, 0)
        robot = model.actor(obs, z)[:, a_h:]
        step = sim.step(torch.cat([human_t, robot], dim=1).cpu().numpy())
        lengths += active
        success |= step.success & active
        # Finished episodes reset inside the simulator and play on unobserved; only `active` counts.
        active &= ~step.done & (t + 1 < play_lengths)
        if not active.any():
            break
        history.push(step.states, new_episode=step.done)
    policy.train(was_training)
    return ReplayResult(success=success, lengths=lengths, demo_lengths=demo_lengths)
