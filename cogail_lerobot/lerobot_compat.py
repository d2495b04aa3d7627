"""Every place the project reaches into LeRobot's internals, each checked against the installed LeRobot.

LeRobot 0.6.1 offers no public hook for three things the project needs, so it uses these internals,
and only here:

- ``lerobot.datasets.dataset_writer.embed_images``: swapped for the identity while state-only episodes
  are saved (``skip_image_embedding``), a speed fix.
- ``DataProcessorPipeline.__post_init__``: wrapped so that a pipeline LeRobot rebuilds from a checkpoint
  with its default batch converter starts with the converter that one of the project's steps names
  (``start_pipelines_with_step_converters``). Pipelines without such a step are left as LeRobot built
  them, so no other policy is affected.
- ``PreTrainedPolicy._load_as_safetensor``: wrapped by the project's policies (``NamedWeightFileErrors``)
  so that a damaged weight file ends in an error naming the file, not a raw ``SafetensorError``.

Each is checked when first used (the pipeline and policy hooks at import); a LeRobot that moved one
raises ``LeRobotCompatError`` naming the attribute, the installed version and the one this code was
written against.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import inspect
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import lerobot
from lerobot.processor import converters
from lerobot.processor.pipeline import DataProcessorPipeline, ProcessorStep
from safetensors import SafetensorError

LEROBOT_VERSION = "0.6.1"
"""The LeRobot version whose internals this module was written against (pyproject.toml pins it)."""


class LeRobotCompatError(ImportError):
    """The installed LeRobot lacks an internal the project relies on (renamed, moved or reshaped)."""


class DamagedCheckpointError(ValueError):
    """A policy's weight file exists but cannot be read as safetensors (truncated, or another format)."""


def _incompatible(what: str, needed_for: str) -> LeRobotCompatError:
    return LeRobotCompatError(
        f"{what} changed in the installed lerobot {lerobot.__version__}; cogail_lerobot relies on it "
        f"(as in lerobot {LEROBOT_VERSION}, the version pinned in its pyproject.toml) {needed_for}. Install "
        f"lerobot=={LEROBOT_VERSION}, or update cogail_lerobot/lerobot_compat.py to the new LeRobot."
    )


# --- Saving state-only episodes -------------------------------------------------------------------


@contextlib.contextmanager
def skip_image_embedding() -> Iterator[None]:
    """Within the block, LeRobot's dataset writer keeps saved episodes as they are instead of embedding
    image bytes into them.

    lerobot 0.6.1 runs ``datasets.map`` row by row over every saved episode to embed images, even when
    no feature is an image; for state-only data it returns the table unchanged and costs ~90% of the
    saving time (a 180-episode dataset: about a minute instead of a few seconds). Only for datasets
    without cameras.
    """
    from lerobot.datasets import dataset_writer

    original = getattr(dataset_writer, "embed_images", None)
    if not callable(original):
        raise _incompatible(
            "lerobot.datasets.dataset_writer.embed_images",
            "to skip embedding images into state-only episodes",
        )
    dataset_writer.embed_images = _unchanged
    try:
        yield
    finally:
        dataset_writer.embed_images = original


def _unchanged(ep_dataset):
    return ep_dataset


# --- Batch converters of rebuilt pipelines ---------------------------------------------------------

_CONVERTER_STEPS: list[type[ProcessorStep]] = []


def _check_pipeline_internals() -> None:
    fields = {field.name: field for field in dataclasses.fields(DataProcessorPipeline)}
    to_transition = fields.get("to_transition")
    default = getattr(to_transition, "default_factory", None)
    if (
        "steps" not in fields
        or not callable(default)
        or default() is not converters.batch_to_transition
        or not callable(getattr(DataProcessorPipeline, "__post_init__", None))
    ):
        raise _incompatible(
            "lerobot.processor.pipeline.DataProcessorPipeline (its `steps` / `to_transition` fields, default "
            "converter `batch_to_transition` or `__post_init__`)",
            "to carry the dataset's label columns through pipelines loaded from a checkpoint",
        )


