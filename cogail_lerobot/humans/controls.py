"""What people press, as 2D-Fetch-Quest actions: keys and game-controller sticks, read from pygame events.

Everything is read from the event stream (``KEYDOWN``/``KEYUP``, ``JOYAXISMOTION``) rather than polled, so
a loop driven by synthetic events behaves exactly like one driven by a person. Every action is clipped to
the game's range and rounded to its 0.1 grid here, so what is recorded is what the game applies.

The original demonstrations came from the two sticks of one game controller: a stick's deflection in
[-1, 1] scales the full move of ``ACTION_LIMIT`` cells per step. A key moves at ``key_speed`` cells per
step (0.5 by default: from the level's whole-cell starts every position stays on the half-cell grid, so
diamonds and flags, which need an agent within 0.15 of a cell, can be reached exactly).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from cogail_lerobot.envs.fetch_quest.layout import ACTION_LIMIT

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
with warnings.catch_warnings():
    warnings.simplefilter("ignore", UserWarning)  # pygame 2.6 warns about pkg_resources on import
    import pygame

HUMAN_KEYS = "w,a,s,d"
"""Default keys of the human (agent 0), in the order up, left, down, right."""
ROBOT_KEYS = "up,left,down,right"
"""Default keys of the second person, who plays the robot (agent 1)."""
DEFAULT_KEY_SPEED = 0.5
DEADZONE = 0.15
"""Stick deflections below this are read as 0: a resting stick never reads exactly 0."""
RESERVED_KEYS = ("return", "backspace", "r", "escape", "space", "0", "1", "2", "3", "f12")
"""Keys of the session itself (keep, discard, redo, quit, pause, strategy choice, screenshot)."""


class ControlsError(ValueError):
    """A key map or controller set-up that cannot work; the message says how to fix it."""


@dataclass(frozen=True)
class KeyMap:
    """Four pygame key codes: up, left, down, right (rows grow downwards, as in the game)."""

    up: int
    left: int
    down: int
    right: int

    @property
    def keys(self) -> tuple[int, int, int, int]:
        return (self.up, self.left, self.down, self.right)


def key_code(name: str) -> int:
    """pygame's code of a key name ("w", "up", "keypad 8"); ValueError for an unknown name."""
    with warnings.catch_warnings():
        # Naming keys needs no initialised pygame, whatever its warning says.
        warnings.filterwarnings("ignore", message=r"pygame\.init\(\) has not been called")
        return pygame.key.key_code(name)


def parse_key_map(text: str, who: str) -> KeyMap:
    """A ``KeyMap`` from "up,left,down,right" pygame key names (e.g. "w,a,s,d" or "up,left,down,right")."""
    names = [name.strip().lower() for name in text.split(",")]
    if len(names) != 4 or not all(names):
        raise ControlsError(
            f"{who}'s keys {text!r} must be four key names, up,left,down,right (e.g. {HUMAN_KEYS!r})."
        )
    codes = []
    for name in names:
        try:
            codes.append(key_code(name))
        except ValueError:
            raise ControlsError(
                f"{who}'s keys {text!r}: {name!r} is not a pygame key name; use names such as 'w', 'up', "
                "'left', 'keypad 8' (pygame.key.name gives a key's name)."
            ) from None
    if len(set(codes)) != 4:
        raise ControlsError(f"{who}'s keys {text!r} name the same key twice; give four different keys.")
    clash = sorted(set(names) & set(RESERVED_KEYS))
    if clash:
        raise ControlsError(
            f"{who}'s keys {text!r} use {clash}, which the session needs ({', '.join(RESERVED_KEYS)}); "
            "choose other keys."
        )
    return KeyMap(*codes)


def check_disjoint(key_maps: Sequence[tuple[str, KeyMap]]) -> None:
    """Refuse two players sharing a key: one press would move both."""
    for i, (who, keys) in enumerate(key_maps):
        for other, other_keys in key_maps[i + 1 :]:
            shared = set(keys.keys) & set(other_keys.keys)
            if shared:
                names = sorted(pygame.key.name(k) for k in shared)
                raise ControlsError(f"{who} and {other} share the keys {names}; give each player their own.")


def check_key_speed(speed: float) -> float:
    tenths = round(speed * 10)
    if not 0 < speed <= ACTION_LIMIT or abs(speed * 10 - tenths) > 1e-6:
        raise ControlsError(
            f"key speed {speed} must be a multiple of 0.1 in (0, {ACTION_LIMIT}] cells per step, the moves "
            "the game applies."
        )
    return tenths / 10


def game_action(deltas: np.ndarray) -> np.ndarray:
    """Deltas clipped to the game's range and rounded to its 0.1 grid, as float32."""
    clipped = np.clip(np.asarray(deltas, dtype=np.float64), -ACTION_LIMIT, ACTION_LIMIT)
    return (np.rint(clipped * 10) / 10).astype(np.float32)


