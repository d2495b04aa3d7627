"""``cogail viz``: play dataset episodes, policy rollouts and the strategy space back in rerun.

    cogail viz dataset --dataset.root=DIR [--episode N ... | --split NAME]
    cogail viz rollout --policy.path=CKPT [--partner self|replay|scripted] [--episodes N] [--seed S]
                       [--env fetch_quest|handover] [--role 0|1] [--max_steps N] [--strategy S ...]
                       [--dataset.root=DIR [--episode N ... | --split NAME]]
    cogail viz latent  --policy.path=CKPT --dataset.root=DIR [--split heldout]

Each writes an .rrd file by default (``--save FILE.rrd``, or a default name in ``--output-dir``, the
current folder unless given), headless, with its layout inside; open it with ``rerun FILE.rrd``.
``--spawn`` streams to a native viewer instead, ``--serve`` to rerun's web viewer (for a remote machine).
Bad input prints one line to stderr and exits with code 2.
"""

from __future__ import annotations

import argparse
import pkgutil
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from cogail_lerobot.envs.simulators import TrainingEnv
    from cogail_lerobot.viz.dataset import EpisodeFrames
    from cogail_lerobot.viz.recording import Output
    from cogail_lerobot.viz.rollout import ReplayDemo

EXIT_BAD_INPUT = 2


def build_parser() -> argparse.ArgumentParser:
    from cogail_lerobot.envs.simulators import ENVS, FETCH_QUEST

    parser = argparse.ArgumentParser(
        prog="cogail viz",
        description="Record dataset episodes, policy rollouts and the strategy space for rerun.",
    )
    commands = parser.add_subparsers(dest="command", required=True)

    dataset = commands.add_parser(
        "dataset",
        help="dataset episodes: the scene, actions, labels and metadata",
        description="Record dataset episodes: the task's scene with both agents and their trails, a plot "
        "per action column and of the strategy and role labels, and the episode's metadata.",
    )
    _add_dataset(dataset, required=True)
    chosen = dataset.add_mutually_exclusive_group()
    chosen.add_argument(
        "--episode", dest="episodes", type=int, nargs="+", metavar="N", help="episode indices (default: 0)"
    )
    chosen.add_argument("--split", help="record every episode of this split instead (e.g. heldout)")
    _add_output(dataset)

    rollout = commands.add_parser(
        "rollout",
        help="live policy rollouts in the simulator: the scene, z, ψ's estimate, reward, success",
        description="Run a checkpoint in the batched simulator and record its episodes. Partners: self "
        "(the policy plays both agents, z drawn from the prior), replay (the human replays held-out demos "
        "from their own first scenes and ψ infers z every step, as in the replay evaluation), scripted "
        "(the scripted demonstrator's human plays alone, closed-loop, and ψ infers z from its actions). A "
        "cogail_role_switch checkpoint (replay or scripted) also records its detector's role probabilities, "
        "the acting role and the partner's true role.",
    )
    _add_policy(rollout)
    rollout.add_argument(
        "--env", default=FETCH_QUEST.name, choices=tuple(ENVS), help="environment (default: %(default)s)"
    )
    rollout.add_argument(
        "--partner",
        default="self",
        choices=("self", "replay", "scripted"),
        help="who plays the human (default: self)",
    )
    rollout.add_argument("--episodes", type=int, default=4, help="number of episodes (default: 4)")
    rollout.add_argument(
        "--role",
        type=int,
        choices=(0, 1),
        help="handover only: who gives, 0 the human or 1 the robot (default: 0; a replay takes each demo's)",
    )
    rollout.add_argument("--max_steps", type=int, default=300, help="episode step cap (default: %(default)s)")
    rollout.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the self-play codes z; with --partner scripted, episode i's partner draws its "
        "variation (and its handover scene) from seed SEED + i (default: 0; the recipes' demonstrations "
        "use seeds from 0 on, so pick e.g. 1000000000 for a partner the policy never saw)",
    )
    rollout.add_argument(
        "--strategy",
        dest="strategies",
        type=int,
        nargs="+",
        metavar="S",
        help="--partner scripted: the partner's strategy per episode, cycled over the episodes "
        "(default: 0 1 2 3)",
    )
    _add_dataset(rollout, required=False)
    demos = rollout.add_mutually_exclusive_group()
    demos.add_argument(
        "--episode",
        dest="demo_episodes",
        type=int,
        nargs="+",
        metavar="N",
        help="--partner replay: replay these dataset episodes (default: the first --episodes of --split)",
    )
    demos.add_argument("--split", help="split the replayed demos come from (default: heldout)")
    rollout.add_argument(
        "--discriminator",
        type=Path,
        help="discriminator weights whose logit is logged as the reward (default: the GAIL checkpoint's own, "
        "CKPT/../training_state/discriminator.safetensors, when present)",
    )
    rollout.add_argument(
        "--png",
        type=Path,
        metavar="DIR",
        help="Fetch-Quest: also draw each episode (both agents' paths over its last frame) to "
        "DIR/rollout_<i>.png",
    )
    _add_output(rollout)

    latent = commands.add_parser(
        "latent",
        help="ψ's codes of held-out demos, coloured by strategy label (the strategy space)",
        description="Infer ψ's strategy code at every frame of a split's episodes (from the dataset's "
        "history and the human's action) and plot the codes as 2D points coloured by strategy label.",
    )
    _add_policy(latent)
    _add_dataset(latent, required=True)
    latent.add_argument(
        "--split", default="heldout", help="split whose episodes are encoded (default: heldout)"
    )
    _add_output(latent)
    return parser


