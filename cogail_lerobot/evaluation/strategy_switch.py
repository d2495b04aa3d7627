"""``cogail eval strategy-switch``: the partner changes strategy mid-episode; does the robot follow?

Each episode starts with the partner (by default the scripted human) playing strategy A and is asked to
switch to strategy B at an event (``--switch.event``; by default the env's: in 2D-Fetch-Quest
``first_door``, the first time a door opens, i.e. someone first stands on a button; in the handover
``first_grasp``, the first time a hand holds the hammer, i.e. the giver has picked it up: the same
phase of every strategy) or at a fixed step (``--switch.step``). The scripted human switches only while
the strategy is still open (Fetch-Quest: no diamond held, nobody in a pocket; the handover: the hammer
not yet offered or reached for) and drops a switch after that; an episode counts as switched from the
step its partner actually plays B. The robot is never told: it can only notice through ψ, which reads
the partner's actions (``--robot=scripted``: the scripted robot keeps playing A, the reference of a
robot that does not follow; its control plays B). Three things say whether it followed:

- **success after the switch**, beside a control that plays B from the start with the same noise
  seeds (what the robot manages when nothing changes);
- **the robot's diamond** (Fetch-Quest): under strategy s the robot fetches D(1 - s // 2), so where A
  and B give the human different diamonds, the diamond the robot ends up holding says which strategy it
  followed; where they differ in role, which agent picked up a diamond first says the same for the order;
- **ψ's code**: each step's code is assigned to the nearest strategy centroid of ψ's codes on the
  held-out demonstrations; the share of steps whose code sits with B after the switch (and with A
  before it) shows whether the robot's belief moved, and how fast (``switch_codes.png``).

Writes ``results.json``, ``report.md``, ``switch_outcomes.png`` and, for policies with ψ,
``switch_codes.png`` into ``--output_dir``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cogail_lerobot.envs.handover.state import STATE_NAMES as HANDOVER_STATE_NAMES
from cogail_lerobot.envs.simulators import FETCH_QUEST, HANDOVER, Simulator
from cogail_lerobot.evaluation import harness
from cogail_lerobot.evaluation.codes import demo_codes, load_demo_frames
from cogail_lerobot.evaluation.interactive import HUMAN, ROBOT, InteractiveResult, play
from cogail_lerobot.evaluation.metrics import seed_summary, success_summary
from cogail_lerobot.evaluation.partner import add_partner_arguments, dataset_info, prepare_bc_humans
from cogail_lerobot.evaluation.partners import (
    PARTNER_KINDS,
    check_unused_seeds,
    make_partner,
    partner_seeds,
    scene_roles,
)
from cogail_lerobot.rollouts.seats import ScriptedRobotSeat

PROTOCOL = "strategy-switch"
_GRASPS = [HANDOVER_STATE_NAMES.index(f"{agent}_grasp") for agent in ("human", "robot")]


def _first_door(sim: Simulator) -> np.ndarray:
    return sim.door_open.any(axis=0)


def _first_grasp(sim: Simulator) -> np.ndarray:
    return (sim.states()[:, _GRASPS] > 0.5).any(axis=1)


EVENTS = {"first_door": (FETCH_QUEST, _first_door), "first_grasp": (HANDOVER, _first_grasp)}
"""Switch events: the env each belongs to and (N,) whether it holds in the sim's current state."""
DEFAULT_SWITCH_EVENTS = {FETCH_QUEST.name: "first_door", HANDOVER.name: "first_grasp"}
OUTCOMES_FIGURE = "switch_outcomes.png"
CODES_FIGURE = "switch_codes.png"
STRATEGIES = (0, 1, 2, 3)


def parse_pair(text: str) -> tuple[int, int]:
    """``"A:B"`` -> (A, B), two different strategies."""
    try:
        a, b = (int(part) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"a pair is FROM:TO, e.g. 0:2; got {text!r}") from None
    if a == b or not {a, b} <= set(STRATEGIES):
        raise argparse.ArgumentTypeError(
            f"a pair names two different strategies out of {STRATEGIES}; got {text!r}"
        )
    return a, b


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--partner", choices=PARTNER_KINDS, default="scripted", help="default: scripted")
    parser.add_argument(
        "--pairs", nargs="+", type=parse_pair, help="FROM:TO strategy pairs (default: every ordered pair)"
    )
    when = parser.add_mutually_exclusive_group()
    when.add_argument(
        "--switch.step",
        dest="switch_step",
        type=int,
        help="step at which the partner is asked to switch (instead of the event)",
    )
    when.add_argument(
        "--switch.event",
        dest="switch_event",
        choices=sorted(EVENTS),
        help="event at which the partner is asked to switch (default: first_door in Fetch-Quest, "
        "first_grasp in the handover)",
    )
    parser.add_argument("--window", type=int, default=40, help="steps either side of the switch in the plot")
    add_partner_arguments(parser)


