"""Closed-loop episodes of a trained robot with a partner that reacts, all episodes in one batched simulator.

As in the replay protocol (``evaluation.replay``), whatever plays the human moves first: its action of
the current step is known before the robot acts, ψ infers the strategy code from the history and that
action, and the robot plays the policy mean's robot half for that code. Unlike replay, the partner reads
the game as it unfolds (``Partner.act``), so a late robot is waited for instead of walked past.

Self-play is the same loop with no partner: the policy plays both halves for a code drawn once per
episode from its prior, which is what the policy was trained to do and so the reference the partner
results are compared against.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from cogail_lerobot.envs.fetch_quest.layout import MAX_STEPS, STATE_DIM
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.rollouts.engine import Recorder, Step, run_episodes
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


class Partner(Protocol):
    """Plays the human half for N episodes, reading the game before each step."""

    def act(self, sim: FetchQuestSim, obs: np.ndarray) -> np.ndarray:
        """(N, 2) human actions for the sim's current state; ``obs`` is the (N, K*S) history."""
        ...


@dataclass
class InteractiveResult:
    """Per-episode outcomes of one batch of interactive episodes."""

    success: np.ndarray
    """(E,) bool: the episode was won."""
    lengths: np.ndarray
    """(E,) steps played."""
    failures: np.ndarray
    """(E,) str: "" for a success, else the cause (one of ``FAILURE_CAUSES``)."""
    robot_diamond: np.ndarray
    """(E,) int: the diamond the robot held last (0 = D0, 1 = D1), -1 if it never held one."""
    human_diamond: np.ndarray
    """(E,) int: the same for the human."""
    first_pick: np.ndarray
    """(E, 2) int: step at which the human / robot first held a diamond, -1 if never."""
    codes: np.ndarray | None = None
    """(T, E, d) code the robot acted on at each step (ψ's, or the prior's in self-play); NaN once the
    episode has ended. Only when asked for."""

    @property
    def success_rate(self) -> float:
        return float(self.success.mean()) if self.success.size else 0.0

    @property
    def played_strategy(self) -> np.ndarray:
        """(E,) the strategy the episode's robot actually played, -1 if it never held a diamond.

        Strategy s gives the human D(s // 2) and the robot the other, and s % 2 says who holds a
        diamond first (0 = the human), so the robot's diamond and the first pick name s.
        """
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


@torch.no_grad()
def play(
    policy: CogailPolicy,
    partner: Partner | None,
    num_episodes: int,
    prior_codes: np.ndarray | None = None,
    max_steps: int = MAX_STEPS,
    record_codes: bool = False,
    before_step: Callable[[int, FetchQuestSim, np.ndarray], None] | None = None,
    robot: RobotSeat | None = None,
    strategies: np.ndarray | None = None,
    recorders: Sequence[Recorder] = (),
) -> InteractiveResult:
    """Play ``num_episodes`` episodes of the robot with ``partner`` (None: self-play), all batched.

    Args:
        prior_codes: (E, d) per-episode codes for self-play; required without a partner.
        max_steps: Step cap (the game's is 300).
        record_codes: Keep the code of every step (``InteractiveResult.codes``).
        before_step: Called as ``before_step(t, sim, active)`` before the partner acts at step t, where
            the strategy-switch protocol changes the partner's strategy.
        robot: Plays the robot instead of ``policy`` (a role switch's ``PolicySeat``); needs a partner,
            and records no codes. ``policy`` then only sets the history length.
        strategies: (E,) the strategy each partner plays, for the failure cause ``WRONG_DIAMOND``;
            None (self-play, or unknown) leaves that cause out.
        recorders: More recorders of every step (e.g. a role switch's acting roles).
    """
    if robot is not None and (partner is None or record_codes):
        raise ValueError("A robot given by `robot` plays with a partner only, and has no codes to record.")
    if partner is None and prior_codes is None:
        raise ValueError("Self-play (no partner) needs prior_codes, one code per episode.")
    was_training = policy.training
    policy.eval()
    sim = FetchQuestSim(num_episodes, max_steps=max_steps)
    diamonds = DiamondRecorder(num_episodes)
    codes = CodesRecorder(sim.max_steps, num_episodes, policy.config.latent_dim) if record_codes else None
    seat = robot if robot is not None else PolicySeat(policy, codes=prior_codes if partner is None else None)
    try:
        outcome = run_episodes(
            sim,
            sim.reset(),
            seat,
            partner,
            policy.config.history,
            recorders=[diamonds, *([codes] if codes is not None else []), *recorders],
            before_step=before_step,
        )
    finally:
        policy.train(was_training)
    last_held = diamonds.last_held
    failures = failure_causes(outcome.success, last_held[:, HUMAN], last_held[:, ROBOT], strategies)
    return InteractiveResult(
        outcome.success,
        outcome.lengths,
        failures,
        last_held[:, ROBOT],
        last_held[:, HUMAN],
        diamonds.first_pick,
        None if codes is None else codes.codes,
    )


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


def check_fetch_quest_policy(policy: object, where: str) -> CogailPolicy:
    """The policy, after making sure it is a co-policy that reads 2D-Fetch-Quest's raw states and actions."""
    if not isinstance(policy, CogailPolicy):
        raise ValueError(
            f"{where} is a {type(policy).__name__}; the interactive protocols drive Co-GAIL co-policies "
            "(types cogail, cogail_alpha1, ma_gail, cogail_bc)."
        )
    config = policy.config
    if (config.state_dim, config.action_dim) != (STATE_DIM, 4):
        raise ValueError(
            f"{where} reads {config.state_dim}-D states and acts {config.action_dim}-D; 2D-Fetch-Quest has "
            f"{STATE_DIM}-D states and 4-D joint actions. Pass a checkpoint trained on Fetch-Quest data."
        )
    config.check_raw_units(where)
    return policy
