"""The handover's human arm at the keyboard: robosuite's own ``Keyboard`` device, read as arm 0's action.

robosuite's device keeps the pressed keys as an end-effector target and a gripper toggle, and its
``input2action`` turns them into OSC_POSE deltas in [-1, 1] and the gripper command (+1 closed, -1 open),
which is the handover's action of one arm (``envs/handover/state.py``'s ``ARM_ACTIONS``). The arms take
world-frame deltas, so the keys move the hand in the world as the window's front camera shows it: the up
and down arrows away from and toward the viewer, left and right to the viewer's left and right, ";" and
"." up and down; e/r, y/h and o/p turn it (roll, pitch, yaw) and Space opens or closes the gripper. A key
press moves the hand by one full step (5 cm); a held key repeats at the keyboard's rate.

The device reads the keys through pynput, which listens to the X server itself, not to the window's
events; the session's own keys (Enter, Backspace, Esc, the digits) mean nothing to it, and robosuite's
reset key, q, is the session's restart.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from cogail_lerobot.envs.handover.state import ARM_ACTION_DIM
from cogail_lerobot.humans.controls import ControlsError

if TYPE_CHECKING:
    from robosuite.devices import Keyboard

    from cogail_lerobot.envs.handover.task import HandoverTask
    from cogail_lerobot.humans.window import pygame

KEY_HELP = "arrows: move in the floor's plane, ; and .: up and down, e/r y/h o/p: turn, Space: open or close"
"""What the arm's keys do, for the command's help."""
SHORT_KEY_HELP = "arrows ; . e r y h o p Space: your arm"
"""The same, short enough for the panel."""
OPEN = -1.0
"""robosuite's gripper command of an open hand."""


def robosuite_keyboard() -> type[Keyboard]:
    """robosuite's ``Keyboard`` class; ``ControlsError`` saying how to fix it when pynput cannot run."""
    try:
        # robosuite's devices package reports on stdout that the SpaceMouse's library is missing.
        with contextlib.redirect_stdout(io.StringIO()):
            from robosuite.devices.keyboard import Keyboard
    except ModuleNotFoundError as error:
        if error.name is None or not error.name.startswith("pynput"):
            raise
        raise ControlsError(
            "The handover's keyboard is robosuite's, which reads keys through pynput, and pynput is not "
            "installed: pip install 'lerobot_policy_cogail[play]' (or pip install pynput)."
        ) from None
    except ImportError as error:
        reason = str(error).strip().splitlines()[0]
        raise ControlsError(
            f"robosuite's keyboard reads keys through pynput, which cannot reach an X server ({reason}). "
            "Play on an X desktop (DISPLAY set; under Wayland, in an XWayland session) or under a virtual "
            "display (`xvfb-run cogail play ...`)."
        ) from None
    return Keyboard


class ArmKeyboard:
    """robosuite's keyboard driving the human's arm (arm 0) of one handover task, as ``Controls``."""

    def __init__(self, pos_sensitivity: float = 1.0, rot_sensitivity: float = 1.0):
        self.device_class = robosuite_keyboard()  # refused now, before any window opens
        self.pos_sensitivity, self.rot_sensitivity = pos_sensitivity, rot_sensitivity
        self.device: Keyboard | None = None

    def attach(self, task: HandoverTask) -> None:
        """Start listening to the keys for ``task``'s human arm."""
        self.close()
        with contextlib.redirect_stdout(io.StringIO()):  # robosuite prints its own key table
            self.device = self.device_class(
                env=task, pos_sensitivity=self.pos_sensitivity, rot_sensitivity=self.rot_sensitivity
            )
        # One robot for the device: its "=" (next robot) would hand the person the robot's arm.
        self.device.num_robots = 1
        self.device.start_control()

    def handle(self, events: Iterable[pygame.event.Event]) -> None:
        """Nothing to read from the window: pynput's thread hands the keys to the device."""

    def release_all(self) -> None:
        """Forget the keys pressed so far: the hand holds still and the gripper is open."""
        self._attached().start_control()

    def actions(self) -> np.ndarray:
        """(1, 7) the human arm's action: the deltas of the keys pressed since the last call, and the
        gripper."""
        device = self._attached()
        action = device.input2action()
        if action is None:  # robosuite's reset key: the session restarts on it, the device starts over
            device.start_control()
            move = np.zeros(ARM_ACTION_DIM, np.float32)
            move[-1] = OPEN
            return move[None]
        arm = device.active_arm
        return np.concatenate([action[f"{arm}_delta"], action[f"{arm}_gripper"]]).astype(np.float32)[None]

    def close(self) -> None:
        """Stop listening to the keys."""
        if self.device is not None:
            self.device.listener.stop()
            self.device = None

    def _attached(self) -> Keyboard:
        if self.device is None:
            raise RuntimeError("The arm keyboard listens to no task yet; call attach(task) first.")
        return self.device
