"""alpha-2's whole recipe: split the demonstrations by role, train one policy per role, train the detector,
assemble the role switch.

    OUT/datasets/role_<r>/            the dataset's role-r episodes, its splits kept (train / held-out)
    OUT/shared/                       (warm_start=shared) a `cogail train` run on all the demonstrations
    OUT/role_<r>/                     a `cogail train` run on that subset (checkpoints, metrics, curves)
    OUT/detector/                     `cogail role-detector train` on the whole dataset's train split
                                      (or on ``detector_dataset``'s)
    OUT/pretrained_model/             the assembled cogail_role_switch checkpoint

The role subsets are written with the project's own writer, not LeRobot's ``split_dataset`` /
``delete_episodes``: those copy the LeRobot files only, so a subset would lose ``meta/cogail.json`` (the
train / held-out split and the per-episode labels) and its renumbered episodes would no longer match it.
Each role policy is the best held-out replay checkpoint of its run when the run evaluated one, else its
last. The assembled checkpoint is written under a temporary name and renamed when complete.

By default (``warm_start=shared``) each role policy is fine-tuned from one policy trained on the whole
dataset, for a tenth of the budget's env steps and without a second behaviour-cloning pass. Trained
from scratch on its half of the demonstrations (``warm_start=none``, the paper's literal recipe), the
Fetch-Quest role-1 policy of 1.5M env steps never won with the scripted human, and no robot reached
more than 20%. Fine-tuned for 600k steps from the Fig. 7 policies, the role switch won 73% over 5
seeds, as often as the upper bound told the true role (``docs/results.md``, Fig. 10).
``warm_start=CKPT`` fine-tunes from a checkpoint trained before.
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import draccus
import numpy as np
from lerobot.configs import PreTrainedConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.utils.constants import (
    ACTION,
    CHECKPOINTS_DIR,
    LAST_CHECKPOINT_LINK,
    OBS_STATE,
    PRETRAINED_MODEL_DIR,
)

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.data.metadata import EpisodeRecord, load_metadata
from cogail_lerobot.data.writer import write_dataset
from cogail_lerobot.policies.cogail_role_detector.configuration_cogail_role_detector import (
    CogailRoleDetectorConfig,
)
from cogail_lerobot.policies.cogail_role_switch.configuration_cogail_role_switch import CogailRoleSwitchConfig
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.role_detection.training import DetectorTrainResult, train_detector

DETECTOR_PREFIX = "detector."
"""Overrides for the detector: its config fields and ``epochs`` / ``batch_size``."""
SWITCH_PREFIX = "role_switch."
"""Overrides for the assembled role switch's config (``switch_rule``, ``confidence``)."""
DETECTOR_TRAINING = {"epochs": int, "batch_size": int}
BEST_DIR = "best"
SHARED_RUN = "shared"
FINE_TUNE_SHARE = 10
"""A fine-tuned role run gets 1/FINE_TUNE_SHARE of the budget's env steps (at least one update)."""


@dataclass
class RoleSwitchRun:
    """What ``train_role_switch`` produced."""

    output_dir: Path
    checkpoint: Path
    """The assembled ``cogail_role_switch`` checkpoint."""
    role_checkpoints: list[Path]
    """The role policy checkpoint assembled for each role."""
    detector: DetectorTrainResult
    warm_start: Path | None
    """The checkpoint both role runs were fine-tuned from; None when they trained from scratch."""


