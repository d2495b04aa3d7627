"""A keyboard player for the handover's receiver: the key strokes a person would make, read off the state.

It waits until the robot holds the hammer, follows the handle from 8 cm above its grasp point (3 cm
from the handle's centre toward the head, which faces the receiver), comes down onto it, closes the hand
with Space and holds still while the robot lets go. One stroke per axis and step moves the hand about a
centimetre (the OSC controller takes each delta from where the hand is), so it steers closed-loop.
"""

from __future__ import annotations

import numpy as np

from cogail_lerobot.envs.handover.state import AGENT_COLUMNS, AGENT_DIM

AXIS_KEYS = (("right", "left"), ("up", "down"), (";", "."))
"""The keys that move the hand along +/- the human arm's own x (toward the robot: world +y, the right
arrow), y (its left: world -x, away from the camera) and z."""
GRASP_FROM_CENTRE = 0.03
HOVER = 0.08
_COLUMN = {name: i for i, name in enumerate(AGENT_COLUMNS)}


class HandoverKeyBot:
    """``keys(state)``: the key strokes of one step, robosuite's key names ("right", ";", "space")."""

    def __init__(self):
        self.phase, self.steady, self.last = "wait", 0, None

    def keys(self, state: np.ndarray) -> list[str]:
        human, robot = state[:AGENT_DIM], state[AGENT_DIM:]
        to_handle = human[_COLUMN["handle_dx"] : _COLUMN["handle_dz"] + 1]
        axis = human[_COLUMN["handle_axis_x"] : _COLUMN["handle_axis_z"] + 1]
        handle = human[_COLUMN["hand_x"] : _COLUMN["hand_z"] + 1] + to_handle
        moved = np.inf if self.last is None else float(np.linalg.norm(handle - self.last))
        self.last, self.steady = handle, self.steady + 1 if moved < 0.003 else 0
        to_grasp = to_handle + GRASP_FROM_CENTRE * axis
        strokes: list[str] = []
        error = np.zeros(3)
        if self.phase == "wait" and self.steady >= 5 and robot[_COLUMN["grasp"]] > 0.5:
            self.phase = "follow"
        if self.phase == "follow":
            error = to_grasp + (0.0, 0.0, HOVER)
            if np.all(np.abs(error) < 0.015):
                self.phase = "descend"
        if self.phase == "descend":
            error = to_grasp - (0.0, 0.0, 0.005)
            if np.all(np.abs(error) < 0.01):
                self.phase, error, strokes = "hold", np.zeros(3), ["space"]
        for (up, down), e in zip(AXIS_KEYS, error, strict=True):
            if abs(e) > 0.008:
                strokes.append(up if e > 0 else down)
        return strokes
