"""The real window of `cogail play --env handover` on an X server (Xvfb): the arm driven by xdotool's key
strokes through robosuite's keyboard (pynput listening to the X server), beside the scripted robot."""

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
from cogail_lerobot.envs.handover.state import AGENT_COLUMNS
from cogail_lerobot.humans.handover_session import BOARD_SIZE
from cogail_lerobot.humans.window import PANEL_PX

from .xvfb import NEEDS_X_TOOLS, read_xwd

SCRIPT = Path(__file__).with_name("xvfb_handover_session.py")
pytestmark = [pytest.mark.slow, NEEDS_X_TOOLS]
HAND_Y, HAND_Z = AGENT_COLUMNS.index("hand_y"), AGENT_COLUMNS.index("hand_z")
OPENING = AGENT_COLUMNS.index("gripper_opening")


def test_a_person_at_the_real_window_drives_the_human_arm_beside_the_scripted_robot(tmp_path, display):
    save, rrd, xwd = tmp_path / "sessions", tmp_path / "play.rrd", tmp_path / "window.xwd"
    env = {**os.environ, "DISPLAY": display, "SDL_VIDEODRIVER": "x11"}
    env.pop("PYNPUT_BACKEND", None)  # pynput's real X backend, as a person's session has
    flags = ["--env", "handover", "--robot", "scripted", "--role", "0", "--seed", "1", "--fps", "5"]
    flags += ["--max_steps", "30", "--save", str(save), "--rrd", str(rrd), "--screenshot_dir", str(tmp_path)]
    done = subprocess.run(
        [sys.executable, str(SCRIPT), str(xwd), "2", "--", *flags],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "2 episodes kept" in done.stdout and f"saved 2 episodes to {save}" in done.stdout
    assert rrd.read_bytes()[:4] == b"RRF2"

    records = load_metadata(save).episodes
    assert [(r.strategy, r.role, r.length) for r in records] == [(2, 0, 30), (2, 0, 30)]
    frames = LeRobotDataset("cogail/handover_play", root=save).hf_dataset.with_format("numpy")[:]
    for episode in (0, 1):
        rows = np.flatnonzero(frames["episode_index"] == episode)
        states, actions = frames[OBS_STATE][rows], frames[ACTION][rows]
        # Each stroke reached the arm as robosuite maps it: Up is world -x, ";" up, Space closes.
        assert (actions[:, 0] == -1).sum() == 4 and (actions[:, 2] == 1).sum() == 3
        assert actions[0, 6] == -1 and actions[-1, 6] == 1
        assert states[-1, HAND_Y] - states[0, HAND_Y] > 0.04
        assert states[-1, HAND_Z] - states[0, HAND_Z] > 0.025
        assert states[-1, OPENING] < states[0, OPENING] - 0.03

    # The X server's picture of the window: the camera's scene above the panel.
    image = read_xwd(xwd)
    assert image.shape[:2] == (BOARD_SIZE[1] + PANEL_PX, BOARD_SIZE[0])
    scene = image[: BOARD_SIZE[1]]
    assert len(np.unique(scene.reshape(-1, 3), axis=0)) > 1000  # a rendered scene, not a blank board
    assert len(list(tmp_path.glob("cogail_*.png"))) == 1  # F12's own screenshot
