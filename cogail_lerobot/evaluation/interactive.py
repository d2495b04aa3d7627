"""Closed-loop episodes of a robot with a partner that reacts, all episodes in one batched simulator of
either env (2D-Fetch-Quest or the robosuite handover).

As in the replay protocol (``evaluation.replay``), whatever plays the human moves first: its action of
the current step is known before the robot acts, ψ infers the strategy code from the history and that
action, and the robot plays the policy mean's robot half for that code. Unlike replay, the partner reads
the game as it unfolds (``Partner.act``), so a late robot is waited for instead of walked past. The
robot is a co-policy, a role switch, or the env's scripted demonstrator (``ScriptedRobotSeat``).

Self-play is the same loop with no partner: the policy plays both halves for a code drawn once per
episode from its prior, which is what the policy was trained to do and so the reference the partner
results are compared against.

What an episode's end says differs per env: in Fetch-Quest which diamond each agent held and when (the
strategy the robot played follows from that), in the handover whether the hammer dropped.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from lerobot.envs.configs import EnvConfig
from torch import nn

from cogail_lerobot.envs.fetch_quest.layout import MAX_STEPS
from cogail_lerobot.envs.simulators import (
    FETCH_QUEST,
    Simulator,
    TrainingEnv,
    open_simulator,
    replay_batch_size,
)
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.rollouts.engine import Outcome, Recorder, Step, run_episodes
from cogail_lerobot.rollouts.seats import PolicySeat, RobotSeat

# Why an episode that reached the step cap (the only way to fail in 2D-Fetch-Quest) failed, the first
# that applies. A scripted partner waits for the robot, so each names what the robot left undone.
PARTNER_NO_DIAMOND = "partner_never_held_a_diamond"
"""The human never held a diamond: the robot never stood on the button that opens the human's door,
or, where the robot fetches first, never fetched its own diamond, which the human waits for."""
ROBOT_NO_DIAMOND = "robot_never_held_a_diamond"
"""The human fetched its diamond, the robot never got its own."""
SAME_DIAMOND = "both_held_the_same_diamond"
"""Both agents ended on one diamond (each takes over a diamond it passes): they got in each other's way."""
WRONG_DIAMOND = "robot_held_the_partners_diamond"
"""The robot fetched the diamond the partner's strategy gives the partner."""
NOT_AT_FLAGS = "time_ran_out_after_both_diamonds"
"""Both diamonds were held, but the agents did not meet at opposite flags before the cap."""
FAILURE_CAUSES = (PARTNER_NO_DIAMOND, ROBOT_NO_DIAMOND, SAME_DIAMOND, WRONG_DIAMOND, NOT_AT_FLAGS)
HUMAN, ROBOT = 0, 1
# States hold positions / 10, so "within 0.15 cells" is 0.015 in state units.
_PICK_STATE = 0.015
_AGENT_COLS = ((0, 1), (2, 3))
_DIAMOND_COLS = ((6, 7), (4, 5))  # D0 then D1: the state lists D1 first; D0 wins when both are near


# The handover's failures (an episode that neither succeeded nor failed ran out of time).
HAMMER_DROPPED = "hammer_dropped"
PHYSICS_UNSTABLE = "physics_unstable"
TIME_RAN_OUT = "time_ran_out"
HANDOVER_FAILURE_CAUSES = (HAMMER_DROPPED, PHYSICS_UNSTABLE, TIME_RAN_OUT)


class Partner(Protocol):
    """Plays the human half for N episodes, reading the game before each step.

    A partner may also have ``history`` (the K frames of history ``obs`` holds; default 1) and
    ``reads_simulation`` (it reads the simulator's scenes, so they must stay in this process)."""

    def act(self, sim: Simulator, obs: np.ndarray) -> np.ndarray:
        """(N, A_H) human actions for the sim's current state; ``obs`` is the (N, K*S) history."""
        ...


