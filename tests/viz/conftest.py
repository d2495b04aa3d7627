"""Reading recordings back with rerun's own reader, and tiny checkpoints for rollout and latent tests."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.factory import get_policy_class
from lerobot.utils.constants import ACTION, OBS_STATE, PRETRAINED_MODEL_DIR
from rerun.experimental import RrdReader

from cogail_lerobot.policies import CogailConfig


class Recording:
    """An .rrd file as rerun reads it: per entity, the record batches of its chunks; plus the blueprint."""

    def __init__(self, path: Path):
        reader = RrdReader(path)
        self.recordings = reader.recordings()
        self.application_id = self.recordings[0].application_id
        self._temporal: dict[str, list] = defaultdict(list)
        self._static: dict[str, list] = defaultdict(list)
        for chunk in reader.store().stream():
            kind = self._static if chunk.is_static else self._temporal
            kind[chunk.entity_path.lstrip("/")].append(chunk.to_record_batch())
        self.views: set[tuple[str, str]] = set()
        for blueprint in reader.blueprints():
            for chunk in reader.store(store=blueprint).stream():
                batch = chunk.to_record_batch()
                if "ViewBlueprint:class_identifier" in batch.schema.names:
                    (kind,) = batch.column("ViewBlueprint:class_identifier").to_pylist()[0]
                    (origin,) = batch.column("ViewBlueprint:space_origin").to_pylist()[0]
                    self.views.add((kind, origin))

    @property
    def entities(self) -> set[str]:
        return set(self._temporal) | set(self._static)

    def column(self, entity: str, component: str, timeline: str = "frame_index") -> tuple[np.ndarray, list]:
        """(times as int64, per-row values) of a temporal component, sorted by time."""
        times, values = [], []
        for batch in self._temporal[entity]:
            if component in batch.schema.names:
                # Sequence timelines are int64, timestamp ones nanoseconds since the epoch.
                times += batch.column(timeline).cast(pa.int64()).to_pylist()
                values += batch.column(component).to_pylist()
        if not times:
            raise KeyError(f"{entity} has no temporal {component}; it has {self.components(entity)}")
        order = np.argsort(times, kind="stable")
        return np.asarray(times)[order], [values[i] for i in order]

    def points(self, entity: str, component: str) -> tuple[np.ndarray, np.ndarray]:
        """(times, (T, ...) array) of a component with exactly one instance per frame."""
        times, values = self.column(entity, component)
        assert all(len(v) == 1 for v in values), f"{entity} {component} is not one instance per frame"
        return times, np.asarray([v[0] for v in values])

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        return self.points(entity, "Scalars:scalars")

    def static(self, entity: str, component: str) -> list:
        for batch in self._static[entity]:
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[0]
        raise KeyError(f"{entity} has no static {component}")

    def components(self, entity: str) -> list[str]:
        return sorted({n for b in self._temporal[entity] + self._static[entity] for n in b.schema.names})


@pytest.fixture
def read_rrd() -> Callable[[Path], Recording]:
    """``read_rrd(path) -> Recording``."""
    return Recording


def save_checkpoint(
    root: Path, cls: type[CogailConfig] = CogailConfig, state_dim: int = 10, seed: int = 0, **fields
) -> Path:
    """A randomly initialised policy of ``cls`` saved as ``root/pretrained_model``; returns that path."""
    config = cls(device="cpu", z_seed=0, **fields)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(state_dim,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    torch.manual_seed(seed)
    path = root / PRETRAINED_MODEL_DIR
    get_policy_class(config.type)(config).save_pretrained(path)
    return path


@pytest.fixture
def make_checkpoint(tmp_path: Path) -> Callable[..., Path]:
    """``make_checkpoint(cls=CogailConfig, state_dim=10, seed=0, name="ckpt", **config_fields) -> path``."""

    def build(cls: type[CogailConfig] = CogailConfig, name: str = "ckpt", **kwargs) -> Path:
        return save_checkpoint(tmp_path / name, cls, **kwargs)

    return build
