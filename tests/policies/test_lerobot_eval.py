"""`lerobot-eval` runs a saved checkpoint on `--env.type=cogail_fetch` with no plugin flag."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from lerobot.policies.factory import make_policy, make_pre_post_processors

from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.policies import CogailConfig


@pytest.mark.slow
def test_lerobot_eval_scores_a_saved_cogail_checkpoint(make_tiny_dataset, tmp_path):
    meta = open_dataset(make_tiny_dataset(num_train=2, num_heldout=0)).meta
    config = CogailConfig(device="cpu", z_seed=0)
    policy = make_policy(config, ds_meta=meta)
    checkpoint = tmp_path / "pretrained_model"
    for part in (policy, *make_pre_post_processors(config, dataset_stats=meta.stats)):
        part.save_pretrained(checkpoint)

    out = tmp_path / "eval"
    command = [
        str(Path(sys.executable).with_name("lerobot-eval")),
        f"--policy.path={checkpoint}",
        "--env.type=cogail_fetch",
        "--env.episode_length=20",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        "--policy.device=cpu",
        f"--output_dir={out}",
    ]
    subprocess.run(command, check=True, env={**os.environ, "SDL_VIDEODRIVER": "dummy"}, timeout=300)
    overall = json.loads((out / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 2
    assert overall["pc_success"] == 0.0  # an untrained policy cannot finish in 20 steps
    assert len(list((out / "videos").rglob("*.mp4"))) == 2
