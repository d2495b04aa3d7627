"""Write demonstration episodes as a LeRobotDataset v3, with the project's split and labels beside it.

Everything goes through LeRobot's own ``LeRobotDataset.create`` / ``add_frame`` / ``save_episode`` /
``finalize``, so the result loads, trains and pushes like any LeRobot dataset. What LeRobot has no
place for (the train/held-out split, per-episode strategy, role and source id) lives in
``meta/cogail.json`` (``cogail_lerobot.data.metadata``, whose readers are importable from here too).

The dataset is built in a temporary folder next to the destination and moved into place at the end,
so a failure never leaves a half-written dataset at ``root``.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE
from tqdm.auto import tqdm

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.data.metadata import (
    COGAIL_META_PATH,
    DatasetMetadata,
    EpisodeRecord,
    load_metadata,
    load_split,
    write_metadata,
)
from cogail_lerobot.data.schema import DONE, ROLE_LABEL, STRATEGY_LABEL, SUCCESS, dataset_features
from cogail_lerobot.lerobot_compat import skip_image_embedding

__all__ = [
    "COGAIL_META_PATH",
    "DatasetExistsError",
    "load_metadata",
    "load_split",
    "open_dataset",
    "write_dataset",
]

# State-only data never needs a video decoder; naming one stops LeRobot probing torchcodec, which
# prints a long traceback on machines without FFmpeg's shared libraries.
_VIDEO_BACKEND = "pyav"


class DatasetExistsError(FileExistsError):
    """The destination already holds a dataset (or other files) and overwriting was not asked for."""


def write_dataset(
    episodes: Sequence[Episode],
    root: str | Path,
    repo_id: str,
    fps: int,
    split: Mapping[str, Sequence[int]],
    state_names: Sequence[str],
    action_names: Sequence[str],
    robot_type: str = "cogail_fetch_quest",
    overwrite: bool = False,
    provenance: Mapping | None = None,
    progress: bool = True,
) -> LeRobotDataset:
    """Write ``episodes`` to a new LeRobotDataset at ``root`` and return it opened for reading.

    ``split`` maps a split name to the indices (into ``episodes``, which become the dataset's episode
    indices) of its episodes; every episode belongs to exactly one split. ``provenance`` (JSON-able)
    is stored in ``meta/cogail.json`` to say how the data was made (recipe, dropped demonstrations).
    """
    root = Path(root).expanduser()
    _check_episodes(episodes, len(state_names), len(action_names))
    split = _check_split(split, len(episodes))
    _check_destination(root, overwrite)

    root.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{root.name}.partial-", dir=root.parent))
    build_root = staging / root.name
    dataset = None
    try:
        dataset = LeRobotDataset.create(
            repo_id=repo_id,
            fps=fps,
            features=dataset_features(list(state_names), list(action_names)),
            root=build_root,
            robot_type=robot_type,
            use_videos=False,
            video_backend=_VIDEO_BACKEND,
        )
        with _state_only_saving(dataset):
            for episode in tqdm(episodes, desc=f"writing {repo_id}", unit="episode", disable=not progress):
                _add_episode(dataset, episode)
                dataset.save_episode()
        dataset.finalize()
        metadata = DatasetMetadata(
            repo_id=repo_id,
            split=split,
            episodes=tuple(EpisodeRecord.of(i, episode) for i, episode in enumerate(episodes)),
            provenance=provenance or {},
        )
        write_metadata(build_root, metadata)
        _move_into_place(build_root, root, staging)
    except BaseException:
        if dataset is not None:
            # Flush LeRobot's buffered writers now: left to garbage collection they would write into
            # (and so recreate) the staging folder after it is removed.
            with contextlib.suppress(Exception):
                dataset.finalize()
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return LeRobotDataset(repo_id, root=root, video_backend=_VIDEO_BACKEND)


def open_dataset(root: str | Path, **kwargs) -> LeRobotDataset:
    """Open a local cogail dataset for reading without knowing its repo id (it is in the metadata)."""
    root = Path(root).expanduser()
    return LeRobotDataset(load_metadata(root).repo_id, root=root, video_backend=_VIDEO_BACKEND, **kwargs)


def _check_episodes(episodes: Sequence[Episode], state_dim: int, action_dim: int) -> None:
    if len(episodes) == 0:
        raise ValueError("No episodes to write: a dataset needs at least one episode.")
    for index, episode in enumerate(episodes):
        name = f"episode {index} (source id {episode.source_id})"
        if episode.states.shape[1] != state_dim or episode.actions.shape[1] != action_dim:
            raise ValueError(
                f"{name} has states {episode.states.shape} and actions {episode.actions.shape}, but the "
                f"dataset declares {state_dim} state and {action_dim} action names."
            )
        for key, values in (("states", episode.states), ("actions", episode.actions)):
            bad = ~np.isfinite(values).all(axis=1)
            if bad.any():
                frames = np.flatnonzero(bad)
                raise ValueError(
                    f"{name} has NaN or inf in its {key} at frames {frames[:5].tolist()}"
                    f"{' ...' if len(frames) > 5 else ''}; fix or drop that episode before writing."
                )


def _check_split(split: Mapping[str, Sequence[int]], num_episodes: int) -> dict[str, list[int]]:
    """Normalise the split to plain int lists and make sure it partitions the episodes."""
    clean = {str(name): [int(i) for i in indices] for name, indices in split.items()}
    seen = np.zeros(num_episodes, dtype=np.int64)
    for name, indices in clean.items():
        out_of_range = [i for i in indices if not 0 <= i < num_episodes]
        if out_of_range:
            raise ValueError(
                f"split {name!r} names episodes {out_of_range[:5]} outside 0..{num_episodes - 1}."
            )
        np.add.at(seen, indices, 1)
    if (seen != 1).any():
        missing, repeated = np.flatnonzero(seen == 0), np.flatnonzero(seen > 1)
        raise ValueError(
            "The split must put every episode in exactly one split; "
            f"in none: {missing[:5].tolist()}, in several: {repeated[:5].tolist()}."
        )
    return clean


def _check_destination(root: Path, overwrite: bool) -> None:
    if not root.exists() or (root.is_dir() and not any(root.iterdir())):
        return
    if not overwrite:
        raise DatasetExistsError(f"{root} already exists; pass --overwrite (overwrite=True) to replace it.")
    if not (root / "meta" / "info.json").is_file():
        raise DatasetExistsError(
            f"{root} exists and is not a LeRobot dataset (no meta/info.json); refusing to delete it. "
            "Choose another --root."
        )


def _state_only_saving(dataset: LeRobotDataset) -> contextlib.AbstractContextManager:
    """Save episodes without LeRobot's image-embedding pass when the dataset holds no images: a pass
    that leaves state-only episodes as they are and costs most of the saving time."""
    return contextlib.nullcontext() if dataset.meta.camera_keys else skip_image_embedding()


def _add_episode(dataset: LeRobotDataset, episode: Episode) -> None:
    length = len(episode)
    states = np.ascontiguousarray(episode.states, dtype=np.float32)
    actions = np.ascontiguousarray(episode.actions, dtype=np.float32)
    strategy = np.full((length, 1), episode.strategy, dtype=np.int64)
    role = np.full((length, 1), episode.role, dtype=np.int64)
    done = np.zeros((length, 1), dtype=bool)
    done[-1] = True
    success = done & bool(episode.success)
    for t in range(length):
        dataset.add_frame(
            {
                OBS_STATE: states[t],
                ACTION: actions[t],
                STRATEGY_LABEL: strategy[t],
                ROLE_LABEL: role[t],
                DONE: done[t],
                SUCCESS: success[t],
                "task": episode.task,
            }
        )


def _move_into_place(build_root: Path, root: Path, staging: Path) -> None:
    """Swap the finished dataset in; an existing one is moved aside first and restored on failure."""
    previous = staging / "previous"
    if root.exists():
        root.rename(previous)
    try:
        build_root.rename(root)
    except BaseException:
        if previous.exists():
            previous.rename(root)
        raise
