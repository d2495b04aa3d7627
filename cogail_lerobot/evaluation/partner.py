"""``cogail eval partner``: the robot with human partners it never trained with (DESIGN §8).

Replay success says how well the robot follows a recording; this protocol asks how well it cooperates
with a partner that reacts, after Overcooked-AI's human-proxy evaluation. Per evaluation seed and
strategy, a batch of episodes is played with each partner (``evaluation.partners``):

- ``bc``: a behaviour-cloned human model (nearest-neighbour) cloned from the held-out split only;
- ``scripted``: the scripted demonstrator's human with noise seeds the dataset never used.

In 2D-Fetch-Quest strategies 0..3 cover both role orders (role = who fetches first = s % 2); in the
handover the role is the scene's (who gives) and a strategy's episodes alternate between the roles,
starting from each partner noise seed's scene. Either way every partner result is also broken down per
role. The robot infers the partner's strategy code with ψ from the partner's
current action at every step, as in replay. Self-play (the policy playing both halves, one code per
episode from its prior) is the reference: the gap between self-play and partner success is how much of
the policy's competence survives a partner it did not co-train with.

``--robot=scripted`` seats the env's scripted demonstrator's robot instead of checkpoints (it plays
each partner's strategy, as two people who agreed on one do; its self-play is the scripted pair): the
reference a policy's numbers are read against.

Writes ``results.json``, ``report.md`` and ``partner_success.png`` into ``--output_dir``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence

import numpy as np
from lerobot.envs.configs import EnvConfig

from cogail_lerobot.data.metadata import DatasetMetadata, EpisodeRecord
from cogail_lerobot.envs.simulators import TrainingEnv
from cogail_lerobot.evaluation import harness
from cogail_lerobot.evaluation.codes import DemoFrames, demo_codes, load_demo_frames
from cogail_lerobot.evaluation.diversity import DIVERSITY_CODES, strategy_diversity, strategy_shares
from cogail_lerobot.evaluation.interactive import InteractiveResult, play
from cogail_lerobot.evaluation.metrics import seed_summary, separability, success_summary, summaries_by
from cogail_lerobot.evaluation.partners import (
    PARTNER_KINDS,
    PARTNER_SEED_BASE,
    check_unused_seeds,
    fit_bc_humans,
    make_partner,
    partner_seeds,
    scene_roles,
)
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.rollouts.seats import ScriptedRobotSeat

PROTOCOL = "partner"
FIGURE = "partner_success.png"
SELFPLAY = "selfplay"
PARTNER_TITLES = {SELFPLAY: "self-play", "bc": "BC human (held-out)", "scripted": "scripted human"}
SHORT_TITLES = {SELFPLAY: "self-play", "bc": "BC human", "scripted": "scripted"}
EXAMPLES_PER_CAUSE = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--partners", nargs="+", choices=PARTNER_KINDS, default=list(PARTNER_KINDS), help="default: both"
    )
    parser.add_argument(
        "--strategies", type=int, nargs="+", default=[0, 1, 2, 3], help="partner strategies (default 0 1 2 3)"
    )
    add_partner_arguments(parser)


def add_partner_arguments(parser: argparse.ArgumentParser) -> None:
    """Episode counts and how the partners are made (shared with the strategy-switch protocol)."""
    parser.add_argument(
        "--episodes",
        type=int,
        default=10,
        help="episodes per strategy (or pair) and seed; the handover alternates their roles",
    )
    parser.add_argument("--max_steps", type=int, default=300, help="step cap of an episode (default 300)")
    parser.add_argument(
        "--partner_seed_base",
        type=int,
        default=PARTNER_SEED_BASE,
        help=f"first partner noise seed (default {PARTNER_SEED_BASE}; must be unused by the dataset)",
    )
    parser.add_argument("--bc.history", dest="bc_history", type=int, default=10, help="BC human's K frames")
    parser.add_argument(
        "--bc.noise", dest="bc_noise", type=float, default=0.05, help="BC human action noise std (cells)"
    )


def main(argv: list[str] | None = None) -> int:
    return harness.protocol_main(PROTOCOL, __doc__ or "", add_arguments, run, argv, robots=True)


def run(args: argparse.Namespace) -> str:
    """Evaluate every checkpoint with every partner; write the outputs; return the summary line."""
    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}.")
    dataset, root, metadata, heldout = harness.open_eval_dataset(args)
    env = harness.dataset_env_of(dataset)
    policies = harness.load_robots(args, env)
    strategies = np.repeat(np.asarray(args.strategies, dtype=np.int64), args.episodes)
    noise_seeds = {seed: partner_seeds(seed, len(strategies), args.partner_seed_base) for seed in args.seeds}
    check_unused_seeds(metadata, np.concatenate(list(noise_seeds.values())))
    records = metadata.records
    roles = None
    if env.strategy_sets_role:
        roles = {s: strategy_role(s, heldout, records) for s in args.strategies}
        episode_roles = np.array([roles[s] for s in strategies], dtype=np.int64)
    else:
        episode_roles = scene_roles(len(strategies), args.episodes)

    bc_memories, bc_info = None, {}
    if "bc" in args.partners:
        bc_memories, bc_info = prepare_bc_humans(args, dataset, heldout, records, args.strategies)

    demos = load_demo_frames(dataset, heldout)
    env_config = harness.eval_env_config(env, metadata, root, args.max_steps)
    per_policy = []
    for loaded in policies:
        outcomes = play_all(
            loaded.policy, env, strategies, episode_roles, noise_seeds, bc_memories, args, env_config
        )
        entry = {**loaded.describe(), **summarize_outcomes(outcomes, strategies, episode_roles, args)}
        if "scripted" in args.partners and loaded.policy is not None:
            entry["partners"]["scripted"]["examples"] = failure_examples(
                outcomes["scripted"], strategies, episode_roles, noise_seeds, args.seeds, loaded.path, env
            )
        entry["diversity"] = strategy_diversity(loaded.policy, env, args.max_steps)
        entry["separability"] = code_separability(loaded.policy, demos)
        per_policy.append(entry)

    results = {
        "protocol": PROTOCOL,
        "config": harness.config_of(args),
        "versions": harness.versions(),
        "dataset": dataset_info(root, metadata, args.split, heldout),
        "env": env.name,
        "robot": args.robot,
        "seeds": {
            "eval": args.seeds,
            "selfplay_codes": "np.random.default_rng(eval seed).uniform(-1, 1, (episodes, latent_dim))",
            "partner_noise": {str(k): [int(v[0]), int(v[-1])] for k, v in noise_seeds.items()},
        },
        "episodes_per_partner": len(strategies) * len(args.seeds),
        "strategy_roles": roles,
        "role_meaning": env.role_meaning,
        "strategy_meaning": env.strategy_meaning,
        "bc_human": bc_info,
        "policies": per_policy,
        "over_training_seeds": over_training_seeds(per_policy, args.partners, sorted(set(episode_roles))),
    }
    output_dir = args.output_dir or harness.default_output_dir(PROTOCOL)
    path = harness.write_outputs(
        output_dir,
        results,
        report(results, args.partners),
        {FIGURE: lambda p: plot_success(results, args.partners, p)},
    )
    over = results["over_training_seeds"]
    parts = [f"self-play {harness.percent(over[SELFPLAY]['mean'])}"]
    parts += [f"{k} {harness.percent(over[k]['mean'])}" for k in args.partners]
    return f"partner success: {', '.join(parts)} ({len(policies)} policies) -> {path}"


def dataset_info(root, metadata: DatasetMetadata, split: str, episodes: list[int]) -> dict:
    return {"root": str(root), "repo_id": metadata.repo_id, "split": split, "episodes": episodes}


def prepare_bc_humans(
    args: argparse.Namespace,
    dataset,
    heldout: list[int],
    records: Mapping[int, EpisodeRecord],
    strategies: Sequence[int],
) -> tuple[dict, dict]:
    """(memories, what each holds) of a BC human per strategy of ``strategies``, from ``heldout`` only."""
    by_strategy = {s: [e for e in heldout if records[e].strategy == s] for s in strategies}
    memories = fit_bc_humans(dataset, by_strategy, args.bc_history, device=args.device)
    info = {s: {"episodes": m.episodes, "frames": len(m.obs)} for s, m in memories.items()}
    return memories, info


def strategy_role(strategy: int, episodes: Sequence[int], records: Mapping[int, EpisodeRecord]) -> int:
    """The role of a strategy label: the most common role among its episodes, else the demonstrator's."""
    roles = [records[e].role for e in episodes if records[e].strategy == strategy]
    return int(np.bincount(roles).argmax()) if roles else strategy % 2


