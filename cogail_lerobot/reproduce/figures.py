"""Figure builders of the experiments, by recipe ``kind``: what to read from the finished runs, what to draw.

- ``curves`` (Fig. 7, Fig. 8): a ``metrics.jsonl`` column (replay success by default) against updates,
  the paper's "epochs", one line per variant: the mean over training seeds with its 95% t-interval as a
  band, at the updates every seed evaluated.
- ``strategy_space`` (Fig. 2 / Fig. 6): ψ's codes of every held-out demonstration frame, coloured by
  strategy label, one panel per variant (its first seed's last checkpoint), with the separability
  numbers (mean over seeds) in the panel titles.
- ``strategy_comparison`` (Fig. 2): ``strategy_space`` of several methods, plus what each one's codes do
  when played: the share of a grid of self-play codes playing each strategy, success with the scripted
  human per strategy, and whether separability and success go together over the runs.
- ``detector_curves`` (Fig. 9): the role detector's accuracy per training epoch and its held-out accuracy
  against the number of steps read, mean and 95% t-interval over detector seeds (``role_detector.json``
  of each run).
- ``role_switch`` (Fig. 10): each run's role switch replayed on the held-out demos beside the upper
  bound told the true role and the fixed-role robots (``cogail eval role-switch``'s numbers and bars),
  one group of bars per variant.

A builder returns a ``Figure``: the PNGs to draw, the numbers for ``results.json`` and the lines of the
report.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cogail_lerobot.evaluation import harness
from cogail_lerobot.evaluation.metrics import seed_summary, t_interval
from cogail_lerobot.reproduce.recipes import Experiment
from cogail_lerobot.reproduce.runs import Run

FIGURE_FILE = "figure.png"
MAX_EPISODE_STEPS = 300
"""Step cap of the episodes the figures play (both games')."""
SEPARABILITY_BOUNDS = {"silhouette": (-1.0, 1.0), "knn_accuracy": (0.0, 1.0), "nmi": (0.0, 1.0)}


@dataclass
class Figure:
    files: dict[str, Callable[[Path], None]]
    numbers: dict
    report: list[str] = field(default_factory=list)


def curves(experiment: Experiment, runs: Sequence[Run], dataset_root: Path) -> Figure:
    from cogail_lerobot.gail.curves import read_metrics

    metric, numbers = experiment.metric, {}
    for variant in experiment.variants:
        per_seed = {}
        for run in (r for r in runs if r.variant == variant):
            rows = [r for r in read_metrics(run.metrics) if metric in r]
            if not rows:
                raise ValueError(
                    f"{run.metrics} has no `{metric}` values; the run must evaluate during training "
                    "(env_eval_freq > 0, and a held-out split in the dataset)."
                )
            per_seed[run.seed] = {int(r["update"]): float(r[metric]) for r in rows}
        updates = sorted(set.intersection(*(set(values) for values in per_seed.values())))
        table = np.array([[values[u] for u in updates] for values in per_seed.values()])  # (seeds, updates)
        numbers[variant.label] = {
            "policy": variant.policy,
            "settings": variant.train,
            "updates": updates,
            **_band(table),
            "per_seed": {str(seed): [values[u] for u in updates] for seed, values in per_seed.items()},
            "final": seed_summary(table[:, -1]),
            "best": seed_summary(table.max(axis=1)),
        }

    by_variant = dict(numbers)
    reference = _scripted_replay(dataset_root) if experiment.reference == "scripted_replay" else None

    def draw(path: Path) -> None:
        plt = harness.pyplot()
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
        for i, (label, series) in enumerate(by_variant.items()):
            _draw_band(ax, series["updates"], series, f"C{i % 10}", label, "o-")
        if reference is not None:
            rate = reference["success_rate"]
            ax.axhline(rate, color="0.35", ls="--", lw=1.2, label=f"{reference['label']} ({rate:.0%})")
        seeds = len({r.seed for r in runs})
        ax.set(xlabel="updates (the paper's epochs)", ylabel=metric.replace("_", " "), ylim=(-0.02, 1.02))
        ax.set_title(f"{experiment.title}\nmean and 95% CI over {seeds} seeds", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)

    lines = [f"| variant | final {metric} | 95% CI | best per seed | 95% CI |", "| --- " * 5 + "|"]
    for label, series in numbers.items():
        final, best = series["final"], series["best"]
        lines.append(
            f"| {label} | {harness.percent(final['mean'])} | {harness.interval(final['ci95'])} | "
            f"{harness.percent(best['mean'])} | {harness.interval(best['ci95'])} |"
        )
    if reference is not None:
        numbers["reference"] = reference
        lines += [
            "",
            f"Reference (dashed): the {reference['label']}, with noise seeds the dataset never used, "
            f"replayed on the same {reference['num_episodes']} held-out demos, wins "
            f"{harness.percent(reference['success_rate'])}. The replayed human keeps each demo's timing "
            "whatever the robot does, so even the demonstrator's own behaviour, off that timing, loses "
            "many episodes; read the curves against this line.",
        ]
    return Figure({FIGURE_FILE: draw}, numbers, lines)


def _scripted_replay(dataset_root: Path) -> dict:
    """The scripted demonstrator's robot replayed on the dataset's held-out demos (strict ends)."""
    from cogail_lerobot.data.metadata import load_metadata
    from cogail_lerobot.data.writer import open_dataset
    from cogail_lerobot.evaluation.replay import load_replay_demos, scripted_reference

    metadata = load_metadata(dataset_root)
    episodes = list(metadata.split["heldout"])
    demos = load_replay_demos(open_dataset(dataset_root), episodes)
    result, seeds = scripted_reference(demos, metadata)
    return {
        "label": "scripted demonstrator's robot",
        "success_rate": result.success_rate,
        "num_episodes": len(episodes),
        "noise_seeds": [int(seeds[0]), int(seeds[-1])],
    }


def strategy_space(experiment: Experiment, runs: Sequence[Run], dataset_root: Path) -> Figure:
    from cogail_lerobot.data.metadata import load_split
    from cogail_lerobot.data.writer import open_dataset
    from cogail_lerobot.evaluation.codes import demo_codes, load_demo_frames
    from cogail_lerobot.evaluation.metrics import separability

    demos = load_demo_frames(open_dataset(dataset_root), load_split(dataset_root)["heldout"])
    groups = np.concatenate([np.full(len(d), d.index) for d in demos])
    numbers, scatter = {}, {}
    for variant in experiment.variants:
        scores = []
        for run in sorted((r for r in runs if r.variant == variant), key=lambda r: r.seed):
            (loaded,) = harness.load_policies([run.checkpoint], "cpu")
            if not loaded.policy.recognises_codes or loaded.policy.config.latent_dim != 2:
                raise ValueError(
                    f"{run.checkpoint} has no 2-D strategy code to draw; use a policy with one (cogail, "
                    "cogail_alpha1, ma_infogail, cogail_diayn)."
                )
            codes, labels = demo_codes(loaded.policy, demos)
            scatter.setdefault(variant.label, (codes, labels))
            scores.append(separability(codes, labels, groups))
        numbers[variant.label] = {
            "policy": variant.policy,
            "settings": variant.train,
            "per_seed": scores,
            **{
                key: seed_summary([s[key] for s in scores if math.isfinite(s[key])], bounds=bounds)
                for key, bounds in SEPARABILITY_BOUNDS.items()
            },
        }

    def draw(path: Path) -> None:
        plt = harness.pyplot()
        fig, axes = plt.subplots(1, len(scatter), figsize=(4.2 * len(scatter), 4.4), squeeze=False)
        for ax, (label, (codes, labels)) in zip(axes[0], scatter.items(), strict=True):
            for strategy in np.unique(labels):
                points = codes[labels == strategy]
                ax.scatter(
                    points[:, 0], points[:, 1], s=3, alpha=0.5, color=f"C{strategy}", label=f"{strategy}"
                )
            n = numbers[label]
            ax.set_title(
                f"{label}\nsilhouette {_number(n['silhouette'])}, k-NN {_number(n['knn_accuracy'])}, "
                f"NMI {_number(n['nmi'])}",
                fontsize=9,
            )
            ax.set(xlim=(-1.05, 1.05), ylim=(-1.05, 1.05), aspect="equal", xlabel="z₁", ylabel="z₂")
            ax.legend(title="strategy", fontsize=7, title_fontsize=7, markerscale=3, loc="lower right")
        fig.suptitle(f"{experiment.title} (held-out demonstrations)", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)

    lines = ["| variant | silhouette | k-NN accuracy | NMI (k-means) |", "| --- " * 4 + "|"]
    for label, n in numbers.items():
        cells = [f"{_number(n[k])} {_interval(n[k]['ci95'])}".strip() for k in SEPARABILITY_BOUNDS]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return Figure({FIGURE_FILE: draw}, numbers, lines)


def strategy_comparison(experiment: Experiment, runs: Sequence[Run], dataset_root: Path) -> Figure:
    """Fig. 2: ``strategy_space``'s panels and separability, and for every run what its codes do: the
    share of a self-play grid of codes playing each strategy (diversity) and its success with the
    scripted human per strategy, each the mean over seeds; the rank correlation of separability and
    success over all runs says whether the more separable spaces belong to the more successful robots."""
    import importlib

    from scipy.stats import spearmanr

    from cogail_lerobot.data.metadata import load_metadata
    from cogail_lerobot.data.writer import open_dataset
    from cogail_lerobot.evaluation.diversity import strategy_diversity
    from cogail_lerobot.evaluation.interactive import play
    from cogail_lerobot.evaluation.metrics import success_summary, summaries_by
    from cogail_lerobot.evaluation.partners import make_partner, unused_partner_seeds

    space = strategy_space(experiment, runs, dataset_root)
    env = harness.dataset_env_of(open_dataset(dataset_root))
    if not env.end_tells_strategy:
        raise ValueError(
            f"{experiment.name}: the diversity measure needs an env whose end tells the strategy."
        )
    experts = importlib.import_module(env.experts)
    episodes = runs[0].budget.partner_episodes
    strategies = np.repeat(np.arange(experts.NUM_STRATEGIES), episodes)
    seeds = unused_partner_seeds(load_metadata(dataset_root), len(strategies))
    numbers, pairs = space.numbers, []
    for variant in experiment.variants:
        per_seed = []
        for run in sorted((r for r in runs if r.variant == variant), key=lambda r: r.seed):
            (loaded,) = harness.load_policies([run.checkpoint], "cpu", env)
            diversity = strategy_diversity(loaded.policy, env, MAX_EPISODE_STEPS)
            partner = make_partner("scripted", strategies, seeds, env=env)
            result = play(loaded.policy, partner, len(strategies), strategies=strategies, env=env)
            scripted = success_summary(result.success, result.lengths, result.failures)
            by_strategy = summaries_by(strategies, result.success, result.lengths, result.failures)
            per_seed.append(
                {"seed": run.seed, "diversity": diversity, "scripted": scripted, "strategy": by_strategy}
            )
        n = numbers[variant.label]
        n["play"] = per_seed
        n["diversity_min_share"] = seed_summary([p["diversity"]["min_share"] for p in per_seed])
        n["diversity_share"] = {
            key: float(np.mean([p["diversity"]["share"][key] for p in per_seed]))
            for key in per_seed[0]["diversity"]["share"]
        }
        n["scripted"] = seed_summary([p["scripted"]["success_rate"] for p in per_seed])
        n["scripted_strategy"] = {
            s: seed_summary([p["strategy"][s]["success_rate"] for p in per_seed])
            for s in per_seed[0]["strategy"]
        }
        pairs += [
            (score["silhouette"], p["scripted"]["success_rate"])
            for score, p in zip(n["per_seed"], per_seed, strict=True)
        ]
    silhouettes, rates = np.array(pairs).T
    rho = spearmanr(silhouettes, rates) if len(pairs) > 2 and np.ptp(rates) and np.ptp(silhouettes) else None
    numbers["separability_vs_success"] = {
        "runs": len(pairs),
        "spearman_rho": None if rho is None else float(rho.statistic),
        "p_value": None if rho is None else float(rho.pvalue),
    }

    labels = sorted(numbers[experiment.variants[0].label]["scripted_strategy"])
    lines = [
        "| method | silhouette | k-NN accuracy | NMI | self-play codes per strategy "
        f"({'/'.join(labels)}) | least-played share | scripted human | "
        + " | ".join(f"strategy {s}" for s in labels)
        + " |",
        "| --- " * (7 + len(labels)) + "|",
    ]
    for variant in experiment.variants:
        n = numbers[variant.label]
        shares = "/".join(f"{100 * n['diversity_share'][s]:.0f}" for s in labels)
        cells = [f"{_number(n[k])} {_interval(n[k]['ci95'])}".strip() for k in SEPARABILITY_BOUNDS]
        cells += [f"{shares} %", harness.percent(n["diversity_min_share"]["mean"])]
        cells += [f"{harness.percent(n['scripted']['mean'])} {harness.interval(n['scripted']['ci95'])}"]
        cells += [harness.percent(n["scripted_strategy"][s]["mean"]) for s in labels]
        lines.append(f"| {variant.label} | " + " | ".join(cells) + " |")
    link, grid = numbers["separability_vs_success"], per_seed[0]["diversity"]
    lines += [
        "",
        f"Scripted human: {episodes} episodes per strategy and run, noise seeds the dataset never used; "
        f"self-play codes: a grid of {grid['codes']} over [-{grid['span']}, {grid['span']}]². Means over "
        "seeds, 95% t-interval in brackets.",
        "",
        (
            f"Separability against success over all {link['runs']} runs: Spearman rho "
            f"{link['spearman_rho']:.2f} (p = {link['p_value']:.2g}) between a run's silhouette and its "
            "success with the scripted human."
            if link["spearman_rho"] is not None
            else f"Separability against success: undefined over {link['runs']} runs (a constant column)."
        ),
    ]
    return Figure(space.files, numbers, lines)


def detector_curves(experiment: Experiment, runs: Sequence[Run], dataset_root: Path) -> Figure:
    import json

    from cogail_lerobot.role_detection.training import RESULTS_FILE

    numbers = {}
    for variant in experiment.variants:
        reports = [
            json.loads((run.output_dir / RESULTS_FILE).read_text())
            for run in sorted((r for r in runs if r.variant == variant), key=lambda r: r.seed)
        ]
        if any(report["heldout"] is None for report in reports):
            raise ValueError(f"Variant {variant.label!r} was trained without a held-out split to measure.")
        epochs = min(len(report["history"]) for report in reports)
        horizon = min(len(report["heldout"]["accuracy_by_prefix"]) for report in reports)
        per_epoch = {
            split: np.array([[row[f"{split}_accuracy"] for row in r["history"][:epochs]] for r in reports])
            for split in ("train", "heldout")
        }
        prefix = np.array([r["heldout"]["accuracy_by_prefix"][:horizon] for r in reports])
        decided = [r["heldout"]["mean_decision_step"] for r in reports]
        numbers[variant.label] = {
            "policy": variant.policy,
            "settings": variant.train,
            "epochs": list(range(1, epochs + 1)),
            "accuracy_by_epoch": {split: _band(table) for split, table in per_epoch.items()},
            "prefix_lengths": list(range(1, horizon + 1)),
            "heldout_accuracy_by_prefix": _band(prefix),
            "heldout_accuracy": seed_summary([r["heldout"]["accuracy"] for r in reports]),
            "mean_decision_step": seed_summary([d for d in decided if d is not None], bounds=(1, horizon)),
            "steps_to_95pct": [r["heldout"]["steps_to_95pct"] for r in reports],
        }

    def draw(path: Path) -> None:
        plt = harness.pyplot()
        fig, (ax_epoch, ax_prefix) = plt.subplots(1, 2, figsize=(11, 4.2))
        for i, (label, n) in enumerate(numbers.items()):
            for split, style in (("train", "--"), ("heldout", "-")):
                _draw_band(
                    ax_epoch, n["epochs"], n["accuracy_by_epoch"][split], f"C{i}", f"{label}, {split}", style
                )
            _draw_band(ax_prefix, n["prefix_lengths"], n["heldout_accuracy_by_prefix"], f"C{i}", label, "-")
        ax_epoch.set(xlabel="epoch", ylabel="accuracy after the whole sequence", title="training curve")
        ax_prefix.set(xlabel="steps of the human's actions read", ylabel="held-out accuracy")
        ax_prefix.set_title("held-out accuracy against prefix length")
        for ax in (ax_epoch, ax_prefix):
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        seeds = len({r.seed for r in runs})
        fig.suptitle(f"{experiment.title}\nmean and 95% CI over {seeds} detector seeds", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)

    lines = ["| variant | held-out accuracy | 95% CI | mean decision step | steps to 95% per seed |"]
    lines.append("| --- " * 5 + "|")
    for label, n in numbers.items():
        accuracy, decision = n["heldout_accuracy"], n["mean_decision_step"]
        step = "n/a" if not math.isfinite(decision["mean"]) else f"{decision['mean']:.1f}"
        lines.append(
            f"| {label} | {harness.percent(accuracy['mean'])} | {harness.interval(accuracy['ci95'])} | "
            f"{step} | {n['steps_to_95pct']} |"
        )
    return Figure({FIGURE_FILE: draw}, numbers, lines)


def role_switch(experiment: Experiment, runs: Sequence[Run], dataset_root: Path) -> Figure:
    from cogail_lerobot.role_detection.evaluate import evaluate_role_switch
    from cogail_lerobot.role_detection.results import (
        plot_robots,
        pooled_robots,
        robot_summaries,
        robot_table,
    )

    numbers, lines = {}, []
    for variant in experiment.variants:
        per_seed = []
        for run in sorted((r for r in runs if r.variant == variant), key=lambda r: r.seed):
            report = evaluate_role_switch(
                run.checkpoint,
                dataset_root,
                partner=experiment.partner,
                episodes_per_strategy=run.budget.partner_episodes,
            )
            per_seed.append(
                {"seed": run.seed, "robots": robot_summaries(report), "detector": report["detector"]}
            )
        numbers[variant.label] = {
            "policy": variant.policy,
            "settings": variant.train,
            "partner": experiment.partner,
            "robots": pooled_robots(per_seed),
            "per_seed": per_seed,
        }
        lines += [f"{variant.label}:", "", *robot_table(numbers[variant.label]["robots"])]
    # One panel: each variant's robots side by side.
    if experiment.partner == "replay":
        who = "held-out replay"
    else:
        who = f"scripted human, {runs[0].budget.partner_episodes} episodes per strategy label"
    title = f"{experiment.title}, {who}"
    groups = {label: variant["robots"] for label, variant in numbers.items()}
    files = {FIGURE_FILE: lambda path: plot_robots(groups, title, path)}
    return Figure(files, numbers, [f"Partner: {who}.", "", *lines])


KINDS: dict[str, Callable[[Experiment, Sequence[Run], Path], Figure]] = {
    "curves": curves,
    "strategy_space": strategy_space,
    "strategy_comparison": strategy_comparison,
    "detector_curves": detector_curves,
    "role_switch": role_switch,
}
"""A builder for each of ``recipes.FIGURE_KINDS``."""


def _band(table: np.ndarray) -> dict[str, list[float]]:
    """Mean and 95% t-interval over the rows (seeds) of ``table`` (seeds, points), clipped to [0, 1]."""
    intervals = [t_interval(table[:, i]) for i in range(table.shape[1])]
    return {
        "mean": [m for m, _, _ in intervals],
        "ci95_low": [_clip(low) for _, low, _ in intervals],
        "ci95_high": [_clip(high) for _, _, high in intervals],
    }


def _draw_band(ax, x: Sequence[int], band: dict, color: str, label: str, style: str) -> None:
    ax.plot(x, band["mean"], style, ms=3, color=color, label=label)
    low, high = np.array(band["ci95_low"], dtype=float), np.array(band["ci95_high"], dtype=float)
    if np.isfinite(low).any():
        ax.fill_between(x, low, high, color=color, alpha=0.2, lw=0)


def _clip(value: float) -> float:
    return float(np.clip(value, 0.0, 1.0)) if math.isfinite(value) else value


def _number(summary: dict) -> str:
    mean = summary["mean"]
    return "n/a" if mean is None or not math.isfinite(mean) else f"{mean:.2f}"


def _interval(ci: list[float]) -> str:
    low, high = ci
    if not (math.isfinite(low) and math.isfinite(high)):
        return ""
    return f"[{low:.2f}, {high:.2f}]"
