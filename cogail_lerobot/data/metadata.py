"""The project's metadata of a dataset (``meta/cogail.json``): split, per-episode records, provenance.

LeRobot has no place for these (it drops unknown keys of ``meta/info.json`` when it loads it and
rewrites the file on every saved episode), so the writer puts them in a file of their own. This
module is the only one that reads or writes that file: ``DatasetMetadata`` is its content, parsed and
checked once, with errors that name the file; everything else reads the typed fields. The format::

    {"repo_id": "cogail/fetch_quest",
     "cogail_split": {"train": [0, 1, ...], "heldout": [...]},
     "episodes": [{"episode_index": 0, "strategy": 0, "role": 0, "source_id": 0, "success": true,
                   "length": 47}, ...],
     "provenance": {"recipe": {...}, "dropped": {...}, ...}}
"""

from __future__ import annotations

import dataclasses
import functools
import json
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.data.schema import SPLIT_INFO_KEY

COGAIL_META_PATH = "meta/cogail.json"
"""Project metadata inside a dataset root: split, per-episode labels and source ids, provenance."""
_REBUILD = "rebuild the dataset with `cogail dataset build <recipe> --root DIR`"


class MalformedMetadataError(ValueError):
    """``meta/cogail.json`` exists but does not hold what the writer writes."""


@dataclasses.dataclass(frozen=True)
class EpisodeRecord:
    """What the project knows of one episode beyond its frames."""

    episode_index: int
    """The episode's index in the LeRobot dataset."""
    strategy: int
    """Strategy label (0-based), the same as every frame's ``strategy_label``."""
    role: int
    """Role label, the same as every frame's ``role_label``."""
    source_id: int
    """Id of the demonstration in its source: the scripted demonstrator's noise seed, or the original
    file id."""
    success: bool
    """Whether the episode ends in success."""
    length: int
    """Number of frames."""

    @classmethod
    def of(cls, episode_index: int, episode: Episode) -> EpisodeRecord:
        """The record of ``episode`` written as the dataset's episode ``episode_index``."""
        return cls(
            episode_index=episode_index,
            strategy=int(episode.strategy),
            role=int(episode.role),
            source_id=int(episode.source_id),
            success=bool(episode.success),
            length=len(episode),
        )


_RECORD_TYPES = {
    field.name: {"int": int, "bool": bool}[field.type] for field in dataclasses.fields(EpisodeRecord)
}
"""The JSON type of each field of an episode record."""