def play_all(
    policy: CogailPolicy | None,
    env: TrainingEnv,
    strategies: np.ndarray,
    roles: np.ndarray,
    noise_seeds: dict,
    bc_memories,
    args: argparse.Namespace,
    env_config: EnvConfig | None = None,
) -> dict[str, list]:
    """Self-play and every partner, for every evaluation seed: {partner: [InteractiveResult per seed]}.

    Episode e of a seed starts from the scene its partner noise seed draws in role ``roles[e]`` (the
    handover; Fetch-Quest has one layout). No policy: the env's scripted robot, whose self-play is the
    scripted pair. ``env_config``: the env's settings (``harness.eval_env_config``), None its defaults."""
    n = len(strategies)
    outcomes: dict[str, list[InteractiveResult]] = {SELFPLAY: [], **{k: [] for k in args.partners}}
    for seed in args.seeds:
        seeds = noise_seeds[seed]
        episodes = {
            "env": env,
            "scene_seeds": seeds,
            "roles": roles,
            "max_steps": args.max_steps,
            "env_config": env_config,
        }
        if policy is None:
            scripted = make_partner("scripted", strategies, seeds, env=env)
            robot = ScriptedRobotSeat.of(env, strategies, seeds)
            selfplay = play(robot, scripted, n, strategies=strategies, **episodes)
        else:
            prior = np.random.default_rng(seed).uniform(-1, 1, (n, policy.config.latent_dim))
            selfplay = play(policy, None, n, prior_codes=prior.astype(np.float32), **episodes)
        outcomes[SELFPLAY].append(selfplay)
        for kind in args.partners:
            partner = make_partner(kind, strategies, seeds, bc_memories, args.bc_noise, args.max_steps, env)
            robot = policy if policy is not None else ScriptedRobotSeat.of(env, strategies, seeds)
            outcomes[kind].append(play(robot, partner, n, strategies=strategies, **episodes))
    return outcomes


