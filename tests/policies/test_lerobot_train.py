"""The policies under LeRobot's own training path: real dataset batches, and the lerobot-train command."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import OBS_STATE
from torch.utils.data import DataLoader

from cogail_lerobot.data.schema import STRATEGY_LABEL
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.policies import CogailAlpha1Config, CogailBcConfig, CogailConfig, MaGailConfig
from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy

LEROBOT_TRAIN = Path(sys.executable).parent / "lerobot-train"
OFFLINE_NOTICE = "trains the offline part of the objective"


def test_every_type_trains_on_real_dataset_batches(make_tiny_dataset):
    root = make_tiny_dataset(num_train=4, num_heldout=0)
    meta = open_dataset(root).meta
    for cls in (CogailConfig, CogailAlpha1Config, MaGailConfig, CogailBcConfig):
        torch.manual_seed(0)
        config = cls(device="cpu")
        policy = make_policy(config, ds_meta=meta)
        preprocessor, _ = make_pre_post_processors(config, dataset_stats=meta.stats)
        dataset = open_dataset(root, delta_timestamps=resolve_delta_timestamps(config, meta))
        loader = DataLoader(dataset, batch_size=32, shuffle=True, generator=torch.Generator().manual_seed(0))
        optimizer = config.get_optimizer_preset().build(policy.get_optim_params())
        batch = preprocessor(next(iter(loader)))
        assert batch[OBS_STATE].shape == (32, config.history, 10)
        assert STRATEGY_LABEL in batch
        losses = []
        for _ in range(40):
            loss, info = policy.forward(batch)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(info["loss"])
        assert all(map(torch.isfinite, map(torch.tensor, losses))), config.type
        assert losses[-1] < 0.9 * losses[0], (config.type, losses[0], losses[-1])


@pytest.mark.slow
def test_lerobot_train_runs_the_offline_part_and_leaves_a_loadable_checkpoint(make_tiny_dataset, tmp_path):
    root = make_tiny_dataset(num_train=4, num_heldout=2)
    out = tmp_path / "out"
    common = ["--wandb.enable=false", "--dataset.video_backend=pyav", "--num_workers=0", "--log_freq=10"]
    train = [
        str(LEROBOT_TRAIN),
        "--policy.type=cogail_alpha1",
        "--dataset.repo_id=cogail/tiny",
        f"--dataset.root={root}",
        "--steps=20",
        "--batch_size=32",
        f"--output_dir={out}",
        "--policy.push_to_hub=false",
        "--env_eval_freq=0",
        "--save_freq=20",
        *common,
    ]
    # No --discover_packages_path: LeRobot must find the plugin from the installed distribution alone.
    result = subprocess.run(train, capture_output=True, text=True, env=dict(os.environ), timeout=300)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log[-3000:]
    assert log.count(OFFLINE_NOTICE) == 1
    assert "classifier_loss" in log

    checkpoint = out / "checkpoints" / "000020" / "pretrained_model"
    names = {p.name for p in checkpoint.iterdir()}
    assert {"config.json", "model.safetensors", "policy_preprocessor.json", "train_config.json"} <= names
    policy = CogailAlpha1Policy.from_pretrained(checkpoint)
    assert policy.select_action({OBS_STATE: torch.rand(2, 10)}).shape == (2, 4)

    # Resuming rebuilds the preprocessor from the checkpoint: the labels must still reach the classifier.
    resume = [
        str(LEROBOT_TRAIN),
        "--resume=true",
        f"--config_path={checkpoint / 'train_config.json'}",
        "--steps=30",
        "--save_freq=30",
        *common,
    ]
    result = subprocess.run(resume, capture_output=True, text=True, env=dict(os.environ), timeout=300)
    assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
    assert (out / "checkpoints" / "000030" / "pretrained_model" / "model.safetensors").is_file()
