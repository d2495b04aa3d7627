"""``cogail role-detector``: alpha-2's role detector and role-switching robot.

    cogail role-detector train --dataset.root=DIR --output_dir=DIR [--epochs N] [--seed S] [--batch_size B]
                               [--detector.use_state=true] [--detector.rnn=lstm] [--detector.<field>=V ...]
    cogail role-detector assemble --detector.path=DIR --role_policy.paths DIR0 DIR1 --output_dir=DIR
                                  [--switch_rule follow|commit] [--confidence P]
    cogail role-detector recipe env=fetch_quest budget=tiny|small|paper output_dir=DIR [seed=S]
                                [policy=cogail_alpha1|cogail] [warm_start=shared|none|CKPT]
                                [fine_tune_env_steps=N] [detector_dataset=RECIPE|DIR]
                                [detector.<field>=V] [role_switch.<field>=V]
                                [any `cogail train` key=value ...]

``train`` fits the detector on the train split and reports its held-out accuracy per prefix length (see
``role_detection.training``); ``assemble`` packs a detector and one policy per role into one
``cogail_role_switch`` checkpoint; ``recipe`` does everything from the dataset on (see
``role_detection.recipe``). The assembled robot is evaluated by ``cogail eval role-switch``.

Bad input prints one line to stderr and exits with code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2
DETECTOR_FLAG = "--detector."
RECIPE_KEYS = (
    "env",
    "budget",
    "output_dir",
    "seed",
    "policy",
    "warm_start",
    "fine_tune_env_steps",
    "detector_dataset",
)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cogail role-detector",
        description="alpha-2: train the role detector and assemble the role-switching robot "
        "(`cogail eval role-switch` evaluates it).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=(__doc__ or "").strip(),
    )
    commands = parser.add_subparsers(dest="command", required=True)

    train = commands.add_parser(
        "train",
        help="train the role detector on a dataset's train split",
        description="Train the role detector; any --detector.<field>=V sets a field of its config (n_roles, "
        "use_state, sequence_length, rnn, hidden_dim, optimizer_lr, optimizer_weight_decay, device).",
    )
    train.add_argument("--dataset.root", dest="dataset_root", type=Path, required=True, help="dataset folder")
    train.add_argument("--output_dir", type=Path, required=True, help="folder to write (must not exist)")
    train.add_argument("--epochs", type=int, default=100, help="training epochs (default: 100, the paper's)")
    train.add_argument("--batch_size", type=int, default=16, help="episodes per minibatch (default: 16)")
    train.add_argument("--seed", type=int, default=0, help="seed of the initialisation and shuffling")
    train.add_argument("--split.train", dest="train_split", default="train", help="split to train on")
    train.add_argument("--split.eval", dest="eval_split", default="heldout", help="split to measure")
    train.add_argument(
        "--torch_threads", type=int, default=1, help="torch threads while training (default: 1)"
    )

    assemble = commands.add_parser("assemble", help="pack a detector and per-role policies into a checkpoint")
    assemble.add_argument("--detector.path", dest="detector_path", type=Path, required=True)
    assemble.add_argument(
        "--role_policy.paths",
        dest="role_paths",
        type=Path,
        nargs="+",
        required=True,
        help="one Co-GAIL checkpoint (pretrained_model folder) per role, in role order",
    )
    assemble.add_argument("--output_dir", type=Path, required=True, help="checkpoint folder to write")
    assemble.add_argument("--switch_rule", choices=("follow", "commit"), help="default: the config's")
    assemble.add_argument("--confidence", type=float, help="probability at which commit locks (the config's)")

    recipe = commands.add_parser(
        "recipe",
        help="split by role, train both role policies and the detector, assemble",
        description="The whole alpha-2 recipe (key=value arguments, as `cogail train`): "
        "env=fetch_quest|handover budget=tiny|small|paper output_dir=DIR [seed=S] "
        "[policy=cogail_alpha1|cogail, the role policies' preset; `cogail train policy=cogail_role_switch` "
        "uses cogail_alpha1] [warm_start=shared|none|CKPT: fine-tune the role policies from one policy "
        "trained on all demos first (default), train each from scratch, or fine-tune a checkpoint] "
        "[fine_tune_env_steps=N, default a tenth of the budget's] "
        "[detector_dataset=RECIPE|DIR: train the detector on another dataset, e.g. fetch_quest_large] "
        "[detector.<field>=V, detector.epochs=N] [role_switch.switch_rule=follow|commit] "
        "[any `cogail train` key=value, for both role runs].",
    )
    recipe.add_argument("args", nargs="*", metavar="key=value")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    detector_flags = [
        arg for arg in argv if arg.startswith(DETECTOR_FLAG) and not arg.startswith("--detector.path")
    ]
    try:
        args = _parser().parse_args([arg for arg in argv if arg not in detector_flags])
    except SystemExit as exit_:  # --help, or a usage error argparse has already reported
        return int(exit_.code or 0)
    import cogail_lerobot  # noqa: F401  (registers the policy types)

    try:
        message = COMMANDS[args.command](args, detector_flags)
    except (ValueError, FileNotFoundError, FileExistsError) as error:
        print(f"cogail role-detector {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(message)
    return 0


def _train(args: argparse.Namespace, detector_flags: list[str]) -> str:
    import draccus

    from cogail_lerobot.policies.cogail_role_detector.configuration_cogail_role_detector import (
        CogailRoleDetectorConfig,
    )
    from cogail_lerobot.role_detection.training import train_detector

    fields = [f"--{flag.removeprefix(DETECTOR_FLAG)}" for flag in detector_flags]
    try:
        config = draccus.parse(CogailRoleDetectorConfig, args=fields)
    except SystemExit as exit_:
        raise ValueError(f"bad --detector.* flag among {detector_flags}") from exit_
    result = train_detector(
        args.dataset_root,
        args.output_dir,
        config,
        epochs=args.epochs,
        batch_size=args.batch_size,
        seed=args.seed,
        train_split=args.train_split,
        eval_split=args.eval_split,
        torch_threads=args.torch_threads,
    )
    lines = [f"role detector -> {result.checkpoint}"]
    for name, evaluation in (("train", result.train), ("held-out", result.heldout)):
        if evaluation is not None:
            summary = evaluation.to_dict()
            lines.append(
                f"{name}: accuracy {summary['accuracy']:.3f} over {summary['num_episodes']} episodes, 95% "
                f"from step {summary['steps_to_95pct']}, mean decision step {summary['mean_decision_step']}"
            )
    return "\n".join(lines)


def _assemble(args: argparse.Namespace, detector_flags: list[str]) -> str:
    from cogail_lerobot.role_detection.recipe import assemble_checkpoint

    fields = {
        k: v for k, v in (("switch_rule", args.switch_rule), ("confidence", args.confidence)) if v is not None
    }
    path = assemble_checkpoint(args.detector_path, args.role_paths, args.output_dir, **fields)
    return f"cogail_role_switch checkpoint -> {path}"


def _recipe(args: argparse.Namespace, detector_flags: list[str]) -> str:
    return run_recipe([*args.args, *detector_flags])


def recipe_main(pairs: list[str], prog: str = "cogail role-detector recipe") -> int:
    """The whole recipe from ``key=value`` pairs, with this command's messages and exit codes; also
    what ``cogail train policy=cogail_role_switch ...`` runs."""
    import cogail_lerobot  # noqa: F401  (registers the policy types)

    try:
        print(run_recipe(pairs))
    except (ValueError, FileNotFoundError, FileExistsError) as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


def run_recipe(pairs: list[str]) -> str:
    """Run ``train_role_switch`` from ``key=value`` (or ``--key=value``) pairs; returns the summary line."""
    from cogail_lerobot.role_detection.recipe import train_role_switch

    pairs = [pair.lstrip("-") for pair in pairs]
    malformed = [pair for pair in pairs if "=" not in pair]
    if malformed:
        raise ValueError(f"Arguments must be key=value, got {malformed}.")
    chosen = {key: value for key, _, value in (pair.partition("=") for pair in pairs) if key in RECIPE_KEYS}
    missing = [key for key in ("env", "budget", "output_dir") if key not in chosen]
    if missing:
        raise ValueError(f"The recipe needs {', '.join(f'{key}=...' for key in missing)}.")
    overrides = [pair for pair in pairs if pair.partition("=")[0] not in RECIPE_KEYS]
    run = train_role_switch(
        env=chosen["env"],
        budget=chosen["budget"],
        output_dir=chosen["output_dir"],
        seed=int(chosen.get("seed", 0)),
        policy=chosen.get("policy", "cogail_alpha1"),
        overrides=overrides,
        warm_start=chosen.get("warm_start", "shared"),
        fine_tune_env_steps=int(chosen["fine_tune_env_steps"]) if "fine_tune_env_steps" in chosen else None,
        detector_dataset=chosen.get("detector_dataset"),
    )
    heldout = run.detector.heldout
    accuracy = "" if heldout is None else f" (detector held-out accuracy {heldout.accuracy:.3f})"
    start = "" if run.warm_start is None else f"; role policies fine-tuned from {run.warm_start}"
    return f"cogail_role_switch checkpoint -> {run.checkpoint}{accuracy}{start}"


COMMANDS = {"train": _train, "assemble": _assemble, "recipe": _recipe}
