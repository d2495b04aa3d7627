"""`cogail play --env handover`: robosuite's keyboard drives the human arm, with key strokes injected into
the device's listener and the session's keys as synthetic pygame events."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE, PRETRAINED_MODEL_DIR

from cogail_lerobot.data.writer import load_metadata
from cogail_lerobot.envs.handover.state import ACTION_DIM, AGENT_COLUMNS, AGENT_DIM, STATE_DIM, STATE_NAMES
from cogail_lerobot.humans import commands, handover_session
from cogail_lerobot.humans.arm_keyboard import ArmKeyboard
from cogail_lerobot.humans.handover_session import BOARD_SIZE, HandoverSession, open_scene
from cogail_lerobot.humans.scripted_robot import ScriptedHandoverRobot
from cogail_lerobot.humans.session import SessionConfig
from cogail_lerobot.humans.window import GameWindow
from cogail_lerobot.policies import CogailConfig
from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy

from .arm_keys import ArmTicks, FakeListener
from .drivers import key, press
from .handover_keybot import HandoverKeyBot

HAND_X, HAND_Y, HAND_Z = (AGENT_COLUMNS.index(f"hand_{axis}") for axis in "xyz")
OPENING, GRASP = AGENT_COLUMNS.index("gripper_opening"), AGENT_COLUMNS.index("grasp")


@pytest.fixture
def window():
    window = GameWindow("test", BOARD_SIZE)
    yield window
    window.close()


def still(steps: int) -> list:
    return [([], [])] * steps


def test_the_keys_move_the_human_hand_as_robosuite_maps_them_and_space_closes_it(window, arm_keys):
    # Human gives (role 0); the scripted receiver waits for the hammer to be lifted, so only the person moves.
    ticks = ArmTicks(
        [(press("1"), [])]
        + [([], ["up"])] * 4  # up arrow: away from the camera, world -x, which is the human arm's +y
        + [([], [";"])] * 3  # ";": up
        + [([], ["space"])]  # closes the gripper, and it stays closed
        + still(12)
        + [(press("return"), [])]
    )
    config = SessionConfig(fps=None, max_steps=20, keep_failures=True)
    session = HandoverSession(
        window, ArmKeyboard(), ScriptedHandoverRobot(), config, ticks, sim=open_scene(0, 20, seed=1)
    )
    (played,) = session.run()
    session.close()
    assert arm_keys.live[-1].stopped  # the listener ends with the session
    human = played.actions[:, :7]
    np.testing.assert_array_equal(human[:4, :6], np.tile([-1, 0, 0, 0, 0, 0], (4, 1)))
    np.testing.assert_array_equal(human[4:7, :6], np.tile([0, 0, 1, 0, 0, 0], (3, 1)))
    np.testing.assert_array_equal(human[8:, :6], 0.0)
    np.testing.assert_array_equal(human[:7, 6], -1.0)  # open until Space
    np.testing.assert_array_equal(human[7:, 6], 1.0)
    first, last = played.states[0], played.states[-1]
    # The OSC controller takes each delta from where the hand is, so a key moves it ~1 cm a step here.
    assert last[HAND_Y] - first[HAND_Y] > 0.04 and last[HAND_Z] - first[HAND_Z] > 0.025
    assert abs(last[HAND_X] - first[HAND_X]) < 0.01
    assert last[OPENING] < first[OPENING] - 0.03
    assert (played.strategy, played.role, played.ended_by) == (1, 0, "step cap")
    assert len(played.actions) == 20 and played.states.shape == (21, STATE_DIM)


def test_q_restarts_the_episode_and_the_device_starts_over(window, arm_keys):
    # The window sees q at once; robosuite's device hears its reset key a tick later and starts over too.
    ticks = ArmTicks(
        [(press("2"), []), ([], ["space", "up"]), ([], ["left"]), ([key("q")], []), ([], ["q"])]
        + still(2)
        + [(press("return"), []), ([key("escape")], [])]
    )
    config = SessionConfig(fps=None, max_steps=3, keep_failures=True)
    session = HandoverSession(
        window, ArmKeyboard(), ScriptedHandoverRobot(), config, ticks, sim=open_scene(1, 3, seed=2)
    )
    (played,) = session.run()
    session.close()
    # The restarted episode is three still steps with an open hand: nothing of the first survives.
    np.testing.assert_array_equal(played.actions[:, :6], 0.0)
    np.testing.assert_array_equal(played.actions[:, 6], -1.0)
    assert (played.strategy, played.role) == (2, 1)


class KeyBotTicks:
    """Starts strategy ``strategy``, taps the key bot's strokes on robosuite's device every step and ends
    the session at the review."""

    def __init__(self, session_of, strategy: int):
        self.session_of, self.strategy, self.bot = session_of, strategy, HandoverKeyBot()

    def __call__(self) -> list:
        session = self.session_of()
        if session.phase == "choose":
            return press(str(self.strategy))
        if session.phase == "review":
            return [key("escape")]
        for stroke in self.bot.keys(session.state):
            FakeListener.live[-1].tap(stroke)
        return []


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_keyboard_player_takes_the_hammer_from_the_scripted_robot(window, arm_keys, seed):
    config = SessionConfig(fps=None, keep_failures=True)
    session = None
    ticks = KeyBotTicks(lambda: session, strategy=seed)
    session = HandoverSession(
        window, ArmKeyboard(), ScriptedHandoverRobot(seed), config, ticks, sim=open_scene(1, seed=seed)
    )
    session.run()
    session.close()
    played = session._last
    assert played.success and played.role == 1, played.outcome
    assert played.states[-1, GRASP] == 1 and played.states[-1, AGENT_DIM + GRASP] == 0  # the person has it


def _handover_checkpoint(root: Path) -> Path:
    config = CogailConfig(device="cpu", z_seed=0, history=3)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))}
    torch.manual_seed(0)
    path = root / PRETRAINED_MODEL_DIR
    CogailPolicy(config).save_pretrained(path)
    return path


@pytest.fixture
def drive(monkeypatch):
    """Replace pygame's event queue with ``ArmTicks``; the live handover sessions are kept for the test."""
    live: list[HandoverSession] = []

    class Watched(HandoverSession):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            live.append(self)

    monkeypatch.setattr(handover_session, "HandoverSession", Watched)

    def install(ticks: ArmTicks) -> list[HandoverSession]:
        monkeypatch.setattr(handover_session.pygame.event, "get", ticks)
        return live

    return install


