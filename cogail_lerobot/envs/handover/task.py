"""robosuite's TwoArmHandover with swappable roles, seeded scenes and the episode outcome of Co-GAIL's task.

Arm 0 (robosuite's ``robot0``, at y = -0.81) is always the human's, arm 1 (y = +0.81) the robot's. The
role says who gives: the table and the hammer sit on the giver's side, and success and reward are
checked on the receiver. The two roles are one scene rotated by 180 degrees about the vertical axis,
and every draw of a scene (joint noise, hammer size and pose) is made in the giver's and receiver's own
frames, so one seed gives mirror images of one scene in the two roles.
"""

from __future__ import annotations

from collections import OrderedDict

import mujoco
import numpy as np
from robosuite.environments.manipulation.two_arm_handover import TwoArmHandover
from robosuite.models.arenas import TableArena
from robosuite.models.objects import HammerObject
from robosuite.models.tasks import ManipulationTask
from robosuite.robots import FixedBaseRobot
from robosuite.utils import transform_utils

from cogail_lerobot.envs.handover import DEFAULT_CONTROLLER, FPS
from cogail_lerobot.envs.handover.controller import check_controller, controller_config
from cogail_lerobot.envs.handover.hammer import swap_hammer
from cogail_lerobot.envs.handover.state import ARM_ACTION_DIM

HUMAN_GIVES, ROBOT_GIVES = 0, 1
ROLES = (HUMAN_GIVES, ROBOT_GIVES)
"""role 0: the human (arm 0) gives and the robot (arm 1) receives; role 1: the other way round."""
HUMAN_ARM, ROBOT_ARM = 0, 1
HOLD_STEPS = 10
"""Steps the handed-over state must last to count as success (the original's "hands apart" condition)."""
LIFT_HEIGHT = 0.1
"""The hammer counts as lifted when its lowest point is this far above the table (robosuite's threshold)."""
FALLEN_DEPTH = 0.05
"""The hammer has fallen off the table when its lowest point is this far below the table top."""

TABLE_CENTRE_Y = 0.45
"""The table's centre is this far from the middle of the scene, toward the giver."""
BASE_Y = 0.81
"""The arms' bases stand this far from the middle, facing each other (robosuite's "opposed" layout)."""
BASE_Z = 0.912
"""Height of the arms' bases (the top of robosuite's Panda mount), for drawing the scene without a sim."""
JOINT_NOISE = 0.02
"""Standard deviation (rad) of the initial joint angles around the Panda's home pose."""
HAMMER_SIZES = {"handle_length": (0.15, 0.25), "handle_radius": (0.015, 0.02)}
"""Ranges of the hammer's handle (m), drawn per scene. robosuite draws lengths from 0.1 m, too short
for two Panda hands side by side; density, friction and head size keep robosuite's ranges."""
HAMMER_DENSITY = (100.0, 250.0)
HAMMER_FRICTION = (3.0, 5.0)
HAMMER_HEAD_RATIO = (1.0, 1.2)
HAMMER_OFFSET = ((-0.1, 0.1), (-0.05, 0.05))
"""Hammer position on the table around its centre, (across, along the reach) in the giver's frame (m)."""
HAMMER_YAW = np.deg2rad(30.0)
"""The hammer lies along the giver's reach with its head toward the receiver, turned by at most this much.

Head first, the giver holds the light end and the receiver takes the handle next to the heavy head, near
the hammer's centre of mass. The other way round the hammer pivots in the receiver's fingers when the
giver lets go and its head catches the giver's opening fingers."""


def check_role(role: int) -> int:
    if isinstance(role, bool) or not isinstance(role, int | np.integer) or int(role) not in ROLES:
        raise ValueError(
            f"Unknown role {role!r}: use 0 (the human gives, the robot receives) or 1 (the robot gives)."
        )
    return int(role)


class _Hammer(HammerObject):
    """robosuite's hammer with every size given, so that a scene's hammer comes from its own seed."""

    def __init__(self, head_ratio: float, **sizes: float):
        self._head_ratio = head_ratio
        super().__init__(name="hammer", **sizes)

    def _get_geom_attrs(self) -> dict:
        # robosuite draws the head size from the global numpy generator right before building the geoms.
        self.head_halfsize = self.handle_radius * self._head_ratio
        return super()._get_geom_attrs()


