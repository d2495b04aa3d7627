"""The 2D-Fetch-Quest scene: walls, doors, buttons, flags, diamonds and both agents with their trails.

Everything is in cell units. Rerun's 2D views point y downwards, as the game's rows do, so the level
reads as its ASCII picture: an element at (col, row) covers the cell [col, col+1] x [row, row+1] and is
drawn at its centre. What moves is derived from the 10-D state alone (positions / 10, door flags), so a
dataset episode and a simulator rollout draw identically.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cogail_lerobot.envs.fetch_quest.layout import (
    DEFAULT_LEVEL,
    NUM_COLS,
    NUM_ROWS,
    PICK_RADIUS,
    STATE_NAMES,
    Level,
)

_COLUMN = {name: i for i, name in enumerate(STATE_NAMES)}
AGENTS = ("human", "robot")

# Rerun draws 2D boxes as outlines; an outline as thick as half the box fills the cell.
_FILL_HALF = 0.25
_OPEN_HALF, _OPEN_LINE = 0.45, 0.03
_AGENT_RADIUS, _DIAMOND_RADIUS, _FLAG_RADIUS, _TRAIL_RADIUS = 0.35, 0.2, 0.25, 0.05

WALL_COLOR = (90, 90, 105)
DOOR_COLORS = {False: (165, 100, 45), True: (80, 200, 120)}
"""Door colour when closed / open."""
BUTTON_COLOR = (235, 200, 50)
FLAG_COLOR = (230, 40, 60)
AGENT_COLORS = ((66, 135, 245), (245, 130, 48))
DIAMOND_COLORS = ((80, 220, 255), (220, 90, 255))
BACKGROUND = (25, 25, 35)

# Draw order, back to front.
_LEVEL_LAYER, _DOOR_LAYER, _MARK_LAYER, _TRAIL_LAYER, _AGENT_LAYER, _DIAMOND_LAYER = 0, 1, 2, 3, 4, 5


def agent_cells(states: np.ndarray) -> np.ndarray:
    """(T, agent, col/row) agent positions in cells from (T, 10) states; agent 0 is the human."""
    cols = [_COLUMN[f"{agent}_{axis}"] for agent in AGENTS for axis in ("col", "row")]
    return _cells(states[:, cols]).reshape(len(states), 2, 2)


def diamond_cells(states: np.ndarray) -> np.ndarray:
    """(T, diamond, col/row) diamond positions in cells; diamond 0 is D0 (the state stores D1 first)."""
    cols = [_COLUMN[f"diamond{d}_{axis}"] for d in (0, 1) for axis in ("col", "row")]
    return _cells(states[:, cols]).reshape(len(states), 2, 2)


def door_open(states: np.ndarray) -> np.ndarray:
    """(T, door) bool: door 0 (in front of D0) and door 1 open."""
    return states[:, [_COLUMN["door0_open"], _COLUMN["door1_open"]]] > 0.5


def holders(states: np.ndarray) -> np.ndarray:
    """(T, agent, diamond) bool: who holds what, by the game's rule (within 0.15 on both axes, D0 first)."""
    gap = agent_cells(states)[:, :, None] - diamond_cells(states)[:, None]
    near = (np.abs(gap) < PICK_RADIUS).all(axis=-1)
    # An agent near both diamonds holds D0 only, as the simulator decides.
    near[:, :, 1] &= ~near[:, :, 0]
    return near


def _cells(scaled: np.ndarray) -> np.ndarray:
    # States are float32 positions / 10; positions live on the 0.1 grid, so rounding recovers them.
    return np.round(scaled.astype(np.float64) * 10.0, 1)


