"""The real window: `cogail record` on an X server (Xvfb), played with key strokes sent by xdotool."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cogail_lerobot.data.writer import load_metadata, load_split
from cogail_lerobot.envs.fetch_quest.render import BACKGROUND_COLOR, HUMAN_COLOR, ROBOT_COLOR, WALL_COLOR

from .xvfb import NEEDS_X_TOOLS, read_xwd

SCRIPT = Path(__file__).with_name("xvfb_session.py")
pytestmark = [pytest.mark.slow, NEEDS_X_TOOLS]


def test_two_people_at_the_real_window_record_a_dataset_that_trains(tmp_path, display):
    root, xwd = tmp_path / "recorded", tmp_path / "window.xwd"
    env = {**os.environ, "DISPLAY": display, "SDL_VIDEODRIVER": "x11"}
    flags = ["fetch_quest", "--root", str(root), "--fps", "5", "--heldout_every", "2"]
    flags += ["--screenshot_dir", str(tmp_path)]
    command = [sys.executable, str(SCRIPT), "record", str(xwd), "0,1,2,3,0,1,2,3", "--", *flags]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "saved 8 episodes" in done.stdout

    records = load_metadata(root).episodes
    assert [r.strategy for r in records] == [0, 1, 2, 3, 0, 1, 2, 3]
    assert [r.role for r in records] == [0, 1, 0, 1, 0, 1, 0, 1]
    assert all(r.success for r in records)
    assert load_split(root) == {"train": [0, 1, 2, 3], "heldout": [4, 5, 6, 7]}

    # The X server's picture of the window shows the level, both agents and the panel.
    image = read_xwd(xwd)
    assert image.shape[:2] == (622, 500)
    colours = {tuple(c) for c in np.unique(image.reshape(-1, 3), axis=0)}
    assert {BACKGROUND_COLOR, WALL_COLOR, HUMAN_COLOR, ROBOT_COLOR} <= colours
    assert len(list(tmp_path.glob("cogail_*.png"))) == 1  # F12's own screenshot

    run = tmp_path / "run"
    train = ["policy=cogail_alpha1", "env=fetch_quest", "budget=tiny", f"dataset.root={root}"]
    train += ["dataset.repo_id=cogail/fetch_quest_recorded", f"output_dir={run}", "total_env_steps=400"]
    trained = subprocess.run(
        [sys.executable, "-m", "cogail_lerobot.cli", "train", *train], env=env, timeout=600
    )
    assert trained.returncode == 0
    assert (run / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
