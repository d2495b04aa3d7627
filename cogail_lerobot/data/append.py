"""Add episodes to a cogail dataset that already exists, for data that arrives a session at a time.

The dataset is read back and written again, old episodes first, through ``write_dataset``: the new one
is built beside the old and swapped in at the end, so a crash or Ctrl-C while saving leaves the old
dataset exactly as it was. The datasets made this way (tens to hundreds of episodes) rewrite in seconds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.data.metadata import DatasetMetadata, load_metadata
from cogail_lerobot.data.schema import ROLE_LABEL, STRATEGY_LABEL, SUCCESS
from cogail_lerobot.data.writer import open_dataset, write_dataset


def read_episodes(root: str | Path) -> tuple[list[Episode], DatasetMetadata]:
    """Every episode of the cogail dataset at ``root`` as an ``Episode``, with the dataset's metadata."""
    dataset, metadata = open_dataset(root), load_metadata(root)
    keys = [OBS_STATE, ACTION, STRATEGY_LABEL, ROLE_LABEL, SUCCESS, "episode_index"]
    columns = dataset.hf_dataset.with_format("numpy", columns=keys)[:]
    tasks = dataset.meta.episodes["tasks"]
    episodes = []
    for index in range(dataset.meta.total_episodes):
        rows = np.flatnonzero(columns["episode_index"] == index)
        record = metadata.records.get(index)
        episodes.append(
            Episode(
                states=columns[OBS_STATE][rows].astype(np.float32),
                actions=columns[ACTION][rows].astype(np.float32),
                success=bool(columns[SUCCESS][rows[-1]].reshape(-1)[0]),
                strategy=int(columns[STRATEGY_LABEL][rows[0]].reshape(-1)[0]),
                role=int(columns[ROLE_LABEL][rows[0]].reshape(-1)[0]),
                task=str(tasks[index][0]),
                source_id=-1 if record is None else record.source_id,
            )
        )
    return episodes, metadata


def append_episodes(
    root: str | Path,
    episodes: Sequence[Episode],
    splits: Sequence[str],
    repo_id: str,
    fps: int,
    state_names: Sequence[str],
    action_names: Sequence[str],
    robot_type: str,
    provenance: Mapping,
) -> list[int]:
    """Write ``episodes`` (episode i into split ``splits[i]``) after those already at ``root``, or into a
    new dataset there; returns the new episodes' indices.

    An existing dataset must have the same schema (state and action names, fps, robot type); its repo
    id and provenance are kept, with ``provenance`` added to a list of the sessions that appended.
    """
    root = Path(root).expanduser()
    if len(episodes) != len(splits):
        raise ValueError(f"{len(episodes)} episodes need as many split names, got {len(splits)}.")
    if not episodes:
        return []
    old: list[Episode] = []
    split: dict[str, list[int]] = {}
    history = {"sessions": [dict(provenance)]}
    if (root / "meta" / "info.json").is_file():
        check_same_schema(root, fps, state_names, action_names, robot_type)
        old, metadata = read_episodes(root)
        split = {name: list(indices) for name, indices in metadata.split.items()}
        repo_id = metadata.repo_id
        previous = dict(metadata.provenance)
        history = {**previous, "sessions": [*previous.get("sessions", []), dict(provenance)]}
    new_indices = list(range(len(old), len(old) + len(episodes)))
    for index, name in zip(new_indices, splits, strict=True):
        split.setdefault(name, []).append(index)
    write_dataset(
        [*old, *episodes],
        root=root,
        repo_id=repo_id,
        fps=fps,
        split=split,
        state_names=state_names,
        action_names=action_names,
        robot_type=robot_type,
        overwrite=True,
        provenance=history,
        progress=False,
    )
    return new_indices


def check_same_schema(
    root: str | Path, fps: int, state_names: Sequence[str], action_names: Sequence[str], robot_type: str
) -> None:
    """Refuse appending to the dataset at ``root`` episodes of another schema (a no-op where none is)."""
    root = Path(root).expanduser()
    if not (root / "meta" / "info.json").is_file():
        return
    dataset = open_dataset(root)
    features = dataset.meta.features
    have = {
        "fps": dataset.meta.fps,
        "robot type": dataset.meta.robot_type,
        "state names": list(features[OBS_STATE]["names"]),
        "action names": list(features[ACTION]["names"]),
    }
    want = {
        "fps": fps,
        "robot type": robot_type,
        "state names": list(state_names),
        "action names": list(action_names),
    }
    differ = [key for key in have if have[key] != want[key]]
    if differ:
        details = "; ".join(f"{key}: the dataset has {have[key]}, new episodes {want[key]}" for key in differ)
        raise ValueError(
            f"Cannot append to the dataset at {root}: its {', '.join(differ)} differ ({details}). "
            "Record into a new --root."
        )
