"""Builders for the trainer tests: tiny-budget command lines and plain LeRobot datasets."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset


@pytest.fixture
def tiny_args(make_tiny_dataset, tmp_path: Path) -> Callable[..., list[str]]:
    """``tiny_args(*extra, policy="cogail", out="run")``: a tiny-budget `cogail train` command line on a
    tiny random-episode dataset (built once per test), writing to ``tmp_path / out``."""
    root = make_tiny_dataset(num_train=4, num_heldout=2, steps=12)

    def args(*extra: str, policy: str = "cogail", out: str = "run") -> list[str]:
        return [
            f"policy={policy}",
            "env=fetch_quest",
            "budget=tiny",
            f"dataset.root={root}",
            "dataset.repo_id=cogail/tiny",
            f"output_dir={tmp_path / out}",
            "seed=0",
            *extra,
        ]

    return args


@pytest.fixture
def make_plain_dataset(tmp_path: Path) -> Callable[..., Path]:
    """``make_plain_dataset(features)``: a one-episode LeRobot dataset with exactly ``features``
    (no cogail split), for datasets the trainer must refuse."""

    def build(features: dict[str, dict]) -> Path:
        root = tmp_path / "plain"
        dataset = LeRobotDataset.create("local/plain", fps=10, features=features, root=root, use_videos=False)
        for _ in range(5):
            dataset.add_frame(
                {key: np.zeros(spec["shape"], dtype=spec["dtype"]) for key, spec in features.items()}
                | {"task": "t"}
            )
        dataset.save_episode()
        dataset.finalize()
        return root

    return build
