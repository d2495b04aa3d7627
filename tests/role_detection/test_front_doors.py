"""alpha-2 through the project's front doors: `cogail train policy=cogail_role_switch` and
`cogail eval role-switch`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from lerobot.configs import PreTrainedConfig

from cogail_lerobot.evaluation import protocols
from cogail_lerobot.gail import commands as train_commands
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy

ROBOTS = {"role_switch", "upper_bound", "fixed_role_0", "fixed_role_1"}


@pytest.fixture(scope="session")
def trained_role_switch(tmp_path_factory) -> tuple[Path, Path]:
    """`cogail train policy=cogail_role_switch` at the tiny budget once per session: (run, dataset root)."""
    base = tmp_path_factory.mktemp("front_door")
    run, root = base / "run", base / "fetch_quest_tiny"
    argv = ["policy=cogail_role_switch", "env=fetch_quest", "budget=tiny", f"output_dir={run}"]
    argv += ["dataset=fetch_quest_tiny", f"dataset.root={root}", "detector.epochs=3", "--detector.device=cpu"]
    assert train_commands.main(argv) == 0
    return run, root


def test_cogail_train_role_switch_runs_the_whole_recipe_into_a_loadable_checkpoint(trained_role_switch):
    run, _ = trained_role_switch
    assert {"role_0", "role_1", "detector", "pretrained_model"} <= {p.name for p in run.iterdir()}
    policy = CogailRoleSwitchPolicy.from_pretrained(run / "pretrained_model")
    assert len(policy.role_policies) == 2
    # The role policies are the recipe's default preset, not the role switch itself.
    assert {p.config.type for p in policy.role_policies} == {"cogail_alpha1"}
    assert PreTrainedConfig.from_pretrained(run / "pretrained_model").type == "cogail_role_switch"


def test_eval_role_switch_writes_every_robot_with_wilson_intervals_and_a_plot(trained_role_switch, capsys):
    run, root = trained_role_switch
    out = run.parent / "eval"
    argv = ["role-switch", f"--policy.path={run / 'pretrained_model'}", f"--dataset.root={root}"]
    assert protocols.main([*argv, "--output_dir", str(out)]) == 0
    assert "role-switch replay success: role_switch" in capsys.readouterr().out
    results = json.loads((out / "results.json").read_text())
    assert results["protocol"] == "role-switch" and set(results["robots"]) == ROBOTS
    (checkpoint,) = results["policies"]
    assert checkpoint["num_episodes"] == 4 and set(checkpoint["robots"]) == ROBOTS
    for robot in results["robots"].values():
        low, high = robot["ci95"]
        assert robot["episodes"] == 4 and low <= robot["success_rate"] <= high
    assert (out / "role_switch_success.png").read_bytes()[:4] == b"\x89PNG"
    report = (out / "report.md").read_text()
    assert "![role_switch_success.png](role_switch_success.png)" in report and "| upper bound |" in report
    assert protocols.main([*argv, "--split", "nope", "--output_dir", str(run.parent / "nope")]) == 2
    assert "no episodes in split 'nope'" in capsys.readouterr().err


def test_eval_role_switch_with_the_scripted_human_plays_episodes_per_strategy(trained_role_switch, capsys):
    run, root = trained_role_switch
    out = run.parent / "eval_scripted"
    argv = ["role-switch", f"--policy.path={run / 'pretrained_model'}", f"--dataset.root={root}"]
    assert protocols.main([*argv, "--partner", "scripted", "--episodes", "3", "--output_dir", str(out)]) == 0
    assert "role-switch scripted success: role_switch" in capsys.readouterr().out
    results = json.loads((out / "results.json").read_text())
    assert results["config"]["partner"] == "scripted"
    assert all(robot["episodes"] == 4 * 3 for robot in results["robots"].values())
    (checkpoint,) = results["policies"]
    for name, robot in results["robots"].items():
        by_strategy = checkpoint["robots"][name]["success_rate_by_strategy"]
        assert set(by_strategy) == {"0", "1", "2", "3"}
        assert robot["success_rate_by_strategy"] == by_strategy
        assert sum(by_strategy.values()) * 3 == pytest.approx(robot["successes"])
    report = (out / "report.md").read_text()
    assert "scripted human" in report and "| robot | role 0 | role 1 | strategy 0 |" in report


def test_eval_role_switch_refuses_a_folder_that_is_no_checkpoint(tmp_path, capsys):
    argv = ["role-switch", f"--policy.path={tmp_path}", f"--dataset.root={tmp_path}"]
    assert protocols.main([*argv, "--output_dir", str(tmp_path / "out")]) == 2
    assert "is not a checkpoint (no config.json)" in capsys.readouterr().err
    assert not (tmp_path / "out" / "results.json").exists()


def test_train_help_lists_the_role_switch_and_shows_its_recipe(capsys):
    assert train_commands.main(["--help"]) == 0
    assert "cogail_role_switch" in capsys.readouterr().out
    assert train_commands.main(["policy=cogail_role_switch", "--help"]) == 0
    assert "output_dir=DIR" in capsys.readouterr().out


def test_train_role_switch_without_output_dir_names_the_missing_key(capsys):
    assert train_commands.main(["policy=cogail_role_switch", "env=fetch_quest", "budget=tiny"]) == 2
    assert "cogail train: error: The recipe needs output_dir=..." in capsys.readouterr().err
