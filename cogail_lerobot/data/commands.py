"""``cogail dataset``: build datasets from recipes, convert Co-GAIL's original demos, summarise a dataset.

Bad input (an unknown recipe, an existing destination, a malformed demo file) prints one line to
stderr and exits with code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

ORIGINAL_RECIPE = "cogail_original_fetch"
EXIT_BAD_INPUT = 2


def _parser() -> argparse.ArgumentParser:
    from cogail_lerobot.data.recipes import RECIPES_DIR, available_recipes

    parser = argparse.ArgumentParser(
        prog="cogail dataset",
        description="Build, convert and inspect the project's LeRobotDatasets (v3, state only, with "
        "per-frame strategy and role labels and a train/held-out split in meta/cogail.json).",
    )
    commands = parser.add_subparsers(dest="command", required=True)

    def add_destination(sub: argparse.ArgumentParser, root_help: str, root_required: bool) -> None:
        sub.add_argument("--root", type=Path, required=root_required, help=root_help)
        sub.add_argument("--repo-id", help="repo id stored in the dataset (default: the recipe's)")
        sub.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --root")
        sub.add_argument("--quiet", action="store_true", help="no progress bar")

    build = commands.add_parser(
        "build",
        help="build a dataset from a recipe",
        description=f"Build a dataset from a recipe: a name in {RECIPES_DIR} "
        f"({', '.join(available_recipes())}) or a path to a recipe yaml. Prints a summary at the end.",
    )
    build.add_argument("recipe", help="recipe name or path to a recipe yaml")
    add_destination(
        build,
        "dataset folder to write (default: $HF_LEROBOT_HOME/<repo id>, where LeRobotDataset(repo_id) "
        "finds it)",
        root_required=False,
    )

    convert = commands.add_parser(
        "convert-original",
        help="convert Co-GAIL's original 2D-Fetch-Quest demo files",
        description="Convert Co-GAIL's original demo files (one <id>.txt per demo, 14 numbers per line) "
        f"with the split and strategy labels of a recipe (default: {ORIGINAL_RECIPE}).",
    )
    convert.add_argument("src", type=Path, metavar="SRC_DIR", help="folder holding the <id>.txt demo files")
    add_destination(convert, "dataset folder to write", root_required=True)
    convert.add_argument(
        "--recipe", default=ORIGINAL_RECIPE, help=f"recipe with source: original (default: {ORIGINAL_RECIPE})"
    )

    info = commands.add_parser(
        "info",
        help="summarise a dataset",
        description="Episodes per split, strategy and role, frames, mean length, success rate and fps.",
    )
    info.add_argument("--root", type=Path, required=True, help="dataset folder")
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exit_:  # --help, or a usage error argparse has already reported
        return int(exit_.code or 0)
    try:
        return _run(args)
    except (ValueError, OSError, RuntimeError) as error:
        print(f"cogail dataset {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _run(args: argparse.Namespace) -> int:
    from cogail_lerobot.data.recipes import build_dataset, load_recipe, summarize

    if args.command == "info":
        print(summarize(args.root))
        return 0
    recipe = load_recipe(args.recipe)
    if args.command == "convert-original":
        if recipe.source != "original":
            raise ValueError(
                f"recipe {recipe.name!r} has source {recipe.source!r}; convert-original needs a recipe "
                "with source: original."
            )
        recipe = dataclasses.replace(recipe, src=str(args.src))
    dataset = build_dataset(
        recipe, root=args.root, repo_id=args.repo_id, overwrite=args.overwrite, progress=not args.quiet
    )
    print(summarize(dataset.root))
    return 0
