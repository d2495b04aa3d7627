"""Event sources that stand in for people at a ``Session``: scripted ticks, the key bot, a stick replay."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np
import pygame

from cogail_lerobot.envs.fetch_quest.layout import ACTION_LIMIT
from cogail_lerobot.humans.controls import key_code
from cogail_lerobot.humans.session import Session

from .keybot import DIRECTIONS, KeyBot

KEY_NAMES = ("w,a,s,d", "up,left,down,right")


def key(name: str, down: bool = True) -> pygame.event.Event:
    return pygame.event.Event(pygame.KEYDOWN if down else pygame.KEYUP, key=key_code(name), mod=0)


def press(name: str) -> list[pygame.event.Event]:
    return [key(name), key(name, down=False)]


class Ticks:
    """Each call hands out the next tick's events; past the end, a window-close event."""

    def __init__(self, ticks: Iterable[Sequence[pygame.event.Event]]):
        self.ticks = [list(t) for t in ticks]
        self.calls = 0

    def __call__(self) -> list[pygame.event.Event]:
        self.calls += 1
        return self.ticks.pop(0) if self.ticks else [pygame.event.Event(pygame.QUIT)]


class BotDriver:
    """Plays whole episodes at the keyboard with ``KeyBot``: starts strategy ``strategies[i]`` with its
    key, holds the bot's keys while playing, and answers each review with ``verdicts[i]`` (a key name)."""

    def __init__(self, session_of: Callable[[], Session], strategies: Sequence[int], verdicts: Sequence[str],
                 players: int = 2):  # fmt: skip
        self.session_of, self.players = session_of, players
        self.strategies, self.verdicts = list(strategies), list(verdicts)
        self.keys = [dict(zip(DIRECTIONS, (key_code(k) for k in names.split(",")), strict=True))
                     for names in KEY_NAMES]  # fmt: skip
        self.held: set[int] = set()
        self.bot: KeyBot | None = None

    def __call__(self) -> list[pygame.event.Event]:
        session = self.session_of()
        if session.phase == "choose":
            if not self.strategies:
                return [key("escape")]
            strategy = self.strategies.pop(0)
            self.bot = KeyBot(strategy)
            return press(str(strategy))
        if session.phase == "review":
            verdict = self.verdicts.pop(0)
            if verdict == "r":  # the same strategy again, from its first leg
                self.bot = KeyBot(self.bot.strategy)
            return self._release() + press(verdict)
        moves = self.bot.keys(session.state)
        want = {self.keys[a][d] for a in range(self.players) for d in moves[a]}
        events = [pygame.event.Event(pygame.KEYUP, key=k, mod=0) for k in self.held - want]
        events += [pygame.event.Event(pygame.KEYDOWN, key=k, mod=0) for k in want - self.held]
        self.held = want
        return events

    def _release(self) -> list[pygame.event.Event]:
        events = [pygame.event.Event(pygame.KEYUP, key=k, mod=0) for k in self.held]
        self.held = set()
        return events


def stick_events(actions: np.ndarray, verdict: str = "return", strategy: int = 0) -> Ticks:
    """Ticks that replay (T, 4) joint actions on two sticks (controllers 0 and 1, axes 0 and 1)."""
    ticks = [press(str(strategy))]
    for action in np.asarray(actions, np.float64):
        deflection = action / ACTION_LIMIT
        motion = pygame.JOYAXISMOTION
        ticks.append(
            [
                pygame.event.Event(motion, instance_id=agent, axis=axis, value=deflection[2 * agent + axis])
                for agent in (0, 1)
                for axis in (0, 1)
            ]
        )
    ticks.append(press(verdict))
    return Ticks(ticks)
