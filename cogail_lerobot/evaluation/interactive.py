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

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from cogail_lerobot.envs.fetch_quest.layout import MAX_STEPS, STATE_DIM
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim, StateHistory
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy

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


@torch.no_grad()
def play(
    policy: CogailPolicy,
    partner: Partner | None,
    num_episodes: int,
    prior_codes: np.ndarray | None = None,
    max_steps: int = MAX_STEPS,
    record_codes: bool = False,
    before_step: Callable[[int, FetchQuestSim, np.ndarray], None] | None = None,
    robot: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    strategies: np.ndarray | None = None,
) -> InteractiveResult:
    """Play ``num_episodes`` episodes of the robot with ``partner`` (None: self-play), all batched.

    Args:
        prior_codes: (E, d) per-episode codes for self-play; required without a partner.
        max_steps: Step cap (the game's is 300).
        record_codes: Keep the code of every step (``InteractiveResult.codes``).
        before_step: Called as ``before_step(t, sim, active)`` before the partner acts at step t, where
            the strategy-switch protocol changes the partner's strategy.
        robot: Plays the robot half instead of ``policy``'s ψ and actor, as ``robot(history, human)``
            -> (N, A_R) with the (N, K*S) history of ``policy``'s length and the human's (N, A_H) action
            (a composite robot such as the role switch); needs a partner, and records no codes.
        strategies: (E,) the strategy each partner plays, for the failure cause ``WRONG_DIAMOND``;
            None (self-play, or unknown) leaves that cause out.
    """
    if robot is not None and (partner is None or record_codes):
        raise ValueError("A robot given by `robot` plays with a partner only, and has no codes to record.")
    if partner is None and prior_codes is None:
        raise ValueError("Self-play (no partner) needs prior_codes, one code per episode.")
    was_training = policy.training
    policy.eval()
    config, model = policy.config, policy.model
    a_h, device = config.human_action_dim, model.log_std.device
    sim = FetchQuestSim(num_episodes, max_steps=max_steps)
    history = StateHistory(num_episodes, config.history, config.state_dim)
    history.reset(sim.reset())
    prior = None if prior_codes is None else torch.as_tensor(prior_codes, dtype=torch.float32, device=device)
    active = np.ones(num_episodes, dtype=bool)
    success = np.zeros(num_episodes, dtype=bool)
    lengths = np.zeros(num_episodes, dtype=np.int64)
    last_held = np.full((num_episodes, 2), -1, dtype=np.int64)
    first_pick = np.full((num_episodes, 2), -1, dtype=np.int64)
    codes = None
    if record_codes:
        codes = np.full((sim.max_steps, num_episodes, config.latent_dim), np.nan, np.float32)
    for t in range(sim.max_steps):
        if before_step is not None:
            before_step(t, sim, active)
        obs = torch.from_numpy(history.buffer).to(device)
        if partner is None:
            z = prior
            joint = model.actor(obs, z)
        else:
            human_np = np.asarray(partner.act(sim, history.buffer), dtype=np.float32)
            human = torch.from_numpy(human_np).to(device)
            if robot is not None:
                robot_half = torch.from_numpy(np.asarray(robot(history.buffer, human_np), np.float32))
                joint = torch.cat([human, robot_half.to(device)], dim=1)
            else:
                z = model.psi(obs, human) if model.psi is not None else obs.new_zeros(num_episodes, 0)
                joint = torch.cat([human, model.actor(obs, z)[:, a_h:]], dim=1)
        if codes is not None:
            codes[t, active] = z.cpu().numpy()[active]
        step = sim.step(joint.cpu().numpy())
        held = held_diamonds(step.final_states)
        last_held = np.where(active[:, None] & (held >= 0), held, last_held)
        first_pick = np.where(active[:, None] & (held >= 0) & (first_pick < 0), t, first_pick)
        lengths += active
        success |= step.success & active
        # Finished episodes reset inside the simulator and play on unobserved; only `active` counts.
        active &= ~step.done
        if not active.any():
            break
        history.push(step.states, new_episode=step.done)
    policy.train(was_training)
    failures = failure_causes(success, last_held[:, HUMAN], last_held[:, ROBOT], strategies)
    return InteractiveResult(
        success, lengths, failures, last_held[:, ROBOT], last_held[:, HUMAN], first_pick, codes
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
