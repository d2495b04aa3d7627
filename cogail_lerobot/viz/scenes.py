"""The scenes an episode can be drawn in, and how a recording picks one.

A scene turns the per-frame ``observation.state`` of one env into rerun entities under a path, and
names the view that shows them. Dataset episodes and policy rollouts log through the same scene, so
both look alike. Each env's spec names its scene (``TrainingEnv.scene``); a dataset's env is found from
the state's feature names, which the dataset stores.
"""

from __future__ import annotations

import pkgutil
from collections.abc import Sequence
from functools import cache
from typing import Protocol, runtime_checkable

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from lerobot.utils.constants import OBS_STATE

from cogail_lerobot.envs.simulators import ENVS, TrainingEnv


class Scene(Protocol):
    """Draws one env's state (the ``observation.state`` of its spec's ``state_names``)."""

    def log_static(self, rec: rr.RecordingStream, path: str) -> None:
        """What never moves (the level, the table), once per episode."""

    def log_frames(
        self, rec: rr.RecordingStream, path: str, times: list[rr.TimeColumn], states: np.ndarray
    ) -> None:
        """What moves, from the (T, S) states at the T frames of ``times``."""

    def view(self, path: str, name: str) -> rrb.View:
        """The view that shows the scene logged under ``path``."""


@runtime_checkable
class LabelledScene(Scene, Protocol):
    """A scene that also draws what an episode's labels fix but its state does not (the handover's table
    side and handover point)."""

    def log_labels(self, rec: rr.RecordingStream, path: str, strategy: int | None, role: int) -> None:
        """What the episode's strategy and role place in the scene, once per episode; ``strategy`` None
        for an episode without a strategy label (self-play), which draws only what the role places."""


def scene_of(env: TrainingEnv) -> Scene:
    """The scene that draws ``env``'s episodes, the one its spec names."""
    return _scene(env.scene)


@cache
def _scene(path: str) -> Scene:
    # One instance per scene class: scenes hold only what never changes (the level's layout).
    return pkgutil.resolve_name(path)()


def env_for_state(state_names: Sequence[str] | None, where: str) -> TrainingEnv:
    """The env whose state names are exactly ``state_names``; ``where`` names the data in errors."""
    names = tuple(state_names or ())
    for env in ENVS.values():
        if names == env.state_names:
            return env
    expected = "; ".join(f"{name}: {list(env.state_names)}" for name, env in ENVS.items())
    raise ValueError(
        f"{where} has `{OBS_STATE}` names {list(names)}, which no scene draws. A scene needs the "
        f"state of one of the project's envs ({expected}); build the dataset with `cogail dataset build`."
    )