def main(argv: list[str] | None = None) -> int:
    return harness.protocol_main(PROTOCOL, __doc__ or "", add_arguments, run, argv, robots=True)


class Switcher:
    """``before_step`` hook of ``interactive.play``: asks each running episode's partner to switch once,
    and records the step from which the partner actually plays the new strategy.

    A partner may defer a switch or drop it (the scripted human waits until the strategy is still open
    and drops it once a diamond is held), so the step asked for and the step it happened differ.
    """

    def __init__(self, partner, targets: np.ndarray, step: int | None = None, event: str | None = None):
        if (step is None) == (event is None):
            raise ValueError("Switch either at a step or at an event.")
        if event is not None and event not in EVENTS:
            raise ValueError(f"Unknown switch event {event!r}; choose one of {sorted(EVENTS)}.")
        self.partner, self.targets, self.step, self.event = partner, targets, step, event
        self._happens = None if event is None else EVENTS[event][1]
        self.asked_step = np.full(len(targets), -1, dtype=np.int64)
        """(N,) step at which each episode's partner was asked to switch, -1 if it ended before."""
        self.switch_step = np.full(len(targets), -1, dtype=np.int64)
        """(N,) first step the partner played the new strategy, -1 if it never did within the episode."""
        self._active = np.ones(len(targets), dtype=bool)

    def __call__(self, t: int, sim, active: np.ndarray) -> None:
        if t > 0:
            self._record(t - 1, self._active)
        self._active = active.copy()
        due = np.full(len(self.targets), t == self.step) if self.step is not None else self._happens(sim)
        due &= active & (self.asked_step < 0)
        if due.any():
            self.partner.set_strategy(due, self.targets)
            self.asked_step[due] = t

    def finish(self, lengths: np.ndarray) -> None:
        """Record switches made on the last step ``play`` ran (no ``before_step`` follows it)."""
        last = int(lengths.max()) - 1
        self._record(last, self._active & (lengths - 1 == last))

    def _record(self, t: int, active: np.ndarray) -> None:
        changed = (np.asarray(self.partner.strategies) == self.targets) & (self.asked_step >= 0)
        self.switch_step[changed & active & (self.switch_step < 0)] = t


@dataclass
class SwitchRun:
    """One evaluation seed's switched episodes and their no-switch control."""

    switched: InteractiveResult
    control: InteractiveResult
    asked_step: np.ndarray
    switch_step: np.ndarray


