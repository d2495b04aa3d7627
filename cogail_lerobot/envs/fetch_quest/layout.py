"""The 2D-Fetch-Quest level: Co-GAIL's 10x10 grid, parsed once into the element lists the rules use.

Coordinates are (col, row) in cell units with row pointing down, as in the original game. Element
lists keep the level's reading order (row by row, left to right) because the collision rule picks the
*first* overlapping blocking cell in that order (walls first, then doors).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEVEL = """\
**********
*f  o   **
*  p   *#*
*      *d*
*        *
*        *
*d*      *
*#*  P   *
**    o f*
**********"""

NUM_COLS = NUM_ROWS = 10
TASK = "Fetch both diamonds and meet at opposite flags"
"""The task text of the project's Fetch-Quest datasets."""
MAX_STEPS = 300
"""Episode cap: the original ends an episode once more than 300 steps were applied."""
ACTION_LIMIT = 0.9
"""Each delta is clipped to [-0.9, 0.9] cells per step, then rounded to 0.1."""
MAX_CORRECTIONS = 10
"""The original gives up correcting a move after 10 passes and applies what it has."""
PICK_RADIUS = 0.15
"""An agent holds a diamond / stands on a flag when within this distance on both axes."""
BUTTON_RADIUS = 0.5
"""An agent presses a button when within this distance on both axes."""
FLAG_SEPARATION = 5.0
"""Success needs the agents more than this far apart on both axes (opposite flags)."""
STATE_DIM = 10
HISTORY = 10
"""Frames of state history a policy reads (K)."""

STATE_NAMES = [
    "human_col",
    "human_row",
    "robot_col",
    "robot_row",
    "diamond1_col",
    "diamond1_row",
    "diamond0_col",
    "diamond0_row",
    "door1_open",
    "door0_open",
]
"""Per-frame state in the original order and units (positions / 10; D1 before D0; door flags 0/1)."""

ACTION_NAMES = ["human_dcol", "human_drow", "robot_dcol", "robot_drow"]


@dataclass(frozen=True, eq=False)
class Level:
    """Element positions of a parsed level, each an int array of (col, row) rows in reading order.

    Button i opens door i: the top button (4,1) opens door0 (8,3) in front of D0 (8,2), the bottom
    button (6,8) opens door1 (1,6) in front of D1 (1,7), so each agent opens the other's pocket.
    """

    walls: np.ndarray
    doors: np.ndarray
    buttons: np.ndarray
    flags: np.ndarray
    diamonds: np.ndarray
    human_start: tuple[int, int]
    robot_start: tuple[int, int]


def parse_level(text: str = LEVEL) -> Level:
    cells: dict[str, list[tuple[int, int]]] = {c: [] for c in "*d#ofpP"}
    for row, line in enumerate(text.splitlines()):
        for col, char in enumerate(line):
            if char in cells:
                cells[char].append((col, row))
    if len(cells["p"]) != 1 or len(cells["P"]) != 1:
        raise ValueError("A level needs exactly one human start 'p' and one robot start 'P'.")
    return Level(
        walls=np.array(cells["*"], dtype=np.int64),
        doors=np.array(cells["d"], dtype=np.int64),
        buttons=np.array(cells["o"], dtype=np.int64),
        flags=np.array(cells["f"], dtype=np.int64),
        diamonds=np.array(cells["#"], dtype=np.int64),
        human_start=cells["p"][0],
        robot_start=cells["P"][0],
    )


DEFAULT_LEVEL = parse_level()
