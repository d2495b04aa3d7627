"""`cogail record` and `cogail play` end to end: the window driven by synthetic events, real datasets out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from cogail_lerobot.data.schema import ROLE_LABEL, STRATEGY_LABEL
from cogail_lerobot.data.writer import load_metadata, load_split, open_dataset, write_dataset
from cogail_lerobot.demo import SHIPPED_CHECKPOINT
from cogail_lerobot.gail import commands as train_commands
from cogail_lerobot.humans import commands, session
from cogail_lerobot.humans.policy_robot import PolicyRobot
from cogail_lerobot.humans.saving import split_names
from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION
from cogail_lerobot.policies.loading import load_policy

from .drivers import BotDriver, Ticks, press

SHIPPED = SHIPPED_CHECKPOINT


@pytest.fixture
def drive(monkeypatch):
    """Replace pygame's event queue with a driver given the live session: drive(make_driver)."""
    live: list[session.Session] = []

    class Watched(session.Session):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            live.append(self)

    monkeypatch.setattr(session, "Session", Watched)

    def install(make_driver):
        driver = make_driver(lambda: live[-1])
        monkeypatch.setattr(session.pygame.event, "get", driver)
        return live

    return install


def record(root: Path, *flags: str) -> int:
    return commands.record(["fetch_quest", "--root", str(root), "--fps", "0", *flags])


def test_recorded_episodes_become_a_labelled_dataset_with_a_split(tmp_path, drive, capsys):
    root = tmp_path / "recorded"
    drive(lambda live: BotDriver(live, [0, 1, 2, 3, 0, 0], ["return"] * 6))
    assert record(root, "--heldout_every", "2") == 0
    assert "saved 6 episodes" in capsys.readouterr().out
    dataset = LeRobotDataset("cogail/fetch_quest_recorded", root=root)
    assert dataset.meta.total_episodes == 6 and dataset.fps == 10
    assert {STRATEGY_LABEL, ROLE_LABEL, "next.done", "next.success"} <= set(dataset.features)
    records = load_metadata(root).episodes
    assert [r.strategy for r in records] == [0, 1, 2, 3, 0, 0]
    assert [r.role for r in records] == [0, 1, 0, 1, 0, 0]
    assert all(r.success for r in records)
    # Per strategy, every second episode is held out: strategy 0's second and fourth.
    assert load_split(root) == {"train": [0, 1, 2, 3, 5], "heldout": [4]}
    assert load_metadata(root).provenance["sessions"][0]["source"] == "recorded"


def test_a_second_session_appends_and_a_failed_save_leaves_the_dataset_as_it_was(
    tmp_path, drive, monkeypatch
):
    root = tmp_path / "recorded"
    drive(lambda live: BotDriver(live, [1], ["return"]))
    assert record(root) == 0
    before = open_dataset(root).hf_dataset.with_format("numpy")[:]
    drive(lambda live: BotDriver(live, [2, 3], ["return", "return"]))
    assert record(root) == 0
    after = load_metadata(root)
    assert [r.strategy for r in after.episodes] == [1, 2, 3]
    assert [r.source_id for r in after.episodes] == [0, 1, 2]
    assert len(after.provenance["sessions"]) == 2
    np.testing.assert_array_equal(
        open_dataset(root).hf_dataset.with_format("numpy")[: len(before["index"])]["observation.state"],
        before["observation.state"],
    )

    # A Ctrl-C in the middle of writing: the old dataset stays, nothing half-written is left beside it.
    from cogail_lerobot.data import writer

    def interrupted(dataset, episode):
        raise KeyboardInterrupt

    monkeypatch.setattr(writer, "_add_episode", interrupted)
    drive(lambda live: BotDriver(live, [0], ["return"]))
    with pytest.raises(KeyboardInterrupt):
        record(root)
    assert [r.strategy for r in load_metadata(root).episodes] == [1, 2, 3]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["recorded"]


def test_ctrl_c_in_a_session_saves_the_episodes_kept_so_far(tmp_path, drive, capsys):
    root = tmp_path / "recorded"

    def make(live):
        bot = BotDriver(live, [3, 2], ["return", "return"])

        def events():
            if len(live().kept) == 1 and live().phase == "play":
                raise KeyboardInterrupt
            return bot()

        return events

    drive(make)
    assert record(root) == 130
    assert "interrupted" in capsys.readouterr().err
    assert [r.strategy for r in load_metadata(root).episodes] == [3]


def test_nothing_kept_leaves_no_dataset_and_bad_set_ups_exit_2(tmp_path, drive, capsys):
    drive(lambda live: Ticks([press("escape")]))
    assert record(tmp_path / "none") == 0
    assert not (tmp_path / "none").exists()
    assert record(tmp_path / "x", "--human_keys", "w,a,s") == 2
    assert "four key names" in capsys.readouterr().err
    assert record(tmp_path / "x", "--input", "joystick") == 2
    assert "No game controller found" in capsys.readouterr().err


def test_a_destination_that_cannot_take_the_episodes_is_refused_before_anyone_plays(
    tmp_path, drive, make_episodes, capsys
):
    root = tmp_path / "other"
    episodes = make_episodes(2)
    names = [f"s{i}" for i in range(10)]
    write_dataset(
        episodes, root, "x/other", 10, {"train": [0, 1]}, names, ["a", "b", "c", "d"], progress=False
    )
    ticks = Ticks([])
    drive(lambda live: ticks)
    assert record(root) == 2
    assert "state names, action names differ" in capsys.readouterr().err and ticks.calls == 0
    assert load_metadata(root).repo_id == "x/other"
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("keep me")
    assert record(tmp_path / "notes") == 2
    assert "is not a LeRobot dataset" in capsys.readouterr().err


