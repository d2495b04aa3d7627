"""Dataset episodes in rerun: the task's scene, each action column, the labels and the episode's metadata.

Frames are read straight from the dataset's columns (no DataLoader: the recording needs whole episodes,
not training windows), with ``frame_index`` and ``timestamp`` taken from the dataset as
``lerobot-dataset-viz`` does. Labels and metadata come from the project's ``meta/cogail.json``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.metadata import load_metadata
from cogail_lerobot.data.schema import DONE, ROLE_LABEL, STRATEGY_LABEL, SUCCESS
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.simulators import TrainingEnv
from cogail_lerobot.viz.blueprint import SCENE, episode_layout, episodes_blueprint
from cogail_lerobot.viz.recording import (
    ENTITY_EVENTS,
    ENTITY_INFO,
    Output,
    frame_times,
    log_events,
    log_info,
    log_series,
    open_recording,
)
from cogail_lerobot.viz.scenes import LabelledScene, Scene, env_for_state, scene_of

REQUIRED_FEATURES = (OBS_STATE, ACTION, STRATEGY_LABEL, ROLE_LABEL)
"""What the dataset view draws: the scene reads the state, the plots the actions and both labels."""
ACTION_GROUP = "action"
LABEL_GROUP = "labels"
DATASET_SERIES = ((ACTION_GROUP, "action"), (LABEL_GROUP, "strategy / role label"))


@dataclass
class EpisodeFrames:
    """One dataset episode's columns, frame by frame."""

    index: int
    states: np.ndarray
    """(T, S) float32 ``observation.state``."""
    actions: np.ndarray
    """(T, A) float32 joint actions, human half first."""
    strategy: np.ndarray
    """(T,) int64 strategy label."""
    role: np.ndarray
    """(T,) int64 role label."""
    frame_index: np.ndarray
    timestamp: np.ndarray
    done: np.ndarray
    success: np.ndarray
    info: dict = field(default_factory=dict)
    """What the episode is (split, labels, outcome, source), shown beside its scene."""

    def __len__(self) -> int:
        return len(self.states)


def episode_prefix(index: int) -> str:
    return f"episode_{index}"


def check_features(dataset: LeRobotDataset, where: str) -> TrainingEnv:
    """The env of the dataset's state, after making sure it has every feature the views read."""
    missing = [key for key in REQUIRED_FEATURES if key not in dataset.features]
    if missing:
        raise ValueError(
            f"{where} lacks the features {missing} that the episode view draws (it has "
            f"{sorted(dataset.features)}). Build a dataset with state, action and labels using "
            "`cogail dataset build <recipe> --root DIR`."
        )
    return env_for_state(dataset.features[OBS_STATE].get("names"), where)


def feature_names(dataset: LeRobotDataset, key: str) -> list[str]:
    """Per-dimension names of a 1-D feature, ``key_i`` where the dataset stores none."""
    feature = dataset.features[key]
    names = feature.get("names")
    if isinstance(names, list) and len(names) == feature["shape"][-1]:
        return [str(name) for name in names]
    return [f"{key}_{i}" for i in range(feature["shape"][-1])]


def select_episodes(root: Path, total: int, episodes: Sequence[int] | None, split: str | None) -> list[int]:
    """The episode indices asked for: explicit ones, every one of a split, or episode 0."""
    if episodes and split is not None:
        raise ValueError("Pass either --episode or --split, not both.")
    if split is not None:
        splits = load_metadata(root).split
        if split not in splits:
            raise ValueError(f"Dataset at {root} has no split {split!r}; it has {sorted(splits)}.")
        chosen = list(splits[split])
        if not chosen:
            raise ValueError(f"Split {split!r} of the dataset at {root} holds no episodes.")
        return chosen
    chosen = [int(i) for i in episodes] if episodes else [0]
    bad = [i for i in chosen if not 0 <= i < total]
    if bad:
        raise ValueError(
            f"Dataset at {root} has episodes 0..{total - 1}; {bad} {'is' if len(bad) == 1 else 'are'} not "
            "among them. Pick --episode indices in that range (`cogail dataset info --root DIR` lists them)."
        )
    return list(dict.fromkeys(chosen))


