"""Where played episodes go: a LeRobotDataset like the scripted ones, and a rerun recording.

A recorded dataset has every feature of a scripted one, train/held-out split included, so `cogail
train`, `cogail eval` and `cogail viz` take it as they are. Episodes are split per strategy: of every
``heldout_every`` episodes of one strategy the last goes to ``heldout`` (3: a third, as in the default
recipe), counting the episodes the dataset already holds, so sessions that append keep the proportion.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cogail_lerobot.data.append import append_episodes, check_same_schema
from cogail_lerobot.data.writer import load_metadata
from cogail_lerobot.envs.fetch_quest.gym_env import FPS
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, STATE_NAMES
from cogail_lerobot.humans.session import PlayedEpisode

RECORDED_REPO_ID = "cogail/fetch_quest_recorded"
ROBOT_TYPE = "cogail_fetch_quest"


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


def check_destination(root: str | Path) -> None:
    """Refuse, before anyone plays, a destination that episodes of the game cannot be appended to."""
    root = Path(root).expanduser()
    if root.exists() and any(root.iterdir()) and not (root / "meta" / "info.json").is_file():
        raise ValueError(
            f"{root} exists and is not a LeRobot dataset (no meta/info.json); choose another folder."
        )
    check_same_schema(root, FPS, STATE_NAMES, ACTION_NAMES, ROBOT_TYPE)


def save_dataset(
    root: str | Path,
    episodes: Sequence[PlayedEpisode],
    heldout_every: int,
    provenance: Mapping,
    repo_id: str = RECORDED_REPO_ID,
) -> list[int]:
    """Append ``episodes`` to the dataset at ``root`` (made if missing); returns their episode indices."""
    root = Path(root).expanduser()
    existing: list[int] = []
    first_id = 0
    if (root / "meta" / "info.json").is_file():
        records = load_metadata(root).episodes
        existing = [r.strategy for r in records]
        first_id = 1 + max((r.source_id for r in records), default=-1)
    splits = split_names(existing, [e.strategy for e in episodes], heldout_every)
    return append_episodes(
        root,
        [episode.to_episode(first_id + i) for i, episode in enumerate(episodes)],
        splits,
        repo_id=repo_id,
        fps=FPS,
        state_names=STATE_NAMES,
        action_names=ACTION_NAMES,
        robot_type=ROBOT_TYPE,
        provenance=provenance,
    )


def save_recording(
    path: str | Path, episodes: Sequence[PlayedEpisode], describe: Mapping[str, object]
) -> Path:
    """A rerun recording of ``episodes`` at ``path``, laid out as ``cogail viz rollout``'s."""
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
                ended_by="success" if episode.success else "step cap",
                partner_strategy=np.full(steps, episode.strategy),
                role_probabilities=episode.trace.get("role_probabilities"),
                acting_role=None if acting is None else acting.reshape(steps),
                true_role=None if acting is None else np.full(steps, episode.strategy % 2),
            )
        )
    path = Path(path).expanduser()
    record_rollouts(rollouts, Output(save=path), "cogail_play", dict(describe))
    return path
