"""Fixtures of the people-at-the-game tests."""

from __future__ import annotations

import pytest

from .arm_keys import FakeListener, fake_listeners


@pytest.fixture
def arm_keys(monkeypatch: pytest.MonkeyPatch) -> type[FakeListener]:
    """robosuite's keyboard device with its pynput listener replaced by ``FakeListener``."""
    return fake_listeners(monkeypatch)