def train_role_switch(
    env: str,
    budget: str,
    output_dir: str | Path,
    seed: int = 0,
    policy: str = "cogail_alpha1",
    overrides: Sequence[str] = (),
    progress: bool = True,
    warm_start: str = SHARED_RUN,
    fine_tune_env_steps: int | None = None,
    detector_dataset: str | None = None,
) -> RoleSwitchRun:
    """Train and assemble a role-switching robot for ``env`` (a ``cogail train`` env preset name).

    Args:
        env: Env preset of ``cogail train`` (``fetch_quest``, ``handover``); its recipe gives the dataset.
        budget: Budget of the role policies' training runs (``tiny``, ``small``, ``paper``).
        output_dir: Folder of the whole run; must not exist yet (or be empty).
        seed: Seed of both role runs and of the detector.
        policy: Policy preset of the role policies (``cogail`` or ``cogail_alpha1``).
        overrides: ``key=value`` arguments. ``detector.<field>=v`` sets a detector config field or its
            ``epochs`` / ``batch_size``; ``role_switch.<field>=v`` a field of the assembled config
            (``switch_rule``, ``confidence``); anything else goes to both role runs as to ``cogail train``
            (e.g. ``dataset.root=DIR``, ``dataset=fetch_quest_tiny``, ``total_env_steps=...``).
        progress: Show progress bars.
        warm_start: Where the role runs start: ``shared`` (train one policy on the whole dataset with the
            budget first, then fine-tune it per role), ``none`` (each role from scratch, with the budget),
            or a checkpoint folder of the role policies' type to fine-tune.
        fine_tune_env_steps: Env steps of each fine-tuned role run; default a tenth of the budget's.
        detector_dataset: The detector's dataset, if not the role policies': a dataset folder or a
            recipe name (built at LeRobot's default place if missing), e.g. ``fetch_quest_large``, whose
            320 train demos lift the detector from 93-98% to 97-100% of fetch_quest's held-out episodes.
    """
    from cogail_lerobot.gail.parsing import parse_config
    from cogail_lerobot.gail.presets import expand_short_form
    from cogail_lerobot.gail.trainer import prepare_dataset, train

    output_dir = Path(output_dir).expanduser()
    if output_dir.exists() and any(output_dir.iterdir()):
        raise FileExistsError(f"{output_dir} already exists and is not empty; choose another output_dir.")
    detector_args, switch_fields, trainer_args = _route_overrides(overrides)
    detector_config, detector_training = _detector_settings(detector_args)
    base = [f"policy={policy}", f"env={env}", f"budget={budget}", f"seed={seed}", *trainer_args]

    def run_config(name: str, extra: Sequence[str] = ()):
        return parse_config(expand_short_form([*base, f"output_dir={output_dir / name}", *extra]))

    first = run_config(SHARED_RUN)
    init = _warm_start_checkpoint(warm_start, policy)
    dataset = prepare_dataset(first)
    # Resolved (and built) before any training, so that a wrong name stops the recipe at once.
    detector_root = (
        dataset.root if detector_dataset is None else _detector_dataset_root(detector_dataset, progress)
    )
    # An env that stages a given role (the handover) must play each run's own role only.
    env_has_roles = hasattr(first.env, "role")
    subsets = write_role_subsets(dataset, output_dir / "datasets", progress=progress)
    if warm_start == SHARED_RUN:
        init = _role_checkpoint(train(first).output_dir)
    fine_tune = []
    if init is not None:
        steps = fine_tune_env_steps or _fine_tune_steps(first.total_env_steps, first.steps_per_update)
        fine_tune = [f"policy.path={init}", "bc_epochs=0", f"total_env_steps={steps}"]
    role_checkpoints = []
    for role, (root, repo_id) in enumerate(subsets):
        extra = [f"dataset.root={root}", f"dataset.repo_id={repo_id}", *fine_tune]
        if env_has_roles:
            extra.append(f"env.role={role}")
        result = train(run_config(f"role_{role}", extra))
        role_checkpoints.append(_role_checkpoint(result.output_dir))
    detector = train_detector(
        detector_root,
        output_dir / "detector",
        detector_config,
        seed=seed,
        progress=progress,
        **detector_training,
    )
    checkpoint = assemble_checkpoint(
        detector.checkpoint, role_checkpoints, output_dir / PRETRAINED_MODEL_DIR, **switch_fields
    )
    return RoleSwitchRun(output_dir, checkpoint, role_checkpoints, detector, init)


