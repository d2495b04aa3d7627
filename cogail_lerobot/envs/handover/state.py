"""Per-frame state and action layout of the handover, from the human's and the robot's point of view.

Every column belongs to one agent and is expressed in that agent's own frame: the base of its arm, x
pointing at the partner, y to its left, z up. The two bases face each other, so a scene and its mirror
image across the roles (see ``task.py``) give the same state with the human and robot blocks swapped:
``human_handle_dx`` means "the handle is this far in front of my hand" whoever gives.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cogail_lerobot.envs.handover.task import HandoverTask

ARM_ACTION_DIM = 7
"""Action entries per arm (see ``ARM_ACTIONS``)."""
HISTORY = 10
"""Frames of state history a policy reads (K), as in the 2D task."""

AGENT_COLUMNS = [
    "hand_x",
    "hand_y",
    "hand_z",
    "hand_rx",
    "hand_ry",
    "hand_rz",
    "handle_dx",
    "handle_dy",
    "handle_dz",
    "handle_axis_x",
    "handle_axis_y",
    "handle_axis_z",
    "gripper_opening",
    "grasp",
]
"""One agent's columns, all in its own frame (m, rad):

- ``hand_x/y/z``: its hand (the grip point between the fingertips) relative to its arm's base.
- ``hand_rx/ry/rz``: its hand's orientation as a rotation vector from the home pose, gripper pointing
  down with the fingers closing across the reach.
- ``handle_dx/dy/dz``: the centre of the hammer's handle relative to its hand.
- ``handle_axis_x/y/z``: unit vector along the handle, from the free end toward the head.
- ``gripper_opening``: distance between its fingers (0 closed, 0.08 fully open).
- ``grasp``: 1 while both of its finger pads touch the handle, else 0.
"""
AGENT_DIM = len(AGENT_COLUMNS)
STATE_NAMES = [f"{agent}_{column}" for agent in ("human", "robot") for column in AGENT_COLUMNS]
"""Per-frame state: the human's 14 columns, then the robot's (see ``AGENT_COLUMNS``)."""
STATE_DIM = len(STATE_NAMES)

ARM_ACTIONS = ["dx", "dy", "dz", "drx", "dry", "drz", "gripper"]
"""Per arm, robosuite's OSC_POSE deltas in the world frame (1 = 0.05 m or 0.5 rad, clipped to [-1, 1])
and the gripper (+1 closes, -1 opens)."""
ACTION_NAMES = [f"{agent}_{name}" for agent in ("human", "robot") for name in ARM_ACTIONS]
"""Joint 14-D action: the human's arm (arm 0) first, then the robot's (arm 1)."""
ACTION_DIM = len(ACTION_NAMES)

HOME_ORIENTATION = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Hand orientation (columns: the grip site's axes) of the home pose in the arm's own frame."""


def frame_state(task: HandoverTask) -> np.ndarray:
    """(28,) float32 state of the task's current frame (see ``STATE_NAMES``)."""
    data = task.sim.data
    sites = task.eef_site_ids
    base_pos, base_rot = arm_frames(task)
    to_local = base_rot.transpose(0, 2, 1)
    hand_world = data.site_xpos[sites]
    hand_rot = to_local @ data.site_xmat[sites].reshape(2, 3, 3) @ HOME_ORIENTATION.T
    handle = data.geom_xpos[task.hammer_handle_geom_id]
    axis = data.geom_xmat[task.hammer_handle_geom_id].reshape(3, 3)[:, 2]
    fingers = data.qpos[task.finger_qpos_ids]
    out = np.empty((2, AGENT_DIM), dtype=np.float64)
    out[:, 0:3] = np.einsum("aij,aj->ai", to_local, hand_world - base_pos)
    out[:, 3:6] = rotation_vectors(hand_rot)
    out[:, 6:9] = np.einsum("aij,aj->ai", to_local, handle - hand_world)
    out[:, 9:12] = to_local @ axis
    out[:, 12] = fingers[:, 0] - fingers[:, 1]
    out[:, 13] = task.grasps()[:, 0]
    return out.reshape(STATE_DIM).astype(np.float32)


def arm_frames(task: HandoverTask) -> tuple[np.ndarray, np.ndarray]:
    """(2, 3) base positions and (2, 3, 3) base rotations (columns: the arm's x, y, z in the world)."""
    return (
        np.stack([robot.base_pos for robot in task.robots]),
        np.stack([robot.base_ori for robot in task.robots]),
    )


def rotation_vectors(matrices: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors of (..., 3, 3) rotation matrices (angles in [0, pi]).

    The quaternion's magnitudes come from the diagonal and its signs from the skew part, which stays
    well conditioned for every angle short of an exact half turn."""
    m = np.asarray(matrices)
    d0, d1, d2 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    w = 0.5 * np.sqrt(np.maximum(0.0, 1.0 + d0 + d1 + d2))
    v = 0.5 * np.sqrt(
        np.maximum(0.0, np.stack([1.0 + d0 - d1 - d2, 1.0 - d0 + d1 - d2, 1.0 - d0 - d1 + d2], -1))
    )
    skew = np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1
    )
    v = np.copysign(v, skew)
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = 2.0 * np.arctan2(norm, w[..., None]) / np.maximum(norm, 1e-12)
    return v * np.where(norm > 1e-12, scale, 2.0)


def mirror_states(states: np.ndarray) -> np.ndarray:
    """States (..., 28) of the mirrored scene: the human's and the robot's columns swapped."""
    states = np.asarray(states)
    return np.concatenate([states[..., AGENT_DIM:], states[..., :AGENT_DIM]], axis=-1)


def mirror_actions(actions: np.ndarray) -> np.ndarray:
    """Joint actions (..., 14) of the mirrored scene: arms swapped and the world-frame deltas turned by
    180 degrees about the vertical axis, which maps each arm's base onto the other's."""
    actions = np.asarray(actions)
    flip = np.array([-1.0, -1.0, 1.0, -1.0, -1.0, 1.0, 1.0], dtype=actions.dtype)
    per_arm = actions.reshape(*actions.shape[:-1], 2, ARM_ACTION_DIM)[..., ::-1, :] * flip
    return per_arm.reshape(actions.shape)
