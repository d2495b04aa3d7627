"""The real window of `cogail play --env handover` on an X server (Xvfb): the arm driven by xdotool's key
strokes through robosuite's keyboard (pynput listening to the X server) takes the hammer from the
scripted robot."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.writer import load_metadata
from cogail_lerobot.envs.handover.state import AGENT_COLUMNS, AGENT_DIM
from cogail_lerobot.humans.handover_session import BOARD_SIZE
from cogail_lerobot.humans.window import PANEL_PX

from .xvfb import NEEDS_X_TOOLS, read_xwd

SCRIPT = Path(__file__).with_name("xvfb_handover_session.py")
pytestmark = [pytest.mark.slow, NEEDS_X_TOOLS]
GRASP = AGENT_COLUMNS.index("grasp")


def test_a_person_at_the_real_window_takes_the_hammer_from_the_scripted_robot(tmp_path, display):
    save, rrd, xwd = tmp_path / "sessions", tmp_path / "play.rrd", tmp_path / "window.xwd"
    env = {**os.environ, "DISPLAY": display, "SDL_VIDEODRIVER": "x11"}
    env.pop("PYNPUT_BACKEND", None)  # pynput's real X backend, as a person's session has
    # Scene seed 0: with the osc_held arms the key bot, whose strokes reach the arm through X, loses seed
    # 1's handover at this window (it wins it with osc) and wins seeds 0 and 2.
    flags = ["--env", "handover", "--robot", "scripted", "--role", "1", "--seed", "0", "--fps", "5"]
    flags += ["--save", str(save), "--rrd", str(rrd), "--screenshot_dir", str(tmp_path)]
    done = subprocess.run(
        [sys.executable, str(SCRIPT), str(xwd), "1", "--", *flags],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "1 episodes kept, 1 won" in done.stdout and f"saved 1 episodes to {save}" in done.stdout
    assert rrd.read_bytes()[:4] == b"RRF2"

    (record,) = load_metadata(save).episodes
    assert (record.strategy, record.role, record.success) == (2, 1, True)
    frames = LeRobotDataset("cogail/handover_play", root=save).hf_dataset.with_format("numpy")[:]
    states, actions = frames[OBS_STATE], frames[ACTION]
    # xdotool's strokes reached the arm through pynput as robosuite maps them: whole steps, then Space.
    assert set(np.unique(actions[:, :3])) == {-1.0, 0.0, 1.0} and (actions[:, :3] != 0).sum() > 20
    assert actions[0, 6] == -1 and actions[-1, 6] == 1
    assert states[-1, GRASP] == 1 and states[-1, AGENT_DIM + GRASP] == 0  # the person holds the hammer

    # The X server's picture of the window: the camera's scene above the panel.
    image = read_xwd(xwd)
    assert image.shape[:2] == (BOARD_SIZE[1] + PANEL_PX, BOARD_SIZE[0])
    scene = image[: BOARD_SIZE[1]]
    assert len(np.unique(scene.reshape(-1, 3), axis=0)) > 1000  # a rendered scene, not a blank board
    assert len(list(tmp_path.glob("cogail_*.png"))) == 1  # F12's own screenshot