def _warm_start_checkpoint(warm_start: str, policy: str) -> Path | None:
    """The checkpoint of ``warm_start=CKPT``, checked to be one of ``policy``'s type before anything is
    trained; None for the others."""
    from cogail_lerobot.gail.presets import check_checkpoint_type, load_policy_preset

    if warm_start in (SHARED_RUN, "none"):
        return None
    path = Path(warm_start).expanduser()
    if not (path / "config.json").is_file():
        raise FileNotFoundError(
            f"warm_start={warm_start} is neither `shared`, `none` nor a checkpoint (no config.json there); "
            "pass a pretrained_model folder, e.g. RUN/checkpoints/best/pretrained_model."
        )
    check_checkpoint_type(str(path), load_policy_preset(policy)["type"], policy)
    return path


def _detector_dataset_root(name: str, progress: bool) -> Path:
    """A dataset folder as given, or a recipe's dataset at LeRobot's default place, built if missing."""
    from cogail_lerobot.data.recipes import build_if_missing, default_root, load_recipe

    path = Path(name).expanduser()
    if (path / "meta" / "info.json").is_file():
        return path
    recipe = load_recipe(name)
    return build_if_missing(recipe, default_root(recipe.repo_id), progress=progress)


def _fine_tune_steps(total_env_steps: int, steps_per_update: int) -> int:
    updates = max(1, total_env_steps // steps_per_update // FINE_TUNE_SHARE)
    return updates * steps_per_update


def write_role_subsets(
    dataset: LeRobotDataset, output_dir: str | Path, progress: bool = True
) -> list[tuple[Path, str]]:
    """Write one dataset per role (``output_dir/role_<r>``, repo id ``<repo_id>_role<r>``) holding the
    episodes of that role, each split of the source kept; returns (root, repo id) per role."""
    meta = load_metadata(dataset.root)
    records = sorted(meta.episodes, key=lambda record: record.episode_index)
    roles = sorted({record.role for record in records})
    if roles != list(range(len(roles))) or len(roles) < 2:
        raise ValueError(
            f"Dataset {dataset.repo_id!r} at {dataset.root} has roles {roles}; a role switch needs episodes "
            "of every role 0, 1, ... (at least two)."
        )
    episodes = _read_episodes(dataset, records)
    names = {key: dataset.meta.features[key]["names"] for key in (OBS_STATE, ACTION)}
    subsets = []
    for role in roles:
        mine = [i for i, record in enumerate(records) if record.role == role]
        split: dict[str, list[int]] = {}
        for position, i in enumerate(mine):
            split.setdefault(meta.split_of[records[i].episode_index], []).append(position)
        if not split.get("train"):
            raise ValueError(f"Dataset {dataset.repo_id!r} has no train episodes of role {role}.")
        root, repo_id = Path(output_dir) / f"role_{role}", f"{dataset.repo_id}_role{role}"
        write_dataset(
            [episodes[i] for i in mine],
            root=root,
            repo_id=repo_id,
            fps=dataset.meta.fps,
            split=split,
            state_names=names[OBS_STATE],
            action_names=names[ACTION],
            robot_type=dataset.meta.robot_type,
            provenance={
                # What made the episodes (the handover's arms' controller is read from these).
                **{key: meta.provenance[key] for key in ("recipe", "sessions") if key in meta.provenance},
                "role_subset_of": {"repo_id": dataset.repo_id, "root": str(dataset.root), "role": role},
                "source_episodes": [records[i].episode_index for i in mine],
            },
            progress=progress,
        )
        subsets.append((root, repo_id))
    return subsets


def assemble_checkpoint(
    detector_path: str | Path,
    role_policy_paths: Sequence[str | Path],
    output_dir: str | Path,
    device: str = "cpu",
    **config_fields,
) -> Path:
    """Write a ``cogail_role_switch`` checkpoint at ``output_dir`` from trained part checkpoints (the
    detector's and one Co-GAIL policy's per role, in role order); returns ``output_dir``."""
    output_dir = Path(output_dir).expanduser()
    if output_dir.exists() and any(output_dir.iterdir()):
        raise FileExistsError(f"{output_dir} already exists and is not empty; choose another output_dir.")
    detector = _load(detector_path, device)
    policy = CogailRoleSwitchPolicy.assemble(
        detector, [_load(path, device) for path in role_policy_paths], device=device, **config_fields
    )
    output_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{output_dir.name}.partial-", dir=output_dir.parent))
    try:
        policy.save_pretrained(staging)
        for processor in make_pre_post_processors(policy.config):
            processor.save_pretrained(staging)
        if output_dir.exists():
            output_dir.rmdir()
        staging.rename(output_dir)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return output_dir


def _load(path: str | Path, device: str):
    path = Path(path).expanduser()
    if not (path / "config.json").is_file():
        raise FileNotFoundError(
            f"{path} is not a checkpoint (no config.json); pass a pretrained_model folder, e.g. "
            "RUN/checkpoints/last/pretrained_model or DETECTOR_RUN/pretrained_model."
        )
    config = PreTrainedConfig.from_pretrained(path)
    config.device = device
    return get_policy_class(config.type).from_pretrained(path, config=config, strict=True)


def _read_episodes(dataset: LeRobotDataset, records: Sequence[EpisodeRecord]) -> list[Episode]:
    """The dataset's episodes, in the order of ``records``, with the labels its metadata holds."""
    keys = [OBS_STATE, ACTION, "episode_index", "task_index"]
    columns = dataset.hf_dataset.with_format("numpy", columns=keys)[:]
    tasks = {int(row.task_index): str(name) for name, row in dataset.meta.tasks.iterrows()}
    order = np.argsort(columns["episode_index"], kind="stable")
    owner = columns["episode_index"][order]
    bounds = np.searchsorted(owner, [[r.episode_index, r.episode_index + 1] for r in records])
    episodes = []
    for record, (start, stop) in zip(records, bounds, strict=True):
        rows = order[start:stop]
        episodes.append(
            Episode(
                states=columns[OBS_STATE][rows].astype(np.float32),
                actions=columns[ACTION][rows].astype(np.float32),
                success=record.success,
                strategy=record.strategy,
                role=record.role,
                task=tasks[int(columns["task_index"][rows[0]])],
                source_id=record.source_id,
            )
        )
    return episodes


def _role_checkpoint(run_dir: Path) -> Path:
    checkpoints = Path(run_dir) / CHECKPOINTS_DIR
    best = checkpoints / BEST_DIR / PRETRAINED_MODEL_DIR
    return best if best.is_dir() else checkpoints / LAST_CHECKPOINT_LINK / PRETRAINED_MODEL_DIR


def _route_overrides(overrides: Sequence[str]) -> tuple[list[str], dict[str, str], list[str]]:
    """Split ``key=value`` overrides into the detector's, the role switch's and the role runs'."""
    detector, switch, trainer = [], {}, []
    for item in overrides:
        key = item.lstrip("-").split("=", 1)[0]
        if key.startswith(DETECTOR_PREFIX):
            detector.append(item.lstrip("-").removeprefix(DETECTOR_PREFIX))
        elif key.startswith(SWITCH_PREFIX):
            if "=" not in item:
                raise ValueError(f"Override {item!r} needs a value: {key}=VALUE.")
            switch[key.removeprefix(SWITCH_PREFIX)] = item.split("=", 1)[1]
        else:
            trainer.append(item)
    unknown = set(switch) - {f.name for f in dataclasses.fields(CogailRoleSwitchConfig)}
    if unknown:
        raise ValueError(
            f"Unknown role_switch fields {sorted(unknown)}; e.g. role_switch.switch_rule=follow."
        )
    if "confidence" in switch:
        switch["confidence"] = float(switch["confidence"])
    return detector, switch, trainer


def _detector_settings(args: list[str]) -> tuple[CogailRoleDetectorConfig, dict[str, int]]:
    """The detector config (parsed by draccus, as LeRobot parses policy flags) and its training options."""
    training, fields = {}, []
    for item in args:
        key, _, value = item.partition("=")
        if key in DETECTOR_TRAINING:
            training[key] = DETECTOR_TRAINING[key](value)
        else:
            fields.append(f"--{item}")
    return draccus.parse(CogailRoleDetectorConfig, args=fields), training