@dataclasses.dataclass(frozen=True)
class DatasetMetadata:
    """The content of a dataset's ``meta/cogail.json``."""

    repo_id: str
    """The dataset's repo id (what ``LeRobotDataset(repo_id, root=...)`` opens)."""
    split: Mapping[str, tuple[int, ...]]
    """Episode indices per split name, e.g. ``{"train": (...), "heldout": (...)}``; read-only."""
    episodes: tuple[EpisodeRecord, ...] = ()
    """One record per episode, in episode order."""
    provenance: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """How the data was made (JSON): ``recipe`` (the recipe's fields), ``dropped`` / ``failures`` (the
    demonstrations replaced), ``role_subset_of`` / ``source_episodes`` (a role subset's origin)."""

    def __post_init__(self) -> None:
        split = {str(name): tuple(int(i) for i in indices) for name, indices in self.split.items()}
        object.__setattr__(self, "split", types.MappingProxyType(split))
        object.__setattr__(self, "episodes", tuple(self.episodes))
        object.__setattr__(self, "provenance", types.MappingProxyType(dict(self.provenance)))

    @functools.cached_property
    def records(self) -> Mapping[int, EpisodeRecord]:
        """The records by episode index."""
        return types.MappingProxyType({record.episode_index: record for record in self.episodes})

    @property
    def recipe(self) -> Mapping[str, Any]:
        """The fields of the recipe that built the dataset (empty when no recipe did)."""
        return self.provenance.get("recipe", {})

    @functools.cached_property
    def split_of(self) -> Mapping[int, str]:
        """The split name of each episode index the split lists."""
        return types.MappingProxyType({i: name for name, indices in self.split.items() for i in indices})

    def to_json(self) -> dict[str, Any]:
        """The JSON object written to ``meta/cogail.json``."""
        return {
            "repo_id": self.repo_id,
            SPLIT_INFO_KEY: {name: list(indices) for name, indices in self.split.items()},
            "episodes": [dataclasses.asdict(record) for record in self.episodes],
            "provenance": dict(self.provenance),
        }

    @classmethod
    def from_json(cls, data: Any, where: str = COGAIL_META_PATH) -> DatasetMetadata:
        """Parse the JSON object of a ``meta/cogail.json`` (``where`` names it in errors).

        ``episodes`` and ``provenance`` may be absent (no records, no provenance); once there are
        records, every episode the split names needs one. Unknown keys are ignored.
        """

        def malformed(problem: str) -> MalformedMetadataError:
            return MalformedMetadataError(f"{where} is malformed: {problem}; {_REBUILD}.")

        if not isinstance(data, dict):
            raise malformed(f"it holds a JSON {type(data).__name__}, not an object")
        repo_id = data.get("repo_id")
        if not isinstance(repo_id, str) or not repo_id:
            raise malformed(f"`repo_id` is {repo_id!r}, not a repo id")
        split = data.get(SPLIT_INFO_KEY)
        if not isinstance(split, dict) or not all(_is_int_list(indices) for indices in split.values()):
            raise malformed(f"`{SPLIT_INFO_KEY}` must map split names to lists of episode indices")
        raw_records = data.get("episodes", [])
        if not isinstance(raw_records, list):
            raise malformed("`episodes` must be a list of episode records")
        episodes = tuple(
            _parse_record(record, position, malformed) for position, record in enumerate(raw_records)
        )
        indices = [record.episode_index for record in episodes]
        if len(set(indices)) != len(indices):
            raise malformed("`episodes` lists an episode index more than once")
        unrecorded = sorted({i for listed in split.values() for i in listed} - set(indices))
        if episodes and unrecorded:
            raise malformed(
                f"`{SPLIT_INFO_KEY}` names episodes {unrecorded[:5]} that `episodes` has no record of"
            )
        provenance = data.get("provenance", {})
        if not isinstance(provenance, dict):
            raise malformed("`provenance` must be an object")
        return cls(repo_id=repo_id, split=split, episodes=episodes, provenance=provenance)


def _is_int_list(values: Any) -> bool:
    return isinstance(values, list) and all(type(value) is int for value in values)


def _parse_record(record: Any, position: int, malformed) -> EpisodeRecord:
    if not isinstance(record, dict):
        raise malformed(f"`episodes[{position}]` is not an object")
    for name, kind in _RECORD_TYPES.items():
        if type(record.get(name)) is not kind:  # bool is an int subclass: compare types exactly
            raise malformed(
                f"`episodes[{position}].{name}` is {record.get(name)!r}, not a JSON "
                f"{'boolean' if kind is bool else 'integer'}"
            )
    return EpisodeRecord(**{name: record[name] for name in _RECORD_TYPES})


def load_metadata(root: str | Path) -> DatasetMetadata:
    """The project metadata of a dataset written by ``write_dataset`` (``meta/cogail.json``)."""
    path = Path(root).expanduser() / COGAIL_META_PATH
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: {root} is not a dataset written by cogail (or not a dataset at all). "
            "Build one with `cogail dataset build <recipe> --root DIR`."
        )
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise MalformedMetadataError(f"{path} is not valid JSON ({error}); {_REBUILD}.") from error
    return DatasetMetadata.from_json(data, str(path))


def load_split(root: str | Path) -> dict[str, list[int]]:
    """Episode indices per split name (e.g. ``{"train": [...], "heldout": [...]}``) of a dataset."""
    return {name: list(indices) for name, indices in load_metadata(root).split.items()}


def write_metadata(root: str | Path, metadata: DatasetMetadata) -> Path:
    """Write ``metadata`` as the ``meta/cogail.json`` of the dataset at ``root``; returns its path."""
    path = Path(root) / COGAIL_META_PATH
    path.write_text(json.dumps(metadata.to_json(), indent=2) + "\n")
    return path
