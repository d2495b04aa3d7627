"""Headless pygame drawing of 2D-Fetch-Quest frames, as RGB arrays and as episode PNGs.

Everything is drawn with shapes on ``pygame.Surface``s: no window opens, no video driver is needed and no
image file is read, so frames render on servers and in vector-env worker processes. The video driver is
left to whoever opens a window (``humans.window``): setting one here would hide that window. The level's
static part (floor, walls, buttons, flags, doors) is drawn once per door state and copied for each frame,
and surfaces store bytes in RGB order, so a frame costs two memory copies plus a few small shapes.

Each button shares its door's colour, since button i opens door i. A closed door is a solid block, an open
one only its outline. Diamonds are drawn over the agents so that a carried one stays visible.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np

from cogail_lerobot.envs.fetch_quest.layout import DEFAULT_LEVEL, NUM_COLS, NUM_ROWS, STATE_DIM, Level

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
with warnings.catch_warnings():
    # pygame 2.6 warns on import that pkg_resources is deprecated; nothing here depends on it.
    warnings.simplefilter("ignore", UserWarning)
    import pygame

CELL_PX = 50
"""Pixels per cell, as in the original game."""
FRAME_SHAPE = (NUM_ROWS * CELL_PX, NUM_COLS * CELL_PX, 3)
"""(height, width, 3) of a rendered frame."""

BACKGROUND_COLOR = (45, 45, 45)
WALL_COLOR = (118, 112, 128)
WALL_EDGE_COLOR = (82, 78, 92)
DOOR_COLORS = ((235, 185, 50), (185, 105, 235))
"""Door i and the button that opens it: door0 (8,3) / button (4,1), door1 (1,6) / button (6,8)."""
FLAG_COLOR = (90, 205, 95)
FLAG_POLE_COLOR = (220, 220, 220)
DIAMOND_COLOR = (95, 230, 240)
DIAMOND_EDGE_COLOR = (20, 60, 70)
HUMAN_COLOR = (75, 140, 255)
ROBOT_COLOR = (255, 105, 70)
OUTLINE_COLOR = (245, 245, 245)
TRAIL_ALPHA = 150

_SIZE = (NUM_COLS * CELL_PX, NUM_ROWS * CELL_PX)
_HALF = CELL_PX // 2
_RGB_MASKS = (0x0000FF, 0x00FF00, 0xFF0000, 0)
"""24-bit pixels laid out R, G, B in memory (little-endian masks), so a frame is read out as a plain copy."""


def _cell_rect(col: float, row: float, inset: int = 0) -> pygame.Rect:
    return pygame.Rect(
        round(col * CELL_PX) + inset, round(row * CELL_PX) + inset, CELL_PX - 2 * inset, CELL_PX - 2 * inset
    )


def _centre(col: float, row: float) -> tuple[int, int]:
    """Pixel centre of a 1x1 sprite whose top-left corner is at (col, row), as the original draws it."""
    return round(col * CELL_PX) + _HALF, round(row * CELL_PX) + _HALF


@lru_cache(maxsize=16)
def _background(level: Level, door_open: tuple[bool, ...]) -> pygame.Surface:
    """Floor, walls, flags, buttons and doors of one door state; never drawn on, only copied."""
    surface = pygame.Surface(_SIZE, depth=24, masks=_RGB_MASKS)
    surface.fill(BACKGROUND_COLOR)
    for col, row in level.walls:
        pygame.draw.rect(surface, WALL_COLOR, _cell_rect(col, row))
        pygame.draw.rect(surface, WALL_EDGE_COLOR, _cell_rect(col, row), width=2)
    for col, row in level.flags:
        x, y = _centre(col, row)
        pygame.draw.line(surface, FLAG_POLE_COLOR, (x - 10, y - 18), (x - 10, y + 18), width=3)
        pygame.draw.polygon(surface, FLAG_COLOR, [(x - 8, y - 18), (x + 16, y - 10), (x - 8, y - 2)])
    for (col, row), color in zip(level.buttons, DOOR_COLORS, strict=True):
        x, y = _centre(col, row)
        pygame.draw.circle(surface, color, (x, y), 15)
        pygame.draw.circle(surface, BACKGROUND_COLOR, (x, y), 15, width=3)
    for (col, row), color, is_open in zip(level.doors, DOOR_COLORS, door_open, strict=True):
        if is_open:
            pygame.draw.rect(surface, color, _cell_rect(col, row, inset=2), width=3)
        else:
            pygame.draw.rect(surface, color, _cell_rect(col, row, inset=2))
            # Bars make a closed door read as a gate rather than a coloured floor tile.
            rect = _cell_rect(col, row, inset=2)
            for x in (rect.left + 12, rect.right - 13):
                pygame.draw.line(surface, WALL_EDGE_COLOR, (x, rect.top + 4), (x, rect.bottom - 5), width=2)
    return surface


def _check_states(states: np.ndarray, what: str) -> None:
    if states.ndim == 0 or states.shape[-1] != STATE_DIM or not np.isfinite(states).all():
        raise ValueError(
            f"{what} must hold finite {STATE_DIM}-D Fetch-Quest states in layout.STATE_NAMES order "
            f"(positions / 10, D1 before D0, door1_open, door0_open); got shape {states.shape}."
        )


def _door_state(state: np.ndarray) -> tuple[bool, bool]:
    # The state holds door1 before door0; the level lists door0 first.
    return bool(state[9] > 0.5), bool(state[8] > 0.5)


def _draw_pieces(surface: pygame.Surface, state: np.ndarray) -> None:
    """Agents, then diamonds on top of them, at the frame's positions (state units are cells / 10)."""
    cells = state[:8] * 10.0
    human, robot = _centre(*cells[0:2]), _centre(*cells[2:4])
    pygame.draw.circle(surface, HUMAN_COLOR, human, 19)
    pygame.draw.circle(surface, OUTLINE_COLOR, human, 19, width=2)
    body = pygame.Rect(0, 0, 36, 36)
    body.center = robot
    pygame.draw.rect(surface, ROBOT_COLOR, body, border_radius=5)
    pygame.draw.rect(surface, OUTLINE_COLOR, body, width=2, border_radius=5)
    pygame.draw.rect(surface, DIAMOND_EDGE_COLOR, pygame.Rect(body.left + 7, body.top + 6, 22, 6))
    for col, row in (cells[6:8], cells[4:6]):
        x, y = _centre(col, row)
        points = [(x, y - 14), (x + 11, y), (x, y + 14), (x - 11, y)]
        pygame.draw.polygon(surface, DIAMOND_COLOR, points)
        pygame.draw.polygon(surface, DIAMOND_EDGE_COLOR, points, width=2)


