"""The numbers, table and figure of a role-switch evaluation, per robot: the detector's pick (role
switch), the told role (upper bound) and each fixed role.

Shared by ``cogail eval role-switch`` (``protocol.py``) and ``cogail reproduce fig10``, so both report
the same intervals the same way.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cogail_lerobot.evaluation import harness
from cogail_lerobot.evaluation.metrics import seed_summary, wilson_interval

ROLE_SWITCH, UPPER_BOUND = "role_switch", "upper_bound"
FIXED_PREFIX = "fixed_role_"


def robot_summaries(report: dict) -> dict[str, dict]:
    """Success count, rate and Wilson interval of each robot of one ``evaluate_role_switch`` report."""
    robots = {ROLE_SWITCH: report[ROLE_SWITCH], UPPER_BOUND: report[UPPER_BOUND]}
    robots |= {f"{FIXED_PREFIX}{role}": summary for role, summary in report["fixed_role"].items()}
    summaries = {}
    for name, summary in robots.items():
        n = summary["num_episodes"]
        wins = round(summary["success_rate"] * n)
        summaries[name] = {
            "episodes": n,
            "successes": wins,
            "success_rate": wins / n,
            "ci95": list(wilson_interval(wins, n)),
            "success_rate_by_role": summary["success_rate_by_role"],
            "success_rate_by_strategy": summary.get("success_rate_by_strategy", {}),
        }
    return summaries


def pooled_robots(per_policy: Sequence[dict]) -> dict[str, dict]:
    """Each robot over every checkpoint: the Wilson interval of the pooled episodes beside the
    t-interval of the per-checkpoint rates (NaN for one checkpoint), and the success per role and per
    strategy label over the pooled episodes (every checkpoint plays the same episodes, so the mean of
    its rates)."""
    pooled = {}
    for name in per_policy[0]["robots"]:
        robots = [p["robots"][name] for p in per_policy]
        wins = sum(robot["successes"] for robot in robots)
        n = sum(robot["episodes"] for robot in robots)
        pooled[name] = {
            "episodes": n,
            "successes": wins,
            "success_rate": wins / n,
            "ci95": list(wilson_interval(wins, n)),
            "over_checkpoints": seed_summary([robot["success_rate"] for robot in robots]),
        }
        for split in ("success_rate_by_role", "success_rate_by_strategy"):
            groups = robots[0].get(split, {})
            pooled[name][split] = {g: float(np.mean([robot[split][g] for robot in robots])) for g in groups}
    return pooled


def plot_robots(groups: dict[str, dict[str, dict]], title: str, path: Path) -> None:
    """Bars of each robot's success with its 95% Wilson interval over the pooled episodes, one group of
    bars per set of robots in ``groups`` (label -> robots; a single group is drawn without a legend)."""
    plt = harness.pyplot()
    labels = list(groups)
    names = list(groups[labels[0]])
    width = 0.8 / len(labels)
    fig, ax = plt.subplots(figsize=(1.4 * len(names) * max(1, 0.7 * len(labels)) + 2.5, 4.2))
    for g, label in enumerate(labels):
        robots = groups[label]
        rates = np.array([robots[n]["success_rate"] for n in names])
        ci = np.array([robots[n]["ci95"] for n in names]).T
        x = np.arange(len(names)) + (g - (len(labels) - 1) / 2) * width
        colors = [f"C{i % 10}" for i in range(len(names))] if len(labels) == 1 else f"C{g % 10}"
        yerr = [rates - ci[0], ci[1] - rates]
        ax.bar(x, rates, width, yerr=yerr, color=colors, capsize=4, label=label)
    ax.set_xticks(range(len(names)), [n.replace("_", " ") for n in names], fontsize=8)
    ax.set(ylabel="success rate", ylim=(0, 1.05))
    episodes = groups[labels[0]][names[0]]["episodes"]
    ax.set_title(f"{title}\n95% Wilson intervals over {episodes} episodes", fontsize=9)
    if len(labels) > 1:
        ax.legend(fontsize=8, loc="lower right")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def robot_table(robots: dict[str, dict]) -> list[str]:
    """The report's table of the robots (shared with ``cogail reproduce fig10``)."""
    lines = ["| robot | success | 95% CI (episodes) | 95% CI (checkpoints) |", "| --- " * 4 + "|"]
    for name, robot in robots.items():
        lines.append(
            f"| {name.replace('_', ' ')} | {robot['successes']}/{robot['episodes']} "
            f"({harness.percent(robot['success_rate'])}) | {harness.interval(robot['ci95'])} | "
            f"{harness.interval(robot['over_checkpoints']['ci95'])} |"
        )
    return [
        *lines,
        "",
        *_split_table(robots),
        "All numbers (per checkpoint, per role, per strategy, detector accuracy): `results.json`.",
        "",
    ]


def _split_table(robots: dict[str, dict]) -> list[str]:
    """Each robot's success per role and per strategy label of the episodes, where the report has them."""
    first = next(iter(robots.values()))
    columns = [(f"role {g}", "success_rate_by_role", g) for g in first.get("success_rate_by_role", {})]
    columns += [
        (f"strategy {g}", "success_rate_by_strategy", g) for g in first.get("success_rate_by_strategy", {})
    ]
    if not columns:
        return []
    lines = [
        "| robot | " + " | ".join(title for title, _, _ in columns) + " |",
        "| --- " * (len(columns) + 1) + "|",
    ]
    for name, robot in robots.items():
        rates = " | ".join(harness.percent(robot[split][g]) for _, split, g in columns)
        lines.append(f"| {name.replace('_', ' ')} | {rates} |")
    return [*lines, ""]
