"""What the interactive protocols share: their command line, checkpoints, dataset, and the files they write.

Every protocol writes into its output folder ``results.json`` (every number, the config, package
versions and seeds), ``report.md`` (a short summary that embeds the plots) and the plots as PNG. All of
them are written into a staging folder first and moved into place together, so a failed evaluation
leaves no half-written report.
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib.metadata
import json
import math
import platform
import shutil
import sys
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from lerobot.envs.configs import EnvConfig

    from cogail_lerobot.data.metadata import DatasetMetadata
    from cogail_lerobot.envs.simulators import TrainingEnv
    from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy

EXIT_BAD_INPUT = 2
RESULTS_FILE = "results.json"
REPORT_FILE = "report.md"
VERSIONED_PACKAGES = ("lerobot_policy_cogail", "lerobot", "torch", "numpy", "scikit-learn", "matplotlib")


ROBOTS = ("policy", "scripted")
"""Who plays the robot in the protocols that offer ``--robot``: the checkpoints, or the env's scripted
demonstrator (the reference a policy is read against)."""


@dataclass
class LoadedPolicy:
    """A checkpoint to evaluate, with what the results say about it; no policy (and no path) stands for
    the env's scripted robot."""

    path: Path | None
    policy: CogailPolicy | None
    train_seed: int | None
    """The ``seed`` of the training run, read from the checkpoint's ``train_config.json`` when present."""

    def describe(self) -> dict:
        if self.policy is None:
            return {"path": "scripted", "type": "scripted", "train_seed": None}
        return {"path": str(self.path), "type": self.policy.config.type, "train_seed": self.train_seed}


def add_common_arguments(parser: argparse.ArgumentParser, protocol: str, robots: bool = False) -> None:
    """Checkpoints, dataset, seeds, output folder and device, as every protocol reads them; with
    ``robots``, ``--robot`` too (then ``--policy.path`` is needed only for ``--robot=policy``)."""
    parser.add_argument(
        "--policy.path",
        dest="policy_paths",
        metavar="CKPT",
        type=Path,
        nargs="+",
        action="extend",
        required=not robots,
        default=[],
        help="checkpoint dir(s) (pretrained_model folders); several = one per training seed, and the "
        "results get a 95%% t-interval over them",
    )
    if robots:
        parser.add_argument(
            "--robot",
            choices=ROBOTS,
            default="policy",
            help="who plays the robot: the checkpoints (default) or the env's scripted demonstrator",
        )
    parser.add_argument(
        "--dataset.root",
        dest="dataset_root",
        metavar="DIR",
        type=Path,
        help="dataset folder (default: by its repo id)",
    )
    parser.add_argument(
        "--dataset.repo_id", dest="dataset_repo_id", help="dataset repo id (default: read from the dataset)"
    )
    parser.add_argument("--split", default="heldout", help="held-out split of the dataset (default: heldout)")
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[0],
        help="evaluation seeds: each draws its own partner noise and self-play codes (default: 0)",
    )
    parser.add_argument(
        "--output_dir", type=Path, help=f"where results go (default: outputs/eval/<time>_{protocol})"
    )
    parser.add_argument("--policy.device", dest="device", default="cpu", help="torch device (default: cpu)")


def load_robots(args: argparse.Namespace, env: TrainingEnv) -> list[LoadedPolicy]:
    """The robots ``--robot`` and ``--policy.path`` name: the env's scripted robot, or each checkpoint."""
    if args.robot == "scripted":
        if args.policy_paths:
            raise ValueError("--robot=scripted plays the scripted demonstrator; drop --policy.path.")
        return [LoadedPolicy(None, None, None)]
    if not args.policy_paths:
        raise ValueError("Name the checkpoint(s): --policy.path=CKPT (or --robot=scripted).")
    return load_policies(args.policy_paths, args.device, env)


def load_policies(paths: list[Path], device: str, env: TrainingEnv | None = None) -> list[LoadedPolicy]:
    """Each checkpoint as a co-policy that can play ``env`` (default: 2D-Fetch-Quest)."""
    from cogail_lerobot.envs.simulators import FETCH_QUEST
    from cogail_lerobot.policies.loading import check_co_policy, load_policy

    loaded = []
    for path in paths:
        policy = load_policy(path, device)
        check_co_policy(policy, env or FETCH_QUEST, str(path))
        train_config = path / "train_config.json"
        seed = json.loads(train_config.read_text()).get("seed") if train_config.is_file() else None
        loaded.append(LoadedPolicy(path, policy, seed))
    return loaded