def test_split_names_hold_out_the_last_of_every_n_per_strategy():
    assert split_names([0, 0], [0, 1, 0, 1, 1], heldout_every=3) == [
        "heldout",
        "train",
        "train",
        "train",
        "heldout",
    ]
    with pytest.raises(ValueError, match="at least 1"):
        split_names([], [0], heldout_every=0)


def test_a_recorded_dataset_trains_like_any_other(tmp_path, drive):
    root = tmp_path / "recorded"
    drive(lambda live: BotDriver(live, [0, 1, 2, 3, 0, 1, 2, 3], ["return"] * 8))
    assert record(root, "--heldout_every", "2") == 0
    run = tmp_path / "run"
    argv = ["policy=cogail_alpha1", "env=fetch_quest", "budget=tiny", f"dataset.root={root}"]
    argv += ["dataset.repo_id=cogail/fetch_quest_recorded", f"output_dir={run}", "total_env_steps=400"]
    assert train_commands.main(argv) == 0
    assert (run / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()


def test_the_played_robot_acts_as_its_policy_does_and_shows_its_code():
    robot = PolicyRobot(load_policy(SHIPPED), "shipped")
    reference = load_policy(SHIPPED)
    reference.config.z_mode = "infer"
    robot.reset(0, None)
    reference.reset()
    state = np.array([0.3, 0.2, 0.5, 0.7, 0.1, 0.7, 0.8, 0.2, 0.0, 0.0], np.float32)
    for human in ([0.5, 0.0], [0.5, 0.5], [0.0, 0.5]):
        human = np.array(human, np.float32)
        state[:2] += human / 10  # the human moves, so the game never freezes (no unstick noise)
        mine = robot.act(state, human, human[None])
        batch = {
            "observation.state": torch.from_numpy(state)[None],
            OBS_HUMAN_ACTION: torch.from_numpy(human)[None],
        }
        np.testing.assert_allclose(mine, reference.select_action(batch)[0].numpy(), rtol=1e-6)
        assert robot.trace()["z"].shape == (2,) and robot.status().startswith("z = (")


@pytest.mark.parametrize(
    "checkpoint", [SHIPPED, SHIPPED.with_name("cogail_role_switch")], ids=["alpha1", "switch"]
)
def test_the_shipped_robots_win_beside_a_keyboard_player_in_every_strategy(
    checkpoint, tmp_path, drive, capsys
):
    # The human half of the key bot: a player at the keys, who waits at doors and buttons for the robot.
    drive(lambda live: BotDriver(live, [0, 1, 2, 3], ["return"] * 4, players=1))
    assert commands.play(["--policy.path", str(checkpoint), "--fps", "0", "--save", str(tmp_path / "s")]) == 0
    assert "4 episodes kept, 4 won" in capsys.readouterr().out
    records = load_metadata(tmp_path / "s").episodes
    assert [(r.strategy, r.role, r.success) for r in records] == [(s, s % 2, True) for s in range(4)]


def test_play_keeps_the_sessions_as_a_dataset_and_a_rerun_recording(tmp_path, drive, capsys):
    # The human half of the key bot's strategy-2 plan; the shipped robot plays its own half.
    drive(lambda live: BotDriver(live, [2, 1], ["return", "return"], players=1))
    save, rrd = tmp_path / "sessions", tmp_path / "play.rrd"
    argv = [
        "--policy.path",
        str(SHIPPED),
        "--fps",
        "0",
        "--save",
        str(save),
        "--rrd",
        str(rrd),
        "--max_steps",
        "60",
    ]
    assert commands.play(argv) == 0
    out = capsys.readouterr().out
    assert "2 episodes kept" in out and f"saved 2 episodes to {save}" in out
    records = load_metadata(save).episodes
    assert [r.strategy for r in records] == [2, 1] and all(r.length <= 60 for r in records)
    assert load_metadata(save).provenance["sessions"][0]["policy"] == str(SHIPPED)
    assert rrd.is_file() and rrd.read_bytes()[:4] == b"RRF2"


def test_play_refuses_a_folder_that_is_not_a_checkpoint(tmp_path, capsys):
    assert commands.play(["--policy.path", str(tmp_path)]) == 2
    assert "not a policy checkpoint" in capsys.readouterr().err


def test_without_a_display_the_commands_refuse_instead_of_playing_an_invisible_game(tmp_path):
    # A fresh process with no display and no driver named: importing the package must not choose one
    # (a driver set at import would hide the window on a desktop), and SDL's off-screen fallback is refused.
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY")}
    script = (
        "import os, cogail_lerobot.humans.window, cogail_lerobot.envs.fetch_quest.render\n"
        "from cogail_lerobot.humans import commands\n"
        "print('driver', os.environ.get('SDL_VIDEODRIVER'))\n"
        f"print('rc', commands.record(['fetch_quest', '--root', {str(tmp_path / 'r')!r}]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300
    )
    assert "driver None" in done.stdout and "rc 2" in done.stdout, done.stderr[-2000:]
    assert "No display found" in done.stderr and not (tmp_path / "r").exists()
