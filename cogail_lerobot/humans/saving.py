"""Where played episodes go: a LeRobotDataset like the scripted ones, and a rerun recording.

A recorded dataset has every feature of a scripted one of its game (``SCHEMAS``), train/held-out split
included, so `cogail train`, `cogail eval` and `cogail viz` take it as they are. Episodes are split per
strategy: of every ``heldout_every`` episodes of one strategy the last goes to ``heldout`` (3: a third,
as in the default recipe), counting the episodes the dataset already holds, so sessions that append
keep the proportion.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cogail_lerobot.data.append import append_episodes, check_same_schema
from cogail_lerobot.data.writer import load_metadata
from cogail_lerobot.envs import handover
from cogail_lerobot.envs.fetch_quest import gym_env, layout
from cogail_lerobot.envs.handover import state as handover_state
from cogail_lerobot.envs.simulators import FETCH_QUEST, HANDOVER
from cogail_lerobot.humans.session import PlayedEpisode

RECORDED_REPO_ID = "cogail/fetch_quest_recorded"


@dataclass(frozen=True)
class Schema:
    """What a game's datasets declare: the rate, the state and action names and the robot type."""

    fps: int
    state_names: Sequence[str]
    action_names: Sequence[str]
    robot_type: str


SCHEMAS = {
    "fetch_quest": Schema(gym_env.FPS, layout.STATE_NAMES, layout.ACTION_NAMES, FETCH_QUEST.robot_type),
    "handover": Schema(
        handover.FPS, handover_state.STATE_NAMES, handover_state.ACTION_NAMES, HANDOVER.robot_type
    ),
}


def split_names(existing: Sequence[int], strategies: Sequence[int], heldout_every: int) -> list[str]:
    """The split of each new episode of ``strategies``, after episodes of ``existing`` strategies."""
    if heldout_every < 1:
        raise ValueError(f"heldout_every must be at least 1 (1: all held out), got {heldout_every}.")
    seen = Counter(int(s) for s in existing)
    names = []
    for strategy in strategies:
        names.append("heldout" if seen[strategy] % heldout_every == heldout_every - 1 else "train")
        seen[strategy] += 1
    return names


def check_destination(root: str | Path, env: str = "fetch_quest") -> None:
    """Refuse, before anyone plays, a destination that episodes of the game ``env`` cannot be appended
    to."""
    root = Path(root).expanduser()
    if root.exists() and any(root.iterdir()) and not (root / "meta" / "info.json").is_file():
        raise ValueError(
            f"{root} exists and is not a LeRobot dataset (no meta/info.json); choose another folder."
        )
    schema = SCHEMAS[env]
    check_same_schema(root, schema.fps, schema.state_names, schema.action_names, schema.robot_type)


def save_dataset(
    root: str | Path,
    episodes: Sequence[PlayedEpisode],
    heldout_every: int,
    provenance: Mapping,
    repo_id: str = RECORDED_REPO_ID,
    env: str = "fetch_quest",
) -> list[int]:
    """Append ``episodes`` of the game ``env`` to the dataset at ``root`` (made if missing); returns their
    episode indices."""
    root = Path(root).expanduser()
    existing: list[int] = []
    first_id = 0
    if (root / "meta" / "info.json").is_file():
        records = load_metadata(root).episodes
        existing = [r.strategy for r in records]
        first_id = 1 + max((r.source_id for r in records), default=-1)
    splits = split_names(existing, [e.strategy for e in episodes], heldout_every)
    schema = SCHEMAS[env]
    return append_episodes(
        root,
        [episode.to_episode(first_id + i) for i, episode in enumerate(episodes)],
        splits,
        repo_id=repo_id,
        fps=schema.fps,
        state_names=schema.state_names,
        action_names=schema.action_names,
        robot_type=schema.robot_type,
        provenance=provenance,
    )


def save_recording(
    path: str | Path,
    episodes: Sequence[PlayedEpisode],
    describe: Mapping[str, object],
    env: str = "fetch_quest",
) -> Path:
    """A rerun recording of ``episodes`` of the game ``env`` at ``path``, laid out as ``cogail viz
    rollout``'s."""
    from cogail_lerobot.viz.recording import Output
    from cogail_lerobot.viz.rollout import RolloutEpisode, record_rollouts

    rollouts = []
    for episode in episodes:
        steps = len(episode.actions)
        z = episode.trace.get("z", np.zeros((steps, 0), np.float32))
        acting = episode.trace.get("acting_role")
        rollouts.append(
            RolloutEpisode(
                states=episode.states,
                actions=episode.actions,
                z=z,
                psi=z,
                reward=None,
                success=episode.success,
                ended_by=episode.ended_by,
                role=episode.scene_role,
                partner_strategy=np.full(steps, episode.strategy),
                role_probabilities=episode.trace.get("role_probabilities"),
                acting_role=None if acting is None else acting.reshape(steps),
                true_role=None if acting is None else np.full(steps, episode.true_role),
            )
        )
    path = Path(path).expanduser()
    record_rollouts(rollouts, Output(save=path), "cogail_play", dict(describe), env=env)
    return path