def run(args: argparse.Namespace) -> str:
    """Play every pair switched and unswitched with every checkpoint; write the outputs; return a summary."""
    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}.")
    dataset, root, metadata, heldout = harness.open_eval_dataset(args)
    env = harness.dataset_env_of(dataset)
    step, event = args.switch_step, args.switch_event
    if step is None and event is None:
        event = DEFAULT_SWITCH_EVENTS[env.name]
    if event is not None and EVENTS[event][0] is not env:
        raise ValueError(
            f"--switch.event={event} is {EVENTS[event][0].name}'s; this dataset is {env.name}'s."
        )
    if step is not None and not 0 < step < args.max_steps:
        raise ValueError(f"--switch.step must lie inside the episode, 1..{args.max_steps - 1}; got {step}.")
    pairs = args.pairs or [(a, b) for a in STRATEGIES for b in STRATEGIES if a != b]
    old = np.repeat([a for a, _ in pairs], args.episodes)
    new = np.repeat([b for _, b in pairs], args.episodes)
    pair_of = np.repeat(np.arange(len(pairs)), args.episodes)
    roles = np.zeros(len(old), np.int64) if env.strategy_sets_role else scene_roles(len(old), args.episodes)

    policies = harness.load_robots(args, env)
    noise_seeds = {seed: partner_seeds(seed, len(old), args.partner_seed_base) for seed in args.seeds}
    check_unused_seeds(metadata, np.concatenate(list(noise_seeds.values())))
    env_config = harness.eval_env_config(env, metadata, root, args.max_steps)
    bc_memories, bc_info = None, {}
    if args.partner == "bc":
        strategies = sorted({*old.tolist(), *new.tolist()})
        bc_memories, bc_info = prepare_bc_humans(args, dataset, heldout, metadata.records, strategies)
    demos = load_demo_frames(dataset, heldout)

    def partner_for(strategies: np.ndarray, seed: int):
        return make_partner(
            args.partner, strategies, noise_seeds[seed], bc_memories, args.bc_noise, args.max_steps, env
        )

    per_policy = []
    for loaded in policies:
        policy = loaded.policy
        centroids = None
        if policy is not None and policy.recognises_codes:
            codes, labels = demo_codes(policy, demos)
            centroids = {int(s): codes[labels == s].mean(axis=0) for s in np.unique(labels)}
        runs = []
        for seed in args.seeds:
            seeds = noise_seeds[seed]
            episodes = {
                "env": env,
                "scene_seeds": seeds,
                "roles": roles,
                "max_steps": args.max_steps,
                "env_config": env_config,
            }
            partner = partner_for(old, seed)
            switcher = Switcher(partner, new, step=step, event=event)
            switched = play(
                policy if policy is not None else ScriptedRobotSeat.of(env, old, seeds),
                partner,
                len(old),
                record_codes=policy is not None,
                before_step=switcher,
                strategies=new,
                **episodes,
            )
            control_robot = policy if policy is not None else ScriptedRobotSeat.of(env, new, seeds)
            control = play(control_robot, partner_for(new, seed), len(new), strategies=new, **episodes)
            switcher.finish(switched.lengths)
            runs.append(SwitchRun(switched, control, switcher.asked_step, switcher.switch_step))
        entry = {**loaded.describe(), **analyse(runs, pairs, old, new, pair_of, centroids, args.window)}
        per_policy.append(entry)

    headline = ("after_switch_success", "control_success", "diamond_follows_new", "order_follows_new")
    headline += ("code_with_new_after", "code_with_old_before")
    results = {
        "protocol": PROTOCOL,
        "config": harness.config_of(args),
        "versions": harness.versions(),
        "dataset": dataset_info(root, metadata, args.split, heldout),
        "env": env.name,
        "robot": args.robot,
        "switch": {"step": step, "event": event},
        "pairs": [list(p) for p in pairs],
        "seeds": {
            "eval": args.seeds,
            "partner_noise": {str(k): [int(v[0]), int(v[-1])] for k, v in noise_seeds.items()},
        },
        "episodes_per_pair": args.episodes * len(args.seeds),
        "bc_human": bc_info,
        "policies": per_policy,
        "over_training_seeds": {
            key: seed_summary([p["overall"][key] for p in per_policy if _finite(p["overall"][key])])
            for key in headline
        },
    }
    figures = {OUTCOMES_FIGURE: lambda path: plot_outcomes(results, path)}
    if any(p["code_curve"] is not None for p in per_policy):
        figures[CODES_FIGURE] = lambda path: plot_codes(results, path)
    output_dir = args.output_dir or harness.default_output_dir(PROTOCOL)
    path = harness.write_outputs(output_dir, results, report(results, figures), figures)
    over = results["over_training_seeds"]
    return (
        f"strategy switch: success after the switch {harness.percent(over['after_switch_success']['mean'])} "
        f"(control {harness.percent(over['control_success']['mean'])}), robot diamond follows the new "
        f"strategy {harness.percent(over['diamond_follows_new']['mean'])} -> {path}"
    )


