"""The arms' controllers: robosuite's OSC_POSE ("osc") and the same law with its matrices held ("osc_held").

robosuite's operational space controller recomputes the Jacobian, the mass matrix, its inverse, the
operational-space inertia Lambda and the nullspace projection at every physics substep, 25 per control
step, in Python; that is most of a handover step. ``HeldOperationalSpaceController`` computes them once
per control step, when the goal is set, and per substep recomputes only what the arm's motion changes
fast: the pose and velocity errors, the bias forces (gravity, Coriolis) and the nullspace pull. Gains,
limits, world-frame deltas, the "achieved"-pose goal and the gripper stay robosuite's. It plugs in the
robosuite way: the composite controller ``HELD_OSC`` (registered with robosuite) builds it for the arm
and robosuite's own part controllers for everything else.

A dataset records which controller made it (``envs.handover.dataset_controller``); training, replay
and the evaluations on a dataset take the dataset's (``TrainingEnv.for_dataset``). See
docs/handover_training.md.
"""

from __future__ import annotations

import copy
from functools import cache

import mujoco
import numpy as np
from robosuite.controllers import controller_factory, load_composite_controller_config
from robosuite.controllers.composite.composite_controller import (
    CompositeController,
    register_composite_controller,
)
from robosuite.controllers.parts.arm.osc import OperationalSpaceController
from robosuite.controllers.parts.controller import Controller
from robosuite.utils.control_utils import opspace_matrices, orientation_error

from cogail_lerobot.envs.handover import CONTROLLERS, DEFAULT_CONTROLLER

STOCK, HELD = CONTROLLERS
NULLSPACE_KP = 10.0
"""robosuite's nullspace gain toward the initial joints (``control_utils.nullspace_torques``' default)."""


def check_controller(name: str) -> str:
    if name not in CONTROLLERS:
        raise ValueError(
            f"Unknown handover controller {name!r}: use 'osc' (robosuite's OSC_POSE) or 'osc_held' (its "
            "matrices held over each control step, about twice as fast)."
        )
    return name


def controller_config(name: str = DEFAULT_CONTROLLER) -> dict:
    """The Panda's composite controller config for ``name``, with world-frame OSC_POSE deltas (robosuite's
    default frame is the arm's base, which differs between the two facing arms). A fresh copy per call."""
    config = copy.deepcopy(_world_frame_controller())
    if check_controller(name) == HELD:
        config["type"] = HeldOSCComposite.name
    return config


@cache
def _world_frame_controller() -> dict:
    config = load_composite_controller_config(robot="Panda")
    config["body_parts"]["right"]["input_ref_frame"] = "world"
    return config


class HeldOperationalSpaceController(OperationalSpaceController):
    """robosuite's OSC with J, Lambda and the nullspace projection computed once per control step.

    The first substep after ``set_goal`` runs on robosuite's full state update, as the stock controller's
    does; the others read the site's pose and velocity, the joints and the bias forces afresh and reuse
    the held matrices. Linear interpolation of the goal is not supported (the handover uses none).
    """

    def __init__(self, sim, ref_name, joint_indexes, actuator_range, **kwargs):
        if kwargs.get("interpolator_pos") is not None or kwargs.get("interpolator_ori") is not None:
            raise ValueError(
                "HeldOperationalSpaceController does not interpolate goals; set the arm's "
                "'interpolation' to null or use robosuite's OSC_POSE."
            )
        super().__init__(sim, ref_name, joint_indexes, actuator_range, **kwargs)
        model = sim.model._model
        self._model, self._data = model, sim.data._data
        self._site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, ref_name)
        base_site = mujoco.mj_name2id(
            model, mujoco.mjtObj.mjOBJ_SITE, f"{self.naming_prefix}{self.part_name}_center"
        )
        # robosuite subtracts the base's velocity; a base welded to the world (the Panda's mount) has none.
        self._base_site_id = None if _welded(model, model.site_bodyid[base_site]) else base_site
        self._qpos = np.asarray(self.qpos_index)
        self._qvel = np.asarray(self.qvel_index)
        self._velocity = np.zeros(6)
        self._base_velocity = np.zeros(6)
        self._kd_null = 2 * np.sqrt(NULLSPACE_KP)
        self._held: tuple[np.ndarray, np.ndarray] | None = None
        """(J^T Lambda (7, 6), N^T M (7, 7)) of the current control step, or None until the next substep."""

    def set_goal(self, action: np.ndarray) -> None:
        super().set_goal(action)
        self._held = None

    def reset_goal(self, goal_update_mode: str = "achieved") -> None:
        super().reset_goal(goal_update_mode)
        self._held = None

    def run_controller(self) -> np.ndarray:
        data = self._data
        if self._held is None:
            self.update()
            self._held = self._hold()
        else:
            self._update_motion(data)
        wrench_map, nullspace_map = self._held
        if self.input_ref_frame == "base":
            desired_pos = self.origin_pos + self.origin_ori @ self.goal_pos
            desired_ori = self.origin_ori @ self.goal_ori
        else:
            desired_pos, desired_ori = self.goal_pos, self.goal_ori
        # mj_objectVelocity gives (angular, linear).
        relative = self._velocity
        if self._base_site_id is not None:
            mujoco.mj_objectVelocity(
                self._model, data, mujoco.mjtObj.mjOBJ_SITE, self._base_site_id, self._base_velocity, 0
            )
            relative = relative - self._base_velocity
        error = np.empty(6)
        error[:3] = self.kp[:3] * (desired_pos - self.ref_pos) - self.kd[:3] * relative[3:]
        error[3:] = (
            self.kp[3:] * orientation_error(desired_ori, self.ref_ori_mat) - self.kd[3:] * relative[:3]
        )
        pull = NULLSPACE_KP * (self.initial_joint - self.joint_pos) - self._kd_null * self.joint_vel
        self.torques = wrench_map @ error + data.qfrc_bias[self._qvel] + nullspace_map @ pull
        Controller.run_controller(self)
        return self.torques

    def _hold(self) -> tuple[np.ndarray, np.ndarray]:
        """The control step's matrices, from robosuite's own ``opspace_matrices``."""
        lambda_full, lambda_pos, lambda_ori, nullspace = opspace_matrices(
            self.mass_matrix, self.J_full, self.J_pos, self.J_ori
        )
        if self.uncoupling:
            lam = np.zeros((6, 6))
            lam[:3, :3], lam[3:, 3:] = lambda_pos, lambda_ori
        else:
            lam = lambda_full
        mujoco.mj_objectVelocity(
            self._model, self._data, mujoco.mjtObj.mjOBJ_SITE, self._site_id, self._velocity, 0
        )
        return self.J_full.T @ lam, nullspace.T @ self.mass_matrix

    def _update_motion(self, data: mujoco.MjData) -> None:
        """What the held matrices leave out: the site's pose and velocity and the joints, this substep."""
        self.ref_pos[:] = data.site_xpos[self._site_id]
        self.ref_ori_mat[:] = data.site_xmat[self._site_id].reshape(3, 3)
        mujoco.mj_objectVelocity(
            self._model, data, mujoco.mjtObj.mjOBJ_SITE, self._site_id, self._velocity, 0
        )
        self.ref_pos_vel[:] = self._velocity[3:]
        self.ref_ori_vel[:] = self._velocity[:3]
        self.joint_pos = data.qpos[self._qpos]
        self.joint_vel = data.qvel[self._qvel]


