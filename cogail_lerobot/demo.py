"""``cogail demo``: the main job end to end on the built-in default, as ``make demo`` runs it.

demonstrations -> LeRobotDataset -> alpha-1 training (the ``small`` budget) -> replay evaluation ->
rerun recording of the trained policy cooperating with held-out demos, all under one output folder.
A short run shows the trainer at work, not a robot that wins; the last stage plays the shipped alpha-1
checkpoint (``pretrained/fetch_quest/cogail_alpha1``, trained at a larger budget) with the scripted
human and the replayed held-out humans, prints its success and records those episodes for rerun.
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

from cogail_lerobot.evaluation.partners import PARTNER_SEED_BASE
from cogail_lerobot.resources import resource

SHIPPED_CHECKPOINT = resource("pretrained", "fetch_quest", "cogail_alpha1")
"""The shipped alpha-1 checkpoint the demo plays (a LeRobot pretrained_model folder with a model card)."""
STAGES = 7


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="cogail demo", description=__doc__)
    parser.add_argument("--output-dir", type=Path, default=Path("outputs/demo"), help="where everything goes")
    parser.add_argument("--recipe", default="fetch_quest", help="dataset recipe (datasets_cfg/<name>.yaml)")
    parser.add_argument("--policy", default="cogail_alpha1", help="policy preset (policies/<name>.yaml)")
    parser.add_argument("--budget", default="small", choices=("tiny", "small", "paper"), help="train budget")
    parser.add_argument(
        "--shipped",
        type=Path,
        default=SHIPPED_CHECKPOINT,
        help="the shipped checkpoint the last stage plays (default: %(default)s)",
    )
    parser.add_argument(
        "--shipped-episodes",
        type=int,
        default=10,
        help="scripted-partner episodes per strategy (default: 10)",
    )
    args = parser.parse_args(argv)

    from cogail_lerobot.data.recipes import build_dataset, load_recipe, summarize
    from cogail_lerobot.data.writer import load_split
    from cogail_lerobot.envs.fetch_quest.render import render_episode_png

    # Checked first: a missing checkpoint should stop the demo before minutes of work, not after.
    if not (args.shipped / "model.safetensors").is_file():
        raise SystemExit(
            f"cogail demo: no shipped checkpoint at {args.shipped} (model.safetensors missing); pass "
            "--shipped with a pretrained_model folder."
        )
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

    shipped = _play_shipped(args.shipped, dataset_root, out, args.shipped_episodes)
    print(f"\nDone in {time.perf_counter() - started:.0f} s. Open the recordings with:")
    print(f"  rerun {recording}\n  rerun {shipped}")
    print("Play with the shipped robot yourself (a window; WASD moves you):")
    print(f"  cogail play --policy.path {args.shipped}")
    return 0


def _play_shipped(checkpoint: Path, dataset_root: Path, out: Path, episodes: int) -> Path:
    """The shipped checkpoint with the scripted human and the replayed held-out humans: success printed,
    those episodes recorded; returns the recording's path."""
    partner = ["partner", f"--policy.path={checkpoint}", f"--dataset.root={dataset_root}"]
    partner += [
        "--partners",
        "scripted",
        "--episodes",
        str(episodes),
        f"--output_dir={out / 'shipped_partner'}",
    ]
    _stage(5, "the shipped alpha-1 checkpoint with the scripted human", "cogail eval " + shlex.join(partner))
    _run("cogail_lerobot.evaluation.protocols", partner)

    replay = ["replay", f"--policy.path={checkpoint}", f"--dataset.root={dataset_root}"]
    replay.append(f"--output_dir={out / 'shipped_replay'}")
    _stage(6, "the shipped checkpoint with the replayed held-out humans", "cogail eval " + shlex.join(replay))
    _run("cogail_lerobot.evaluation.commands", replay)

    recording = out / "shipped_rollout.rrd"
    viz = [
        "rollout",
        f"--policy.path={checkpoint}",
        "--partner",
        "scripted",
        "--strategy",
        "0",
        "1",
        "2",
        "3",
    ]
    viz += ["--episodes", "4", "--seed", str(PARTNER_SEED_BASE), "--save", str(recording)]
    viz += ["--png", str(out / "shipped_pictures")]
    _stage(
        7,
        "rerun recording of the shipped checkpoint with the scripted human",
        "cogail viz " + shlex.join(viz),
    )
    _run("cogail_lerobot.viz.commands", viz)
    return recording


def _stage(number: int, what: str, command: str) -> None:
    print(f"\n[{number}/{STAGES}] {what}\n      $ {command}", flush=True)


def _run(module: str, argv: list[str]) -> None:
    """Run one of the project's sub-commands in-process; stop the demo if it fails."""
    import importlib

    code = importlib.import_module(module).main(argv)
    if code:
        raise SystemExit(f"cogail demo: the stage above failed (exit code {code}).")
