"""End-to-end tiny-budget training: checkpoints, determinism, resume after a kill, divergence, bad data."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lerobot.policies.factory import get_policy_class
from safetensors.torch import load_file

from cogail_lerobot.envs.fetch_quest.layout import ACTION_NAMES, STATE_NAMES
from cogail_lerobot.gail import commands
from cogail_lerobot.gail import trainer as trainer_module
from cogail_lerobot.gail.curves import read_metrics

KILL_AFTER_CHECKPOINT = """
import os, signal, sys
from cogail_lerobot.gail import commands, trainer

save = trainer.save_training_checkpoint

def save_then_die(cfg, state, *args):
    path = save(cfg, state, *args)
    if state.update == 2:
        os.kill(os.getpid(), signal.SIGKILL)  # no cleanup, no flush: a real crash
    return path

trainer.save_training_checkpoint = save_then_die
sys.exit(commands.main(sys.argv[1:]))
"""


def checkpoint_tensors(checkpoint: Path) -> dict[str, torch.Tensor]:
    """Policy and discriminator tensors of a checkpoint dir."""
    policy = load_file(checkpoint / "pretrained_model" / "model.safetensors")
    disc = load_file(checkpoint / "training_state" / "discriminator.safetensors")
    return {f"policy.{k}": v for k, v in policy.items()} | {f"disc.{k}": v for k, v in disc.items()}


def test_tiny_run_writes_lerobot_checkpoints_and_no_pickles(tiny_args, tmp_path, capsys):
    assert commands.main(tiny_args(policy="cogail_alpha1")) == 0
    out = tmp_path / "run" / "checkpoints"
    assert sorted(p.name for p in out.iterdir()) == ["000002", "000003", "best", "last"]
    assert (out / "last").resolve() == (out / "000003").resolve()
    model = out / "last" / "pretrained_model"
    for name in ("config.json", "model.safetensors", "train_config.json", "policy_preprocessor.json"):
        assert (model / name).is_file(), name
    state = out / "last" / "training_state"
    for name in (
        "training_step.json",
        "rng_state.safetensors",
        "discriminator.safetensors",
        "gail_state.json",
    ):
        assert (state / name).is_file(), name
    assert (state / "policy" / "optimizer_state.safetensors").is_file()
    assert (state / "discriminator" / "optimizer_state.safetensors").is_file()
    assert json.loads((state / "training_step.json").read_text())["step"] == 3
    suffixes = {p.suffix for p in (tmp_path / "run").rglob("*") if p.is_file()}
    assert suffixes <= {".json", ".safetensors", ".jsonl", ".png"}  # no pickles anywhere
    rows = read_metrics(tmp_path / "run" / "metrics.jsonl")
    assert [r["update"] for r in rows] == [1, 2, 3] and "replay_success" in rows[1]
    assert (tmp_path / "run" / "learning_curve.png").stat().st_size > 0
    policy = get_policy_class("cogail_alpha1").from_pretrained(model)
    assert policy.model.classifier is not None
    best = json.loads((out / "best" / "best.json").read_text())
    assert best["update"] == 2 and 0.0 <= best["success"] <= 1.0
    logged = capsys.readouterr().out
    for text in ("update 3/3", "self-play success", "disc acc", "lz_loss", "la_loss", "classifier_loss"):
        assert text in logged


def test_same_seed_gives_the_same_run_and_another_seed_does_not(tiny_args, tmp_path):
    for out, seed in (("a", 0), ("b", 0), ("c", 1)):
        assert commands.main(tiny_args(f"seed={seed}", out=out)) == 0
    a, b, c = (checkpoint_tensors(tmp_path / out / "checkpoints" / "last") for out in "abc")
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_run_killed_after_a_checkpoint_resumes_there_and_ends_as_if_never_stopped(
    tiny_args, tmp_path, compiled
):
    mode = f"compile_losses={str(compiled).lower()}"
    killed = subprocess.run(
        [sys.executable, "-c", KILL_AFTER_CHECKPOINT, *tiny_args(mode, out="killed")],
        capture_output=True,
        text=True,
        env=os.environ | {"PYTHONPATH": str(Path(__file__).resolve().parents[2])},
        timeout=300,
    )
    assert killed.returncode == -9, killed.stderr[-2000:]
    checkpoints = tmp_path / "killed" / "checkpoints"
    assert sorted(p.name for p in checkpoints.iterdir()) == ["000002", "best", "last"]

    assert commands.main([f"output_dir={tmp_path / 'killed'}", "resume=true"]) == 0
    assert (checkpoints / "last").resolve().name == "000003"
    assert [r["update"] for r in read_metrics(tmp_path / "killed" / "metrics.jsonl")] == [1, 2, 3]
    assert commands.main(tiny_args(mode, out="straight")) == 0
    resumed = checkpoint_tensors(checkpoints / "last")
    straight = checkpoint_tensors(tmp_path / "straight" / "checkpoints" / "last")
    assert all(torch.equal(resumed[k], straight[k]) for k in straight)


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_nan_loss_stops_naming_the_loss_and_keeps_the_last_good_checkpoint(
    tiny_args, tmp_path, monkeypatch, capsys, compiled
):
    advantages = trainer_module.compute_advantages
    calls = []

    def poisoned(rollout, *args):
        calls.append(1)
        adv, returns = advantages(rollout, *args)
        return (adv * float("nan"), returns) if len(calls) == 3 else (adv, returns)

    monkeypatch.setattr(trainer_module, "compute_advantages", poisoned)
    assert commands.main(tiny_args(f"compile_losses={str(compiled).lower()}")) == commands.EXIT_DIVERGED
    error = capsys.readouterr().err
    assert "policy_loss" in error and "nan" in error and "update 3" in error
    checkpoints = tmp_path / "run" / "checkpoints"
    assert (checkpoints / "last").resolve().name == "000002"
    assert not (checkpoints / "000003").exists()
    assert not any(p.name.startswith(".partial") for p in checkpoints.iterdir())


def _features(state_dim: int = len(STATE_NAMES), labels: bool = True) -> dict[str, dict]:
    features = {
        "observation.state": {"dtype": "float32", "shape": (state_dim,), "names": None},
        "action": {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": None},
    }
    if labels:
        features["strategy_label"] = {"dtype": "int64", "shape": (1,), "names": None}
    return features


@pytest.mark.parametrize(
    ("policy", "features", "missing"),
    [
        ("cogail_alpha1", _features(labels=False), "strategy_label"),
        ("cogail", _features(state_dim=8), "observation.state"),
    ],
)
def test_dataset_the_policy_cannot_use_stops_before_training_naming_feature_and_recipe(
    policy, features, missing, make_plain_dataset, tmp_path, capsys
):
    root = make_plain_dataset(features)
    args = [f"policy={policy}", "env=fetch_quest", "budget=tiny", f"dataset.root={root}"]
    args += ["dataset.repo_id=local/plain", f"output_dir={tmp_path / 'run'}"]
    assert commands.main(args) == commands.EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert missing in error and "cogail dataset build fetch_quest" in error
    assert not (tmp_path / "run" / "checkpoints").exists()


def test_ma_gail_trains_without_latent_losses_and_bc_only_trains_offline(tiny_args, tmp_path, capsys):
    assert commands.main(tiny_args(policy="ma_gail", out="ma")) == 0
    logged = capsys.readouterr().out
    assert "update 3/3" in logged and "lz_loss" not in logged and "la_loss" not in logged

    assert commands.main(tiny_args(policy="cogail_bc", out="bc")) == 0
    logged = capsys.readouterr().err
    assert "GAIL updates" not in logged
    checkpoints = tmp_path / "bc" / "checkpoints"
    assert (checkpoints / "last").resolve().name == "000002"  # the tiny budget's 2 BC epochs
    assert (checkpoints / "best" / "pretrained_model" / "model.safetensors").is_file()


def test_missing_dataset_is_built_from_its_recipe_at_lerobots_default_place(tmp_path, capsys):
    args = ["policy=cogail", "env=fetch_quest", "dataset=fetch_quest_tiny", "budget=tiny"]
    args += [f"output_dir={tmp_path / 'run'}", "total_env_steps=400"]
    assert commands.main(args) == 0
    out = capsys.readouterr().out
    assert "building it from recipe 'fetch_quest_tiny'" in out
    home = Path(os.environ["HF_LEROBOT_HOME"])
    assert (home / "cogail" / "fetch_quest_tiny" / "meta" / "info.json").is_file()


def test_warm_start_from_a_checkpoint_with_a_preset_begins_from_its_weights(tiny_args, tmp_path, monkeypatch):
    assert commands.main(tiny_args(policy="cogail_alpha1", out="first")) == 0
    checkpoint = tmp_path / "first" / "checkpoints" / "last" / "pretrained_model"
    saved = load_file(checkpoint / "model.safetensors")
    updates = trainer_module._gail_updates
    started_from = {}

    def record_then_update(cfg, state, *args):
        started_from.update({k: v.clone() for k, v in state.policy.state_dict().items()})
        return updates(cfg, state, *args)

    monkeypatch.setattr(trainer_module, "_gail_updates", record_then_update)
    warm = tiny_args(f"policy.path={checkpoint}", "bc_epochs=0", policy="cogail_alpha1", out="warm")
    assert commands.main(warm) == 0
    assert saved.keys() <= started_from.keys()
    assert all(torch.equal(saved[k], started_from[k]) for k in saved)
    assert (tmp_path / "warm" / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()

    mismatched = tiny_args(f"policy.path={checkpoint}", policy="ma_gail", out="wrong")
    assert commands.main(mismatched) == commands.EXIT_BAD_INPUT


def test_psi_code_cloning_and_the_expert_prior_train_and_save_their_settings(tiny_args, tmp_path):
    args = tiny_args("policy.bc_code=psi", "z_prior=expert", policy="cogail_alpha1", out="psi")
    assert commands.main(args) == 0
    model = tmp_path / "psi" / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((model / "config.json").read_text())["bc_code"] == "psi"
    assert json.loads((model / "train_config.json").read_text())["z_prior"] == "expert"


def test_the_expert_prior_without_a_code_is_refused(tiny_args, tmp_path, capsys):
    assert commands.main(tiny_args("z_prior=expert", policy="ma_gail")) == commands.EXIT_BAD_INPUT
    assert "z_prior='expert'" in capsys.readouterr().err


def test_a_code_reading_discriminator_trains_and_viz_scores_its_rollouts(tiny_args, tmp_path):
    from cogail_lerobot.viz.commands import main as viz_main

    args = tiny_args(
        "policy.bc_code=psi", "z_prior=expert", "disc_code=true", policy="cogail_alpha1", out="dc"
    )
    assert commands.main(args) == 0
    state = tmp_path / "dc" / "checkpoints" / "last"
    weights = load_file(state / "training_state" / "discriminator.safetensors")
    assert weights["net.0.weight"].shape[1] == 10 * 10 + 2 + 4  # history, code, joint action
    model = state / "pretrained_model"
    assert (
        viz_main(
            [
                "rollout",
                f"--policy.path={model}",
                "--episodes",
                "1",
                "--max_steps",
                "5",
                "--save",
                str(tmp_path / "r.rrd"),
            ]
        )
        == 0
    )
    assert (tmp_path / "r.rrd").stat().st_size > 0


@pytest.mark.parametrize("policy", ["ma_infogail", "cogail_diayn"])
def test_latent_baselines_train_their_posterior_and_pay_its_bonus(tiny_args, tmp_path, policy):
    assert commands.main(tiny_args(policy=policy, out=policy)) == 0
    rows = read_metrics(tmp_path / policy / "metrics.jsonl")
    assert all("posterior_loss" in row and "lz_loss" not in row and "la_loss" not in row for row in rows)
    assert rows[-1]["posterior_loss"] < rows[0]["posterior_loss"]
    model = tmp_path / policy / "checkpoints" / "last" / "pretrained_model"
    loaded = get_policy_class(policy).from_pretrained(model)
    assert loaded.model.posterior is not None and loaded.model.psi is None
    # The same run without the bonus gets other rewards from the same discriminator scores' start.
    assert commands.main(tiny_args("policy.lambda_info=0", policy=policy, out="nobonus")) == 0
    plain = read_metrics(tmp_path / "nobonus" / "metrics.jsonl")
    assert plain[0]["reward"] != rows[0]["reward"]


def test_latent_baselines_refuse_options_that_read_psi(tiny_args, capsys):
    assert commands.main(tiny_args("disc_code=true", policy="ma_infogail")) == commands.EXIT_BAD_INPUT
    assert "has no ψ" in capsys.readouterr().err
