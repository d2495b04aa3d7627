"""Run `cogail play --env handover` in a real X window and drive the human arm with xdotool key strokes.

Started by the slow handover window test with DISPLAY set to an Xvfb server: the command runs here in
the main thread as a person would start it, while a second thread watches its session and types, for
every step, the strokes ``HandoverKeyBot`` makes (closed loop: the receiver's keys, so the robot should
give, ``--role 1``). Every episode starts with strategy ``STRATEGY``'s digit and each review is answered
with Return; after ``EPISODES`` episodes Esc ends the session. At step ``XVFB_SHOT_STEP`` of the first
episode the whole X window is saved with ``xwd`` to XWD_FILE and F12 takes the command's own screenshot.

    python tests/humans/xvfb_handover_session.py XWD_FILE EPISODES -- COMMAND FLAGS...
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from handover_keybot import HandoverKeyBot  # noqa: E402
from xvfb import capture_window, session_updates  # noqa: E402
from xvfb_session import window_id, xdotool  # noqa: E402

from cogail_lerobot.humans import commands, handover_session  # noqa: E402

STRATEGY = 2
X_KEYS = {"right": "Right", "left": "Left", "up": "Up", "down": "Down", ";": "semicolon", ".": "period"}
"""X's names of the key bot's keys ("space" is X's name too)."""
SHOT_STEP = int(os.environ.get("XVFB_SHOT_STEP", "80"))
live: list[handover_session.HandoverSession] = []


class Watched(handover_session.HandoverSession):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        live.append(self)


def type_keys(episodes: int, xwd: Path) -> None:
    wid = window_id("cogail ")
    xdotool("windowfocus", "--sync", wid)
    shot, played, bot = False, 0, None
    for current, steps in session_updates(live):
        if current.phase == "choose":
            if played == episodes:
                xdotool("key", "Escape")
                return
            played, bot = played + 1, HandoverKeyBot()
            xdotool("key", str(STRATEGY))
        elif current.phase == "review":
            xdotool("key", "Return")
        else:
            strokes = [X_KEYS.get(k, k) for k in bot.keys(current.state)]
            if strokes:
                xdotool("key", *strokes)
            if not shot and steps >= SHOT_STEP:
                shot = True
                capture_window(wid, xwd)


def main() -> int:
    xwd, episodes, rest = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[4:]
    handover_session.HandoverSession = Watched
    typist = threading.Thread(target=type_keys, args=(episodes, xwd), daemon=True)
    typist.start()
    code = commands.play(rest)
    typist.join(timeout=5)
    return code


if __name__ == "__main__":
    sys.exit(main())