class _Panda(FixedBaseRobot):
    """robosuite's fixed-base robot with its action size computed once per controller load.

    robosuite asks every robot's ``action_dim`` three times per physics substep (two asserts and the
    action split), and each time rebuilds the composite controller's action limits: a tenth of a step."""

    _action_dim: int | None = None

    def _load_controller(self) -> None:
        super()._load_controller()
        self._action_dim = None

    @property
    def action_dim(self) -> int:
        if self._action_dim is None:
            self._action_dim = super().action_dim
        return self._action_dim


class HandoverTask(TwoArmHandover):
    """Two Panda arms hand a hammer over; ``role`` (applied at the next reset) says who gives.

    Args:
        role: 0 = the human (arm 0) gives, 1 = the robot (arm 1) gives.
        rng: generator of the scenes (joint noise, hammer size and pose); the gym env passes its own.
        hold_steps: steps the handed-over state must last before the episode succeeds.
        hard_reset: rebuild the model at every reset (~0.6 s). Without it (the default) each reset
            draws its hammer all the same and swaps it into the compiled scene (``hammer.swap_hammer``,
            ~15 ms): the same model, scene and episode as a hard reset from the same generator state.
        controller: the arms' controller, ``"osc"`` (robosuite's OSC_POSE) or ``"osc_held"`` (its
            matrices held over each control step; see ``controller.py``).
    """

    def __init__(
        self,
        role: int = HUMAN_GIVES,
        rng: np.random.Generator | None = None,
        hold_steps: int = HOLD_STEPS,
        hard_reset: bool = False,
        controller: str = DEFAULT_CONTROLLER,
    ):
        if hold_steps < 1:
            raise ValueError(f"hold_steps must be at least 1, got {hold_steps}.")
        self.role = check_role(role)
        self.scene_rng = rng if rng is not None else np.random.default_rng()
        self.hold_steps = hold_steps
        self.controller = check_controller(controller)
        self._scene_role = self.role
        self._task_info_time = -1.0
        super().__init__(
            robots=["Panda", "Panda"],
            env_configuration="opposed",
            controller_configs=controller_config(controller),
            initialization_noise=None,
            prehensile=True,
            use_camera_obs=False,
            has_renderer=False,
            has_offscreen_renderer=False,
            control_freq=FPS,
            # Episodes end in the gym env (success, failure, TimeLimit); robosuite's cap stays out of reach.
            horizon=2**31 - 1,
            ignore_done=True,
            hard_reset=hard_reset,
        )

    @property
    def giver(self) -> int:
        """Arm index of the giver in the current episode."""
        return self._scene_role

    @property
    def receiver(self) -> int:
        return 1 - self._scene_role

    def _load_robots(self) -> None:
        for index, (name, config) in enumerate(zip(self.robot_names, self.robot_configs, strict=True)):
            self.robots[index] = _Panda(robot_type=name, idn=index, **config)
            self.robots[index].load_model()

    def _setup_observables(self) -> OrderedDict:
        # The gym env reads its state from the simulation (``state.frame_state``); robosuite's observables
        # would be sampled at every physics substep for nothing.
        return OrderedDict()

    def _load_model(self) -> None:
        # The robots' loader, then our own arena and hammer: TwoArmHandover's draws its hammer and
        # placements from numpy's global generator.
        super(TwoArmHandover, self)._load_model()
        for robot, sign in zip(self.robots, (1.0, -1.0), strict=True):
            rotation = np.array((0.0, 0.0, sign * np.pi / 2))
            xpos = robot.robot_model.base_xpos_offset["table"](self.table_full_size[0])
            xpos = transform_utils.euler2mat(rotation) @ np.array(xpos) + np.array((0.0, -sign * 0.25, 0.0))
            robot.robot_model.set_base_xpos(xpos)
            robot.robot_model.set_base_ori(rotation)
        arena = TableArena(
            table_full_size=self.table_true_size,
            table_friction=self.table_friction,
            table_offset=self.table_offset,
        )
        arena.set_origin([0, 0, 0])
        arena.set_camera(
            camera_name="agentview",
            pos=[0.8894354364730311, -3.481824231498976e-08, 1.7383813133506494],
            quat=[0.6530981063842773, 0.2710406184196472, 0.27104079723358154, 0.6530979871749878],
        )
        self.hammer = self._draw_hammer()
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=self.hammer,
        )

    def _draw_hammer(self) -> _Hammer:
        rng = self.scene_rng
        radius = rng.uniform(*HAMMER_SIZES["handle_radius"])
        return _Hammer(
            head_ratio=rng.uniform(*HAMMER_HEAD_RATIO),
            handle_radius=radius,
            handle_length=rng.uniform(*HAMMER_SIZES["handle_length"]),
            handle_density=rng.uniform(*HAMMER_DENSITY),
            handle_friction=rng.uniform(*HAMMER_FRICTION),
        )

    def reset(self) -> dict:
        if not self.hard_reset:
            # The hammer a hard reset would build, drawn at the same point of the generator's stream.
            self.hammer = self._draw_hammer()
            swap_hammer(self.sim.model._model, self.sim.data._data, self.hammer)
        return super().reset()

    def _setup_references(self) -> None:
        super()._setup_references()
        model = self.sim.model
        self.table_body_id = model.body_name2id("table")
        self.hammer_joint = self.hammer.joints[0]
        self.eef_site_ids = np.array([robot.eef_site_id["right"] for robot in self.robots])
        self.finger_qpos_ids = np.array(
            [robot._ref_gripper_joint_pos_indexes["right"] for robot in self.robots]
        )
        # One lookup table per contact side: which arm's pads a geom is, and which hammer part.
        self._pad_bits = np.zeros(model.ngeom, dtype=np.int64)
        for arm, robot in enumerate(self.robots):
            pads = robot.gripper["right"].important_geoms
            for side, group in enumerate(("left_fingerpad", "right_fingerpad")):
                for name in pads[group]:
                    self._pad_bits[model.geom_name2id(name)] |= 1 << (2 * arm + side)
        self._is_handle = np.zeros(model.ngeom, dtype=bool)
        self._is_hammer = np.zeros(model.ngeom, dtype=bool)
        self._is_handle[[model.geom_name2id(g) for g in self.hammer.handle_geoms]] = True
        self._is_hammer[[model.geom_name2id(g) for g in self.hammer.contact_geoms]] = True

    def _reset_internal(self) -> None:
        self._scene_role = self.role
        giver, receiver = self.giver, self.receiver
        # Draws in giver-then-receiver order, so the same seed mirrors the same scene across the roles.
        noise = self.scene_rng.normal(0.0, JOINT_NOISE, (2, ARM_ACTION_DIM))
        home = np.array(self.robots[0].robot_model.init_qpos)
        self.robots[giver].init_qpos = home + noise[0]
        self.robots[receiver].init_qpos = home + noise[1]
        super(TwoArmHandover, self)._reset_internal()
        side = 1.0 if giver == ROBOT_ARM else -1.0
        self.table_offset = [0.0, side * TABLE_CENTRE_Y, self.table_offset[2]]
        body_pos = self.sim.model.body_pos[self.table_body_id]
        body_pos[:2] = self.table_offset[:2]
        self._place_hammer(side)
        self.lifted = False
        self.hold = 0
        self._instabilities = _instability_count(self.sim.data._data)
        self._task_info_time = -1.0

    def _place_hammer(self, side: float) -> None:
        """The hammer flat on the table, head toward the receiver; ``side`` = -1 when arm 0 gives."""
        rng = self.scene_rng
        across, along = (rng.uniform(*r) for r in HAMMER_OFFSET)
        yaw = rng.uniform(-HAMMER_YAW, HAMMER_YAW)
        face_up = 1.0 if rng.random() < 0.5 else -1.0
        # Giver frame: x toward the receiver, y to the giver's left. World = giver frame turned by side * 90°.
        forward = np.array((0.0, -side))
        left = np.array((side, 0.0))
        xy = np.array(self.table_offset[:2]) + across * left + along * forward
        handle = np.cos(yaw) * forward + np.sin(yaw) * left
        z_axis = np.array((handle[0], handle[1], 0.0))
        y_axis = np.array((0.0, 0.0, face_up))
        rotation = np.column_stack((np.cross(y_axis, z_axis), y_axis, z_axis))
        quat_wxyz = transform_utils.convert_quat(transform_utils.mat2quat(rotation), to="wxyz")
        height = self.table_offset[2] + self.hammer.head_halfsize + 0.001
        self.sim.data.set_joint_qpos(self.hammer_joint, np.concatenate([xy, [height], quat_wxyz]))

    def grasps(self) -> np.ndarray:
        """(arm, part) bool: arm 0 / 1 holds the handle (part 0) / any part of the hammer (part 1).

        Holding = both finger pads touch, robosuite's definition; read from MuJoCo's contact array in
        one pass instead of robosuite's name-by-name search."""
        self._refresh_task_info()
        return self._grasps

    def hammer_height(self) -> float:
        """Height of the hammer's lowest point above the table top (robosuite's formula, NaN-free)."""
        self._refresh_task_info()
        return self._hammer_height

    def _refresh_task_info(self) -> None:
        data = self.sim.data._data
        if data.time == self._task_info_time:
            return
        self._task_info_time = data.time
        pairs = data.contact.geom
        pads = self._pad_bits[pairs]
        touches = np.zeros(2, dtype=np.int64)  # pad bits touching the handle / any hammer part
        if len(pairs):
            for part, table in enumerate((self._is_handle, self._is_hammer)):
                part_hit = table[pairs]
                touches[part] = np.bitwise_or.reduce(
                    np.concatenate([pads[part_hit[:, 1], 0], pads[part_hit[:, 0], 1], [0]])
                )
        both = np.array([0b11, 0b1100])[:, None]
        self._grasps = (touches[None, :] & both) == both
        self._hammer_height = self._compute_hammer_height()

    def _compute_hammer_height(self) -> float:
        handle_z = self.sim.data.geom_xpos[self.hammer_handle_geom_id][2]
        offset = (self.hammer.handle_length / 2 + 2 * self.hammer.head_halfsize) * np.sin(self._hammer_angle)
        return float(
            handle_z - self.hammer.top_offset[2] - offset - self.sim.data.site_xpos[self.table_top_id][2]
        )

    @property
    def _hammer_angle(self) -> float:
        # robosuite's arccos gets |cos| slightly above 1 for an upright hammer and returns NaN.
        mat = transform_utils.quat2mat(self._hammer_quat)
        return float(np.pi / 2 - np.arccos(np.clip(mat[2, 2], -1.0, 1.0)))

    def _get_task_info(self) -> tuple[bool, bool, float, float]:
        """(giver holds any part, receiver holds the handle, hammer height, table height): robosuite's
        arm 0 / arm 1 become the giver / the receiver, so its sparse and shaped rewards follow the role."""
        grasps = self.grasps()
        table = float(self.sim.data.site_xpos[self.table_top_id][2])
        return bool(grasps[self.giver, 1]), bool(grasps[self.receiver, 0]), self._hammer_height + table, table

    @property
    def _gripper_0_to_handle(self) -> np.ndarray:
        return self._gripper_to_handle(self.giver)

    @property
    def _gripper_1_to_handle(self) -> np.ndarray:
        return self._gripper_to_handle(self.receiver)

    def _gripper_to_handle(self, arm: int) -> np.ndarray:
        data = self.sim.data
        return data.geom_xpos[self.hammer_handle_geom_id] - data.site_xpos[self.eef_site_ids[arm]]

    def handed_over(self) -> bool:
        """The receiver holds the handle, the giver holds nothing, the hammer is lifted (this step)."""
        grasps = self.grasps()
        return bool(
            grasps[self.receiver, 0] and not grasps[self.giver, 1] and self._hammer_height > LIFT_HEIGHT
        )

    def _post_action(self, action: np.ndarray) -> tuple[float, bool, dict]:
        reward, done, info = super()._post_action(action)
        grasps = self.grasps()
        height = self._hammer_height
        self.lifted |= height > LIFT_HEIGHT
        self.hold = self.hold + 1 if self.handed_over() else 0
        data = self.sim.data._data
        # MuJoCo resets the whole simulation when a position, velocity or acceleration blows up, and
        # says so only in its warning counters.
        count = _instability_count(data)
        unstable = count != self._instabilities or not np.isfinite(data.qpos).all()
        self._instabilities = count
        fallen = height < -FALLEN_DEPTH
        dropped = fallen or (self.lifted and not grasps[:, 1].any() and height < LIFT_HEIGHT)
        info["is_success"] = self.hold >= self.hold_steps and not unstable
        info["failure"] = (
            "unstable" if unstable else "dropped" if dropped and not info["is_success"] else None
        )
        return reward, done, info


_INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


def _instability_count(data: mujoco.MjData) -> int:
    return sum(int(data.warning[w].number) for w in _INSTABILITY_WARNINGS)
