"""The core of the paper's Fig. 10: the role-switching robot against an upper bound and fixed-role robots.

Every held-out demo is replayed (Co-GAIL's replay protocol: the human half open-loop from the recording,
the robot from the policy) three ways, with the human's role being whatever role that demo shows, so
both roles come up in the mix the split holds:

- role switch: the detector reads the human's actions and the switch rule picks the role policy;
- upper bound: the robot is told the demo's true role and acts with that role's policy throughout;
- fixed role r: the robot acts with role r's policy whatever the human does.

``replay_role_switch`` plays the replay protocol of ``evaluation.replay`` (its simulators, scenes and
episode ends; strict end: the episode ends with the demo) with the role switch in the robot's seat,
acting through the policy's ``select_action``. With a told role it gives exactly what ``replay_evaluate``
gives for that role's policy, which the tests check.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.envs.configs import EnvConfig

from cogail_lerobot.data.metadata import load_metadata, load_split
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.simulators import FETCH_QUEST, TrainingEnv
from cogail_lerobot.evaluation.harness import eval_env_config
from cogail_lerobot.evaluation.interactive import MAX_STEPS, play
from cogail_lerobot.evaluation.partners import ScriptedPartner, scene_roles, unused_partner_seeds
from cogail_lerobot.evaluation.replay import ReplayDemos, ReplayResult, load_replay_demos, replay_with
from cogail_lerobot.policies.cogail_role_switch.configuration_cogail_role_switch import CogailRoleSwitchConfig
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.role_detection.sequences import load_role_sequences
from cogail_lerobot.role_detection.training import decision_steps, evaluate_detector
from cogail_lerobot.rollouts.engine import Step
from cogail_lerobot.rollouts.seats import PolicySeat

PARTNERS = ("replay", "scripted")
"""Who plays the human: the held-out demos replayed open-loop, or the env's scripted human."""


@dataclass(frozen=True)
class Partner:
    """Who plays the human (``PARTNERS``); for the scripted human, episodes per strategy and the first
    noise seed (None: the evaluation partners' block)."""

    kind: str
    episodes: int
    seed_base: int | None


@dataclass
class RoleSwitchReplay:
    """Outcomes of one replay of the role switch, with the role it acted in at every step."""

    result: ReplayResult
    acting_roles: np.ndarray
    """(T, E) role whose policy played each step; -1 once the episode has ended."""

    def summary(self) -> dict:
        """Success (overall, per true role and per strategy label), and how the acting role tracked the
        true one."""
        roles, lengths = self.result.roles, self.result.lengths
        horizon = self.acting_roles.shape[0]
        # Past an episode's end its last acting role stands, as for the detector's prefix accuracy.
        last = np.minimum(np.arange(horizon)[:, None], lengths[None] - 1)
        acting = np.take_along_axis(self.acting_roles, last, axis=0).T
        correct = acting == roles[:, None]
        decided = decision_steps(correct)
        switches = (np.diff(acting, axis=1) != 0).sum(axis=1)
        outcomes = self.result.to_dict()
        return {
            key: outcomes[key]
            for key in ("success_rate", "success_rate_by_role", "success_rate_by_strategy")
            if key in outcomes
        } | {
            "num_episodes": len(roles),
            "mean_length": float(lengths.mean()),
            "acting_role_accuracy": float(correct.mean()),
            "final_role_accuracy": float(correct[:, -1].mean()),
            "mean_decision_step": float(decided[decided > 0].mean()) if (decided > 0).any() else None,
            "mean_switches": float(switches.mean()),
        }


@torch.no_grad()
def replay_role_switch(
    policy: CogailRoleSwitchPolicy,
    demos: ReplayDemos,
    told_roles: np.ndarray | None = None,
    workers: int | None = None,
) -> RoleSwitchReplay:
    """Replay every demo's human actions against the role switch (strict end), batched as the replay
    evaluation batches them; ``told_roles`` (E,) makes the robot act in those roles instead."""
    n = len(demos)
    horizon = max((len(a) for a in demos.actions), default=0)
    acting_roles = np.full((horizon, n), -1, dtype=np.int64)

    def seat(sim, states, rows, real):
        told = None if told_roles is None else np.asarray(told_roles)[rows]
        return _RoleSwitchSeat(policy, told, acting_roles, rows[:real])

    was_training = policy.training
    policy.eval()
    try:
        result = replay_with(demos, seat, policy.detector.config.human_action_dim, workers=workers)
    finally:
        policy.train(was_training)
    played = np.arange(horizon)[:, None] < result.lengths[None]
    acting_roles[~played] = -1
    return RoleSwitchReplay(result, acting_roles)