def summarize_outcomes(
    outcomes: dict[str, list], strategies: np.ndarray, roles: np.ndarray, args: argparse.Namespace
) -> dict:
    """Self-play and per-partner summaries (all episodes, per role, per strategy, per seed) and the gaps;
    ``roles`` (E,) is each episode's role."""
    summary = {SELFPLAY: _pooled(outcomes[SELFPLAY])}
    summary[SELFPLAY]["per_seed"] = [r.success_rate for r in outcomes[SELFPLAY]]
    tiled = np.tile(strategies, len(args.seeds))
    role_of = np.tile(roles, len(args.seeds))
    partners = {}
    for kind in args.partners:
        success, lengths, failures = _concat(outcomes[kind])
        partners[kind] = {
            "all": success_summary(success, lengths, failures),
            "role": summaries_by(role_of, success, lengths, failures),
            "strategy": summaries_by(tiled, success, lengths, failures),
            "played": {},
            "per_seed": [r.success_rate for r in outcomes[kind]],
        }
        if outcomes[kind][0].played_strategy is not None:
            played = np.concatenate([r.played_strategy for r in outcomes[kind]])
            partners[kind]["played"] = {str(s): strategy_shares(played[tiled == s]) for s in np.unique(tiled)}
    selfplay = summary[SELFPLAY]["success_rate"]
    gap = {kind: selfplay - partners[kind]["all"]["success_rate"] for kind in args.partners}
    return {**summary, "partners": partners, "gap": gap}