@dataclass
class InteractiveResult:
    """Per-episode outcomes of one batch of interactive episodes."""

    success: np.ndarray
    """(E,) bool: the episode was won."""
    lengths: np.ndarray
    """(E,) steps played."""
    failures: np.ndarray
    """(E,) str: "" for a success, else the cause (one of ``FAILURE_CAUSES`` in Fetch-Quest,
    ``HANDOVER_FAILURE_CAUSES`` in the handover)."""
    robot_diamond: np.ndarray | None = None
    """(E,) int: the diamond the robot held last (0 = D0, 1 = D1), -1 if it never held one (Fetch-Quest)."""
    human_diamond: np.ndarray | None = None
    """(E,) int: the same for the human."""
    first_pick: np.ndarray | None = None
    """(E, 2) int: step at which the human / robot first held a diamond, -1 if never."""
    codes: np.ndarray | None = None
    """(T, E, d) code the robot acted on at each step (ψ's, or the prior's in self-play); NaN once the
    episode has ended. Only when asked for."""

    @property
    def success_rate(self) -> float:
        return float(self.success.mean()) if self.success.size else 0.0

    @property
    def played_strategy(self) -> np.ndarray | None:
        """(E,) the strategy the episode's robot actually played, -1 if it never held a diamond; None
        where the env tells no strategy from an episode's end (the handover).

        Strategy s gives the human D(s // 2) and the robot the other, and s % 2 says who holds a
        diamond first (0 = the human), so the robot's diamond and the first pick name s.
        """
        if self.robot_diamond is None:
            return None
        never = np.iinfo(np.int64).max
        human_first, robot_first = (np.where(p < 0, never, p) for p in self.first_pick.T)
        played = 2 * (1 - self.robot_diamond) + (robot_first < human_first)
        return np.where(self.robot_diamond < 0, -1, played)


def held_diamonds(states: np.ndarray) -> np.ndarray:
    """(N, 2) diamond each agent holds in ``states`` (N, 10): 0 = D0, 1 = D1, -1 = none (the sim's rule)."""
    held = np.full((len(states), 2), -1, dtype=np.int64)
    for agent, (col, row) in enumerate(_AGENT_COLS):
        # Reverse order so that D0, checked last, wins where both diamonds are near.
        for diamond in (1, 0):
            d_col, d_row = _DIAMOND_COLS[diamond]
            near = (np.abs(states[:, col] - states[:, d_col]) < _PICK_STATE) & (
                np.abs(states[:, row] - states[:, d_row]) < _PICK_STATE
            )
            held[near, agent] = diamond
    return held


class DiamondRecorder:
    """Which diamond each agent held last, and at which step each first held one, per episode."""

    def __init__(self, num_episodes: int):
        self.last_held = np.full((num_episodes, 2), -1, dtype=np.int64)
        self.first_pick = np.full((num_episodes, 2), -1, dtype=np.int64)

    def record(self, step: Step) -> None:
        held = held_diamonds(step.result.final_states)
        counted = step.active[:, None] & (held >= 0)
        self.last_held = np.where(counted, held, self.last_held)
        self.first_pick = np.where(counted & (self.first_pick < 0), step.t, self.first_pick)


class CodesRecorder:
    """The code the robot acted on at every step of every episode, NaN once the episode has ended."""

    def __init__(self, steps: int, num_episodes: int, latent_dim: int):
        self.codes = np.full((steps, num_episodes, latent_dim), np.nan, np.float32)

    def record(self, step: Step) -> None:
        self.codes[step.t, step.active] = step.robot.last["z"][step.active]


class HandoverFailureRecorder:
    """Whether each ended handover episode failed by physics instability rather than a dropped hammer."""

    def __init__(self, num_episodes: int):
        self.unstable = np.zeros(num_episodes, dtype=bool)

    def record(self, step: Step) -> None:
        self.unstable[step.ended] = step.result.unstable[step.ended]

    def failures(self, outcome: Outcome) -> np.ndarray:
        causes = np.where(outcome.ended_by == "failure", HAMMER_DROPPED, TIME_RAN_OUT).astype(object)
        causes[(outcome.ended_by == "failure") & self.unstable] = PHYSICS_UNSTABLE
        causes[outcome.success] = ""
        return causes.astype(str)


