"""The robosuite handover in 3D: the table, both hands with their fingers, the hammer and the handover point.

The state holds each agent's columns in its own arm's frame (see ``envs/handover/state.py``); the world
poses drawn here are those columns taken through the two fixed arm bases of the task (robosuite's
"opposed" Pandas at y = -/+ ``BASE_Y``, ``BASE_Z`` up, facing each other). The table's side and the
handover point depend on the episode's role and strategy, which the state does not hold, so they come
from the labels.
Units are metres, z up, as in MuJoCo.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cogail_lerobot.envs.handover.state import AGENT_COLUMNS, AGENT_DIM, HOME_ORIENTATION

AGENTS = ("human", "robot")
"""Arm 0 is always the human's, arm 1 the robot's."""
_COLUMN = {name: i for i, name in enumerate(AGENT_COLUMNS)}

# robosuite's TwoArmHandover table: 0.8 x 0.3 m top at 0.8 m (its `table_true_size` and `table_offset`).
TABLE_HALF_SIZE = (0.4, 0.15, 0.025)
TABLE_TOP = 0.8
# Nominal hammer: the state gives the handle's centre and axis but not the drawn sizes (handle length
# 0.15-0.25 m, radius 0.015-0.02 m), so every hammer is drawn at the middle of those ranges. The roll
# about the handle is not in the state either; the boxes take the shortest turn from z onto the axis.
HANDLE_HALF_SIZE = (0.0175, 0.0175, 0.1)
HEAD_HALF_SIZE = (0.05, 0.02, 0.02)
"""The head lies across the handle at its head end (along +axis)."""
# Fingers close along the grip site's x (across the reach in the home pose) and reach 5 cm back up the
# gripper's pointing axis (the site's z) from the grip point between the fingertips.
FINGER_HALF_SIZE = (0.006, 0.01, 0.025)
BASE_HALF_WIDTH = 0.1
"""The arms' bases are drawn as pillars from the floor up to the base."""

AGENT_COLORS = ((66, 135, 245), (245, 130, 48))
GRASP_COLOR = (60, 200, 90)
"""Fingers of a hand that holds the handle."""
TABLE_COLOR = (150, 115, 80)
HANDLE_COLOR = (200, 170, 120)
HEAD_COLOR = (110, 110, 120)
POINT_COLOR = (230, 40, 60)


@cache
def arm_bases() -> tuple[np.ndarray, np.ndarray]:
    """(2, 3) base positions and (2, 3, 3) base rotations (columns: the arm's x, y, z in the world).

    Arm 0 stands at -y turned by +90 degrees about z (its x toward +y), arm 1 at +y turned by -90."""
    from cogail_lerobot.envs.handover.task import BASE_Y, BASE_Z

    positions = np.array([[0.0, -BASE_Y, BASE_Z], [0.0, BASE_Y, BASE_Z]])
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return positions, np.stack([turn, turn.T])


