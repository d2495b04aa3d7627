"""Scripted giver and receiver for the robosuite handover: four strategies, both roles, human-like variation.

A strategy is where the giver offers the hammer, seen from the giver: low or high, to its left or its
right. Both agents know it, as two people who have agreed on a handover do: the giver carries the
hammer there and the receiver reaches out to it before the hammer arrives, so the human's motion tells
the strategy in both roles.

Each agent is a phase machine over poses in its own frame (its arm's base: x toward the partner, y to
its left, z up), closed-loop on the simulation: the giver grasps the handle's free end from above,
lifts, turns the handle toward the receiver and brings the receiver's grasp point (next to the head) to
the handover point; the receiver waits above that point, tilted away from the giver's hand, follows the
handle down once it is steady and closes; the giver opens, moves straight up and goes home while the
receiver pulls the hammer toward itself. Because the scripts live in the agents' own frames, the same
script plays the giver (or the receiver) whichever arm it drives. Each script reads the simulation
only (its hand, the hammer, the partner's hand and grasps), never the other script, so one arm
(``ScriptedArm``; over a batch of episodes: ``ScriptedHuman``, ``ScriptedRobot``) plays beside anything that
drives the other, a policy included.

Per-episode variation, drawn from the episode's seed: both agents' speeds, the handover point, the
grasp points on the handle, the hover and lift heights, the receiver's reaction time and tilt, the
giver's pause before letting go, action noise on free moves and where each hand goes home to.

Demonstrations that teach recovery (DART, Laskey et al. 2017): with a ``Perturbation`` the arms now and
then execute a short push on top of the scripted action, while the episode records the script's own
(clean) action for the state the push led to. A clone of such data has seen, and been told how to leave,
the states its own small errors lead to, which clean demonstrations never visit.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.envs.handover import DEFAULT_CONTROLLER, MAX_STEPS
from cogail_lerobot.envs.handover.env import TASK_DESCRIPTION, HandoverEnv
from cogail_lerobot.envs.handover.state import (
    ACTION_DIM,
    ARM_ACTION_DIM,
    HOME_ORIENTATION,
    arm_frames,
    rotation_vectors,
)
from cogail_lerobot.envs.handover.task import BASE_Y, HUMAN_ARM, ROBOT_ARM, HandoverTask, check_role
from cogail_lerobot.envs.handover.vector import HandoverVectorSim, worker_context

TASK = TASK_DESCRIPTION
POS_SCALE, ROT_SCALE = 0.05, 0.5
"""Metres and radians of one unit of OSC_POSE delta."""


@dataclass(frozen=True)
class Strategy:
    """Where the giver offers the hammer: the receiver's grasp point at this world height, this far to
    the giver's left (negative: its right) of the line between the bases."""

    name: str
    height: float
    side: float


STRATEGIES = (
    Strategy("low_left", 0.95, 0.15),
    Strategy("low_right", 0.95, -0.15),
    Strategy("high_left", 1.10, 0.15),
    Strategy("high_right", 1.10, -0.15),
)
NUM_STRATEGIES = len(STRATEGIES)
STRATEGY_NAMES = [s.name for s in STRATEGIES]

HEAD_MARGIN = 0.045
"""The receiver's grasp point stays this far (m) from the head, its fingers ~3 cm clear of it."""
BUTT_MARGIN = 0.03
"""The giver grasps this far from the handle's free end."""
RECEIVER_TILT = np.deg2rad((15.0, 25.0))
"""The receiver's hand leans back (fingertips toward the giver) by this much, clearing the giver's hand."""