@torch.no_grad()
def play(
    robot: CogailPolicy | RobotSeat,
    partner: Partner | None,
    num_episodes: int,
    prior_codes: np.ndarray | None = None,
    max_steps: int = MAX_STEPS,
    record_codes: bool = False,
    before_step: Callable[[int, Simulator, np.ndarray], None] | None = None,
    strategies: np.ndarray | None = None,
    recorders: Sequence[Recorder] = (),
    env: TrainingEnv = FETCH_QUEST,
    scene_seeds: np.ndarray | None = None,
    roles: np.ndarray | None = None,
    env_config: EnvConfig | None = None,
) -> InteractiveResult:
    """Play ``num_episodes`` episodes of the robot with ``partner`` (None: self-play), all batched.

    Args:
        robot: A co-policy (played through ``PolicySeat``), or a robot seat of its own (a role switch's
            ``PolicySeat``, the scripted robot), which needs a partner and has no codes to record.
        prior_codes: (E, d) per-episode codes for self-play; required without a partner.
        max_steps: Step cap (both games' is 300).
        record_codes: Keep the code of every step (``InteractiveResult.codes``).
        before_step: Called as ``before_step(t, sim, active)`` before the partner acts at step t, where
            the strategy-switch protocol changes the partner's strategy.
        strategies: (E,) the strategy each partner plays, for the failure cause ``WRONG_DIAMOND``;
            None (self-play, or unknown) leaves that cause out.
        recorders: More recorders of every step (e.g. a role switch's acting roles).
        env: The env to play in (its simulator and how its episodes end).
        scene_seeds, roles: (E,) the seed each handover episode's scene is drawn from and who gives in
            it (as a demonstrator's episode of that seed); None: the simulator's own draws. Fetch-Quest
            has one layout and no scene roles.
        env_config: The env's settings (``harness.eval_env_config``: a dataset's); None: the env's
            defaults with ``max_steps`` as the step cap.
    """
    policy = robot if isinstance(robot, nn.Module) else None
    if policy is None and (partner is None or record_codes):
        raise ValueError("A robot seat plays with a partner only, and has no codes to record.")
    if partner is None and prior_codes is None:
        raise ValueError("Self-play (no partner) needs prior_codes, one code per episode.")
    seat = robot if policy is None else PolicySeat(policy, codes=prior_codes if partner is None else None)
    in_process = any(getattr(player, "reads_simulation", False) for player in (seat, partner))
    batch = num_episodes if in_process else replay_batch_size(env, num_episodes)
    if partner is None and batch < num_episodes and not recorders and before_step is None:
        # Self-play in worker processes, one per core at a time: one process per episode of a large
        # evaluation would hold a simulator and torch each (about 1 GB apiece).
        parts = [
            play(
                robot,
                None,
                len(rows),
                prior_codes[rows],
                max_steps,
                record_codes,
                env=env,
                scene_seeds=None if scene_seeds is None else scene_seeds[rows],
                roles=None if roles is None else roles[rows],
                env_config=env_config,
            )
            for rows in np.array_split(np.arange(num_episodes), -(-num_episodes // batch))
        ]
        return _joined(parts)
    if env_config is None:
        env_config = EnvConfig.get_choice_class(env.env_type)(episode_length=max_steps)
    diamonds = env.end_tells_strategy  # by which diamond each agent held, and who first
    ends = DiamondRecorder(num_episodes) if diamonds else HandoverFailureRecorder(num_episodes)
    codes = CodesRecorder(max_steps, num_episodes, policy.config.latent_dim) if record_codes else None
    was_training = policy is not None and policy.training
    if policy is not None:
        policy.eval()
    try:
        with open_simulator(env, env_config, num_episodes, None, scene_seeds is not None, in_process) as sim:
            first = sim.reset() if scene_seeds is None else env.start_scenes(sim, scene_seeds, roles)
            outcome = run_episodes(
                sim,
                first,
                seat,
                partner,
                getattr(partner, "history", 1),
                recorders=[ends, *([codes] if codes is not None else []), *recorders],
                before_step=before_step,
            )
    finally:
        if policy is not None:
            policy.train(was_training)
    recorded = None if codes is None else codes.codes
    if not diamonds:
        return InteractiveResult(outcome.success, outcome.lengths, ends.failures(outcome), codes=recorded)
    last_held = ends.last_held
    failures = failure_causes(outcome.success, last_held[:, HUMAN], last_held[:, ROBOT], strategies)
    return InteractiveResult(
        outcome.success,
        outcome.lengths,
        failures,
        last_held[:, ROBOT],
        last_held[:, HUMAN],
        ends.first_pick,
        recorded,
    )


def _joined(parts: Sequence[InteractiveResult]) -> InteractiveResult:
    """One result of consecutive batches of episodes (the fields a self-play batch fills)."""
    codes = None if parts[0].codes is None else np.concatenate([p.codes for p in parts], axis=1)
    joined = {
        name: np.concatenate([getattr(p, name) for p in parts])
        for name in ("success", "lengths", "failures", "robot_diamond", "human_diamond", "first_pick")
        if getattr(parts[0], name) is not None
    }
    return InteractiveResult(**joined, codes=codes)


def failure_causes(
    success: np.ndarray, human_diamond: np.ndarray, robot_diamond: np.ndarray, strategies: np.ndarray | None
) -> np.ndarray:
    """(E,) str: "" for a success, else the first of ``FAILURE_CAUSES`` that applies.

    The simulator truncates every episode at its cap, so an episode that did not succeed ran out of
    time; the cause says how far it got.
    """
    causes = np.full(len(success), NOT_AT_FLAGS, dtype=object)
    if strategies is not None:
        causes[robot_diamond == np.asarray(strategies) // 2] = WRONG_DIAMOND
    causes[(robot_diamond >= 0) & (robot_diamond == human_diamond)] = SAME_DIAMOND
    causes[robot_diamond < 0] = ROBOT_NO_DIAMOND
    causes[human_diamond < 0] = PARTNER_NO_DIAMOND
    causes[success] = ""
    return causes.astype(str)
