"""`cogail train`'s command line: presets, budgets, overrides, help, and the parsed LeRobot config."""

from __future__ import annotations

import pytest

from cogail_lerobot.gail import commands
from cogail_lerobot.gail.parsing import parse_config
from cogail_lerobot.gail.presets import BUDGETS, available_policy_presets, expand_short_form


def test_short_form_expands_preset_env_and_budget_before_explicit_flags():
    args = expand_short_form(["policy=cogail_alpha1", "env=fetch_quest", "budget=small", "seed=3"])
    assert "--policy.type=cogail_alpha1" in args and "--policy.actor_hidden=[64, 64]" in args
    assert "--env.type=cogail_fetch" in args
    assert "--dataset.repo_id=cogail/fetch_quest" in args and "--dataset_recipe=fetch_quest" in args
    assert f"--total_env_steps={BUDGETS['small']['total_env_steps']}" in args
    assert args[-1] == "--seed=3"


def test_explicit_values_win_over_presets_budgets_and_recipes(tmp_path):
    cfg = parse_config(
        expand_short_form(
            [
                "policy=cogail_alpha1",
                "env=fetch_quest",
                "budget=tiny",
                "--policy.lambda_classifier=-0.3",
                "num_envs=10",
                "dataset.repo_id=me/mine",
                f"output_dir={tmp_path / 'run'}",
            ]
        )
    )
    assert cfg.policy.type == "cogail_alpha1" and cfg.policy.lambda_classifier == -0.3
    assert cfg.num_envs == 10 and cfg.steps_per_update == BUDGETS["tiny"]["steps_per_update"]
    assert cfg.dataset.repo_id == "me/mine" and cfg.dataset_recipe == "fetch_quest"
    assert cfg.env.type == "cogail_fetch" and not cfg.policy.push_to_hub
    assert cfg.steps == BUDGETS["tiny"]["total_env_steps"] // BUDGETS["tiny"]["steps_per_update"]


def test_paper_defaults_match_the_original_run(tmp_path):
    cfg = parse_config(expand_short_form(["policy=cogail", "env=fetch_quest", f"output_dir={tmp_path}/r"]))
    assert (cfg.steps_per_update, cfg.total_env_steps, cfg.steps) == (6000, 6_000_000, 1000)
    assert (cfg.disc_epochs, cfg.disc_warmup_epochs, cfg.disc_warmup_updates, cfg.grad_penalty) == (
        5,
        50,
        10,
        10.0,
    )
    assert (cfg.disc_lr, cfg.disc_hidden, cfg.batch_size, cfg.bc_epochs) == (1e-3, 64, 128, 30)
    assert (cfg.optimizer.lr, cfg.optimizer.eps, cfg.optimizer.grad_clip_norm) == (3e-4, 1e-5, 0.5)
    assert (cfg.clip_param, cfg.ppo_epochs, cfg.num_minibatches, cfg.gamma, cfg.gae_lambda) == (
        0.2,
        10,
        32,
        0.99,
        0.95,
    )
    assert (cfg.entropy_coef, cfg.value_coef, cfg.linear_lr_decay, cfg.clip_value_loss) == (
        0.0,
        0.5,
        True,
        True,
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["policy=nope", "env=fetch_quest"], "Unknown policy preset 'nope'"),
        (["policy=cogail", "env=mars"], "Unknown env 'mars'"),
        (["policy=cogail", "env=fetch_quest", "budget=huge"], "Unknown budget 'huge'"),
        (["policy=cogail", "env=fetch_quest", "num_envs=7"], "multiple of num_envs"),
        (["output_dir=/nonexistent/run", "resume=true"], "Nothing to resume"),
    ],
)
def test_bad_command_lines_exit_2_with_the_reason(args, message, capsys):
    assert commands.main(args) == commands.EXIT_BAD_INPUT
    assert message in capsys.readouterr().err


def test_help_lists_presets_envs_budgets_and_the_lerobot_options(capsys):
    assert commands.main(["--help"]) == 0
    text = capsys.readouterr().out
    for name in [*available_policy_presets(), "fetch_quest", *BUDGETS]:
        assert name in text
    assert "--policy.type" in text and "--num_envs" in text and "--disc_warmup_epochs" in text