class _RoleSwitchSeat(PolicySeat):
    """The role switch in the replay's robot seat, writing the role it acted in at each step into
    ``acting_roles[t, demo_rows]`` for the batch's first ``len(demo_rows)`` episodes."""

    def __init__(
        self,
        policy: CogailRoleSwitchPolicy,
        told_roles: np.ndarray | None,
        acting_roles: np.ndarray,
        demo_rows: np.ndarray,
    ):
        super().__init__(policy, told_roles=told_roles)
        self.acting_roles, self.demo_rows, self.t = acting_roles, demo_rows, 0

    def act(self, sim, history: np.ndarray, human: np.ndarray | None) -> np.ndarray:
        robot = super().act(sim, history, human)
        self.acting_roles[self.t, self.demo_rows] = self.last["acting_role"][: len(self.demo_rows)]
        self.t += 1
        return robot


class ActingRoles:
    """The role whose policy acted at every step, for every episode of the batch."""

    def __init__(self):
        self.roles: list[np.ndarray] = []

    def record(self, step: Step) -> None:
        self.roles.append(step.robot.last["acting_role"])


@torch.no_grad()
def play_role_switch(
    policy: CogailRoleSwitchPolicy,
    strategies: np.ndarray,
    roles: np.ndarray,
    noise_seeds: np.ndarray,
    told_roles: np.ndarray | None = None,
    env: TrainingEnv = FETCH_QUEST,
    env_config: EnvConfig | None = None,
) -> RoleSwitchReplay:
    """Episodes of the role switch with the env's scripted human (``evaluation.interactive``): episode
    i's human plays strategy ``strategies[i]`` in role ``roles[i]`` with noise seed ``noise_seeds[i]``
    and reacts to the robot; ``told_roles`` makes the robot act in those roles. In the handover, whose
    role is the scene's (who holds the hammer), episode i starts from the scene its noise seed draws in
    role ``roles[i]``, as in ``cogail eval partner``; ``env_config`` is the dataset's env settings."""
    n = len(strategies)
    trace = ActingRoles()
    scenes = {} if env.strategy_sets_role else {"scene_seeds": noise_seeds, "roles": roles}
    was_training = policy.training
    policy.eval()
    try:
        played = play(
            PolicySeat(policy, told_roles=told_roles),
            ScriptedPartner(strategies, noise_seeds, env),
            n,
            strategies=strategies,
            recorders=[trace],
            env=env,
            env_config=env_config,
            **scenes,
        )
    finally:
        policy.train(was_training)
    acting_roles = np.stack(trace.roles)
    steps = len(acting_roles)
    acting_roles[np.arange(steps)[:, None] >= played.lengths[None]] = -1
    # The horizon stands in for a demo's length: the scripted human plays on until the step cap.
    horizon = np.full(n, steps, dtype=np.int64)
    result = ReplayResult(
        played.success, played.lengths, horizon, np.asarray(roles, dtype=np.int64), strategies
    )
    return RoleSwitchReplay(result, acting_roles)