def test_play_with_the_scripted_robot_saves_a_handover_dataset_and_a_rerun_recording(
    tmp_path, arm_keys, drive, capsys
):
    live = drive(
        ArmTicks(
            [(press("3"), []), ([], ["down"]), ([], ["down"])]
            + still(6)
            + [(press("return"), []), (press("0"), [])]
            + still(8)
            + [(press("return"), []), ([key("escape")], [])]
        )
    )
    save, rrd = tmp_path / "sessions", tmp_path / "play.rrd"
    argv = ["--env", "handover", "--robot", "scripted", "--fps", "0", "--max_steps", "8", "--seed", "4"]
    assert commands.play([*argv, "--role", "1", "--save", str(save), "--rrd", str(rrd)]) == 0
    out = capsys.readouterr().out
    assert "2 episodes kept, 0 won" in out and f"saved 2 episodes to {save}" in out
    (session,) = live
    assert [e.strategy for e in session.kept] == [3, 0]
    dataset = LeRobotDataset("cogail/handover_play", root=save)
    assert dataset.fps == 20 and dataset.meta.robot_type == "cogail_handover_panda"
    assert dataset.features[OBS_STATE]["names"] == STATE_NAMES and dataset.features[ACTION]["shape"] == (14,)
    records = load_metadata(save).episodes
    assert [(r.strategy, r.role, r.length) for r in records] == [(3, 1, 8), (0, 1, 8)]
    saved = dataset.hf_dataset.with_format("numpy")[:8][ACTION]
    np.testing.assert_array_equal(saved, session.kept[0].actions)
    assert saved[0, 0] == 1.0 and saved[1, 0] == 1.0  # the down arrow: toward the camera, world +x
    assert load_metadata(save).provenance["sessions"][0]["input"] == "robosuite keyboard"
    assert load_metadata(save).provenance["sessions"][0]["controller"] == "osc_held"  # the arms' controller
    assert rrd.is_file() and rrd.read_bytes()[:4] == b"RRF2"


def test_a_policy_robot_acts_through_select_action_and_shows_its_code(tmp_path, arm_keys, drive, capsys):
    checkpoint = _handover_checkpoint(tmp_path)
    live = drive(ArmTicks([(press("1"), [])] + still(4) + [(press("return"), []), ([key("escape")], [])]))
    argv = ["--env", "handover", "--policy.path", str(checkpoint), "--fps", "0", "--max_steps", "4"]
    assert commands.play(argv) == 0
    (session,) = live
    assert session.teammate.status().startswith("z = (")
    (played,) = session.kept
    assert played.trace["z"].shape[0] == 4
    reference = CogailPolicy.from_pretrained(checkpoint)
    reference.config.z_mode = "infer"
    reference.reset()
    for t in range(4):
        batch = {
            OBS_STATE: torch.from_numpy(played.states[t])[None],
            OBS_HUMAN_ACTION: torch.from_numpy(played.actions[t, :7])[None],
        }
        with torch.no_grad():
            expected = reference.select_action(batch)[0].numpy()
        np.testing.assert_allclose(played.actions[t, 7:], np.clip(expected, -1, 1), rtol=1e-5, atol=1e-6)


def test_play_refuses_a_fetch_quest_checkpoint_and_bad_flags(arm_keys, capsys):
    from cogail_lerobot.demo import SHIPPED_CHECKPOINT

    assert commands.play(["--env", "handover"]) == 2
    assert "--policy.path=CKPT" in capsys.readouterr().err
    assert commands.play(["--robot", "scripted"]) == 2
    assert "scripted robot" in capsys.readouterr().err
    assert commands.play(["--env", "handover", "--policy.path", str(SHIPPED_CHECKPOINT)]) == 2
    assert "the robosuite handover" in capsys.readouterr().err


def test_without_an_x_server_or_pynput_play_says_how_to_fix_it(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "PYNPUT_BACKEND")}
    script = (
        "import sys\n"
        "from cogail_lerobot.humans import commands\n"
        "print('rc', commands.play(['--env', 'handover', '--robot', 'scripted']))\n"
        "sys.modules['pynput'] = None\n"
        "for name in [m for m in sys.modules if m.startswith('robosuite.devices')]: del sys.modules[name]\n"
        "print('rc', commands.play(['--env', 'handover', '--robot', 'scripted']))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert done.stdout.count("rc 2") == 2, done.stderr[-2000:]
    assert "cannot reach an X server" in done.stderr and "xvfb-run cogail play" in done.stderr
    assert "pynput is not installed: pip install 'lerobot_policy_cogail[play]'" in done.stderr