def rotation_matrices(vectors: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of (..., 3) rotation vectors (Rodrigues' formula)."""
    vectors = np.asarray(vectors, dtype=np.float64)
    angle = np.linalg.norm(vectors, axis=-1)[..., None, None]
    axis = vectors / np.maximum(angle[..., 0], 1e-12)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    skew = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1).reshape(*vectors.shape[:-1], 3, 3)
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * skew @ skew


def world_poses(states: np.ndarray) -> dict[str, np.ndarray]:
    """World-frame poses from (T, 28) states, each with an agent axis (0 human, 1 robot) after T.

    ``hand`` (T, 2, 3) and ``hand_rotation`` (T, 2, 3, 3) are the grip sites' positions and axes;
    ``handle`` (T, 2, 3) and ``axis`` (T, 2, 3) the handle's centre and direction as each agent sees it
    (both agents see the one hammer, so the two agree up to float32 rounding)."""
    per_agent = np.asarray(states, dtype=np.float64).reshape(len(states), 2, AGENT_DIM)
    positions, rotations = arm_bases()

    def to_world(local: np.ndarray) -> np.ndarray:
        return np.einsum("aij,taj->tai", rotations, local)

    hand_local = per_agent[..., _COLUMN["hand_x"] : _COLUMN["hand_z"] + 1]
    hand = positions + to_world(hand_local)
    turn = rotation_matrices(per_agent[..., _COLUMN["hand_rx"] : _COLUMN["hand_rz"] + 1])
    hand_rotation = rotations @ turn @ HOME_ORIENTATION
    handle = hand + to_world(per_agent[..., _COLUMN["handle_dx"] : _COLUMN["handle_dz"] + 1])
    axis = to_world(per_agent[..., _COLUMN["handle_axis_x"] : _COLUMN["handle_axis_z"] + 1])
    return {"hand": hand, "hand_rotation": hand_rotation, "handle": handle, "axis": axis}


def axis_rotations(axes: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations taking z onto each unit (T, 3) axis by the shortest turn."""
    axes = axes / np.maximum(np.linalg.norm(axes, axis=-1, keepdims=True), 1e-12)
    cross = np.cross(np.array([0.0, 0.0, 1.0]), axes)
    sin = np.linalg.norm(cross, axis=-1, keepdims=True)
    angle = np.arctan2(sin, axes[:, 2:3])
    # Straight down has no unique shortest turn: any half turn about a horizontal axis will do.
    fallback = np.where(axes[:, 2:3] < 0, np.array([np.pi, 0.0, 0.0]), 0.0)
    vectors = np.where(sin > 1e-9, cross / np.maximum(sin, 1e-12) * angle, fallback)
    return rotation_matrices(vectors)


def table_centre(role: int) -> np.ndarray:
    """World centre of the table's top slab: on the giver's side (role 0: the human, at -y, gives)."""
    from cogail_lerobot.envs.handover.task import TABLE_CENTRE_Y, check_role

    side = 1.0 if check_role(role) == 1 else -1.0
    return np.array([0.0, side * TABLE_CENTRE_Y, TABLE_TOP - TABLE_HALF_SIZE[2]])


def handover_point(strategy: int, role: int) -> np.ndarray:
    """World position of the strategy's nominal handover point for the giver of ``role``.

    The scripts put the receiver's grasp point at the strategy's height, ``side`` to the giver's left,
    midway between the bases; the per-episode jitter of that point is not in the dataset."""
    from cogail_lerobot.envs.handover.task import BASE_Y, check_role
    from cogail_lerobot.experts.handover import NUM_STRATEGIES, STRATEGIES

    if not 0 <= strategy < NUM_STRATEGIES:
        raise ValueError(f"Handover strategy {strategy} is not one of 0-{NUM_STRATEGIES - 1}.")
    plan = STRATEGIES[strategy]
    positions, rotations = arm_bases()
    giver = check_role(role)
    return positions[giver] + rotations[giver] @ np.array(
        [BASE_Y, plan.side, plan.height - positions[giver, 2]]
    )


class HandoverScene:
    """The two-arm handover on a ``Spatial3DView``."""

    def log_static(self, rec: rr.RecordingStream, path: str) -> None:
        positions, _ = arm_bases()
        for arm, (agent, color) in enumerate(zip(AGENTS, AGENT_COLORS, strict=True)):
            rec.log(
                f"{path}/bases/{agent}",
                rr.Boxes3D(
                    centers=[positions[arm] * [1.0, 1.0, 0.5]],
                    half_sizes=[[BASE_HALF_WIDTH, BASE_HALF_WIDTH, positions[arm, 2] / 2]],
                    colors=color,
                    labels=f"{agent}'s arm base",
                ),
                static=True,
            )
            rec.log(f"{path}/hands/{agent}", rr.Points3D.from_fields(radii=0.01, colors=color), static=True)
        rec.log(
            f"{path}/hammer/handle",
            rr.Boxes3D(half_sizes=[HANDLE_HALF_SIZE], colors=HANDLE_COLOR, fill_mode="solid"),
            static=True,
        )
        rec.log(
            f"{path}/hammer/head",
            rr.Boxes3D(
                centers=[[0.0, 0.0, HANDLE_HALF_SIZE[2] + HEAD_HALF_SIZE[1]]],
                half_sizes=[HEAD_HALF_SIZE],
                colors=HEAD_COLOR,
                fill_mode="solid",
            ),
            static=True,
        )

    def log_labels(self, rec: rr.RecordingStream, path: str, strategy: int | None, role: int) -> None:
        """The table on the giver's side and the strategy's handover point (none without a strategy
        label), once per episode."""
        rec.log(
            f"{path}/table",
            rr.Boxes3D(
                centers=[table_centre(role)],
                half_sizes=[TABLE_HALF_SIZE],
                colors=TABLE_COLOR,
                fill_mode="solid",
            ),
            static=True,
        )
        if strategy is None:
            return
        from cogail_lerobot.experts.handover import STRATEGY_NAMES

        rec.log(
            f"{path}/handover_point",
            rr.Points3D(
                [handover_point(strategy, role)],
                radii=0.015,
                colors=POINT_COLOR,
                labels=f"handover point ({STRATEGY_NAMES[strategy]})",
            ),
            static=True,
        )

    def log_frames(
        self, rec: rr.RecordingStream, path: str, times: list[rr.TimeColumn], states: np.ndarray
    ) -> None:
        poses = world_poses(states)
        per_agent = np.asarray(states, dtype=np.float64).reshape(len(states), 2, AGENT_DIM)
        opening = per_agent[..., _COLUMN["gripper_opening"]]
        grasp = per_agent[..., _COLUMN["grasp"]] > 0.5
        for arm, (agent, color) in enumerate(zip(AGENTS, AGENT_COLORS, strict=True)):
            hand = f"{path}/hands/{agent}"
            rec.send_columns(
                hand,
                indexes=times,
                columns=rr.Transform3D.columns(
                    translation=poses["hand"][:, arm], mat3x3=poses["hand_rotation"][:, arm]
                ),
            )
            labels = [
                f"{agent} (open {o:.3f} m{', grasps' if g else ''})"
                for o, g in zip(opening[:, arm], grasp[:, arm], strict=True)
            ]
            rec.send_columns(
                hand,
                indexes=times,
                columns=rr.Points3D.columns(positions=np.zeros((len(states), 3)), labels=labels),
            )
            # Two fingers per frame, either side of the grip point along the site's x.
            half = opening[:, arm] / 2 + FINGER_HALF_SIZE[0]
            centers = np.zeros((len(states), 2, 3))
            centers[:, 0, 0], centers[:, 1, 0] = -half, half
            centers[:, :, 2] = -FINGER_HALF_SIZE[2]
            colors = np.where(grasp[:, arm, None], GRASP_COLOR, color).astype(np.uint8)
            rec.send_columns(
                f"{hand}/fingers",
                indexes=times,
                columns=rr.Boxes3D.columns(
                    centers=centers.reshape(-1, 3),
                    half_sizes=np.broadcast_to(FINGER_HALF_SIZE, (2 * len(states), 3)),
                    colors=np.repeat(colors, 2, axis=0),
                ).partition(lengths=np.full(len(states), 2)),
            )
        # Both agents see the same hammer; the human's view of it is drawn.
        rec.send_columns(
            f"{path}/hammer",
            indexes=times,
            columns=rr.Transform3D.columns(
                translation=poses["handle"][:, 0], mat3x3=axis_rotations(poses["axis"][:, 0])
            ),
        )

    def view(self, path: str, name: str) -> rrb.View:
        return rrb.Spatial3DView(origin=path, name=name, background=(25, 25, 35))