class FetchQuestScene:
    """The 2D-Fetch-Quest level and what moves in it, on a ``Spatial2DView``."""

    def __init__(self, level: Level = DEFAULT_LEVEL):
        self.level = level

    def log_static(self, rec: rr.RecordingStream, path: str) -> None:
        level = self.level
        rec.log(
            f"{path}/walls",
            rr.Boxes2D(
                centers=level.walls + 0.5,
                half_sizes=np.full((len(level.walls), 2), _FILL_HALF),
                radii=_FILL_HALF,
                colors=WALL_COLOR,
                draw_order=_LEVEL_LAYER,
            ),
            static=True,
        )
        for i, button in enumerate(level.buttons):
            rec.log(
                f"{path}/buttons/button{i}",
                rr.Boxes2D(
                    centers=[button + 0.5],
                    half_sizes=[[0.3, 0.3]],
                    radii=0.05,
                    colors=BUTTON_COLOR,
                    labels=f"button {i} (opens door {i})",
                    draw_order=_MARK_LAYER,
                ),
                static=True,
            )
        rec.log(
            f"{path}/flags",
            rr.Points2D(
                level.flags + 0.5,
                radii=_FLAG_RADIUS,
                colors=FLAG_COLOR,
                labels=["flag"] * len(level.flags),
                draw_order=_MARK_LAYER,
            ),
            static=True,
        )
        for d in range(len(level.doors)):
            rec.log(f"{path}/doors/door{d}", rr.Boxes2D.from_fields(draw_order=_DOOR_LAYER), static=True)
        for agent, color in zip(AGENTS, AGENT_COLORS, strict=True):
            rec.log(
                f"{path}/agents/{agent}",
                rr.Points2D.from_fields(
                    radii=_AGENT_RADIUS, colors=color, labels=agent, draw_order=_AGENT_LAYER
                ),
                static=True,
            )
            rec.log(
                f"{path}/trails/{agent}",
                rr.LineStrips2D.from_fields(radii=_TRAIL_RADIUS, colors=color, draw_order=_TRAIL_LAYER),
                static=True,
            )
        for d, color in enumerate(DIAMOND_COLORS):
            rec.log(
                f"{path}/diamonds/D{d}",
                rr.Points2D.from_fields(radii=_DIAMOND_RADIUS, colors=color, draw_order=_DIAMOND_LAYER),
                static=True,
            )

    def log_frames(
        self, rec: rr.RecordingStream, path: str, times: list[rr.TimeColumn], states: np.ndarray
    ) -> None:
        agents, diamonds = agent_cells(states) + 0.5, diamond_cells(states) + 0.5
        for i, agent in enumerate(AGENTS):
            rec.send_columns(
                f"{path}/agents/{agent}", indexes=times, columns=rr.Points2D.columns(positions=agents[:, i])
            )
            trails = [agents[: t + 1, i] for t in range(len(states))]
            rec.send_columns(
                f"{path}/trails/{agent}", indexes=times, columns=rr.LineStrips2D.columns(strips=trails)
            )
        held = holders(states)
        for d in range(len(DIAMOND_COLORS)):
            # Indexed by who holds the diamond: bit 0 the human, bit 1 the robot.
            names = np.array([f"D{d}", f"D{d} (human)", f"D{d} (robot)", f"D{d} (both)"])
            labels = names[held[:, 0, d] + 2 * held[:, 1, d]]
            rec.send_columns(
                f"{path}/diamonds/D{d}",
                indexes=times,
                columns=rr.Points2D.columns(positions=diamonds[:, d], labels=labels.tolist()),
            )
        opened = door_open(states)
        for d, door in enumerate(self.level.doors):
            is_open = opened[:, d]
            rec.send_columns(
                f"{path}/doors/door{d}",
                indexes=times,
                columns=rr.Boxes2D.columns(
                    centers=np.broadcast_to(door + 0.5, (len(states), 2)),
                    half_sizes=np.repeat(np.where(is_open, _OPEN_HALF, _FILL_HALF)[:, None], 2, axis=1),
                    radii=np.where(is_open, _OPEN_LINE, _FILL_HALF),
                    colors=np.where(is_open[:, None], DOOR_COLORS[True], DOOR_COLORS[False]).astype(np.uint8),
                    labels=np.where(is_open, f"door {d} open", f"door {d} closed").tolist(),
                ),
            )

    def view(self, path: str, name: str) -> rrb.View:
        return rrb.Spatial2DView(
            origin=path,
            name=name,
            background=BACKGROUND,
            visual_bounds=rrb.VisualBounds2D(x_range=[0, NUM_COLS], y_range=[0, NUM_ROWS]),
        )