def _welded(model: mujoco.MjModel, body: int) -> bool:
    """Whether ``body`` and every body above it have no joint, so that it never moves."""
    while body != 0:
        if model.body_jntnum[body]:
            return False
        body = model.body_parentid[body]
    return True


@register_composite_controller
class HeldOSCComposite(CompositeController):
    """robosuite's BASIC composite controller with ``HeldOperationalSpaceController`` for OSC_POSE arms.

    What else is constant is computed once too: the gripper's command over a control step (a function of
    its goal alone), the site ids of the arms' bases and, for bases welded to the world, their poses."""

    name = "HELD_OSC"

    def set_goal(self, all_action: np.ndarray) -> None:
        super().set_goal(all_action)
        self._gripper_commands: dict[str, np.ndarray] = {}

    def reset(self) -> None:
        super().reset()
        self._gripper_commands = {}

    def update_state(self) -> None:
        # Bases welded to the world keep the origin their first update gives (robosuite asks twice a
        # substep); the pose is read from the simulation, so only once it has run.
        if self._origins_held:
            return
        data = self.sim.data._data
        for arm, site in self._base_sites.items():
            self.part_controllers[arm].update_origin(
                data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()
            )
        self._origins_held = self._bases_welded

    def run_controller(self, enabled_parts: dict[str, bool]) -> dict[str, np.ndarray]:
        self.update_state()
        applied = self._applied_action_dict
        applied.clear()
        for part_name, controller in self.part_controllers.items():
            if not enabled_parts.get(part_name, False):
                continue
            if part_name in self.grippers:
                if part_name not in self._gripper_commands:
                    self._gripper_commands[part_name] = controller.run_controller()
                applied[part_name] = self._gripper_commands[part_name]
            else:
                applied[part_name] = controller.run_controller()
        return applied

    def _init_controllers(self) -> None:
        self._gripper_commands = {}
        model = self.sim.model._model
        for part_name, params in self.part_controller_config.items():
            if params["type"] == "OSC_POSE":
                if params.get("interpolation") is not None:
                    raise ValueError(
                        f"The {HELD} controller does not interpolate goals; set body_parts.{part_name}."
                        "interpolation to null."
                    )
                self.part_controllers[part_name] = HeldOperationalSpaceController(control_ori=True, **params)
            else:
                self.part_controllers[part_name] = controller_factory(
                    part_name=part_name, controller_type=params["type"], controller_params=params
                )
        self._base_sites = {
            arm: mujoco.mj_name2id(
                model,
                mujoco.mjtObj.mjOBJ_SITE,
                f"{self.part_controllers[arm].naming_prefix}{self.part_controllers[arm].part_name}_center",
            )
            for arm in self.arms
        }
        self._bases_welded = all(
            _welded(model, model.site_bodyid[site]) for site in self._base_sites.values()
        )
        self._origins_held = False