def load_episodes(dataset: LeRobotDataset, root: Path, indices: Sequence[int]) -> list[EpisodeFrames]:
    """The frames of each of ``indices`` with its metadata, in that order."""
    per_frame = [STRATEGY_LABEL, ROLE_LABEL, "frame_index", "timestamp"]
    per_frame += [key for key in (DONE, SUCCESS) if key in dataset.features]
    columns = dataset.hf_dataset.with_format(
        "numpy", columns=[OBS_STATE, ACTION, "episode_index", *per_frame]
    )[:]
    owner = columns["episode_index"]
    meta = load_metadata(root)
    episodes = []
    for index in indices:
        rows = np.flatnonzero(owner == index)
        if rows.size == 0:
            raise ValueError(f"Dataset at {root} holds no frames of episode {index}.")
        frames = {key: np.asarray(columns[key][rows]).reshape(len(rows)) for key in per_frame}
        task = " / ".join(dataset.meta.episodes[index]["tasks"])
        record = meta.records.get(index)
        success = frames.get(SUCCESS, np.zeros(len(rows), dtype=bool)).astype(bool)
        episodes.append(
            EpisodeFrames(
                index=index,
                states=np.asarray(columns[OBS_STATE][rows], dtype=np.float32),
                actions=np.asarray(columns[ACTION][rows], dtype=np.float32),
                strategy=frames[STRATEGY_LABEL].astype(np.int64),
                role=frames[ROLE_LABEL].astype(np.int64),
                frame_index=frames["frame_index"].astype(np.int64),
                timestamp=frames["timestamp"].astype(np.float64),
                done=frames.get(DONE, np.arange(len(rows)) == len(rows) - 1).astype(bool),
                success=success,
                info={
                    "task": task,
                    "split": meta.split_of.get(index, "none"),
                    "strategy": int(frames[STRATEGY_LABEL][0]),
                    "role": int(frames[ROLE_LABEL][0]),
                    "success": bool(success.any()) if record is None else record.success,
                    "length": len(rows),
                    "source id": "unknown" if record is None else record.source_id,
                },
            )
        )
    return episodes


def log_episode(
    rec: rr.RecordingStream, scene: Scene, episode: EpisodeFrames, action_names: Sequence[str], title: str
) -> None:
    """Everything of one episode under ``episode_<index>/``."""
    prefix = episode_prefix(episode.index)
    times = frame_times(episode.frame_index, episode.timestamp)
    scene.log_static(rec, f"{prefix}/{SCENE}")
    scene.log_frames(rec, f"{prefix}/{SCENE}", times, episode.states)
    if isinstance(scene, LabelledScene):
        scene.log_labels(rec, f"{prefix}/{SCENE}", int(episode.strategy[0]), int(episode.role[0]))
    log_series(rec, f"{prefix}/{ACTION_GROUP}", times, episode.actions, action_names)
    labels = np.stack([episode.strategy, episode.role], axis=1)
    log_series(rec, f"{prefix}/{LABEL_GROUP}", times, labels, ["strategy", "role"])
    log_info(rec, f"{prefix}/{ENTITY_INFO}", title, episode.info)
    ends = np.flatnonzero(episode.done)
    log_events(
        rec,
        f"{prefix}/{ENTITY_EVENTS}",
        episode.frame_index[ends],
        episode.timestamp[ends],
        ["episode ends: success" if episode.success[i] else "episode ends without success" for i in ends],
    )


def record_dataset(
    root: str | Path, output: Output, episodes: Sequence[int] | None = None, split: str | None = None
) -> list[int]:
    """Record dataset episodes (explicit indices, a whole split, or episode 0) to ``output``.

    Returns the recorded episode indices. The application id names the episodes, so the viewer never
    applies one recording's layout to another's entities.
    """
    root = Path(root).expanduser()
    dataset = open_dataset(root)
    where = f"Dataset at {root}"
    scene = scene_of(check_features(dataset, where))
    indices = select_episodes(root, dataset.meta.total_episodes, episodes, split)
    frames = load_episodes(dataset, root, indices)
    action_names = feature_names(dataset, ACTION)
    titles = [f"{dataset.repo_id} episode {episode.index}" for episode in frames]
    tabs = [
        episode_layout(episode_prefix(e.index), title, scene, DATASET_SERIES)
        for e, title in zip(frames, titles, strict=True)
    ]
    app_id = f"cogail_viz/{dataset.repo_id}/episodes_{'-'.join(map(str, indices[:8]))}"
    with open_recording(app_id, episodes_blueprint(tabs, dataset.meta.fps), output) as rec:
        for episode, title in zip(frames, titles, strict=True):
            log_episode(rec, scene, episode, action_names, title)
    return indices
