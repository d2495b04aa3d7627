"""Co-GAIL's replay evaluation: the human replays a held-out demo open-loop, the robot must cooperate.

For each held-out episode the human half of the joint action is the demo's recorded human action,
step by step, whatever happens; ψ re-infers the strategy code at every step from the history and that
action (the human moves first, so its current action is known), and the robot plays the policy mean for
that code. An episode succeeds if the task is done before the demo's actions run out (the original ends a
replay when the demo file ends) or the step cap; a handover episode also ends when the hammer drops.

Each replay starts from the demo's own first scene: Fetch-Quest has one fixed layout; a handover demo
is set up again from its role and its seed (the dataset's ``source_id``, which drew the hammer, its pose
and the arms' starting joints), so replaying both of a demo's halves reproduces it. Fetch-Quest replays
all episodes in one batched simulator; the handover in batches of one worker process per core.

``scripted_replay_evaluate`` puts the scripted demonstrator's own robot (``ScriptedRobot``, each demo's
strategy, noise seeds the dataset never used) in the robot's seat: the protocol's ceiling for a robot
that plays the demonstrations' behaviour but not one demo's exact timing. A replayed human that was
waiting for the demo's robot moves on at the demo's time whatever the robot does, and a move into a
door still shut is lost for good, so this reference wins well short of every episode; a policy's replay
success is best read against it.

``hold_steps`` relaxes the end: once the demo's actions run out the human stands still for up to that
many more steps (within the cap) and the robot may still finish. The original's recordings carry idle
frames (repeated lines) that its replay plays back, giving the robot such slack; demonstrations that
end on their success frame have none, so the relaxed reading is reported beside the strict one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION

from cogail_lerobot.data.metadata import DatasetMetadata, load_metadata
from cogail_lerobot.envs.simulators import (
    Simulator,
    TrainingEnv,
    dataset_env,
    open_simulator,
    replay_batch_size,
)
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.rollouts.engine import run_episodes
from cogail_lerobot.rollouts.seats import PolicySeat, ReplayedHuman, RobotSeat, ScriptedRobotSeat


@dataclass
class ReplayDemos:
    """The demos to replay and what their env needs to set up their first scenes again."""

    env: TrainingEnv
    actions: list[np.ndarray]
    """(T_e, A) recorded joint actions of each demo."""
    seeds: np.ndarray
    """(E,) seed each demo's scene was drawn from (its ``source_id``); the handover's reset reads it."""
    roles: np.ndarray
    """(E,) role label of each demo (the handover: who gives)."""
    strategies: np.ndarray
    """(E,) strategy label of each demo."""
    provenance: Mapping[str, Any] = field(default_factory=dict)
    """How the demos' dataset was made (``DatasetMetadata.provenance``): what the env must match to
    replay them (``TrainingEnv.for_dataset``; the handover: the arms' controller)."""
    where: str = "The replayed dataset"
    """The dataset, named in errors."""

    def __len__(self) -> int:
        return len(self.actions)


@dataclass
class ReplayResult:
    """Per-episode outcomes of one replay evaluation."""

    success: np.ndarray
    """(E,) bool: the episode was won."""
    lengths: np.ndarray
    """(E,) steps played: up to the success, else the demo's length (or the step cap)."""
    demo_lengths: np.ndarray
    """(E,) length of each replayed demo."""
    roles: np.ndarray
    """(E,) role label of each replayed demo."""
    strategies: np.ndarray | None = None
    """(E,) strategy label of each replayed demo, where known."""

    @property
    def success_rate(self) -> float:
        return float(self.success.mean()) if self.success.size else 0.0

    def to_dict(self, episode_indices: Sequence[int] | None = None) -> dict:
        indices = list(range(len(self.success))) if episode_indices is None else list(episode_indices)
        columns = zip(indices, self.roles, self.success, self.lengths, self.demo_lengths, strict=True)
        episodes = [
            {"episode_index": int(i), "role": int(r), "success": bool(s), "length": int(n)}
            | {"demo_length": int(d)}
            for i, r, s, n, d in columns
        ]
        report = {
            "success_rate": self.success_rate,
            "success_rate_by_role": _rate_by(self.roles, self.success),
        }
        if self.strategies is not None:
            for episode, strategy in zip(episodes, self.strategies, strict=True):
                episode["strategy"] = int(strategy)
            report["success_rate_by_strategy"] = _rate_by(self.strategies, self.success)
        return report | {"num_episodes": len(episodes), "episodes": episodes}


def _rate_by(groups: np.ndarray, success: np.ndarray) -> dict[str, float]:
    return {str(g): float(success[groups == g].mean()) for g in np.unique(groups)}


def spread_episodes(episodes: list[int], count: int) -> list[int]:
    """``count`` of ``episodes`` evenly spaced (all for 0): the recipes list a split role by role and
    strategy by strategy, so its first ``count`` would cover only the first of them."""
    if not count or count >= len(episodes):
        return episodes
    return [episodes[i] for i in np.linspace(0, len(episodes) - 1, count).round().astype(int)]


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


def load_replay_demos(
    dataset: LeRobotDataset, episodes: Sequence[int], env: TrainingEnv | None = None
) -> ReplayDemos:
    """``episodes`` of a cogail dataset as demos to replay in ``env`` (default: the dataset's env, read
    from its ``robot_type``); seeds and roles come from its ``meta/cogail.json``."""
    if env is None:
        env = dataset_env(dataset.meta.robot_type, f"Dataset {dataset.repo_id!r} at {dataset.root}")
    metadata = load_metadata(dataset.root)
    records = metadata.records
    missing = [e for e in episodes if e not in records]
    if missing:
        raise ValueError(
            f"Dataset {dataset.repo_id!r} at {dataset.root} has no record of episodes {missing[:5]} in "
            "meta/cogail.json; rebuild it with `cogail dataset build`."
        )
    return ReplayDemos(
        env=env,
        actions=load_demo_actions(dataset, episodes),
        seeds=np.array([records[e].source_id for e in episodes], dtype=np.int64),
        roles=np.array([records[e].role for e in episodes], dtype=np.int64),
        strategies=np.array([records[e].strategy for e in episodes], dtype=np.int64),
        provenance=metadata.provenance,
        where=f"Dataset {dataset.repo_id!r} at {dataset.root}",
    )


@torch.no_grad()
def replay_evaluate(
    policy: CogailPolicy,
    demos: ReplayDemos,
    hold_steps: int = 0,
    env_config: EnvConfig | None = None,
    workers: int | None = None,
) -> ReplayResult:
    """Replay every demo's human actions against the policy's robot, in ``demos.env``.

    Args:
        hold_steps: steps the human stands still after its demo ends (0: the episode ends with the demo).
        env_config: the env's settings (step cap, ...); None uses the env's defaults.
        workers: handover worker processes (default: one per core).
    """
    was_training = policy.training
    policy.eval()
    try:
        return replay_with(
            demos,
            lambda sim, states, rows, real: PolicySeat(policy),
            policy.config.human_action_dim,
            hold_steps,
            env_config,
            workers,
        )
    finally:
        policy.train(was_training)


def scripted_replay_evaluate(
    demos: ReplayDemos, seeds: np.ndarray, hold_steps: int = 0, env_config: EnvConfig | None = None
) -> ReplayResult:
    """Replay every demo's human actions against the scripted demonstrator's robot of the demos' env.

    Demo i's robot plays the demo's strategy with noise seed ``seeds[i]``; with the demo's own seed it
    replays the demo exactly, with one the dataset never used it is the reference described above. The
    scripted handover robot reads the simulation, so the handover replays in this process.
    """
    seeds = np.asarray(seeds, dtype=np.int64)
    if seeds.shape != (len(demos),):
        raise ValueError(f"Need one noise seed per demo ({len(demos)}), got shape {seeds.shape}.")

    def robot(sim, states, rows, real):
        return ScriptedRobotSeat.of(demos.env, demos.strategies[rows], seeds[rows])

    human_dim = demos.env.action_dim // 2
    return replay_with(demos, robot, human_dim, hold_steps, env_config, in_process=True)


def scripted_reference(
    demos: ReplayDemos, metadata: DatasetMetadata, seed_base: int | None = None, hold_steps: int = 0
) -> tuple[ReplayResult, np.ndarray]:
    """``scripted_replay_evaluate`` with the evaluation partners' noise seeds (from ``seed_base``), checked
    unused by the dataset of ``metadata``; returns the result and the seeds."""
    from cogail_lerobot.evaluation.partners import unused_partner_seeds

    seeds = unused_partner_seeds(metadata, len(demos), seed_base)
    return scripted_replay_evaluate(demos, seeds, hold_steps), seeds


def replay_with(
    demos: ReplayDemos,
    make_robot: Callable[[Simulator, np.ndarray, np.ndarray, int], RobotSeat],
    human_dim: int,
    hold_steps: int = 0,
    env_config: EnvConfig | None = None,
    workers: int | None = None,
    in_process: bool = False,
) -> ReplayResult:
    """Replay the demos in batches against the robot ``make_robot(sim, first_states, rows, real)`` seats
    for each batch: ``rows`` (N,) are the demos its episodes replay, of which the first ``real`` count (a
    short last batch repeats its first demo in the spare episodes, which are never looked at).
    ``in_process``: the robot reads the simulation (see ``open_simulator``)."""
    if hold_steps < 0:
        raise ValueError(f"hold_steps must be >= 0, got {hold_steps}.")
    n = len(demos)
    demo_lengths = np.array([len(a) for a in demos.actions], dtype=np.int64)
    success, lengths = np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
    result = ReplayResult(success, lengths, demo_lengths, demos.roles.copy(), demos.strategies.copy())
    if n == 0:
        return result
    batch = replay_batch_size(demos.env, n, workers)
    env_config = demos.env.for_dataset(env_config, demos.provenance, demos.where)
    with open_simulator(demos.env, env_config, batch, None, replay=True, in_process=in_process) as sim:
        for start in range(0, n, batch):
            rows = np.arange(start, min(start + batch, n))
            # A short last batch fills its spare episodes with its first demo and never looks at them.
            padded = np.concatenate([rows, np.full(batch - len(rows), rows[0])])
            states = demos.env.start_scenes(sim, demos.seeds[padded], demos.roles[padded])
            human = ReplayedHuman(
                [demos.actions[row] for row in padded],
                human_dim,
                hold_steps=hold_steps,
                hold_columns=demos.env.human_hold_columns,
                horizon=sim.max_steps,
            )
            play_lengths = human.lengths.copy()
            play_lengths[len(rows) :] = 0
            robot = make_robot(sim, states, padded, len(rows))
            # The replayed human reads nothing and a policy seat keeps its own history: one frame will do.
            outcome = run_episodes(sim, states, robot, human, history=1, lengths=play_lengths)
            success[rows], lengths[rows] = outcome.success[: len(rows)], outcome.lengths[: len(rows)]
    return result
