"""``cogail demo``: the main job end to end on the built-in default, as ``make demo`` runs it.

Builds the default Fetch-Quest dataset from its recipe, prints its summary and renders one held-out
episode to a PNG, all under one output folder.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from lerobot.utils.constants import OBS_STATE


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="cogail demo", description=__doc__)
    parser.add_argument("--output-dir", type=Path, default=Path("outputs/demo"), help="where everything goes")
    parser.add_argument("--recipe", default="fetch_quest", help="dataset recipe (datasets_cfg/<name>.yaml)")
    args = parser.parse_args(argv)

    from cogail_lerobot.data.recipes import build_dataset, load_recipe, summarize
    from cogail_lerobot.data.writer import load_split
    from cogail_lerobot.envs.fetch_quest.render import render_episode_png

    out = args.output_dir
    dataset_root = out / "dataset"
    print(f"[1/2] Building the {args.recipe!r} dataset at {dataset_root}")
    dataset = build_dataset(load_recipe(args.recipe), root=dataset_root, overwrite=True)
    print(summarize(dataset_root))

    episode = load_split(dataset_root)["heldout"][0]
    start = dataset.meta.episodes["dataset_from_index"][episode]
    end = dataset.meta.episodes["dataset_to_index"][episode]
    states = np.stack([dataset.hf_dataset[i][OBS_STATE].numpy() for i in range(start, end)])
    png = render_episode_png(states, out / f"episode_{episode}.png")
    print(f"[2/2] Rendered held-out episode {episode} ({len(states)} frames) to {png}")
    return 0
