"""`cogail train ... env=handover` end to end on robosuite at the tiny budget, and the checkpoint it
writes in LeRobot's evaluation loop."""

from __future__ import annotations

import json
import multiprocessing
import shutil
from pathlib import Path

import pytest
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.factory import make_env, make_env_pre_post_processors
from lerobot.envs.utils import close_envs
from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors
from lerobot.scripts.lerobot_eval import eval_policy_all
from safetensors.torch import load_file

from cogail_lerobot.data.metadata import load_metadata, load_split
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.configs import HandoverEnvConfig
from cogail_lerobot.envs.handover.state import ACTION_DIM, HISTORY, STATE_DIM
from cogail_lerobot.gail import commands
from cogail_lerobot.gail import trainer as trainer_module
from cogail_lerobot.gail.curves import read_metrics


def _args(root: Path, out: Path, policy: str = "cogail_alpha1") -> list[str]:
    return [
        f"policy={policy}",
        "env=handover",
        "budget=tiny",
        f"dataset.root={root}",
        f"output_dir={out}",
        "seed=0",
    ]


@pytest.fixture(scope="module")
def tiny_run(handover_tiny_root, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("handover_train") / "run"
    assert commands.main(_args(handover_tiny_root, out)) == 0
    return out


def test_tiny_handover_run_trains_the_handover_networks_against_a_least_squares_discriminator(tiny_run):
    checkpoints = tiny_run / "checkpoints"
    assert sorted(p.name for p in checkpoints.iterdir()) == ["000002", "best", "last"]
    model_dir = checkpoints / "last" / "pretrained_model"
    policy = get_policy_class("cogail_alpha1").from_pretrained(model_dir)
    actor = [layer.out_features for layer in policy.model.actor.net if hasattr(layer, "out_features")]
    assert actor == [64, 128, 128, 64, ACTION_DIM]
    assert policy.model.actor.net[0].in_features == HISTORY * STATE_DIM + 2
    train_config = json.loads((model_dir / "train_config.json").read_text())
    assert train_config["env"]["type"] == "cogail_handover" and train_config["env"]["role"] is None
    assert train_config["env"]["controller"] == "osc_held"  # the dataset's, recorded for later evaluations
    assert train_config["disc_loss"] == "ls"
    disc = load_file(checkpoints / "last" / "training_state" / "discriminator.safetensors")
    assert disc["net.0.weight"].shape == (64, HISTORY * STATE_DIM + ACTION_DIM)
    rows = read_metrics(tiny_run / "metrics.jsonl")
    assert [r["update"] for r in rows] == [1, 2] and [r["env_steps"] for r in rows] == [80, 160]
    assert "replay_success" in rows[1] and "selfplay_failure" in rows[0] and "classifier_loss" in rows[0]
    assert json.loads((checkpoints / "best" / "best.json").read_text())["update"] == 2


def test_training_refuses_another_controller_than_the_datasets(handover_tiny_root, tmp_path, capsys):
    argv = [*_args(handover_tiny_root, tmp_path / "run"), "env.controller=osc"]
    assert commands.main(argv) == commands.EXIT_BAD_INPUT
    assert "recorded with the arms' controller 'osc_held'" in capsys.readouterr().err
    assert not (tmp_path / "run" / "checkpoints").exists()


def test_worker_processes_end_when_training_stops_with_an_error(handover_tiny_root, tmp_path, monkeypatch):
    seen = []

    def fail(*args, **kwargs):
        seen.append(len(multiprocessing.active_children()))
        raise RuntimeError("stopped in the warm start")

    monkeypatch.setattr(trainer_module, "bc_warm_start", fail)
    with pytest.raises(RuntimeError, match="warm start"):
        commands.main(_args(handover_tiny_root, tmp_path / "run", policy="cogail"))
    assert seen and seen[0] >= 2  # the two rollout workers were running
    assert not [p for p in multiprocessing.active_children() if p.is_alive()]


def test_a_resumed_handover_run_continues_its_updates_with_fresh_episodes(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, symlinks=True)
    args = [f"output_dir={run}", "resume=true", "total_env_steps=240", "env_eval_freq=0"]
    assert commands.main(args) == 0
    assert "starts fresh episodes" in capsys.readouterr().err  # LeRobot's logging writes to stderr
    assert (run / "checkpoints" / "last").resolve().name == "000003"
    assert [r["update"] for r in read_metrics(run / "metrics.jsonl")] == [1, 2, 3]


def test_a_fixed_role_trains_and_replays_only_that_roles_episodes(handover_tiny_root, make_tiny_dataset):
    dataset = open_dataset(handover_tiny_root)
    roles = {r.episode_index: r.role for r in load_metadata(handover_tiny_root).episodes}
    split = trainer_module._dataset_split(dataset, role=1)
    assert split["train"] and split["heldout"]
    assert {roles[e] for episodes in split.values() for e in episodes} == {1}
    assert trainer_module._dataset_split(dataset, role=None) == load_split(handover_tiny_root)
    only_role_0 = open_dataset(make_tiny_dataset(num_train=2, num_heldout=1))
    with pytest.raises(ValueError, match="no train episodes of role 1.*--env.role=null"):
        trainer_module._dataset_split(only_role_0, role=1)


def test_a_handover_checkpoint_runs_in_lerobot_evals_loop(tiny_run):
    checkpoint = tiny_run / "checkpoints" / "last" / "pretrained_model"
    config = PreTrainedConfig.from_pretrained(checkpoint)
    config.pretrained_path = checkpoint
    env_cfg = HandoverEnvConfig(episode_length=1, hard_reset=False, render_mode=None)
    envs = make_env(env_cfg, n_envs=1)
    try:
        policy = make_policy(config, env_cfg=env_cfg)
        processors = make_pre_post_processors(config, pretrained_path=checkpoint)
        info = eval_policy_all(envs, policy, *make_env_pre_post_processors(env_cfg, config), *processors, 1)
    finally:
        close_envs(envs)
    assert info["overall"]["n_episodes"] == 1 and info["overall"]["pc_success"] == 0.0


@pytest.mark.slow
def test_lerobot_eval_scores_a_handover_checkpoint(tiny_run, tmp_path, lerobot_eval):
    out = tmp_path / "eval"
    overall = lerobot_eval(
        tiny_run / "checkpoints" / "last" / "pretrained_model",
        out,
        "--env.type=cogail_handover",
        "--env.episode_length=20",
        "--env.role=1",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        env={"MUJOCO_GL": "egl"},
    )
    assert overall["n_episodes"] == 1 and overall["pc_success"] == 0.0
    assert len(list((out / "videos").rglob("*.mp4"))) == 1