@dataclass(frozen=True)
class Style:
    """Everything one episode varies, drawn from its seed before the first step."""

    giver_speed: float
    receiver_speed: float
    """Top speed of each hand on free moves, in units of 0.05 m per step."""
    offset: np.ndarray
    """(3,) handover point jitter in the giver's frame (m)."""
    giver_grip: float
    receiver_grip: float
    """Extra distance (m) of each grasp point from its end of the handle."""
    hover: float
    """Height (m) above its grasp point from which each hand comes down."""
    lift: float
    """How far (m) the giver lifts the hammer off the table before carrying it."""
    reaction: int
    """Steps the receiver waits after the hammer leaves the table."""
    tilt: float
    """How far (rad) the receiver's hand leans back."""
    release_pause: int
    """Steps the giver keeps holding once the receiver has the handle."""
    noise_std: float
    """Action noise on free moves, in action units."""
    giver_home: np.ndarray
    receiver_home: np.ndarray
    """(3,) where each hand ends up, relative to where it started (the giver) or took the hammer (the
    receiver, which also pulls back 0.1 m and up 0.05 m)."""

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Style:
        return cls(
            giver_speed=rng.uniform(0.55, 1.0),
            receiver_speed=rng.uniform(0.55, 1.0),
            offset=rng.uniform(-0.03, 0.03, 3),
            giver_grip=rng.uniform(0.0, 0.01),
            receiver_grip=rng.uniform(0.0, 0.01),
            hover=rng.uniform(0.06, 0.1),
            lift=rng.uniform(0.08, 0.14),
            reaction=int(rng.integers(0, 16)),
            tilt=rng.uniform(*RECEIVER_TILT),
            release_pause=int(rng.integers(2, 9)),
            noise_std=rng.uniform(0.0, 0.08),
            giver_home=rng.uniform(-0.05, 0.05, 3),
            receiver_home=rng.uniform(-0.05, 0.05, 3) + (-0.1, 0.0, 0.0),
        )


PERTURBATION_STREAM = 2
"""Spawn key of the perturbation's random stream (``episode_style`` uses 0 and 1)."""


