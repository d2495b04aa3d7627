"""The scenes an episode can be drawn in, and how a recording picks one.

A scene turns the per-frame ``observation.state`` of one task into rerun entities under a path, and
names the view that shows them. Dataset episodes and policy rollouts log through the same scene, so
both look alike. A task's scene is found from the state's feature names, which the dataset stores;
a new task (the robosuite handover's 3D view) plugs in by adding its scene to ``SCENES``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from lerobot.utils.constants import OBS_STATE

from cogail_lerobot.viz.scene_fetch import FetchQuestScene
from cogail_lerobot.viz.scene_handover import HandoverScene


class Scene(Protocol):
    """Draws one task's state; ``state_names`` are the ``observation.state`` names it reads."""

    name: str
    state_names: tuple[str, ...]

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

    def log_labels(self, rec: rr.RecordingStream, path: str, strategy: int, role: int) -> None:
        """What the episode's strategy and role place in the scene, once per episode."""


SCENES: dict[str, Scene] = {"fetch_quest": FetchQuestScene(), "handover": HandoverScene()}


def scene_for_state(state_names: Sequence[str] | None, where: str) -> Scene:
    """The scene whose state names are exactly ``state_names``; ``where`` names the data in errors."""
    names = tuple(state_names or ())
    for scene in SCENES.values():
        if names == scene.state_names:
            return scene
    expected = "; ".join(f"{name}: {list(scene.state_names)}" for name, scene in SCENES.items())
    raise ValueError(
        f"{where} has `{OBS_STATE}` names {list(names)}, which no scene draws. A scene needs the "
        f"state of one of the project's tasks ({expected}); build the dataset with `cogail dataset build`."
    )