def start_pipelines_with_step_converters(step_type: type[ProcessorStep]) -> None:
    """Make every pipeline that holds a ``step_type`` step and LeRobot's default batch converter start
    with that step's ``batch_to_transition`` instead (idempotent).

    LeRobot does not save a pipeline's converter: ``make_pre_post_processors(..., pretrained_path=...)``
    and lerobot-train's ``--resume`` rebuild it with ``batch_to_transition``, which drops every column it
    does not know. A saved step is rebuilt, though, so the step is what remembers the converter.
    Pipelines holding no such step keep LeRobot's converter, untouched.
    """
    if not callable(getattr(step_type, "batch_to_transition", None)):
        raise TypeError(f"{step_type.__name__} has no batch_to_transition(batch) to start pipelines with.")
    if not _CONVERTER_STEPS:
        _check_pipeline_internals()
        DataProcessorPipeline.__post_init__ = _with_step_converter(DataProcessorPipeline.__post_init__)
    if step_type not in _CONVERTER_STEPS:
        _CONVERTER_STEPS.append(step_type)


def _with_step_converter(post_init: Callable[[DataProcessorPipeline], None]) -> Callable:
    @functools.wraps(post_init)
    def __post_init__(self: DataProcessorPipeline) -> None:  # noqa: N807  (replaces the dataclass hook)
        post_init(self)
        if self.to_transition is not converters.batch_to_transition:
            return  # a converter chosen by whoever built the pipeline
        for step in self.steps:
            if isinstance(step, tuple(_CONVERTER_STEPS)):
                self.to_transition = step.batch_to_transition
                return

    return __post_init__


# --- Reading a policy's weights --------------------------------------------------------------------


@functools.cache
def _check_policy_internals() -> None:
    from lerobot.policies.pretrained import PreTrainedPolicy

    load = inspect.getattr_static(PreTrainedPolicy, "_load_as_safetensor", None)
    parameters = list(inspect.signature(PreTrainedPolicy._load_as_safetensor).parameters) if load else []
    if not isinstance(load, classmethod) or parameters != ["model", "model_file", "map_location", "strict"]:
        raise _incompatible(
            "lerobot.policies.pretrained.PreTrainedPolicy._load_as_safetensor(model, model_file, "
            "map_location, strict)",
            "to name a damaged weight file when a policy loads",
        )


class NamedWeightFileErrors:
    """Mixin for the project's policies, before ``PreTrainedPolicy`` in the bases: a damaged
    ``model.safetensors`` fails with a ``DamagedCheckpointError`` that names the file and what to do.

    Every load of a policy's weights goes through ``_load_as_safetensor``: ``from_pretrained``,
    LeRobot's ``make_policy`` (lerobot-train, lerobot-eval) and every ``cogail`` command, the role
    switch's parts included.
    """

    def __init_subclass__(cls, **kwargs):
        _check_policy_internals()
        super().__init_subclass__(**kwargs)

    @classmethod
    def _load_as_safetensor(cls, model: Any, model_file: str, map_location: str, strict: bool) -> Any:
        try:
            return super()._load_as_safetensor(model, model_file, map_location, strict)
        except SafetensorError as error:
            raise damaged_checkpoint_error(model_file, error) from error


def damaged_checkpoint_error(path: str | Path, error: Exception) -> DamagedCheckpointError:
    """The error for a weight file at ``path`` that safetensors could not read (``error``)."""
    path = Path(path)
    size = path.stat().st_size if path.is_file() else 0
    return DamagedCheckpointError(
        f"{path} is damaged: it is not a complete safetensors file ({size} bytes; safetensors: {error}). "
        "A download or copy was probably cut short, or another file was saved under that name. Download "
        "or copy the checkpoint again, retrain it, or pick another checkpoint (e.g. an earlier one under "
        "OUTPUT_DIR/checkpoints/)."
    )
