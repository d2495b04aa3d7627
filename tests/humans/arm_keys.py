"""robosuite's keyboard device without an X server: pynput's listener replaced by one the test presses."""

from __future__ import annotations

import contextlib
import enum
import io
from collections.abc import Sequence

import pygame
import pytest


class FakeKey(enum.Enum):
    """pynput's special keys that robosuite's device compares with (pynput's own need an X server)."""

    up = "up"
    down = "down"
    left = "left"
    right = "right"
    space = "space"


class FakeListener:
    """Stands in for pynput's listener thread; ``tap`` calls the device's callbacks as a key stroke does."""

    live: list[FakeListener] = []

    def __init__(self, on_press, on_release):
        self.on_press, self.on_release = on_press, on_release
        self.stopped = False
        FakeListener.live.append(self)

    def start(self) -> None:
        pass

    def stop(self) -> None:
        self.stopped = True

    def tap(self, name: str) -> None:
        """Press and release a key: a special key's name ("up", "space") or a character (".", "q")."""
        from pynput.keyboard import KeyCode

        key = FakeKey[name] if name in FakeKey.__members__ else KeyCode.from_char(name)
        self.on_press(key)
        self.on_release(key)


def fake_listeners(monkeypatch: pytest.MonkeyPatch) -> type[FakeListener]:
    """Make robosuite's ``Keyboard`` listen to ``FakeListener``s (``FakeListener.live[-1]`` the newest)."""
    monkeypatch.setenv("PYNPUT_BACKEND", "dummy")  # pynput's do-nothing backend imports without X
    with contextlib.redirect_stdout(io.StringIO()):
        from robosuite.devices import keyboard
    monkeypatch.setattr(keyboard, "Key", FakeKey)
    monkeypatch.setattr(keyboard, "Listener", FakeListener)
    monkeypatch.setattr(FakeListener, "live", [])
    return FakeListener


class ArmTicks:
    """Each call is one tick: its pygame events are handed out and its arm keys tapped on the newest
    device first; past the end, a window-close event."""

    def __init__(self, ticks: Sequence[tuple[Sequence[pygame.event.Event], Sequence[str]]]):
        self.ticks = [(list(events), list(keys)) for events, keys in ticks]
        self.calls = 0

    def __call__(self) -> list[pygame.event.Event]:
        self.calls += 1
        if not self.ticks:
            return [pygame.event.Event(pygame.QUIT)]
        events, keys = self.ticks.pop(0)
        for name in keys:
            FakeListener.live[-1].tap(name)
        return events
