"""Run `cogail record` (or `cogail play`) in a real X window and play it with xdotool key strokes.

Started by the slow window test with DISPLAY set to an Xvfb server: the command runs here in the main
thread as a person would start it, while a second thread watches its session and types, for every tick,
the keys ``KeyBot`` would hold (closed loop, so a late key stroke is corrected on the next tick). Each
episode's review is answered with Return. Once a game is under way it also saves the whole X window with
``xwd`` to ``--xwd FILE`` and presses F12 for the command's own screenshot.

    python tests/humans/xvfb_session.py record|play XWD_FILE STRATEGIES -- COMMAND FLAGS...

STRATEGIES ("0,1,2,3") are the episodes to play, in order; then Esc ends the session.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from keybot import DIRECTIONS, KeyBot  # noqa: E402
from xvfb import capture_window, session_updates  # noqa: E402

from cogail_lerobot.humans import commands, session  # noqa: E402

X_KEYS = ({"up": "w", "left": "a", "down": "s", "right": "d"}, {d: d.capitalize() for d in DIRECTIONS})
SHOT_STEP = int(os.environ.get("XVFB_SHOT_STEP", "10"))
"""The step of the first episode at which the window is captured."""
live: list[session.Session] = []


class Watched(session.Session):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        live.append(self)


def xdotool(*args: str) -> None:
    subprocess.run(["xdotool", *args], check=True)


def window_id(title: str) -> str:
    """The X id of the top-level window whose title starts with ``title`` (no window manager runs, so
    xwininfo's tree is read rather than xdotool's search, which relies on one)."""
    for _ in range(600):  # the command imports torch and LeRobot before it opens its window
        tree = subprocess.run(["xwininfo", "-root", "-children"], capture_output=True, text=True).stdout
        for line in tree.splitlines():
            if f'"{title}' in line:
                return line.split()[0]
        time.sleep(0.1)
    raise RuntimeError(f"no window named {title!r}... appeared")


def type_keys(players: int, strategies: list[int], xwd: Path) -> None:
    wid = window_id("cogail ")
    xdotool("windowfocus", "--sync", wid)
    held: set[str] = set()
    bot, shot = None, False
    for current, steps in session_updates(live):
        if current.phase == "choose":
            if not strategies:
                xdotool("key", "Escape")
                return
            strategy = strategies.pop(0)
            bot = KeyBot(strategy)
            xdotool("key", str(strategy))
        elif current.phase == "review":
            if held:
                xdotool("keyup", *sorted(held))
                held = set()
            xdotool("key", "Return")
        else:
            moves = bot.keys(current.state)
            want = {X_KEYS[a][d] for a in range(players) for d in moves[a]}
            if held - want:
                xdotool("keyup", *sorted(held - want))
            if want - held:
                xdotool("keydown", *sorted(want - held))
            held = want
            if not shot and steps >= SHOT_STEP:
                shot = True
                capture_window(wid, xwd)


def main() -> int:
    kind, xwd, rest = sys.argv[1], Path(sys.argv[2]), sys.argv[5:]
    strategies = [int(s) for s in sys.argv[3].split(",")]
    session.Session = Watched
    run = commands.record if kind == "record" else commands.play
    typist = threading.Thread(
        target=type_keys, args=(2 if kind == "record" else 1, strategies, xwd), daemon=True
    )
    typist.start()
    code = run(rest)
    typist.join(timeout=5)
    return code


if __name__ == "__main__":
    sys.exit(main())
