"""``cogail eval role-switch``: the role-switching robot against the upper bound and the fixed roles.

Replays the held-out demos of the dataset against each ``cogail_role_switch`` checkpoint (or, with
``--partner scripted``, plays them with the scripted human, who reacts to the robot) three ways
(``role_detection.evaluate``): the detector picks the role policy (role switch), the robot is told the
demo's true role (upper bound), and the robot keeps one role whatever the human does (fixed role r).
Success rates carry Wilson intervals over the episodes; several checkpoints (one per training seed) add
the 95% t-interval over them. Writes ``results.json``, ``report.md`` and ``role_switch_success.png``.
"""

from __future__ import annotations

import argparse

from cogail_lerobot.evaluation import harness
from cogail_lerobot.role_detection.results import plot_robots, pooled_robots, robot_summaries, robot_table

PROTOCOL = "role-switch"
FIGURE = "role_switch_success.png"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from cogail_lerobot.role_detection.evaluate import PARTNERS

    parser.add_argument("--switch_rule", choices=("follow", "commit"), help="default: the checkpoint's")
    parser.add_argument("--confidence", type=float, help="probability at which commit locks")
    parser.add_argument(
        "--partner",
        choices=PARTNERS,
        default="replay",
        help="who plays the human: the replayed held-out demos (default) or the scripted human, which "
        "reacts to the robot",
    )
    parser.add_argument(
        "--episodes", type=int, default=20, help="scripted partner: episodes per strategy (default 20)"
    )
    parser.add_argument(
        "--partner_seed_base", type=int, default=None, help="scripted partner: first noise seed"
    )


def main(argv: list[str] | None = None) -> int:
    return harness.protocol_main(PROTOCOL, __doc__ or "", add_arguments, run, argv)


def run(args: argparse.Namespace) -> str:
    """Evaluate every checkpoint; write the outputs; return the summary line."""
    from cogail_lerobot.data.recipes import default_root
    from cogail_lerobot.role_detection.evaluate import evaluate_role_switch

    if args.dataset_root is None and args.dataset_repo_id is None:
        raise ValueError("Name the dataset: --dataset.root=DIR or --dataset.repo_id=REPO_ID.")
    root = args.dataset_root or default_root(args.dataset_repo_id)
    per_policy = []
    for path in args.policy_paths:
        if not (path / "config.json").is_file():
            raise FileNotFoundError(
                f"{path} is not a checkpoint (no config.json); pass the role switch's pretrained_model "
                "folder, e.g. RUN/pretrained_model of `cogail train policy=cogail_role_switch ...`."
            )
        report = evaluate_role_switch(
            path,
            root,
            args.split,
            args.switch_rule,
            args.confidence,
            device=args.device,
            partner=args.partner,
            episodes_per_strategy=args.episodes,
            partner_seed_base=args.partner_seed_base,
        )
        per_policy.append(report | {"robots": robot_summaries(report)})
    results = {
        "protocol": PROTOCOL,
        "config": harness.config_of(args),
        "versions": harness.versions(),
        "policies": per_policy,
        "robots": pooled_robots(per_policy),
    }
    output_dir = args.output_dir or harness.default_output_dir(PROTOCOL)
    who = f"{args.split} replay" if args.partner == "replay" else "scripted human"
    title = f"Role switch vs upper bound vs fixed roles ({per_policy[0]['env']}, {who})"
    path = harness.write_outputs(
        output_dir,
        results,
        "\n".join([f"# {title}", "", f"![{FIGURE}]({FIGURE})", "", *robot_table(results["robots"])]),
        {FIGURE: lambda p: plot_robots({"": results["robots"]}, title, p)},
    )
    robots = results["robots"]
    parts = ", ".join(f"{name} {harness.percent(r['success_rate'])}" for name, r in robots.items())
    return f"role-switch {args.partner} success: {parts} ({len(per_policy)} checkpoint(s)) -> {path}"