def failure_examples(
    results: list[InteractiveResult],
    strategies: np.ndarray,
    roles: np.ndarray,
    noise_seeds: dict[int, np.ndarray],
    eval_seeds: Sequence[int],
    policy_path: str,
    env: TrainingEnv,
    per_cause: int = EXAMPLES_PER_CAUSE,
) -> dict[str, list[dict]]:
    """Up to ``per_cause`` failed scripted-partner episodes per cause, each with the command that plays
    it again in rerun (the partner of episode i of ``cogail viz rollout`` draws from seed SEED + i, and
    so does its handover scene)."""
    examples: dict[str, list[dict]] = {}
    for seed, result in zip(eval_seeds, results, strict=True):
        for i in np.flatnonzero(~result.success):
            cause = str(result.failures[i])
            if len(examples.setdefault(cause, [])) >= per_cause:
                continue
            strategy, noise = int(strategies[i]), int(noise_seeds[seed][i])
            command = (
                f"cogail viz rollout --policy.path={policy_path} --partner scripted --strategy {strategy} "
                f"--seed {noise} --episodes 1"
            )
            if not env.strategy_sets_role:
                command += f" --env {env.name} --role {int(roles[i])}"
            examples[cause].append({"strategy": strategy, "noise_seed": noise, "command": command})
    return examples


def over_training_seeds(per_policy: list[dict], partners: Sequence[str], roles: Sequence[int]) -> dict:
    """Mean and t-interval over the checkpoints (one per training seed) of every headline rate."""
    over = {SELFPLAY: seed_summary([p[SELFPLAY]["success_rate"] for p in per_policy])}
    for kind in partners:
        over[kind] = seed_summary([p["partners"][kind]["all"]["success_rate"] for p in per_policy])
        over[kind]["role"] = {
            str(r): seed_summary([p["partners"][kind]["role"][str(r)]["success_rate"] for p in per_policy])
            for r in roles
        }
        over[kind]["strategy"] = {
            s: seed_summary([p["partners"][kind]["strategy"][s]["success_rate"] for p in per_policy])
            for s in per_policy[0]["partners"][kind]["strategy"]
        }
        over[kind]["gap"] = seed_summary([p["gap"][kind] for p in per_policy], bounds=(-1.0, 1.0))
    shares = [p["diversity"]["min_share"] for p in per_policy if "min_share" in p.get("diversity", {})]
    if shares:
        over["diversity_min_share"] = seed_summary(shares)
    return over


def code_separability(policy: CogailPolicy | None, demos: Sequence[DemoFrames]) -> dict:
    """Separability of ψ's codes of the held-out demos, or why it was not computed."""
    if policy is None:
        return {"skipped": "the scripted robot has no strategy code"}
    if not policy.recognises_codes:
        return {"skipped": f"{policy.config.type} has no strategy code"}
    codes, labels = demo_codes(policy, demos)
    groups = np.concatenate([np.full(len(d), d.index) for d in demos])
    try:
        return separability(codes, labels, groups)
    except ValueError as error:
        return {"skipped": str(error)}


def _concat(results: list[InteractiveResult]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.concatenate([r.success for r in results]),
        np.concatenate([r.lengths for r in results]),
        np.concatenate([r.failures for r in results]),
    )


def _pooled(results: list[InteractiveResult]) -> dict:
    return success_summary(*_concat(results))


# ---------------------------------------------------------------------------------------------------
# Report.


