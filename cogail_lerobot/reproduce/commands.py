"""``cogail reproduce <name> [--budget tiny|small|medium|paper] [--seeds N] [--output_dir DIR] [--jobs J]
[--backend local|ray [--address ADDR] [--cpus_per_run C]]``.

Runs one of the paper's experiments from its recipe (``eval/<name>.yaml``): builds the dataset once if
it is missing, trains every (variant, seed) run that has not finished yet with ``cogail train`` (or the
trainer its policy names, ``reproduce.runs.TRAINERS``) in parallel processes, or as Ray Tune trials on a
local Ray instance or a cluster with ``--backend ray`` (a killed reproduce resumes where it stopped; see
``reproduce.runs``), then draws the figure and writes ``figure.png``, ``results.json`` and ``report.md``
into the output folder.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130
BACKENDS = ("local", "ray")


def _parser() -> argparse.ArgumentParser:
    from cogail_lerobot.reproduce.recipes import BUDGET_NAMES, available_experiments

    listing = "\n".join(f"  {name:<8} {title}" for name, title in available_experiments().items())
    parser = argparse.ArgumentParser(
        prog="cogail reproduce",
        description=(__doc__ or "").strip(),
        epilog=f"experiments (eval/*.yaml):\n{listing}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("name", help="experiment name (eval/<name>.yaml) or path to an experiment yaml")
    parser.add_argument(
        "--budget",
        choices=BUDGET_NAMES,
        default="small",
        help="tiny: seconds, small: minutes (default), medium: about half an hour on 2 cores, paper",
    )
    parser.add_argument("--seeds", type=int, help="training seeds per variant (default: the budget's)")
    parser.add_argument("--output_dir", type=Path, help="default: outputs/reproduce/<name>")
    parser.add_argument(
        "--runs_dir",
        type=Path,
        help="where the training runs live, shared by experiments (default: OUTPUT/../runs)",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        help="runs in parallel (default: this machine's cores; with ray, as many as the cluster's CPUs hold)",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: a process pool on this machine (default); ray: one Ray Tune trial per run",
    )
    parser.add_argument(
        "--address",
        help="ray: the cluster to run on (`ray start --head` prints it; 'auto': the one on this machine); "
        "default: a local Ray instance for this command",
    )
    parser.add_argument("--cpus_per_run", type=float, help="ray: CPUs each trial reserves (default: 1)")
    parser.add_argument(
        "--dataset.root",
        dest="dataset_root",
        type=Path,
        help="dataset folder (default: $HF_LEROBOT_HOME/<repo>)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exit_:  # --help, or a usage error argparse has already reported
        return int(exit_.code or 0)
    from cogail_lerobot.ray_cluster import RayUnavailable
    from cogail_lerobot.reproduce.runs import RunsFailed

    try:
        path = reproduce(args)
    except (ValueError, FileNotFoundError, RayUnavailable) as error:
        print(f"cogail reproduce: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RunsFailed as error:
        print(f"cogail reproduce: {error}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(
            "\ncogail reproduce: interrupted; run the same command again to continue (finished runs are "
            "kept, the others resume from their last checkpoint).",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(f"Done: {path}")
    return 0


def reproduce(args: argparse.Namespace) -> Path:
    """Train what is missing, draw the figure, write the outputs; returns the results.json path."""
    from cogail_lerobot.data.recipes import build_if_missing, default_root, load_recipe
    from cogail_lerobot.evaluation import harness
    from cogail_lerobot.reproduce.figures import KINDS
    from cogail_lerobot.reproduce.recipes import load_experiment
    from cogail_lerobot.reproduce.runs import plan_runs, run_all

    if args.backend == "ray":
        from cogail_lerobot.ray_cluster import import_ray

        import_ray("cogail reproduce --backend ray")  # before anything is built
    else:
        for flag in ("address", "cpus_per_run"):
            if getattr(args, flag) is not None:
                raise ValueError(f"--{flag} is a setting of the Ray backend; pass it with --backend ray.")
    experiment = load_experiment(args.name)
    if args.budget not in experiment.budgets:
        raise ValueError(
            f"Experiment {experiment.name!r} has no {args.budget!r} budget; choose one of "
            f"{sorted(experiment.budgets)}."
        )
    budget = experiment.budgets[args.budget]
    seeds = budget.seeds if args.seeds is None else args.seeds
    if seeds < 1:
        raise ValueError(f"--seeds must be at least 1, got {seeds}.")
    output_dir = (args.output_dir or Path("outputs/reproduce") / experiment.name).resolve()
    runs_dir = (args.runs_dir or output_dir.parent / "runs").resolve()
    recipe = load_recipe(budget.dataset)
    dataset_root = (args.dataset_root or default_root(recipe.repo_id)).expanduser().resolve()
    build_if_missing(recipe, dataset_root)

    runs = plan_runs(experiment, budget, seeds, runs_dir, dataset_root, recipe.repo_id)
    variants = len(experiment.variants)
    print(f"{experiment.name}: {variants} variants x {seeds} seeds = {len(runs)} runs in {runs_dir}")
    if args.backend == "ray":
        from cogail_lerobot.reproduce.ray_tune import TUNE_DIR, run_trials

        cpus = 1.0 if args.cpus_per_run is None else args.cpus_per_run
        run_trials(runs, runs_dir / TUNE_DIR, args.address, cpus, args.jobs)
    else:
        run_all(runs, (os.cpu_count() or 1) if args.jobs is None else args.jobs)
    import torch

    # The networks are tiny: extra intra-op threads only add synchronisation (as in `cogail eval`).
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        figure = KINDS[experiment.kind](experiment, runs, dataset_root)
    finally:
        torch.set_num_threads(threads)

    results = {
        "experiment": experiment.name,
        "title": experiment.title,
        "kind": experiment.kind,
        "budget": args.budget,
        "recipe": harness.plain({"path": experiment.path, "budget": vars(budget)}),
        "seeds": list(range(seeds)),
        "dataset": str(dataset_root),
        "versions": harness.versions(),
        "runs": [run.describe() for run in runs],
        "numbers": figure.numbers,
    }
    command = f"cogail reproduce {args.name} --budget {args.budget} --seeds {seeds}"
    trainer = runs[0].trainer
    # Long-flag trainers (the role detector) take no budget preset: their length is in the settings.
    trained_by = " ".join(
        ["cogail", *trainer.command, *([] if trainer.long_flags else [f"budget={budget.budget}"])]
    )
    report = [
        f"# {experiment.title}",
        "",
        f"`{command}` ({len(runs)} training runs: {len(experiment.variants)} variants x {seeds} seeds; "
        f"budget `{args.budget}` = `{trained_by}` on dataset `{budget.dataset}`"
        + (f" with {' '.join(f'{k}={v}' for k, v in budget.train.items())}" if budget.train else "")
        + ").",
        "",
        *([experiment.caption.strip(), ""] if experiment.caption else []),
        *[f"![{name}]({name})" for name in figure.files],
        "",
        *figure.report,
        "",
        f"Runs: `{runs_dir}`. Every number, the settings and versions: `results.json`.",
        "",
    ]
    return harness.write_outputs(output_dir, results, "\n".join(report), figure.files)
