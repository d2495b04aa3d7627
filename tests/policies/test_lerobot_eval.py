"""`lerobot-eval` runs a saved checkpoint on `--env.type=cogail_fetch` with no plugin flag."""

from __future__ import annotations

import pytest
from lerobot.policies.factory import make_policy, make_pre_post_processors

from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.policies import CogailConfig


@pytest.mark.slow
def test_lerobot_eval_scores_a_saved_cogail_checkpoint(make_tiny_dataset, tmp_path, lerobot_eval):
    meta = open_dataset(make_tiny_dataset(num_train=2, num_heldout=0)).meta
    config = CogailConfig(device="cpu", z_seed=0)
    policy = make_policy(config, ds_meta=meta)
    checkpoint = tmp_path / "pretrained_model"
    for part in (policy, *make_pre_post_processors(config, dataset_stats=meta.stats)):
        part.save_pretrained(checkpoint)

    out = tmp_path / "eval"
    overall = lerobot_eval(
        checkpoint,
        out,
        "--env.type=cogail_fetch",
        "--env.episode_length=20",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        env={"SDL_VIDEODRIVER": "dummy"},
    )
    assert overall["n_episodes"] == 2
    assert overall["pc_success"] == 0.0  # an untrained policy cannot finish in 20 steps
    assert len(list((out / "videos").rglob("*.mp4"))) == 2