def _bars(results: dict, partners: Sequence[str]) -> list[tuple[str, str, float, list[float]]]:
    """(group, bar label, rate, ci) per bar: CI over training seeds with several policies, else Wilson."""
    over, several = results["over_training_seeds"], len(results["policies"]) > 1
    first = results["policies"][0]
    bars = []
    rate = over[SELFPLAY]["mean"]
    bars.append((SELFPLAY, "all", rate, over[SELFPLAY]["ci95"] if several else first[SELFPLAY]["ci95"]))
    for kind in partners:
        ci = over[kind]["ci95"] if several else first["partners"][kind]["all"]["ci95"]
        bars.append((kind, "all", over[kind]["mean"], ci))
        for role, summary in over[kind]["role"].items():
            ci = summary["ci95"] if several else first["partners"][kind]["role"][role]["ci95"]
            bars.append((kind, f"role {role}", summary["mean"], ci))
    return bars


def plot_success(results: dict, partners: Sequence[str], path) -> None:
    plt = harness.pyplot()
    bars = _bars(results, partners)
    colors = {"all": "C0", "role 0": "C1", "role 1": "C2"}
    fig, ax = plt.subplots(figsize=(1.5 + 1.1 * len(bars), 4))
    x, ticks, labels, last = 0.0, [], [], None
    for group, label, rate, (low, high) in bars:
        if last is not None and group != last:
            x += 0.6
        err = [[rate - low], [high - rate]] if math.isfinite(low) and math.isfinite(high) else None
        ax.bar(x, rate, color=colors.get(label, "C3"), yerr=err, capsize=4)
        ax.text(x, 0.02, f"{100 * rate:.0f}%", ha="center", va="bottom", color="white", fontsize=9)
        ticks.append(x)
        labels.append(SHORT_TITLES[group] if group == SELFPLAY else f"{SHORT_TITLES[group]}\n{label}")
        x, last = x + 1.0, group
    n = len(results["policies"])
    ci = f"95% t-interval over {n} training seeds" if n > 1 else "95% Wilson interval over episodes"
    ax.set_xticks(ticks, labels, fontsize=8)
    ax.set(ylabel="success rate", ylim=(0, 1.05))
    ax.set_title(f"Success with partners it never trained with\n({ci})", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def report(results: dict, partners: Sequence[str]) -> str:
    over = results["over_training_seeds"]
    n_policies = len(results["policies"])
    lines = [
        "# Partner evaluation",
        "",
        f"{n_policies} checkpoint(s), evaluation seeds {results['seeds']['eval']}, "
        f"{results['episodes_per_partner']} episodes per partner and checkpoint; dataset "
        f"`{results['dataset']['root']}` (BC human fitted on split `{results['dataset']['split']}` only).",
        "",
        f"![partner success]({FIGURE})",
        "",
        "| partner | success (mean over checkpoints) | 95% CI over checkpoints | gap to self-play |",
        "| --- | --- | --- | --- |",
        f"| self-play | {harness.percent(over[SELFPLAY]['mean'])} | "
        f"{harness.interval(over[SELFPLAY]['ci95'])} | |",
    ]
    for kind in partners:
        gap = over[kind]["gap"]["mean"]
        lines.append(
            f"| {PARTNER_TITLES[kind]} | {harness.percent(over[kind]['mean'])} | "
            f"{harness.interval(over[kind]['ci95'])} | {100 * gap:+.1f} points |"
        )
        for role, summary in over[kind]["role"].items():
            lines.append(
                f"| {PARTNER_TITLES[kind]}, role {role} | {harness.percent(summary['mean'])} | "
                f"{harness.interval(summary['ci95'])} | |"
            )
    lines += ["", *strategy_table(results, partners)]
    lines += ["", "Per checkpoint (95% Wilson interval over its episodes):", ""]
    titles = " | ".join(PARTNER_TITLES[k] for k in partners)
    lines += [f"| checkpoint | self-play | {titles} | separability |"]
    lines += ["| --- " * (len(partners) + 3) + "|"]
    for p in results["policies"]:
        cells = [_rate_cell(p[SELFPLAY])] + [_rate_cell(p["partners"][k]["all"]) for k in partners]
        cells.append(_separability_cell(p["separability"]))
        lines.append(f"| `{p['path']}` | " + " | ".join(cells) + " |")
    if results["bc_human"]:
        held = ", ".join(
            f"{s}: {len(i['episodes'])} ({i['frames']} frames)" for s, i in results["bc_human"].items()
        )
        lines += ["", f"BC human memories, held-out episodes per strategy: {held}."]
    for p in results["policies"]:
        lines += ["", *checkpoint_details(p, partners)]
    lines += ["", f"Role = {results['role_meaning']}. Every number, seed and version: `results.json`."]
    lines.append("")
    return "\n".join(lines)


def strategy_table(results: dict, partners: Sequence[str]) -> list[str]:
    """Success per partner strategy (mean over checkpoints), and the diversity of the codes."""
    over = results["over_training_seeds"]
    labels = sorted(over[partners[0]]["strategy"]) if partners else []
    lines = [
        f"Success per partner strategy ({results['strategy_meaning']}), mean over checkpoints:",
        "",
        "| partner | " + " | ".join(f"strategy {s}" for s in labels) + " |",
        "| --- " * (len(labels) + 1) + "|",
    ]
    for kind in partners:
        cells = [harness.percent(over[kind]["strategy"][s]["mean"]) for s in labels]
        lines.append(f"| {PARTNER_TITLES[kind]} | " + " | ".join(cells) + " |")
    if "diversity_min_share" in over:
        lines += [
            "",
            f"Diversity: in self-play over a grid of {DIVERSITY_CODES} codes z, the least played strategy "
            f"is played by {harness.percent(over['diversity_min_share']['mean'])} of the codes (mean "
            "over checkpoints; each checkpoint's shares below).",
        ]
    return lines


def checkpoint_details(policy: dict, partners: Sequence[str]) -> list[str]:
    """One checkpoint's strategies played, failure causes with examples to replay, and code diversity."""
    lines = [f"### `{policy['path']}`", ""]
    diversity = policy.get("diversity", {})
    if "share" in diversity:
        shares = ", ".join(f"{k}: {harness.percent(v)}" for k, v in diversity["share"].items())
        lines += [
            f"Self-play over {diversity['codes']} codes, share of codes per strategy played: {shares}.",
            "",
        ]
    for kind in partners:
        partner = policy["partners"][kind]
        lines += [f"{PARTNER_TITLES[kind]}:", ""]
        if partner["played"]:
            lines += ["Strategy the robot played, per partner strategy:", ""]
            lines += ["| partner strategy | played 0 | played 1 | played 2 | played 3 | no diamond |"]
            lines += ["| --- | --- | --- | --- | --- | --- |"]
            for s, shares in partner["played"].items():
                cells = [harness.percent(shares[k]) for k in ("0", "1", "2", "3", "none")]
                lines.append(f"| {s} | " + " | ".join(cells) + " |")
        failures = partner["all"]["failures"]
        if failures:
            causes = ", ".join(f"{cause} {count}" for cause, count in sorted(failures.items()))
            lines += ["", f"Failures by cause: {causes}."]
        for cause, examples in sorted(partner.get("examples", {}).items()):
            lines += ["", f"Episodes that failed with `{cause}`, to watch in rerun:", ""]
            lines += [f"    {example['command']}" for example in examples]
        lines.append("")
    return lines


def _rate_cell(summary: dict) -> str:
    return f"{harness.percent(summary['success_rate'])} {harness.interval(summary['ci95'])}"


def _separability_cell(sep: dict) -> str:
    if "skipped" in sep:
        return "n/a"
    knn = sep["knn_accuracy"]
    knn_text = "n/a" if knn is None or knn != knn else f"{knn:.2f}"
    return f"silhouette {sep['silhouette']:.2f}, k-NN {knn_text}, NMI {sep['nmi']:.2f}"
