"""Builders for the role-detection tests: a toy dataset whose roles the human's first moves give away."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from cogail_lerobot.data.episode import Episode
from cogail_lerobot.data.writer import write_dataset
from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, STATE_NAMES
from cogail_lerobot.policies import CogailRoleDetectorConfig
from cogail_lerobot.role_detection.training import DetectorTrainResult, train_detector


def role_episodes(
    num: int, steps: int = 15, seed: int = 0, roles: Sequence[int] | None = None
) -> list[Episode]:
    """``num`` episodes, roles alternating unless given: the human drifts right in role 0 and left in role
    1 for the first few steps, then moves at random; the robot always moves at random."""
    rng = np.random.default_rng(seed)
    episodes = []
    for i in range(num):
        role, length = (i % 2 if roles is None else roles[i]), steps + i % 3
        actions = rng.uniform(-0.5, 0.5, (length, len(ACTION_NAMES))).astype(np.float32)
        actions[:4, 0] = (0.6 if role == 0 else -0.6) + rng.normal(0, 0.1, 4)
        episodes.append(
            Episode(
                states=rng.uniform(0, 1, (length, len(STATE_NAMES))).astype(np.float32),
                actions=actions,
                success=True,
                strategy=role,
                role=role,
                task="toy roles",
                source_id=i,
            )
        )
    return episodes


def write_role_dataset(
    root: Path, num_train: int = 12, num_heldout: int = 6, steps: int = 15, roles: Sequence[int] | None = None
) -> Path:
    """Write a role-separable toy dataset at ``root`` (train split first, then held-out); returns it."""
    total = num_train + num_heldout
    write_dataset(
        role_episodes(total, steps, roles=roles),
        root=root,
        repo_id="cogail/toy_roles",
        fps=10,
        split={"train": list(range(num_train)), "heldout": list(range(num_train, total))},
        state_names=STATE_NAMES,
        action_names=ACTION_NAMES,
        progress=False,
    )
    return root


@pytest.fixture
def make_role_dataset(tmp_path: Path) -> Callable[..., Path]:
    """``make_role_dataset(num_train=12, num_heldout=6, steps=15, roles=None)``: a fresh toy dataset."""
    return lambda **sizes: write_role_dataset(tmp_path / "roles", **sizes)


@pytest.fixture(scope="session")
def trained_detector(tmp_path_factory) -> tuple[DetectorTrainResult, Path]:
    """A detector trained (40 epochs) on the toy dataset once per session, and that dataset's root."""
    root = write_role_dataset(tmp_path_factory.mktemp("toy") / "roles")
    config = CogailRoleDetectorConfig(device="cpu")
    out = tmp_path_factory.mktemp("detector") / "run"
    return train_detector(root, out, config, epochs=40, seed=0, progress=False), root


@pytest.fixture(scope="session")
def tiny_recipe(tmp_path_factory) -> tuple[Path, Path]:
    """The whole recipe once per session through its command, at the tiny budget on the tiny Fetch-Quest
    recipe: (run folder, full dataset root)."""
    from cogail_lerobot.role_detection import commands

    base = tmp_path_factory.mktemp("recipe")
    run, root = base / "run", base / "fetch_quest_tiny"
    argv = ["recipe", "env=fetch_quest", "budget=tiny", f"output_dir={run}", "seed=0", "policy=cogail_alpha1"]
    argv += ["dataset=fetch_quest_tiny", f"dataset.root={root}", "detector.epochs=5", "detector.device=cpu"]
    assert commands.main(argv) == 0
    return run, root
