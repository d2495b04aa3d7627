"""The real window: `cogail record` on an X server (Xvfb), played with key strokes sent by xdotool."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cogail_lerobot.data.writer import load_metadata, load_split
from cogail_lerobot.envs.fetch_quest.render import BACKGROUND_COLOR, HUMAN_COLOR, ROBOT_COLOR, WALL_COLOR

TOOLS = ("Xvfb", "xdotool", "xwd", "xwininfo")
SCRIPT = Path(__file__).with_name("xvfb_session.py")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        any(shutil.which(t) is None for t in TOOLS),
        reason="needs Xvfb, xdotool, xwd and xwininfo (apt-get install xvfb xdotool x11-apps)",
    ),
]


@pytest.fixture
def display():
    number = next(n for n in range(90, 140) if not Path(f"/tmp/.X{n}-lock").exists())
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "800x700x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{number}").exists():
            break
        server.poll()
        assert server.returncode is None, "Xvfb did not start"
        subprocess.run(["sleep", "0.05"])
    yield f":{number}"
    server.terminate()
    server.wait(timeout=10)


def read_xwd(path: Path) -> np.ndarray:
    """(H, W, 3) RGB pixels of a 24/32-bit ZPixmap xwd dump (the X server's own picture of the window)."""
    data = path.read_bytes()
    header = np.frombuffer(data[:100], dtype=">u4")
    header_size, width, height = int(header[0]), int(header[4]), int(header[5])
    bits_per_pixel, bytes_per_line, colours = int(header[11]), int(header[12]), int(header[19])
    assert bits_per_pixel == 32, f"expected 32-bit pixels, got {bits_per_pixel}"
    start = header_size + 12 * colours
    rows = np.frombuffer(data[start : start + bytes_per_line * height], np.uint8).reshape(
        height, bytes_per_line
    )
    pixels = rows[:, : 4 * width].reshape(height, width, 4)
    little = int(header[7]) == 0  # byte order LSBFirst: B, G, R, pad in memory
    return pixels[..., [2, 1, 0]] if little else pixels[..., [1, 2, 3]]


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