def _to_array(surface: pygame.Surface) -> np.ndarray:
    height, width, _ = FRAME_SHAPE
    rows = np.frombuffer(surface.get_view("0"), dtype=np.uint8).reshape(height, surface.get_pitch())
    # Copy out of pygame's buffer: the view would otherwise keep the surface locked.
    return np.array(rows[:, : width * 3].reshape(FRAME_SHAPE))


def render_surface(state: np.ndarray, level: Level = DEFAULT_LEVEL) -> pygame.Surface:
    """Draw one 10-D frame (``layout.STATE_NAMES`` order and units) on a new 500x500 surface, the form a
    game window blits."""
    state = np.asarray(state, dtype=np.float64)
    _check_states(state, "render_state's state")
    if state.shape != (STATE_DIM,):
        raise ValueError(
            f"render_state draws one frame of shape ({STATE_DIM},), got {state.shape}; "
            "pass states[t] for frame t of an episode, or use render_episode_png for a whole episode."
        )
    surface = _background(level, _door_state(state)).copy()
    _draw_pieces(surface, state)
    return surface


def render_state(state: np.ndarray, level: Level = DEFAULT_LEVEL) -> np.ndarray:
    """Draw one 10-D frame (``layout.STATE_NAMES`` order and units) as a (500, 500, 3) uint8 RGB image."""
    return _to_array(render_surface(state, level))


def render_episode_png(states: np.ndarray, path: str | Path, level: Level = DEFAULT_LEVEL) -> Path:
    """Save the episode's last frame with both agents' paths over it as a PNG; returns the path.

    ``states`` is (T, 10), one frame per step. Each agent's path is a translucent line in its colour
    from a dot at its start, so a strategy (who went where, in which order) reads from one picture.
    """
    states = np.asarray(states, dtype=np.float64)
    _check_states(states, "render_episode_png's states")
    if states.ndim != 2 or len(states) == 0:
        raise ValueError(
            f"render_episode_png needs states of shape (T, {STATE_DIM}) with T >= 1, got {states.shape}."
        )
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(
            f"render_episode_png writes PNG files; give a path ending in .png, got {str(path)!r}."
        )

    surface = _background(level, _door_state(states[-1])).copy()
    trails = pygame.Surface(_SIZE, pygame.SRCALPHA)
    for agent, color in enumerate((HUMAN_COLOR, ROBOT_COLOR)):
        centres = np.rint(states[:, 2 * agent : 2 * agent + 2] * 10.0 * CELL_PX).astype(int) + _HALF
        points = centres.tolist()
        if len(points) > 1:
            pygame.draw.lines(trails, (*color, TRAIL_ALPHA), False, points, width=4)
        pygame.draw.circle(trails, (*color, TRAIL_ALPHA), points[0], 7)
    surface.blit(trails, (0, 0))
    _draw_pieces(surface, states[-1])

    # Write beside the target and rename, so a failed save never leaves a partial PNG at ``path``.
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".png")
    os.close(fd)
    try:
        pygame.image.save(surface, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
