"""The game window people play in: the game's picture (the board), with a status panel beneath.

The board is what the game draws: 2D-Fetch-Quest's level by ``render.render_surface`` (so the window,
the dataset pictures and the rerun scenes show the same game), the handover's scene by robosuite's
camera. The panel holds what a player needs and the board does not say: time left, who holds what, the
episode's strategy, the robot's view of it, and what the keys do now. Under SDL's dummy video driver
the window is drawn off screen, which is how the tests run it.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cogail_lerobot.envs.fetch_quest.layout import NUM_COLS, NUM_ROWS
from cogail_lerobot.envs.fetch_quest.render import (
    BACKGROUND_COLOR,
    CELL_PX,
    HUMAN_COLOR,
    OUTLINE_COLOR,
    ROBOT_COLOR,
)

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
with warnings.catch_warnings():
    warnings.simplefilter("ignore", UserWarning)  # pygame 2.6 warns about pkg_resources on import
    import pygame

PANEL_LINES = 5
LINE_PX = 22
PANEL_PX = PANEL_LINES * LINE_PX + 12
BOARD_SIZE = (NUM_COLS * CELL_PX, NUM_ROWS * CELL_PX)
"""(width, height) of 2D-Fetch-Quest's board, the default."""
HEADLESS_DRIVERS = ("offscreen", "dummy")
"""SDL video drivers that draw nowhere visible: fine when asked for, a mistake when SDL falls back to them."""
BANNER_COLORS = {"won": (90, 205, 95), "lost": (235, 95, 80), "info": (245, 245, 245)}


class NoDisplayError(RuntimeError):
    """No window can open here (no desktop session, no X server)."""


class GameWindow:
    """One pygame window of a ``board_size`` (width, height) board and the panel; ``show`` draws a frame
    and its panel and flips the display."""

    def __init__(self, title: str, board_size: tuple[int, int] = BOARD_SIZE):
        fix = "Run this on a desktop, under a virtual display (`xvfb-run cogail ...`), or with "
        fix += "SDL_VIDEODRIVER=dummy to play headless."
        # SDL would present the window through an OpenGL context of its own, current in this thread, where
        # robosuite's camera renders too: each would draw into the other's (a black window on X).
        os.environ.setdefault("SDL_FRAMEBUFFER_ACCELERATION", "0")
        try:
            pygame.display.init()
            self.surface = pygame.display.set_mode((board_size[0], board_size[1] + PANEL_PX))
        except pygame.error as error:
            driver = os.environ.get("SDL_VIDEODRIVER", "SDL's default")
            raise NoDisplayError(f"No window can open ({driver} video driver: {error}). {fix}") from None
        if "SDL_VIDEODRIVER" not in os.environ and pygame.display.get_driver() in HEADLESS_DRIVERS:
            # With no display SDL falls back to drawing off screen: a game nobody could see.
            pygame.display.quit()
            raise NoDisplayError(f"No display found (SDL fell back to its off-screen driver). {fix}")
        self.board_size = board_size
        pygame.display.set_caption(title)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # the default font is found through pkg_resources
            pygame.font.init()
            self.font = pygame.font.Font(None, 22)

    def show(
        self,
        board: pygame.Surface,
        lines: Sequence[tuple[str, tuple[int, int, int]]],
        banner: tuple[str, str] | None = None,
    ) -> None:
        """Draw the ``board`` picture and the panel's ``lines`` ((text, colour) pairs); ``banner`` is
        (text, kind) over the board, kind one of ``BANNER_COLORS``."""
        self.surface.fill(BACKGROUND_COLOR)
        self.surface.blit(board, (0, 0))
        for i, (text, color) in enumerate(lines[:PANEL_LINES]):
            self.surface.blit(self.font.render(text, True, color), (8, self.board_size[1] + 6 + i * LINE_PX))
        if banner is not None:
            self._banner(*banner)
        pygame.display.flip()

    def _banner(self, text: str, kind: str) -> None:
        label = self.font.render(text, True, BANNER_COLORS[kind])
        box = label.get_rect(center=(self.board_size[0] // 2, self.board_size[1] // 2)).inflate(24, 16)
        pygame.draw.rect(self.surface, BACKGROUND_COLOR, box, border_radius=6)
        pygame.draw.rect(self.surface, OUTLINE_COLOR, box, width=2, border_radius=6)
        self.surface.blit(label, label.get_rect(center=box.center))

    def screenshot(self, path: str | Path) -> Path:
        """Save what the window shows now as a PNG."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        pygame.image.save(self.surface, str(path))
        return path

    def close(self) -> None:
        pygame.display.quit()


def image_surface(image: np.ndarray) -> pygame.Surface:
    """A board from an (H, W, 3) uint8 RGB image, such as a camera frame."""
    return pygame.surfarray.make_surface(np.ascontiguousarray(np.asarray(image).swapaxes(0, 1)))


AGENT_COLORS = (HUMAN_COLOR, ROBOT_COLOR)
"""Panel text about the human is drawn in its colour, about the robot in the robot's."""
