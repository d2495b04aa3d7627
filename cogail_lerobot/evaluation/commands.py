"""``cogail eval``: evaluate a checkpoint.

``cogail eval replay --policy.path=CKPT --dataset.root=DIR [--output_dir OUT]`` replays every held-out
demonstration of the dataset against the checkpoint's robot (Co-GAIL's replay protocol, see
``cogail_lerobot.evaluation.replay``) and writes ``OUT/replay_eval.json`` with the success rate (also per
role) and each episode's outcome and length. The env (2D-Fetch-Quest or the robosuite handover) is the
dataset's, read from its ``robot_type``; ``--env.type`` names it for datasets from elsewhere.

``cogail eval replay --robot=scripted --dataset.root=DIR`` seats the scripted demonstrator's robot instead
of a checkpoint (either env; noise seeds the dataset never used): the protocol's reference for a robot
that plays the demonstrations' behaviour but not each demo's exact timing.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2
RESULT_FILE = "replay_eval.json"


def _parser() -> argparse.ArgumentParser:
    from cogail_lerobot.envs.simulators import TRAINING_ENVS

    parser = argparse.ArgumentParser(prog="cogail eval", description="Evaluate a trained checkpoint.")
    protocols = parser.add_subparsers(dest="protocol", required=True)
    replay = protocols.add_parser(
        "replay",
        help="replay held-out demos: the human half open-loop, the robot from the policy",
        description=(__doc__ or "").strip(),
    )
    replay.add_argument(
        "--policy.path",
        dest="policy_path",
        type=Path,
        help="checkpoint dir (a pretrained_model folder, e.g. OUT/checkpoints/last/pretrained_model)",
    )
    replay.add_argument(
        "--robot",
        choices=("policy", "scripted"),
        default="policy",
        help="who plays the robot: the checkpoint (default) or the env's scripted demonstrator",
    )
    replay.add_argument(
        "--partner_seed_base",
        type=int,
        default=None,
        help="first noise seed of the scripted robot (default: the evaluation partners' block)",
    )
    replay.add_argument(
        "--dataset.root",
        dest="dataset_root",
        type=Path,
        help="dataset folder (default: $HF_LEROBOT_HOME/<--dataset.repo_id>)",
    )
    replay.add_argument(
        "--dataset.repo_id", dest="dataset_repo_id", help="dataset repo id (default: read from the dataset)"
    )
    replay.add_argument(
        "--split", default="heldout", help="split of the dataset to replay (default: heldout)"
    )
    replay.add_argument(
        "--episodes",
        type=int,
        default=0,
        help="replay this many of the split's demos, spread over its roles and strategies (default: all)",
    )
    replay.add_argument(
        "--output_dir",
        type=Path,
        help="where to write replay_eval.json (default: outputs/eval/<time>_replay)",
    )
    replay.add_argument(
        "--hold_steps",
        type=int,
        default=0,
        help="steps the human stands still after its demo ends (default: 0, the original's strict end)",
    )
    replay.add_argument(
        "--env.type",
        dest="env_type",
        choices=sorted(TRAINING_ENVS),
        help="env to replay in (default: the dataset's, from its robot_type)",
    )
    replay.add_argument("--policy.device", dest="device", default="cpu", help="torch device (default: cpu)")
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exit_:  # --help, or a usage error argparse has already reported
        return int(exit_.code or 0)
    try:
        report, path = run_replay(args)
    except (ValueError, FileNotFoundError, KeyError) as error:
        print(f"cogail eval {args.protocol}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    by_strategy = report.get("success_rate_by_strategy", {})
    per = (
        f" (per strategy: {', '.join(f'{s} {v:.2f}' for s, v in by_strategy.items())})" if by_strategy else ""
    )
    print(
        f"replay success {report['success_rate']:.3f} over {report['num_episodes']} episodes{per} -> {path}"
    )
    return 0


def run_replay(args: argparse.Namespace) -> tuple[dict, Path]:
    """Load the checkpoint and the split, replay, write the JSON report; returns it and its path."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import get_policy_class

    import cogail_lerobot  # noqa: F401  (registers the policy types)
    from cogail_lerobot.data.metadata import load_metadata
    from cogail_lerobot.data.recipes import default_root
    from cogail_lerobot.envs.simulators import TRAINING_ENVS
    from cogail_lerobot.evaluation.replay import (
        load_replay_demos,
        replay_evaluate,
        scripted_reference,
        spread_episodes,
    )

    if args.robot == "policy":
        if args.policy_path is None:
            raise ValueError("Name the checkpoint to replay: --policy.path=CKPT (or --robot=scripted).")
        if not (args.policy_path / "config.json").is_file():
            raise FileNotFoundError(
                f"{args.policy_path} is not a policy checkpoint (no config.json); pass a pretrained_model "
                "folder, e.g. OUTPUT_DIR/checkpoints/last/pretrained_model."
            )
    if args.dataset_root is None and args.dataset_repo_id is None:
        raise ValueError("Name the dataset: --dataset.root=DIR or --dataset.repo_id=REPO_ID.")
    root = args.dataset_root or default_root(args.dataset_repo_id)
    metadata = load_metadata(root)
    repo_id = args.dataset_repo_id or metadata.repo_id
    split = metadata.split
    if args.split not in split:
        raise ValueError(f"Dataset at {root} has no split {args.split!r}; it has {sorted(split)}.")
    dataset = LeRobotDataset(repo_id, root=root, video_backend="pyav")
    if args.episodes < 0:
        raise ValueError(f"--episodes must be >= 0 (0 replays the whole split), got {args.episodes}.")
    episodes = spread_episodes(list(split[args.split]), args.episodes)
    env = TRAINING_ENVS[args.env_type] if args.env_type else None
    demos = load_replay_demos(dataset, episodes, env)

    if args.robot == "scripted":
        result, seeds = scripted_reference(demos, metadata, args.partner_seed_base, args.hold_steps)
        who = {"policy": "scripted demonstrator", "policy_type": None, "robot_seeds": seeds.tolist()}
    else:
        config = PreTrainedConfig.from_pretrained(args.policy_path)
        config.device = args.device
        policy = get_policy_class(config.type).from_pretrained(args.policy_path, config=config)
        if (config.state_dim, config.action_dim) != (demos.env.state_dim, demos.env.action_dim):
            raise ValueError(
                f"{args.policy_path} acts on {config.state_dim}-D states and {config.action_dim}-D actions, "
                f"but the dataset's env, {demos.env.name}, has {demos.env.state_dim} and "
                f"{demos.env.action_dim}; evaluate it on a dataset of the env it was trained in."
            )
        result = replay_evaluate(policy, demos, hold_steps=args.hold_steps)
        who = {"policy": str(args.policy_path), "policy_type": config.type}

    report = {
        **who,
        "dataset": str(root),
        "split": args.split,
        "env": demos.env.name,
        "hold_steps": args.hold_steps,
        **result.to_dict(episodes),
    }
    output_dir = args.output_dir or Path("outputs/eval") / f"{dt.datetime.now():%Y-%m-%d/%H-%M-%S}_replay"
    output_dir.mkdir(parents=True, exist_ok=True)
    path = output_dir / RESULT_FILE
    partial = path.with_suffix(".json.partial")
    partial.write_text(json.dumps(report, indent=2) + "\n")
    partial.replace(path)
    return report, path