def open_eval_dataset(args: argparse.Namespace):
    """(dataset, root, metadata, episode indices of ``args.split``) of the dataset the flags name; its
    env is ``dataset_env_of(dataset)``."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from cogail_lerobot.data.metadata import load_metadata
    from cogail_lerobot.data.recipes import default_root

    if args.dataset_root is None and args.dataset_repo_id is None:
        raise ValueError("Name the dataset: --dataset.root=DIR or --dataset.repo_id=REPO_ID.")
    root = args.dataset_root or default_root(args.dataset_repo_id)
    metadata = load_metadata(root)
    split = metadata.split
    if args.split not in split or not split[args.split]:
        raise ValueError(
            f"Dataset at {root} has no episodes in split {args.split!r}; its splits are {sorted(split)}."
        )
    repo_id = args.dataset_repo_id or metadata.repo_id
    dataset = LeRobotDataset(repo_id, root=root, video_backend="pyav")
    return dataset, root, metadata, list(split[args.split])


def eval_env_config(env: TrainingEnv, metadata: DatasetMetadata, root: Path, max_steps: int) -> EnvConfig:
    """The env config of the episodes an evaluation on the dataset at ``root`` plays: its step cap, and
    what the dataset was made with (the handover: the arms' controller; ``TrainingEnv.for_dataset``)."""
    from lerobot.envs.configs import EnvConfig

    config = EnvConfig.get_choice_class(env.env_type)(episode_length=max_steps)
    return env.for_dataset(config, metadata.provenance, f"Dataset at {root}")


def dataset_env_of(dataset) -> TrainingEnv:
    """The env a cogail dataset was recorded in, from its ``robot_type``."""
    from cogail_lerobot.envs.simulators import dataset_env

    return dataset_env(dataset.meta.robot_type, f"Dataset {dataset.repo_id!r} at {dataset.root}")


def versions() -> dict[str, str]:
    """Python and the versions of the packages the numbers depend on."""
    found = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


def plain(value):
    """``value`` with numpy scalars and arrays as Python ones, NaN as None and paths as strings (JSON)."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def config_of(args: argparse.Namespace) -> dict:
    return plain(vars(args))


def default_output_dir(protocol: str) -> Path:
    return Path("outputs/eval") / f"{dt.datetime.now():%Y-%m-%d/%H-%M-%S}_{protocol}"


@contextmanager
def staged_outputs(output_dir: Path) -> Iterator[Path]:
    """A staging folder whose files move into ``output_dir`` when the block ends without an error."""
    output_dir.mkdir(parents=True, exist_ok=True)
    stage = output_dir / f".partial-{dt.datetime.now():%H%M%S%f}"
    stage.mkdir()
    try:
        yield stage
        for path in sorted(stage.iterdir()):
            path.replace(output_dir / path.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def write_outputs(
    output_dir: Path, results: dict, report: str, figures: Mapping[str, Callable[[Path], None]]
) -> Path:
    """Write the figures (each ``draw(path)``), ``report.md`` and ``results.json``; returns the latter."""
    with staged_outputs(output_dir) as stage:
        for name, draw in figures.items():
            draw(stage / name)
        (stage / REPORT_FILE).write_text(report)
        (stage / RESULTS_FILE).write_text(json.dumps(plain(results), indent=2) + "\n")
    return output_dir / RESULTS_FILE


def pyplot():
    """matplotlib's pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def percent(rate: float | None) -> str:
    return "n/a" if rate is None or not math.isfinite(rate) else f"{100 * rate:.1f}%"


def interval(ci: list[float]) -> str:
    low, high = ci
    if not (math.isfinite(low) and math.isfinite(high)):
        return "n/a"
    return f"[{100 * low:.1f}, {100 * high:.1f}]"


def protocol_main(
    name: str,
    description: str,
    add_arguments: Callable[[argparse.ArgumentParser], None],
    run: Callable[[argparse.Namespace], str],
    argv: list[str] | None,
    robots: bool = False,
) -> int:
    """Parse ``argv`` for protocol ``name``, run it, print its summary line; bad input exits 2. With
    ``robots`` the protocol offers ``--robot`` (see ``add_common_arguments``)."""
    parser = argparse.ArgumentParser(
        prog=f"cogail eval {name}",
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_common_arguments(parser, name, robots)
    add_arguments(parser)
    try:
        args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exit_:  # --help, or a usage error argparse has already reported
        return int(exit_.code or 0)
    import torch

    # The networks are tiny: extra intra-op threads only add synchronisation (the trainer runs on one).
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        print(run(args))
    except (ValueError, FileNotFoundError, KeyError) as error:
        print(f"cogail eval {name}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        torch.set_num_threads(threads)
    return 0