def _add_dataset(parser: argparse.ArgumentParser, required: bool) -> None:
    names = parser.add_mutually_exclusive_group(required=required)
    names.add_argument("--dataset.root", dest="dataset_root", type=Path, help="dataset folder")
    names.add_argument(
        "--dataset.repo_id",
        dest="dataset_repo_id",
        help="dataset repo id, found at $HF_LEROBOT_HOME/<repo id>",
    )


def _add_policy(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy.path",
        dest="policy_path",
        required=True,
        type=Path,
        help="checkpoint dir (a pretrained_model folder, e.g. OUT/checkpoints/last/pretrained_model)",
    )
    parser.add_argument("--policy.device", dest="device", default="cpu", help="torch device (default: cpu)")


def _add_output(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--save", type=Path, metavar="FILE.rrd", help="write the recording to this file")
    where.add_argument(
        "--spawn", action="store_true", help="stream to a native rerun viewer instead of a file"
    )
    where.add_argument(
        "--serve", action="store_true", help="serve rerun's web viewer instead of writing a file"
    )
    parser.add_argument(
        "--output-dir",
        type=Path,
        default=Path("."),
        help="folder of the default file name (default: current)",
    )
    parser.add_argument("--web-port", type=int, help="web viewer port with --serve (default: 9090)")
    parser.add_argument("--grpc-port", type=int, help="gRPC port with --serve (default: 9876)")


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exit_:  # --help, or a usage error argparse has already reported
        return int(exit_.code or 0)
    try:
        message = _run(args)
    except (ValueError, OSError, KeyError) as error:
        print(f"cogail viz {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(message)
    return 0


def _run(args: argparse.Namespace) -> str:
    root = _dataset_root(args)
    if args.command == "dataset":
        from cogail_lerobot.viz.dataset import record_dataset

        output, path = _output(args, _dataset_file_name(root, args))
        indices = record_dataset(root, output, episodes=args.episodes, split=args.split)
        return _done(f"{len(indices)} dataset episode(s)", path)
    policy = _load_policy(args)
    if args.command == "rollout":
        return _rollout(args, policy, root)
    return _latent(args, policy, root)


def _rollout(args: argparse.Namespace, policy, root: Path | None) -> str:
    from cogail_lerobot.envs.simulators import ENVS, FETCH_QUEST, env_named
    from cogail_lerobot.viz.rollout import (
        check_policy,
        co_policy,
        discriminator_config,
        discriminator_reads_code,
        find_discriminator,
        load_discriminator,
        record_rollouts,
        run_rollouts,
    )

    env = env_named(args.env)
    if args.role is not None and env.strategy_sets_role:
        raise ValueError(
            f"--role sets who plays which role in the scene; in --env {env.name} the role "
            f"({env.role_meaning}) is part of the strategy. Drop --role."
        )
    if args.png is not None and env.episode_picture is None:
        pictured = " and ".join(e.title for e in ENVS.values() if e.episode_picture is not None)
        raise ValueError(f"--png draws {pictured} episodes; --env {env.name} has no picture. Drop --png.")
    if args.role is not None and args.partner == "replay":
        raise ValueError("--role is each replayed demo's own (its role label); drop --role.")
    if args.strategies is not None and args.partner != "scripted":
        raise ValueError(
            "--strategy sets the scripted partner's strategies; pass it with --partner scripted."
        )
    if (args.demo_episodes is not None or args.split is not None) and args.partner != "replay":
        raise ValueError("--episode and --split pick the demos to replay; pass them with --partner replay.")
    policy = check_policy(policy, str(args.policy_path), args.env)
    # A role switch's parts share the co-policy's sizes; its own config names the checkpoint's type.
    config, sizes = policy.config, co_policy(policy).config
    # fps None: the env's own control rate, unless a replayed dataset says otherwise.
    demos, fps, provenance = None, None, None
    if args.partner == "replay":
        demos, fps, provenance = _replay_demos(args, root)
    disc_path = args.discriminator or find_discriminator(args.policy_path)
    disc = None
    if disc_path is not None:
        loss, hidden = discriminator_config(args.policy_path)
        code_dim = co_policy(policy).config.latent_dim if discriminator_reads_code(args.policy_path) else 0
        obs_dim = sizes.history * sizes.state_dim
        disc = load_discriminator(disc_path, obs_dim, sizes.action_dim, loss, hidden, code_dim)
        disc.to(co_policy(policy).model.log_std.device)
    episodes = run_rollouts(
        policy,
        args.partner,
        args.episodes,
        demos,
        seed=args.seed,
        discriminator=disc,
        max_steps=args.max_steps,
        env=args.env,
        role=args.role or 0,
        strategies=args.strategies,
        provenance=provenance,
    )
    # The default env's recordings keep their untagged names.
    env_tag = "" if env is FETCH_QUEST else f"{env.name}_"
    output, path = _output(args, f"rollout_{env_tag}{config.type}_{args.partner}.rrd")
    describe = {
        "policy": args.policy_path,
        "policy type": config.type,
        "partner": args.partner,
        "discriminator": disc_path or "none found: reward not logged (pass --discriminator PATH)",
    }
    if disc is not None:
        describe["discriminator loss"] = disc.loss
    if env is not FETCH_QUEST:
        describe["env"] = env.name
    app_id = f"cogail_viz/rollout/{env_tag}{config.type}/{args.partner}"
    record_rollouts(episodes, output, app_id, describe, fps, args.env)
    if args.png is not None:
        _draw_episodes(episodes, env, args.png)
    wins = sum(e.success for e in episodes)
    return _done(f"{len(episodes)} rollout(s) with partner {args.partner}, {wins} successful", path)


def _draw_episodes(episodes, env: TrainingEnv, folder: Path) -> None:
    """One picture per rollout, drawn as ``env``'s spec says (Fetch-Quest: the agents' paths over the
    episode's last frame)."""
    draw = pkgutil.resolve_name(env.episode_picture)
    folder.mkdir(parents=True, exist_ok=True)
    for i, episode in enumerate(episodes):
        outcome = "won" if episode.success else episode.ended_by
        path = draw(episode.states, folder / f"rollout_{i}.png")
        print(f"drew rollout {i} ({outcome}) -> {path}")


def _replay_demos(
    args: argparse.Namespace, root: Path | None
) -> tuple[list[ReplayDemo], float, Mapping[str, Any]]:
    """The dataset episodes to replay (``--episode``, else the first ``--episodes`` of ``--split``), the
    dataset's frame rate and its provenance, after checking that they are episodes of ``--env``."""
    from cogail_lerobot.data.metadata import load_metadata
    from cogail_lerobot.viz.dataset import load_episodes, select_episodes
    from cogail_lerobot.viz.rollout import ReplayDemo

    if root is None:
        raise ValueError("--partner replay replays a dataset's demos: pass --dataset.root=DIR.")
    dataset, data_env = _open_viz_dataset(root)
    if data_env.name != args.env:
        raise ValueError(
            f"Dataset at {root} holds {data_env.name} episodes, but the rollouts run in --env {args.env}; "
            f"pass --env {data_env.name} with a checkpoint trained there, or a {args.env} dataset."
        )
    total = dataset.meta.total_episodes
    if args.demo_episodes is not None:
        indices = select_episodes(root, total, args.demo_episodes, None)
    else:
        indices = select_episodes(root, total, None, args.split or "heldout")[: args.episodes]
    frames = load_episodes(dataset, root, indices)
    if data_env.scenes_from_seeds:
        unseeded = [f.index for f in frames if not isinstance(f.info["source id"], int)]
        if unseeded:
            raise ValueError(
                f"Dataset at {root} does not record the seeds of episodes {unseeded[:5]} (meta/cogail.json), "
                f"which a {data_env.name} replay needs to set up their first scenes; rebuild it with "
                "`cogail dataset build`."
            )
    demos = [
        ReplayDemo(
            index=f.index,
            actions=f.actions,
            strategy=int(f.strategy[0]),
            role=int(f.role[0]),
            seed=f.info["source id"] if isinstance(f.info["source id"], int) else -1,
        )
        for f in frames
    ]
    return demos, dataset.meta.fps, load_metadata(root).provenance


def _latent(args: argparse.Namespace, policy, root: Path) -> str:
    from cogail_lerobot.viz.latent import check_latent, record_latent

    check_latent(policy, str(args.policy_path))
    _, frames = _split_episodes(root, args.split)
    output, path = _output(args, f"latent_{policy.config.type}_{root.name}_{args.split}.rrd")
    describe = {
        "policy": args.policy_path,
        "policy type": policy.config.type,
        "dataset": root,
        "split": args.split,
    }
    app_id = f"cogail_viz/latent/{policy.config.type}/{root.name}/{args.split}"
    record_latent(policy, frames, output, app_id, describe)
    return _done(f"ψ codes of {len(frames)} episode(s) of split {args.split!r}", path)


def _split_episodes(root: Path, split: str) -> tuple[LeRobotDataset, list[EpisodeFrames]]:
    """The dataset at ``root`` and every episode of ``split``, checked for the features the views read."""
    from cogail_lerobot.viz.dataset import load_episodes, select_episodes

    dataset, _ = _open_viz_dataset(root)
    indices = select_episodes(root, dataset.meta.total_episodes, None, split)
    return dataset, load_episodes(dataset, root, indices)


def _open_viz_dataset(root: Path) -> tuple[LeRobotDataset, TrainingEnv]:
    """The dataset at ``root`` and its env, checked for the features the views read."""
    from cogail_lerobot.data.writer import open_dataset
    from cogail_lerobot.viz.dataset import check_features

    dataset = open_dataset(root)
    return dataset, check_features(dataset, f"Dataset at {root}")


def _load_policy(args: argparse.Namespace):
    from cogail_lerobot.policies.loading import load_policy

    return load_policy(args.policy_path, args.device)


def _dataset_root(args: argparse.Namespace) -> Path | None:
    from cogail_lerobot.data.recipes import default_root

    if getattr(args, "dataset_root", None) is not None:
        return args.dataset_root.expanduser()
    if getattr(args, "dataset_repo_id", None) is not None:
        return default_root(args.dataset_repo_id)
    return None


def _dataset_file_name(root: Path, args: argparse.Namespace) -> str:
    what = (
        f"split_{args.split}" if args.split else "episode_" + "-".join(map(str, (args.episodes or [0])[:8]))
    )
    return f"{root.name}_{what}.rrd"


def _output(args: argparse.Namespace, default_name: str) -> tuple[Output, Path | None]:
    from cogail_lerobot.viz.recording import Output

    if args.spawn or args.serve:
        return Output(
            spawn=args.spawn, serve=args.serve, web_port=args.web_port, grpc_port=args.grpc_port
        ), None
    path = args.save if args.save is not None else args.output_dir / default_name
    return Output(save=path), path


def _done(what: str, path: Path | None) -> str:
    return f"recorded {what} -> {path}" if path is not None else f"streamed {what}"
