"""The ``cogail`` command: one entry point whose sub-commands live beside the code they drive.

Each sub-command is a function ``main(argv: list[str]) -> int`` (or the one named after a colon) in a
module imported only when used, so ``cogail --help`` stays fast.
"""

from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "dataset": ("cogail_lerobot.data.commands", "build, convert and inspect datasets"),
    "train": ("cogail_lerobot.gail.commands", "train a policy from a preset (Co-GAIL, alpha-1, baselines)"),
    "eval": ("cogail_lerobot.evaluation.protocols", "evaluate checkpoints: replay, partner, strategy-switch"),
    "demo": ("cogail_lerobot.demo", "run the main job end to end on the built-in default"),
    "reproduce": ("cogail_lerobot.reproduce.commands", "the paper's experiments: runs, figures, reports"),
    "viz": ("cogail_lerobot.viz.commands", "rerun recordings: dataset episodes, rollouts, strategy space"),
    "role-detector": ("cogail_lerobot.role_detection.commands", "alpha-2: role detector and role switch"),
    "push": ("cogail_lerobot.hub", "share a checkpoint folder on the Hugging Face Hub as it is"),
    "record": ("cogail_lerobot.humans.commands:record", "two people record demonstrations, game window"),
    "play": ("cogail_lerobot.humans.commands:play", "play the game with a trained robot as your partner"),
}


def _usage() -> str:
    lines = ["usage: cogail <command> [options]", "", "commands:"]
    lines += [f"  {name:<10} {help_}" for name, (_, help_) in COMMANDS.items()]
    lines += ["", "Run `cogail <command> --help` for a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"cogail: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module_name, _, function = COMMANDS[name][0].partition(":")
    command = getattr(importlib.import_module(module_name), function or "main")
    return int(command(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
