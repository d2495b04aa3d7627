"""``cogail demo``: the main job end to end on the built-in default, as ``make demo`` runs it.

demonstrations -> LeRobotDataset -> alpha-1 training (the ``small`` budget) -> replay evaluation ->
rerun recording of the trained policy cooperating with held-out demos, all under one output folder.
Each stage is the project's own command, so the printed lines show how to run any of them alone.
"""

from __future__ import annotations

import argparse
import shlex
import shutil
import time
from pathlib import Path

import numpy as np
from lerobot.utils.constants import OBS_STATE


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="cogail demo", description=__doc__)
    parser.add_argument("--output-dir", type=Path, default=Path("outputs/demo"), help="where everything goes")
    parser.add_argument("--recipe", default="fetch_quest", help="dataset recipe (datasets_cfg/<name>.yaml)")
    parser.add_argument("--policy", default="cogail_alpha1", help="policy preset (policies/<name>.yaml)")
    parser.add_argument("--budget", default="small", choices=("tiny", "small", "paper"), help="train budget")
    args = parser.parse_args(argv)

    from cogail_lerobot.data.recipes import build_dataset, load_recipe, summarize
    from cogail_lerobot.data.writer import load_split
    from cogail_lerobot.envs.fetch_quest.render import render_episode_png

    out = args.output_dir.resolve()
    dataset_root, train_dir = out / "dataset", out / "train"
    started = time.perf_counter()

    build = f"cogail dataset build {args.recipe} --root {dataset_root}"
    _stage(1, f"build the {args.recipe!r} dataset", build)
    dataset = build_dataset(load_recipe(args.recipe), root=dataset_root, overwrite=True)
    print(summarize(dataset_root))
    episode = load_split(dataset_root)["heldout"][0]
    start, end = (dataset.meta.episodes[key][episode] for key in ("dataset_from_index", "dataset_to_index"))
    states = np.stack([dataset.hf_dataset[i][OBS_STATE].numpy() for i in range(start, end)])
    png = render_episode_png(states, out / f"episode_{episode}.png")
    print(f"Rendered held-out episode {episode} to {png}")

    train = [f"policy={args.policy}", "env=fetch_quest", f"budget={args.budget}"]
    train += [f"dataset.root={dataset_root}", f"output_dir={train_dir}"]
    _stage(2, f"train {args.policy} ({args.budget} budget)", "cogail train " + shlex.join(train))
    shutil.rmtree(train_dir, ignore_errors=True)  # the demo's own previous run: LeRobot refuses to reuse it
    _run("cogail_lerobot.gail.commands", train)
    checkpoint = train_dir / "checkpoints" / "last" / "pretrained_model"

    evaluate = ["replay", f"--policy.path={checkpoint}", f"--dataset.root={dataset_root}"]
    evaluate.append(f"--output_dir={out / 'eval'}")
    _stage(3, "replay evaluation on the held-out demos", "cogail eval " + shlex.join(evaluate))
    _run("cogail_lerobot.evaluation.commands", evaluate)

    recording = out / "rollout.rrd"
    viz = ["rollout", f"--policy.path={checkpoint}", "--partner", "replay", f"--dataset.root={dataset_root}"]
    viz += ["--episodes", "4", "--save", str(recording)]
    _stage(4, "rerun recording of the policy with replayed partners", "cogail viz " + shlex.join(viz))
    _run("cogail_lerobot.viz.commands", viz)

    print(f"\nDone in {time.perf_counter() - started:.0f} s. Open the recording with:\n  rerun {recording}")
    return 0


def _stage(number: int, what: str, command: str) -> None:
    print(f"\n[{number}/4] {what}\n      $ {command}", flush=True)


def _run(module: str, argv: list[str]) -> None:
    """Run one of the project's sub-commands in-process; stop the demo if it fails."""
    import importlib

    code = importlib.import_module(module).main(argv)
    if code:
        raise SystemExit(f"cogail demo: the stage above failed (exit code {code}).")
