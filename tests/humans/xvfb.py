"""An Xvfb server for the slow window tests, and the X server's own picture of a window."""

from __future__ import annotations

import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

TOOLS = ("Xvfb", "xdotool", "xwd", "xwininfo")
NEEDS_X_TOOLS = pytest.mark.skipif(
    any(shutil.which(t) is None for t in TOOLS),
    reason="needs Xvfb, xdotool, xwd and xwininfo (apt-get install xvfb xdotool x11-apps)",
)


def xvfb_display() -> Iterator[str]:
    """Run an Xvfb server until the generator is closed; yields its DISPLAY."""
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


def session_updates(live: list) -> Iterator[tuple[object, int]]:
    """The newest session of ``live`` and the steps it has played, each time its phase, kept episodes or
    played steps change (polled: the session runs in another thread)."""
    seen = None
    while True:
        current = live[-1] if live else None
        tick = (
            None
            if current is None
            else (current.phase, len(current.kept), len(getattr(current, "_actions", [])))
        )
        if current is None or tick == seen:
            time.sleep(0.005)
            continue
        seen = tick
        yield current, tick[2]


def capture_window(wid: str, xwd: Path) -> None:
    """The X server's picture of window ``wid`` into ``xwd``, then the session's own screenshot (F12)."""
    subprocess.run(["xwd", "-id", wid, "-out", str(xwd)], check=True)
    subprocess.run(["xdotool", "key", "F12"], check=True)
