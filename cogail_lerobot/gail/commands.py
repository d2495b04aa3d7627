"""``cogail train``: train a Co-GAIL policy (or a baseline) with the adversarial trainer.

Short form: ``cogail train policy=cogail_alpha1 env=fetch_quest [budget=tiny|small|paper] [key=value ...]``
Long form, as lerobot-train: ``cogail train --policy.type=cogail --dataset.repo_id=... --output_dir=...``.
Both can be mixed; explicit flags win over what presets and budgets set. ``resume=true`` with an
``output_dir`` continues that run from its last checkpoint.

``policy=cogail_role_switch`` (alpha-2) is more than one GAIL run: it runs the whole role-switch recipe
(``cogail role-detector recipe``: one policy per role, the role detector, the assembled checkpoint).
"""

import sys
from pathlib import Path

from cogail_lerobot.gail.config import GailTrainConfig
from cogail_lerobot.gail.parsing import parse_config

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 1
EXIT_INTERRUPTED = 130
ROLE_SWITCH_PRESET = "cogail_role_switch"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    from cogail_lerobot.gail.presets import expand_short_form, flag_value

    if (
        flag_value([arg if arg.startswith("-") else f"--{arg}" for arg in argv], "policy")
        == ROLE_SWITCH_PRESET
    ):
        from cogail_lerobot.role_detection import commands as role_detection

        if "-h" in argv or "--help" in argv:
            return role_detection.main(["recipe", "--help"])
        # The recipe's own `policy=` is the role policies' preset; the role switch is what it builds.
        pairs = [arg for arg in argv if arg.lstrip("-").split("=", 1)[0] != "policy"]
        return role_detection.recipe_main(pairs, prog="cogail train")
    if "-h" in argv or "--help" in argv:
        _print_help(argv)
        return 0
    try:
        args = _with_resume_path(expand_short_form(argv))
        cfg = parse_config(args)
    except (ValueError, FileNotFoundError, FileExistsError) as error:
        print(f"cogail train: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SystemExit as exit_:  # a flag draccus could not parse; it has printed why
        return int(exit_.code or EXIT_BAD_INPUT)
    return run(cfg)


def run(cfg: GailTrainConfig) -> int:
    """Train with ``cfg``; a diverged run or bad data ends with a message and a non-zero exit code."""
    from lerobot.utils.utils import init_logging

    from cogail_lerobot.gail.trainer import TrainingDiverged, train

    init_logging()
    try:
        result = train(cfg)
    except TrainingDiverged as error:
        print(f"cogail train: {error}", file=sys.stderr)
        return EXIT_DIVERGED
    except (ValueError, FileNotFoundError) as error:
        print(f"cogail train: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(
            f"\ncogail train: interrupted; continue from the last checkpoint with "
            f"`cogail train output_dir={cfg.output_dir} resume=true`.",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    best = "" if result.best_success is None else f", best replay success {result.best_success:.2f}"
    print(
        f"Done: {result.updates} updates, {result.env_steps} env steps{best}; output in {result.output_dir}"
    )
    return 0


def _with_resume_path(args: list[str]) -> list[str]:
    """``--resume=true`` with ``--output_dir`` and no ``--config_path``: resume that run's last checkpoint."""
    from lerobot.configs import parser
    from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK, PRETRAINED_MODEL_DIR

    from cogail_lerobot.gail.presets import flag_value

    resume = (flag_value(args, "resume") or "false").lower() in ("true", "1", "yes")
    if not resume or parser.parse_arg("config_path", args):
        return args
    output_dir = flag_value(args, "output_dir")
    if output_dir is None:
        raise ValueError(
            "resume=true needs the run's output_dir=DIR (or --config_path=.../train_config.json)."
        )
    config = (
        Path(output_dir) / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK / PRETRAINED_MODEL_DIR / "train_config.json"
    )
    if not config.is_file():
        raise FileNotFoundError(f"Nothing to resume in {output_dir}: {config} does not exist.")
    return [*args, f"--config_path={config}"]


def _print_help(argv: list[str]) -> None:
    from lerobot.configs import parser

    from cogail_lerobot.gail.presets import ENVS, available_policy_presets, expand_short_form, shorthands

    lines = [
        "usage: cogail train policy=PRESET env=ENV [budget=tiny|small|paper] [key=value ...] [--key=value]",
        "       cogail train --policy.type=TYPE --dataset.repo_id=REPO [--dataset.root=DIR] [LeRobot flags]",
        "",
        (__doc__ or "").strip().replace("``", ""),
        "",
        "policy presets (policies/<name>.yaml):",
        *[f"  {name:<16}{text}" for name, text in available_policy_presets().items()],
        "",
        "envs (each with its own budgets; settings and network sizes come before the budget):",
    ]
    for name, env in ENVS.items():
        lines.append(f"  {name:<16}--env.type={env.env.env_type}, dataset recipe {env.env.recipe}")
        if env.settings or env.policy:
            lines.append(f"  {'':<16}{shorthands(env.settings)} {shorthands(env.policy, 'policy.')}")
        lines += [f"    budget={budget:<9}{shorthands(flags)}" for budget, flags in env.budgets.items()]
    lines += [
        "",
        "shorthands: dataset=RECIPE builds the dataset from datasets_cfg/RECIPE.yaml when it is missing;",
        "any other key=value is --key=value (e.g. dataset.root=DIR output_dir=DIR seed=1 resume=true).",
        "",
        "all options:",
    ]
    print("\n".join(lines))
    flags = [arg for arg in argv if arg not in ("-h", "--help")]
    try:
        flags = expand_short_form(flags)
    except ValueError:
        flags = []
    import cogail_lerobot  # noqa: F401

    parser.print_scoped_help(GailTrainConfig, flags)
