"""The choose / play / review loop, driven by synthetic events as a person at the window would drive it."""

from __future__ import annotations

import numpy as np
import pytest

from cogail_lerobot.experts.fetch_quest import demonstrate
from cogail_lerobot.humans.controls import Stick, Sticks, game_action, make_controls
from cogail_lerobot.humans.session import SecondPlayer, Session, SessionConfig
from cogail_lerobot.humans.window import GameWindow

from .drivers import BotDriver, Ticks, key, press


@pytest.fixture(scope="module")
def window():
    window = GameWindow("test")
    yield window
    window.close()


def session_with(window, events, controls=None, **config) -> Session:
    config = SessionConfig(fps=None, **config)
    return Session(window, controls or make_controls(2), SecondPlayer(), config, events=events)


@pytest.mark.parametrize("strategy", range(4))
def test_two_players_at_the_keyboard_win_and_the_episode_is_labelled(window, strategy):
    session = None
    driver = BotDriver(lambda: session, [strategy], ["return"])
    session = session_with(window, driver)
    kept = session.run()
    assert len(kept) == 1
    episode = kept[0].to_episode(source_id=7)
    assert kept[0].success and episode.success
    assert (episode.strategy, episode.role) == (strategy, strategy % 2)  # the role read off the states
    assert len(episode) == len(kept[0].actions) == len(kept[0].states) - 1
    # Every recorded action is a key move the game applied as it is.
    assert set(np.unique(np.abs(episode.actions))) <= {0.0, 0.5}


def test_a_stick_replay_of_a_scripted_demonstration_records_that_demonstration(window):
    demo = demonstrate([2], [5])[0]
    controls = Sticks([Stick(0, 0, 1), Stick(1, 0, 1)], deadzone=0.0)
    from .drivers import stick_events

    session = session_with(window, stick_events(demo.actions, strategy=2), controls=controls)
    (played,) = session.run()
    episode = played.to_episode(source_id=0)
    np.testing.assert_array_equal(episode.states, demo.states)
    np.testing.assert_array_equal(episode.actions, game_action(demo.actions))
    assert (episode.strategy, episode.role, episode.success) == (2, demo.role, True)


def test_discard_and_redo_keep_nothing_and_restart_the_episode(window):
    session = None
    # Strategy 3 is thrown away at review, then strategy 1 is redone once before it is kept.
    driver = BotDriver(lambda: session, [3, 1], ["backspace", "r", "return"])
    session = session_with(window, driver, episodes=1)
    kept = session.run()
    assert [e.strategy for e in kept] == [1]
    assert kept[0].success and kept[0].states[0].tolist() == session.sim.reset()[0].tolist()


def test_an_episode_that_ran_out_of_time_is_not_kept_as_a_demonstration(window):
    ticks = Ticks([press("0"), [key("d")], [], [], press("return"), press("backspace")])
    session = session_with(window, ticks, max_steps=3)
    assert session.run() == []
    # With failures allowed, the same episode is kept only when nobody needs its role.
    ticks = Ticks([press("0"), [key("d")], [], [], press("return")])
    session = session_with(window, ticks, max_steps=3, keep_failures=True)
    assert session.run() == []
    ticks = Ticks([press("0"), [key("d")], [], [], press("return")])
    session = session_with(window, ticks, max_steps=3, keep_failures=True, need_role=False)
    (played,) = session.run()
    assert not played.success and played.role is None and len(played.actions) == 3
    np.testing.assert_allclose(played.actions[:, 0], 0.5)  # the human held "d" for the whole episode


def test_a_fixed_strategy_starts_with_space_and_escape_ends_the_session(window):
    ticks = Ticks([press("2"), press("space"), [key("s")], [key("escape")]])
    session = session_with(window, ticks, strategy=1)
    assert session.run() == []
    assert ticks.calls == 4 and session.phase == "play" and len(session._actions) == 1


def test_the_kept_episodes_survive_an_interruption(window):
    session = None
    driver = BotDriver(lambda: session, [0, 1], ["return", "return"])

    def interrupted():
        if len(session.kept) == 1 and session.phase == "play":
            raise KeyboardInterrupt
        return driver()

    session = session_with(window, interrupted)
    with pytest.raises(KeyboardInterrupt):
        session.run()
    assert [e.strategy for e in session.kept] == [0]


def test_f12_saves_a_screenshot_of_the_window(window, tmp_path):
    ticks = Ticks([press("1"), [key("d")], [], press("f12")])
    session = session_with(window, ticks, screenshot_dir=tmp_path)
    session.run()
    (shot,) = session.screenshots
    import pygame

    image = pygame.surfarray.array3d(pygame.image.load(str(shot)))
    assert image.shape[:2] == window.surface.get_size()
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10  # the scene, not a blank window


def test_bad_session_settings_are_refused(window):
    with pytest.raises(ValueError, match="strategy 4 must be one of 0..3"):
        session_with(window, Ticks([]), strategy=4)
    with pytest.raises(ValueError, match="episodes 0 must be at least 1"):
        session_with(window, Ticks([]), episodes=0)