def evaluate_role_switch(
    checkpoint: str | Path,
    dataset_root: str | Path,
    split: str = "heldout",
    switch_rule: str | None = None,
    confidence: float | None = None,
    device: str = "cpu",
    workers: int | None = None,
    torch_threads: int = 1,
    partner: str = "replay",
    episodes_per_strategy: int = 20,
    partner_seed_base: int | None = None,
) -> dict:
    """Replay ``split`` of the dataset against the role switch, the upper bound and each fixed role.

    ``switch_rule`` / ``confidence`` override the checkpoint's, to compare rules on one checkpoint.
    ``partner="scripted"`` (Fetch-Quest) plays the three robots with the scripted human instead of the
    replayed demos: ``episodes_per_strategy`` episodes of each strategy label of the split, each
    strategy's role read from the split's episodes, noise seeds the dataset never used (from
    ``partner_seed_base``). The detector's offline numbers are the split's either way.
    Returns success rates (overall and per true role), the detector's accuracy by prefix length and
    decision steps on the demos, and how the acting role tracked the true role in the replays.
    ``torch_threads``: the replays run one small step at a time, where more threads only add
    synchronisation (one thread is about three times faster than two here).
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        return _evaluate(
            Path(checkpoint),
            Path(dataset_root).expanduser(),
            split,
            switch_rule,
            confidence,
            device,
            workers,
            Partner(partner, episodes_per_strategy, partner_seed_base),
        )
    finally:
        torch.set_num_threads(threads)


def _evaluate(
    checkpoint: Path,
    root: Path,
    split: str,
    switch_rule: str | None,
    confidence: float | None,
    device: str,
    workers: int | None,
    partner: Partner,
) -> dict:
    if partner.kind not in PARTNERS:
        raise ValueError(f"partner must be one of {PARTNERS}, got {partner.kind!r}.")
    splits = load_split(root)
    if not splits.get(split):
        raise ValueError(f"Dataset at {root} has no episodes in split {split!r}; it has {sorted(splits)}.")
    episodes = splits[split]
    overrides = {"switch_rule": switch_rule, "confidence": confidence}
    config = PreTrainedConfig.from_pretrained(checkpoint)
    if not isinstance(config, CogailRoleSwitchConfig):
        raise ValueError(
            f"{checkpoint} holds a {config.type!r} checkpoint; this evaluation compares a cogail_role_switch "
            "robot (`cogail role-detector recipe ...` builds one). Use `cogail eval replay` for one policy."
        )
    # replace() runs the config's validation on the overrides.
    config = dataclasses.replace(
        config, device=device, **{k: v for k, v in overrides.items() if v is not None}
    )
    policy = CogailRoleSwitchPolicy.from_pretrained(checkpoint, config=config)
    dataset = open_dataset(root)
    demos = load_replay_demos(dataset, episodes)
    roles = demos.roles
    n_roles = len(policy.role_policies)
    if roles.min() < 0 or roles.max() >= n_roles:
        raise ValueError(
            f"Dataset at {root} has roles {sorted(set(roles.tolist()))}; the checkpoint has {n_roles}."
        )

    if partner.kind == "scripted":
        strategies, roles, seeds = _scripted_episodes(demos, root, partner)
        episode_ids = [
            {"strategy": int(s), "noise_seed": int(seed)} for s, seed in zip(strategies, seeds, strict=True)
        ]
        env_config = eval_env_config(demos.env, load_metadata(root), root, MAX_STEPS)

        def play_robot(told: np.ndarray | None) -> RoleSwitchReplay:
            return play_role_switch(policy, strategies, roles, seeds, told, demos.env, env_config)
    else:
        episode_ids = [{"episode_index": int(e)} for e in episodes]

        def play_robot(told: np.ndarray | None) -> RoleSwitchReplay:
            return replay_role_switch(policy, demos, told_roles=told, workers=workers)

    switch, upper = play_robot(None), play_robot(roles)
    fixed = {str(r): play_robot(np.full_like(roles, r)) for r in range(n_roles)}
    sequences = load_role_sequences(dataset, episodes, policy.detector.config.sequence_length)
    detector = evaluate_detector(policy.detector, sequences.to(device))
    upper_rate = upper.result.success_rate
    return {
        "checkpoint": str(checkpoint),
        "dataset": str(root),
        "split": split,
        "env": demos.env.name,
        "num_episodes": len(roles),
        "roles": {str(r): int((roles == r).sum()) for r in range(n_roles)},
        "switch_rule": config.switch_rule,
        "confidence": config.confidence,
        "role_switch": switch.summary(),
        "upper_bound": upper.summary(),
        "fixed_role": {r: replay.summary() for r, replay in fixed.items()},
        "role_switch_over_upper_bound": switch.result.success_rate / upper_rate if upper_rate else None,
        "detector": detector.to_dict(),
        "partner": partner.kind,
        "episodes": [
            ids | {"role": int(r), "role_switch": bool(s), "upper_bound": bool(u)}
            for ids, r, s, u in zip(
                episode_ids, roles, switch.result.success, upper.result.success, strict=True
            )
        ],
    }


def _scripted_episodes(demos: ReplayDemos, root: Path, partner: Partner):
    """(strategies, roles, noise seeds) of the scripted human's episodes: ``partner.episodes`` per
    strategy label of the split. Where the strategy sets the role (Fetch-Quest) each strategy's role is
    the one its split episodes show; where the role is the scene's (the handover) a strategy's episodes
    alternate between the roles, as in ``cogail eval partner``."""
    if partner.episodes < 1:
        raise ValueError(f"Need at least one episode per strategy, got {partner.episodes}.")
    labels = np.unique(demos.strategies)
    strategies = np.repeat(labels, partner.episodes).astype(np.int64)
    seeds = unused_partner_seeds(load_metadata(root), len(strategies), partner.seed_base)
    if not demos.env.strategy_sets_role:
        return strategies, scene_roles(len(strategies), partner.episodes), seeds
    role_of = {}
    for label in labels:
        shown = np.unique(demos.roles[demos.strategies == label])
        if len(shown) != 1:
            raise ValueError(f"Strategy {label} shows roles {shown.tolist()} in the split; it must show one.")
        role_of[int(label)] = int(shown[0])
    roles = np.array([role_of[int(s)] for s in strategies], dtype=np.int64)
    return strategies, roles, seeds
