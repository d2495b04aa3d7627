"""Keys and sticks become the game's moves, and set-ups that cannot work are refused by name."""

from __future__ import annotations

import numpy as np
import pygame
import pytest

from cogail_lerobot.humans.controls import (
    ControlsError,
    Keyboard,
    Stick,
    Sticks,
    game_action,
    make_controls,
    open_sticks,
    parse_key_map,
)

from .drivers import key


def axis(controller: int, number: int, value: float) -> pygame.event.Event:
    return pygame.event.Event(pygame.JOYAXISMOTION, instance_id=controller, axis=number, value=value)


def test_held_keys_move_each_player_at_the_key_speed():
    controls = make_controls(2)
    controls.handle([key("d"), key("up")])
    np.testing.assert_array_equal(controls.actions(), [[0.5, 0.0], [0.0, -0.5]])
    controls.handle([key("a"), key("left")])  # opposite keys cancel
    np.testing.assert_array_equal(controls.actions(), [[0.0, 0.0], [-0.5, -0.5]])
    controls.handle([key("d", down=False), key("s")])
    np.testing.assert_array_equal(controls.actions(), [[-0.5, 0.5], [-0.5, -0.5]])
    controls.release_all()
    np.testing.assert_array_equal(controls.actions(), np.zeros((2, 2)))


def test_key_speed_must_be_a_move_the_game_applies():
    assert Keyboard([parse_key_map("w,a,s,d", "x")], speed=0.3).speed == pytest.approx(0.3)
    for speed in (0.0, 0.35, 1.0):
        with pytest.raises(ControlsError, match="multiple of 0.1"):
            make_controls(1, key_speed=speed)


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ("w,a,s", "four key names"),
        ("w,a,s,banana", "'banana' is not a pygame key name"),
        ("w,a,w,d", "same key twice"),
        ("w,a,s,r", r"use \['r'\], which the session needs"),
    ],
)
def test_bad_key_maps_are_refused_with_the_reason(keys, message):
    with pytest.raises(ControlsError, match=message):
        make_controls(1, key_maps=(keys,))


def test_two_players_cannot_share_a_key():
    with pytest.raises(ControlsError, match=r"share the keys \['up'\]"):
        make_controls(2, key_maps=("up,a,s,d", "up,left,down,right"))


def test_sticks_scale_to_the_full_move_round_to_the_grid_and_ignore_a_resting_stick():
    sticks = Sticks([Stick(0, 0, 1), Stick(1, 3, 4)], deadzone=0.15)
    sticks.handle([axis(0, 0, 1.0), axis(0, 1, -0.5), axis(1, 3, 0.1), axis(1, 4, -1.7)])
    # 1.0 -> the full 0.9; -0.5 * 0.9 = -0.45 rounds to the grid; 0.1 lies in the deadzone; -1.7 clips.
    np.testing.assert_allclose(sticks.actions(), [[0.9, -0.4], [0.0, -0.9]])
    sticks.handle([axis(2, 0, 1.0)])  # a controller nobody plays on moves nobody
    np.testing.assert_allclose(sticks.actions(), [[0.9, -0.4], [0.0, -0.9]])


def test_game_action_is_what_the_game_applies():
    np.testing.assert_allclose(game_action([0.94, -0.26, 0.04, -3.0]), [0.9, -0.3, 0.0, -0.9])
    assert game_action([0.3]).dtype == np.float32


def test_missing_controllers_are_refused_clearly():
    # SDL's dummy driver sees no controller, as a machine with none plugged in.
    with pytest.raises(ControlsError, match="No game controller found.*--input keyboard"):
        open_sticks(2)
    with pytest.raises(ControlsError, match="Unknown input 'mouse'"):
        make_controls(1, input_kind="mouse")