@dataclass(frozen=True)
class Perturbation:
    """Short random pushes executed on top of the demonstrators' actions (never recorded).

    Each step, each arm not already pushed starts a push with probability ``rate``: for ``steps`` steps
    its hand's translation command gets a fixed offset of length ``scale`` (action units, 0.05 m per
    step) in a random direction. Rotation and gripper commands are never pushed, so a push displaces a
    hand without making it let go.
    """

    rate: float
    scale: float
    steps: int

    def __post_init__(self) -> None:
        if not 0.0 <= self.rate <= 1.0 or self.scale < 0.0 or self.steps < 1:
            raise ValueError(
                f"A perturbation needs 0 <= rate <= 1, scale >= 0 and steps >= 1; got rate={self.rate}, "
                f"scale={self.scale}, steps={self.steps}."
            )

    def pushes(self, seed: int, max_steps: int) -> np.ndarray:
        """(max_steps, ACTION_DIM) offsets to execute on top of episode ``seed``'s actions.

        Drawn from a stream of the seed of its own, so a perturbed episode's scene, style and free-move
        noise are those of the clean episode of that seed.
        """
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(PERTURBATION_STREAM,)))
        pushes = np.zeros((max_steps, ACTION_DIM))
        for arm in range(ACTION_DIM // ARM_ACTION_DIM):
            step = 0
            while step < max_steps:
                if rng.random() < self.rate:
                    direction = rng.standard_normal(3)
                    direction *= self.scale / max(float(np.linalg.norm(direction)), 1e-9)
                    start = arm * ARM_ACTION_DIM
                    pushes[step : step + self.steps, start : start + 3] = direction
                    step += self.steps
                else:
                    step += 1
        return pushes


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _hand_pose(yaw: float, tilt: float = 0.0) -> np.ndarray:
    """A gripper-down orientation turned by ``yaw`` about the vertical and leaning back by ``tilt``."""
    return _rot_z(yaw) @ _rot_y(-tilt) @ HOME_ORIENTATION


def _half_turn(angle: float) -> float:
    """The angle folded into [-pi/2, pi/2): a parallel gripper grasps the same way turned by pi."""
    return (angle + np.pi / 2) % np.pi - np.pi / 2


class _View:
    """What one agent sees of the scene, in its own frame."""

    def __init__(self, task: HandoverTask, arm: int, base_pos: np.ndarray, base_rot: np.ndarray):
        data = task.sim.data
        to_local = base_rot.T
        site = task.eef_site_ids[arm]
        handle = task.hammer_handle_geom_id
        self.hand = to_local @ (data.site_xpos[site] - base_pos)
        self.rotation = to_local @ data.site_xmat[site].reshape(3, 3)
        self.centre = to_local @ (data.geom_xpos[handle] - base_pos)
        self.axis = to_local @ data.geom_xmat[handle].reshape(3, 3)[:, 2]
        """Along the handle toward the head."""
        self.half_length = task.hammer.handle_length / 2
        grasps = task.grasps()
        self.holds_any = bool(grasps[arm, 1])
        self.partner_holds_handle = bool(grasps[1 - arm, 0])
        self.partner_holds_any = bool(grasps[1 - arm, 1])
        self.partner_hand = to_local @ (data.site_xpos[task.eef_site_ids[1 - arm]] - base_pos)
        self.lifted = task.hammer_height()

    @property
    def yaw(self) -> float:
        turn = self.rotation @ HOME_ORIENTATION.T
        return float(np.arctan2(turn[1, 0], turn[0, 0]))

    def handle_point(self, from_centre: float) -> np.ndarray:
        return self.centre + from_centre * self.axis


class _Script:
    """A phase machine that turns a view into one arm's action in its own frame."""

    phases: tuple[str, ...] = ()
    open_phases: tuple[str, ...] = ()
    """Phases before the script commits to its handover point (``ScriptedArm.open``)."""

    def __init__(self, style: Style, speed: float, noise: np.ndarray):
        self.style, self.speed, self.noise = style, speed, noise
        self.phase, self.since = self.phases[0], 0
        self.home: np.ndarray | None = None

    def go(self, phase: str) -> None:
        self.phase, self.since = phase, 0

    def move(
        self,
        view: _View,
        target: np.ndarray,
        orientation: np.ndarray,
        gripper: float,
        step: int,
        speed: float | None = None,
        noisy: bool = False,
    ) -> np.ndarray:
        """Proportional steering toward a pose, capped at the agent's speed (in units of 0.05 m/step)."""
        move = (target - view.hand) * (1.5 / POS_SCALE)
        cap = self.speed if speed is None else speed
        norm = np.linalg.norm(move)
        if norm > cap:
            move *= cap / norm
        if noisy:
            move = move + self.style.noise_std * self.noise[step]
        turn = rotation_vectors(orientation @ view.rotation.T) / ROT_SCALE
        return np.concatenate([move, np.clip(turn, -1.0, 1.0), [gripper]])


class _Giver(_Script):
    phases = ("reach", "descend", "close", "lift", "carry", "hold", "release", "up", "home")
    open_phases = ("reach", "descend", "close", "lift", "carry")

    def __init__(self, style: Style, target: np.ndarray, noise: np.ndarray):
        super().__init__(style, style.giver_speed, noise)
        self.target = target
        """Handover point in the giver's frame: where the receiver's grasp point goes."""
        self.waited = 0

    def act(self, view: _View, step: int) -> np.ndarray:
        if self.home is None:
            self.home = view.hand + self.style.giver_home
        s = self.style
        self.since += 1
        grasp = view.handle_point(-view.half_length + BUTT_MARGIN + s.giver_grip)
        offered = view.handle_point(view.half_length - HEAD_MARGIN - s.receiver_grip)
        handle_yaw = float(np.arctan2(view.axis[1], view.axis[0]))
        phase = self.phase
        if phase == "reach":
            self.grasp_yaw = _half_turn(handle_yaw)
            target = grasp + (0.0, 0.0, s.hover)
            aligned = abs(_half_turn(view.yaw - self.grasp_yaw)) < 0.08
            if (_near(view.hand, target, 0.02) and aligned) or self.since > 80:
                self.go("descend")
            return self.move(view, target, _hand_pose(self.grasp_yaw), -1.0, step, noisy=True)
        if phase == "descend":
            target = grasp - (0.0, 0.0, 0.005)
            if _near(view.hand, target, 0.012) or self.since > 40:
                self.go("close")
            return self.move(view, target, _hand_pose(self.grasp_yaw), -1.0, step)
        if phase == "close":
            if self.since > 10:
                self.lift_to = view.hand + (0.0, 0.0, s.lift)
                self.go("lift")
            return self.move(view, grasp, _hand_pose(self.grasp_yaw), 1.0, step)
        if phase == "lift":
            if _near(view.hand, self.lift_to, 0.03) or self.since > 40:
                self.go("carry")
            return self.move(view, self.lift_to, _hand_pose(self.grasp_yaw), 1.0, step)
        if phase in ("carry", "hold"):
            # Turn the handle toward the receiver and bring the offered point onto the handover point.
            target = view.hand + (self.target - offered)
            pose = _hand_pose(view.yaw - handle_yaw)
            if phase == "carry":
                if (_near(offered, self.target, 0.02) and abs(handle_yaw) < 0.08) or self.since > 80:
                    self.go("hold")
                return self.move(view, target, pose, 1.0, step, noisy=True)
            self.waited = self.waited + 1 if view.partner_holds_handle else 0
            if self.waited > s.release_pause:
                self.release_at = view.hand.copy()
                self.release_yaw = view.yaw
                self.go("release")
            return self.move(view, target, pose, 1.0, step)
        if phase == "release":
            if self.since > 6 and not view.holds_any:
                self.up_to = self.release_at + (0.0, 0.0, 0.09)
                self.go("up")
            return self.move(view, self.release_at, _hand_pose(self.release_yaw), -1.0, step)
        if phase == "up":
            # Slowly: a fast start swings the open fingers along the handle.
            if _near(view.hand, self.up_to, 0.03):
                self.go("home")
            return self.move(view, self.up_to, _hand_pose(self.release_yaw), -1.0, step, speed=0.4)
        return self.move(view, self.home, _hand_pose(0.0), -1.0, step, noisy=True)


class _Receiver(_Script):
    phases = ("wait", "reach", "track", "descend", "close", "take", "pull")
    open_phases = ("wait", "reach")

    def __init__(self, style: Style, target: np.ndarray, noise: np.ndarray):
        super().__init__(style, style.receiver_speed, noise)
        self.target = target
        """Handover point in the receiver's frame."""
        self.waited = 0
        self.last_centre: np.ndarray | None = None
        self.steady = 0

    def act(self, view: _View, step: int) -> np.ndarray:
        if self.home is None:
            self.home = view.hand.copy()
        s = self.style
        self.since += 1
        grasp = view.handle_point(view.half_length - HEAD_MARGIN - s.receiver_grip)
        pose = _hand_pose(_half_turn(float(np.arctan2(view.axis[1], view.axis[0]))), s.tilt)
        ready = np.array((-0.05, 0.0, s.hover))
        moved = 0.0 if self.last_centre is None else float(np.linalg.norm(view.centre - self.last_centre))
        self.last_centre = view.centre
        self.steady = self.steady + 1 if moved < 0.004 else 0
        phase = self.phase
        if phase == "wait":
            if view.lifted > 0.04:
                self.waited += 1
            if self.waited > s.reaction:
                self.go("reach")
            return self.move(view, self.home, _hand_pose(0.0), -1.0, step)
        if phase == "reach":
            # Reach out to where the hammer will be, then follow it once it comes close.
            if _near(grasp, self.target, 0.1):
                self.go("track")
            return self.move(view, self.target + ready, _hand_pose(0.0, s.tilt), -1.0, step, noisy=True)
        if phase == "track":
            target = grasp + ready
            if (_near(view.hand, target, 0.025) and self.steady >= 3) or self.since > 60:
                self.go("descend")
            return self.move(view, target, pose, -1.0, step)
        if phase == "descend":
            if _near(view.hand, grasp, 0.012) or self.since > 30:
                self.go("close")
            return self.move(view, grasp, pose, -1.0, step)
        if phase == "close":
            if self.since > 10:
                self.take_at = view.hand.copy()
                self.go("take")
            return self.move(view, grasp, pose, 1.0, step)
        if phase == "take":
            # Hold still until the giver has let go and lifted its hand clear of the handle.
            if not view.partner_holds_any and view.partner_hand[2] > view.centre[2] + 0.05:
                self.go("pull")
            return self.move(view, self.take_at, pose, 1.0, step)
        pull_to = self.take_at + s.receiver_home + (0.0, 0.0, 0.05)
        return self.move(view, pull_to, pose, 1.0, step, speed=0.5 * self.speed)


def _near(a: np.ndarray, b: np.ndarray, tolerance: float) -> bool:
    return float(np.linalg.norm(a - b)) < tolerance


def handover_targets(task: HandoverTask, strategy: int, style: Style) -> tuple[np.ndarray, np.ndarray]:
    """The episode's handover point, where the receiver's grasp point goes, in the giver's frame and in
    the receiver's: both agents know the strategy, as two people who agreed on a handover do."""
    plan = STRATEGIES[strategy]
    base_pos, _ = arm_frames(task)
    giver_base_z = base_pos[task.giver][2]
    # The offered point goes past the middle by half the gap between the two grasps, so that both
    # hands reach equally far.
    gap = task.hammer.handle_length - HEAD_MARGIN - BUTT_MARGIN - style.giver_grip - style.receiver_grip
    target = np.array((BASE_Y + gap / 2, plan.side, plan.height - giver_base_z)) + style.offset
    # The receiver's frame is the giver's turned by half a turn about the vertical, 2 * BASE_Y away.
    return target, np.array((2 * BASE_Y - target[0], -target[1], target[2]))


def episode_style(seed: int, max_steps: int = MAX_STEPS) -> tuple[Style, np.ndarray]:
    """An episode's variation and its (max_steps, agent, 3) free-move noise, both drawn from ``seed``."""
    style_rng, noise_rng = np.random.default_rng(seed).spawn(2)
    return Style.draw(style_rng), noise_rng.standard_normal((max_steps, 2, 3))


class ScriptedArm:
    """One arm of the scripted pair: the giver's script if ``arm`` gives in the task's episode, else the
    receiver's, for ``strategy`` with the episode's ``style`` and ``noise`` (see ``episode_style``).

    Its phases read the simulation only (its own hand, the hammer, the partner's hand and grasps), never
    the partner's script, so it plays beside whatever drives the other arm: a scripted partner, a
    policy, or nothing, in which case it waits for the partner as a person would. It needs the
    simulation itself, so it runs in the process that steps the task.
    """

    def __init__(self, task: HandoverTask, arm: int, strategy: int, style: Style, noise: np.ndarray):
        self.task, self.arm, self.style = task, arm, style
        base_pos, base_rot = arm_frames(task)
        self.base_pos, self.rotation = base_pos[arm], base_rot[arm]
        self.gives = arm == task.giver
        target = handover_targets(task, strategy, style)[0 if self.gives else 1]
        if self.gives:
            self.script: _Script = _Giver(style, target, noise[:, 0])
        else:
            self.script = _Receiver(style, target, noise[:, 1])

    @property
    def open(self) -> bool:
        """The handover point can still change: the giver has not offered the hammer yet, or the
        receiver has not started to close in on it."""
        return self.script.phase in self.script.open_phases

    def retarget(self, strategy: int) -> None:
        """Carry the hammer to (or reach for) ``strategy``'s handover point from now on."""
        self.script.target = handover_targets(self.task, strategy, self.style)[0 if self.gives else 1]

    def act(self, step: int) -> np.ndarray:
        """(7,) world-frame OSC_POSE deltas and gripper command of this arm at episode step ``step``."""
        local = self.script.act(_View(self.task, self.arm, self.base_pos, self.rotation), step)
        part = np.empty(ARM_ACTION_DIM)
        part[0:3] = self.rotation @ local[0:3]
        part[3:6] = self.rotation @ local[3:6]
        part[6] = local[6]
        return np.clip(part, -1.0, 1.0)


class ScriptedPair:
    """The scripted giver and receiver of one episode, producing joint 14-D world-frame actions."""

    def __init__(self, task: HandoverTask, strategy: int, style: Style, noise: np.ndarray):
        self.arms = [ScriptedArm(task, arm, strategy, style, noise) for arm in (task.giver, task.receiver)]

    def act(self, step: int) -> np.ndarray:
        action = np.empty(ACTION_DIM)
        for arm in self.arms:
            action[arm.arm * ARM_ACTION_DIM : (arm.arm + 1) * ARM_ACTION_DIM] = arm.act(step)
        return action


class ScriptedAgent:
    """One arm of the scripted demonstrator (``arm``), reacting to whatever drives the other arm.

    Episode e of a ``HandoverVectorSim(in_process=True)`` plays strategy ``strategies[e]`` with the
    variation ``seeds[e]`` draws for the demonstrator (``episode_style``); run in a simulator seeded so
    that env e's scene is drawn from ``seeds[e]`` too, the human and the robot agent of one seed are the
    pair of ``play(env, strategy, role, seed)``. Its script starts afresh with every episode and plays
    the giver or the receiver, as the episode's role says.
    """

    arm: int

    def __init__(self, strategies: Sequence[int], seeds: Sequence[int]):
        if len(strategies) != len(seeds):
            raise ValueError(
                f"Got {len(strategies)} strategies but {len(seeds)} seeds; pass one seed per episode."
            )
        self.strategies = np.array(_check_strategies(strategies), dtype=np.int64)
        """(N,) strategy each episode plays now."""
        self.seeds = [int(s) for s in seeds]
        self._arms: list[ScriptedArm | None] = [None] * len(seeds)

    def set_strategy(self, mask: np.ndarray, strategies: np.ndarray) -> None:
        """Episodes where ``mask`` holds play ``strategies`` (N,) from the next step on, if the handover
        point is still open (the hammer not yet offered or reached for); otherwise the switch is dropped.
        An episode not started yet starts with the new strategy."""
        for e in np.flatnonzero(mask):
            arm = self._arms[e]
            if arm is None or arm.open:
                self.strategies[e] = int(strategies[e])
                if arm is not None:
                    arm.retarget(self.strategies[e])

    def reset(self, mask: np.ndarray) -> None:
        """The episodes where ``mask`` holds start over (the simulator restarted them)."""
        for e in np.flatnonzero(mask):
            self._arms[e] = None

    def act(self, sim: HandoverVectorSim) -> np.ndarray:
        """(N, 7) float32 world-frame action of the agent's arm for the simulator's current state."""
        envs = getattr(sim.envs, "envs", None)
        if envs is None:
            raise ValueError(
                "The scripted handover agents read the simulations, which worker processes keep to "
                "themselves; step them in a HandoverVectorSim(..., in_process=True)."
            )
        if len(envs) != len(self.seeds):
            raise ValueError(
                f"The scripted agent plays {len(self.seeds)} episodes but the simulator runs {len(envs)}."
            )
        actions = np.empty((len(envs), ARM_ACTION_DIM), np.float32)
        for e, env in enumerate(envs):
            step = int(sim.steps[e])
            if step == 0 or self._arms[e] is None:
                style, noise = episode_style(self.seeds[e], max(MAX_STEPS, sim.max_steps))
                self._arms[e] = ScriptedArm(
                    env.unwrapped.sim, self.arm, int(self.strategies[e]), style, noise
                )
            actions[e] = self._arms[e].act(step)
        return actions


class ScriptedHuman(ScriptedAgent):
    """The scripted demonstrator's human arm, reacting to whatever drives the robot's arm."""

    arm = HUMAN_ARM


class ScriptedRobot(ScriptedAgent):
    """The scripted demonstrator's robot arm, reacting to whatever drives the human's arm."""

    arm = ROBOT_ARM


def play(
    env: HandoverEnv,
    strategy: int,
    role: int,
    seed: int,
    max_steps: int = MAX_STEPS,
    perturbation: Perturbation | None = None,
) -> Episode:
    """One scripted episode in ``env``; the scene and the variation both come from ``seed``.

    With a ``perturbation`` the env executes the scripted action plus its pushes, and the episode records
    the scripted (clean) action; ``extra["perturbed_steps"]`` counts the steps that were pushed.
    """
    style, noise = episode_style(seed, max_steps)
    pushes = perturbation.pushes(seed, max_steps) if perturbation is not None else None
    obs, _ = env.reset(seed=seed, options={"role": role})
    pair = ScriptedPair(env.sim, strategy, style, noise)
    states = np.empty((max_steps, len(obs["agent_pos"])), np.float32)
    actions = np.empty((max_steps, ACTION_DIM), np.float32)
    success, failure, length = False, "timeout", max_steps
    for step in range(max_steps):
        states[step] = obs["agent_pos"]
        actions[step] = pair.act(step)
        executed = actions[step] if pushes is None else np.clip(actions[step] + pushes[step], -1.0, 1.0)
        obs, _, terminated, _, info = env.step(executed)
        if terminated:
            success, failure, length = info["is_success"], info["failure"], step + 1
            break
    return Episode(
        states=states[:length].copy(),
        actions=actions[:length].copy(),
        success=bool(success),
        strategy=int(strategy),
        role=int(role),
        task=TASK,
        source_id=int(seed),
        extra={"failure": None if success else failure}
        | ({} if pushes is None else {"perturbed_steps": int(pushes[:length].any(axis=1).sum())}),
    )


def demonstrate(
    strategies: Sequence[int],
    roles: Sequence[int],
    seeds: Sequence[int],
    max_steps: int = MAX_STEPS,
    workers: int | None = 1,
    progress: bool = False,
    controller: str = DEFAULT_CONTROLLER,
    perturbation: Perturbation | None = None,
) -> list[Episode]:
    """Play one scripted episode per (strategy, role, seed); the same triple always gives the same episode.

    ``perturbation``: pushes executed on top of every episode's actions (see ``play``).

    ``workers`` > 1 spreads the episodes over that many processes (``None``: one per core); failed
    episodes are returned too, with ``success=False`` and ``extra["failure"]`` in ``{"dropped",
    "unstable", "timeout"}``. ``controller``: the arms' (``envs.handover.CONTROLLERS``).
    """
    strategies, roles, seeds = _check_requests(strategies, roles, seeds, max_steps)
    jobs = list(zip(strategies, roles, seeds, strict=True))
    workers = min(len(jobs), (os.cpu_count() or 1) if workers is None else workers)
    if not jobs:
        return []
    bar = tqdm(total=len(jobs), desc="handover demonstrations", unit="episode", disable=not progress)
    with bar:
        if workers <= 1:
            env = HandoverEnv(controller=controller)
            try:
                episodes = []
                for strategy, role, seed in jobs:
                    episodes.append(play(env, strategy, role, seed, max_steps, perturbation))
                    bar.update()
                return episodes
            finally:
                env.close()
        with ProcessPoolExecutor(
            max_workers=workers,
            mp_context=worker_context(__name__),
            initializer=_start_worker,
            initargs=(controller,),
        ) as pool:
            futures = [pool.submit(_play_in_worker, *job, max_steps, perturbation) for job in jobs]
            for future in futures:
                future.add_done_callback(lambda _: bar.update())
            return [future.result() for future in futures]


def _check_requests(strategies, roles, seeds, max_steps) -> tuple[list[int], list[int], list[int]]:
    if not len(strategies) == len(roles) == len(seeds):
        raise ValueError(
            f"Got {len(strategies)} strategies, {len(roles)} roles and {len(seeds)} seeds; pass one of each "
            "per episode."
        )
    strategies = _check_strategies(strategies)
    if max_steps < 1:
        raise ValueError(f"max_steps must be at least 1, got {max_steps}.")
    return strategies, [check_role(r) for r in roles], [int(s) for s in seeds]


def _check_strategies(strategies) -> list[int]:
    values = [s.item() if isinstance(s, np.generic) else s for s in strategies]
    bad = sorted({s for s in values if not (isinstance(s, int) and 0 <= s < NUM_STRATEGIES)})
    if bad:
        raise ValueError(
            f"Unknown handover strategies {bad}; use labels 0-{NUM_STRATEGIES - 1} "
            f"({', '.join(STRATEGY_NAMES)})."
        )
    return [int(s) for s in strategies]


_worker_env: HandoverEnv | None = None


def _start_worker(controller: str) -> None:
    global _worker_env
    _worker_env = HandoverEnv(controller=controller)


def _play_in_worker(
    strategy: int, role: int, seed: int, max_steps: int, perturbation: Perturbation | None
) -> Episode:
    return play(_worker_env, strategy, role, seed, max_steps, perturbation)