def analyse(
    runs: Sequence[SwitchRun],
    pairs: Sequence[tuple[int, int]],
    old: np.ndarray,
    new: np.ndarray,
    pair_of: np.ndarray,
    centroids: dict[int, np.ndarray] | None,
    window: int,
) -> dict:
    """Per-pair and overall numbers of one policy, pooled over its evaluation seeds."""
    seeds = len(runs)
    old, new, pair_of = np.tile(old, seeds), np.tile(new, seeds), np.tile(pair_of, seeds)
    success = np.concatenate([r.switched.success for r in runs])
    lengths = np.concatenate([r.switched.lengths for r in runs])
    failures = np.concatenate([r.switched.failures for r in runs])
    control = np.concatenate([r.control.success for r in runs])
    switch_step = np.concatenate([r.switch_step for r in runs])
    asked = np.concatenate([r.asked_step for r in runs]) >= 0
    switched = switch_step >= 0
    diamond, order = np.full(len(old), -1), np.full(len(old), -1)
    diamond_matters = order_matters = np.zeros(len(old), dtype=bool)  # where no diamonds tell (handover)
    if runs[0].switched.robot_diamond is not None:
        diamond = np.concatenate([r.switched.robot_diamond for r in runs])
        first = np.concatenate([r.switched.first_pick for r in runs])
        # Who picked up a diamond first: 1 = the robot (role 1), 0 = the human, -1 = neither did.
        robot_first = (first[:, ROBOT] >= 0) & ((first[:, HUMAN] < 0) | (first[:, ROBOT] < first[:, HUMAN]))
        human_first = (first[:, HUMAN] >= 0) & ~robot_first
        order = np.where(robot_first, 1, np.where(human_first, 0, -1))
        diamond_matters = old // 2 != new // 2
        order_matters = old % 2 != new % 2

    code_label = None
    if centroids is not None:
        codes = np.concatenate([r.switched.codes for r in runs], axis=1)  # (T, E, d), NaN once ended
        code_label = nearest_centroid(codes, centroids)

    def rate(values: np.ndarray, mask: np.ndarray) -> float:
        return float(values[mask].mean()) if mask.any() else math.nan

    def code_agreement(mask: np.ndarray, target: np.ndarray, after: bool) -> float:
        if code_label is None or not mask.any():
            return math.nan
        t = np.arange(code_label.shape[0])[:, None]
        phase = (t >= switch_step) if after else (t < switch_step)
        valid = (code_label >= 0) & phase & mask[None]
        return float((code_label == target[None])[valid].mean()) if valid.any() else math.nan

    def numbers(mask: np.ndarray) -> dict:
        sw = mask & switched
        return {
            "episodes": int(mask.sum()),
            "asked": int((mask & asked).sum()),
            "switched": int(sw.sum()),
            "ended_before_asked": int((mask & ~asked).sum()),
            "switch_dropped": int((mask & asked & ~switched).sum()),
            "mean_switch_step": float(switch_step[sw].mean()) if sw.any() else math.nan,
            "after_switch": success_summary(success[sw], lengths[sw], failures[sw]),
            "after_switch_success": rate(success, sw),
            "control_success": rate(control, mask),
            "diamond_follows_new": rate(diamond == robot_diamond_of(new), sw & diamond_matters),
            "diamond_follows_old": rate(diamond == robot_diamond_of(old), sw & diamond_matters),
            "order_follows_new": rate(order == new % 2, sw & order_matters),
            "order_follows_old": rate(order == old % 2, sw & order_matters),
            "code_with_new_after": code_agreement(sw, new, after=True),
            "code_with_old_before": code_agreement(sw, old, after=False),
        }

    per_pair = {f"{a}:{b}": numbers(pair_of == p) for p, (a, b) in enumerate(pairs)}
    curve = None
    if code_label is not None:
        curve = code_curve(code_label, switch_step, old, new, switched, window)
    return {"pairs": per_pair, "overall": numbers(np.ones_like(switched)), "code_curve": curve}


def robot_diamond_of(strategy: np.ndarray) -> np.ndarray:
    """The diamond the robot fetches under each strategy: the one the human does not, D(1 - s // 2)."""
    return 1 - strategy // 2


def nearest_centroid(codes: np.ndarray, centroids: dict[int, np.ndarray]) -> np.ndarray:
    """(T, E) strategy whose centroid is nearest to each code of ``codes`` (T, E, d); -1 where NaN."""
    labels = np.array(sorted(centroids))
    centres = np.stack([centroids[s] for s in labels])
    distance = np.linalg.norm(codes[:, :, None, :] - centres[None, None], axis=-1)
    nearest = labels[np.nan_to_num(distance, nan=np.inf).argmin(axis=-1)]
    return np.where(np.isnan(codes).any(axis=-1), -1, nearest)


def code_curve(
    code_label: np.ndarray,
    switch_step: np.ndarray,
    old: np.ndarray,
    new: np.ndarray,
    switched: np.ndarray,
    window: int,
) -> dict:
    """Share of switched episodes whose code sits with the old / new strategy, by step from the switch."""
    offsets = np.arange(-window, window + 1)
    steps = switch_step[switched][None] + offsets[:, None]  # (W, E')
    inside = (steps >= 0) & (steps < code_label.shape[0])
    labels = np.where(
        inside, code_label[np.clip(steps, 0, code_label.shape[0] - 1), np.flatnonzero(switched)], -1
    )
    valid = labels >= 0
    count = valid.sum(axis=1)

    def share(target: np.ndarray) -> list[float]:
        hits = ((labels == target[switched][None]) & valid).sum(axis=1)
        return [float(h / c) if c else math.nan for h, c in zip(hits, count, strict=True)]

    return {"offset": offsets.tolist(), "new": share(new), "old": share(old), "episodes": count.tolist()}


