"""Fixtures of the people-at-the-game tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from .arm_keys import FakeListener, fake_listeners
from .xvfb import xvfb_display


@pytest.fixture
def arm_keys(monkeypatch: pytest.MonkeyPatch) -> type[FakeListener]:
    """robosuite's keyboard device with its pynput listener replaced by ``FakeListener``."""
    return fake_listeners(monkeypatch)


@pytest.fixture
def display() -> Iterator[str]:
    """The DISPLAY of an Xvfb server that runs for the test."""
    yield from xvfb_display()