class Keyboard:
    """Held keys, kept from ``KEYDOWN``/``KEYUP`` events, as (col, row) moves of each key map's agent."""

    def __init__(self, key_maps: Sequence[KeyMap], speed: float = DEFAULT_KEY_SPEED):
        self.key_maps = tuple(key_maps)
        self.speed = check_key_speed(speed)
        self.held: set[int] = set()

    def handle(self, events: Iterable[pygame.event.Event]) -> None:
        for event in events:
            if event.type == pygame.KEYDOWN:
                self.held.add(event.key)
            elif event.type == pygame.KEYUP:
                self.held.discard(event.key)

    def release_all(self) -> None:
        """Forget held keys (a new episode, or the window lost focus and will not see the releases)."""
        self.held.clear()

    def actions(self) -> np.ndarray:
        """(len(key_maps), 2) moves: opposite keys held together cancel."""
        moves = np.zeros((len(self.key_maps), 2))
        for i, keys in enumerate(self.key_maps):
            moves[i, 0] = (keys.right in self.held) - (keys.left in self.held)
            moves[i, 1] = (keys.down in self.held) - (keys.up in self.held)
        return game_action(moves * self.speed)


@dataclass(frozen=True)
class Stick:
    """One analogue stick: the controller (its pygame instance id) and its x and y axes."""

    controller: int
    x_axis: int
    y_axis: int


class Sticks:
    """Stick deflections, kept from ``JOYAXISMOTION`` events, as (col, row) moves of each stick's agent."""

    def __init__(self, sticks: Sequence[Stick], deadzone: float = DEADZONE):
        if not 0 <= deadzone < 1:
            raise ControlsError(f"deadzone {deadzone} must lie in [0, 1).")
        self.sticks = tuple(sticks)
        self.deadzone = deadzone
        self.axes: dict[tuple[int, int], float] = {}

    def handle(self, events: Iterable[pygame.event.Event]) -> None:
        for event in events:
            if event.type == pygame.JOYAXISMOTION:
                self.axes[event.instance_id, event.axis] = float(event.value)

    def release_all(self) -> None:
        self.axes.clear()

    def actions(self) -> np.ndarray:
        """(len(sticks), 2) moves: a full deflection is the game's full move."""
        raw = np.array(
            [
                [self.axes.get((s.controller, s.x_axis), 0.0), self.axes.get((s.controller, s.y_axis), 0.0)]
                for s in self.sticks
            ]
        ).reshape(len(self.sticks), 2)
        raw[np.abs(raw) < self.deadzone] = 0.0
        return game_action(np.clip(raw, -1.0, 1.0) * ACTION_LIMIT)


def parse_axes(text: str) -> tuple[int, ...]:
    try:
        axes = tuple(int(a) for a in text.split(","))
    except ValueError:
        axes = ()
    if not axes or any(a < 0 for a in axes):
        raise ControlsError(f"axes {text!r} must be comma-separated axis numbers, e.g. '0,1' or '0,1,3,4'.")
    return axes


def open_sticks(players: int, axes: str | None = None) -> list[Stick]:
    """The sticks of ``players`` players on the connected controllers, refused clearly if they are missing.

    One player: the first controller's left stick. Two: one controller's two sticks when only one is
    connected (the original set-up), else each controller's left stick. ``axes`` overrides the axis
    numbers, "x,y" per stick in player order (SDL numbers them differently per controller model).
    """
    pygame.joystick.init()
    count = pygame.joystick.get_count()
    if count == 0:
        raise ControlsError(
            "No game controller found: connect one (pygame sees none) or play with --input keyboard."
        )
    joysticks = [pygame.joystick.Joystick(i) for i in range(min(count, players))]
    for joystick in joysticks:
        joystick.init()
    if players == 1 or len(joysticks) == 1:
        pad = joysticks[0]
        default = (0, 1) if players == 1 else ((0, 1, 3, 4) if pad.get_numaxes() >= 5 else (0, 1, 2, 3))
        pads = [pad] * players
    else:
        default, pads = (0, 1, 0, 1), joysticks
    chosen = default if axes is None else parse_axes(axes)
    if len(chosen) != 2 * players:
        raise ControlsError(f"axes {axes!r} must give an x,y pair for each of the {players} players.")
    sticks = [Stick(pad.get_instance_id(), chosen[2 * i], chosen[2 * i + 1]) for i, pad in enumerate(pads)]
    for stick, pad in zip(sticks, pads, strict=True):
        if max(stick.x_axis, stick.y_axis) >= pad.get_numaxes():
            raise ControlsError(
                f"Controller {pad.get_name()!r} has {pad.get_numaxes()} axes; axes {stick.x_axis},"
                f"{stick.y_axis} do not exist. Pass --axes with the right numbers."
            )
    return sticks


Controls = Keyboard | Sticks
"""The players' input device; both read the same events and give (players, 2) moves on the game's grid."""


def make_controls(
    players: int,
    input_kind: str = "keyboard",
    key_maps: Sequence[str] = (HUMAN_KEYS, ROBOT_KEYS),
    key_speed: float = DEFAULT_KEY_SPEED,
    axes: str | None = None,
    deadzone: float = DEADZONE,
) -> Controls:
    """Controls for ``players`` players (1: the human alone, 2: human then robot) on ``input_kind``."""
    if input_kind == "keyboard":
        if len(key_maps) < players:
            raise ControlsError(f"{players} players need {players} key maps, got {len(key_maps)}.")
        names = ("the human", "the robot's player")
        maps = [(names[i], parse_key_map(text, names[i])) for i, text in enumerate(key_maps[:players])]
        check_disjoint(maps)
        return Keyboard([keys for _, keys in maps], key_speed)
    if input_kind == "joystick":
        return Sticks(open_sticks(players, axes), deadzone)
    raise ControlsError(f"Unknown input {input_kind!r}; choose 'keyboard' or 'joystick'.")