def _finite(value: float) -> bool:
    return value is not None and math.isfinite(value)


# ---------------------------------------------------------------------------------------------------
# Report.


def plot_outcomes(results: dict, path) -> None:
    """Per pair, averaged over the checkpoints: success after the switch, control, diamond follows new."""
    plt = harness.pyplot()
    keys = [f"{a}:{b}" for a, b in results["pairs"]]
    series = {
        "success after the switch": "after_switch_success",
        "control (new strategy from the start)": "control_success",
        "robot's diamond follows the new strategy": "diamond_follows_new",
    }
    fig, ax = plt.subplots(figsize=(max(6, 0.8 * len(keys) + 2), 4))
    width = 0.8 / len(series)
    for i, (label, key) in enumerate(series.items()):
        values = [_mean([p["pairs"][k][key] for p in results["policies"]]) for k in keys]
        ax.bar(np.arange(len(keys)) + (i - 1) * width, np.nan_to_num(values), width, label=label)
    ax.set_xticks(np.arange(len(keys)), keys)
    ax.set(xlabel="strategy before : after the switch", ylabel="rate", ylim=(0, 1.05))
    ax.set_title(f"Partner switches strategy ({_when(results['switch'])})", fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=len(series))
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_codes(results: dict, path) -> None:
    """Share of episodes whose ψ code sits with the old / new strategy around the switch."""
    plt = harness.pyplot()
    curves = [p["code_curve"] for p in results["policies"] if p["code_curve"] is not None]
    offsets = curves[0]["offset"]
    fig, ax = plt.subplots(figsize=(7, 4))
    for key, label, color in (("new", "new strategy", "C2"), ("old", "old strategy", "C3")):
        ax.plot(
            offsets,
            [_mean(values) for values in zip(*(c[key] for c in curves), strict=True)],
            color=color,
            label=label,
        )
    ax.axvline(0, color="0.4", ls="--", lw=1)
    ax.set(xlabel="steps from the switch", ylabel="share of episodes", ylim=(-0.02, 1.02))
    ax.set_title("Which strategy's cluster ψ's code sits in (nearest held-out centroid)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(results: dict, figures: dict) -> str:
    over = results["over_training_seeds"]
    lines = [
        "# Strategy-switch evaluation",
        "",
        f"{len(results['policies'])} checkpoint(s); the {results['config']['partner']} partner switches "
        f"{_when(results['switch'])}; {results['episodes_per_pair']} episodes per pair and checkpoint "
        f"(evaluation seeds {results['seeds']['eval']}).",
        "",
        *[f"![{name}]({name})" for name in figures],
        "",
        "| measure | mean over checkpoints | 95% CI over checkpoints |",
        "| --- | --- | --- |",
    ]
    names = {
        "after_switch_success": "success after the switch",
        "control_success": "control: new strategy from the start",
        "diamond_follows_new": "robot's diamond follows the new strategy",
        "order_follows_new": "fetch order follows the new strategy",
        "code_with_new_after": "ψ's code with the new strategy, after the switch",
        "code_with_old_before": "ψ's code with the old strategy, before the switch",
    }
    for key, name in names.items():
        lines.append(
            f"| {name} | {harness.percent(over[key]['mean'])} | {harness.interval(over[key]['ci95'])} |"
        )
    lines += ["", "Per pair (first checkpoint):", ""]
    lines += [
        "| pair | switched / asked / all | success after | control | diamond new / old | code new after |"
    ]
    lines += ["| --- " * 6 + "|"]
    for key, p in results["policies"][0]["pairs"].items():
        lines.append(
            f"| {key} | {p['switched']} / {p['asked']} / {p['episodes']} | "
            f"{harness.percent(p['after_switch_success'])} | "
            f"{harness.percent(p['control_success'])} | {harness.percent(p['diamond_follows_new'])} / "
            f"{harness.percent(p['diamond_follows_old'])} | {harness.percent(p['code_with_new_after'])} |"
        )
    lines += [
        "",
        "Diamond rates count only pairs whose strategies give the robot different diamonds, order rates",
        "only pairs with different roles; n/a where no pair qualifies. All numbers: `results.json`.",
        "",
    ]
    return "\n".join(lines)


def _when(switch: dict) -> str:
    return f"at step {switch['step']}" if switch["step"] is not None else f"at the {switch['event']} event"


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if _finite(v)]
    return float(np.mean(finite)) if finite else math.nan
