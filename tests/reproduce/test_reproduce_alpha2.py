"""`cogail reproduce fig9` (role detector runs) and `fig10` (role-switch recipe runs) at the tiny budget."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from cogail_lerobot.reproduce import commands
from cogail_lerobot.reproduce.recipes import load_experiment
from cogail_lerobot.reproduce.runs import NEW, plan_runs

ROOT = Path("/data/fetch_quest")


def test_detector_runs_are_role_detector_commands_that_never_resume(tmp_path):
    fig9 = load_experiment("fig9")
    runs = plan_runs(fig9, fig9.budgets["paper"], 2, tmp_path, ROOT, "cogail/fetch_quest")
    assert [r.seed for r in runs] == [0, 1]
    run = runs[1]
    assert run.command(NEW)[:5] == [sys.executable, "-m", "cogail_lerobot.cli", "role-detector", "train"]
    assert {f"--dataset.root={ROOT}", "--seed=1", "--epochs=100", f"--output_dir={run.output_dir}"} <= set(
        run.args
    )
    assert run.checkpoint == run.output_dir / "pretrained_model"
    run.checkpoint.mkdir(parents=True)
    (run.root / "run.json").write_text(json.dumps({"args": list(run.args), "status": "running"}))
    assert run.state() == NEW  # a killed detector run starts over: it has no resume


def test_role_switch_runs_are_cogail_train_with_the_assembled_checkpoint(tmp_path):
    fig10 = load_experiment("fig10")
    paper, beyond = plan_runs(fig10, fig10.budgets["tiny"], 1, tmp_path, ROOT, "cogail/fetch_quest_tiny")
    for run in (paper, beyond):
        assert run.command(NEW)[3:5] == ["train", "policy=cogail_role_switch"]
        assert run.checkpoint == run.output_dir / "pretrained_model"
    assert "policy.action_gain=1.2" in beyond.command(NEW) and "z_prior=expert" in beyond.command(NEW)
    assert not any("action_gain" in arg for arg in paper.command(NEW))


def test_tiny_fig9_draws_training_and_prefix_accuracy_over_detector_seeds(tmp_path):
    out = tmp_path / "out" / "fig9"
    argv = ["fig9", "--budget", "tiny", "--output_dir", str(out), "--jobs", "2"]
    argv += ["--dataset.root", str(tmp_path / "fetch_quest_tiny")]
    assert commands.main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["kind"] == "detector_curves" and len(results["runs"]) == 2
    assert all(r["command"].startswith("cogail role-detector train") for r in results["runs"])
    (series,) = results["numbers"].values()
    assert series["epochs"] == [1, 2, 3]
    prefix = series["heldout_accuracy_by_prefix"]
    assert len(prefix["mean"]) == len(series["prefix_lengths"]) > 1
    assert series["heldout_accuracy"]["seeds"] == 2 and len(series["steps_to_95pct"]) == 2
    for low, mean, high in zip(prefix["ci95_low"], prefix["mean"], prefix["ci95_high"], strict=True):
        assert low is None or low <= mean <= high
    assert (out / "figure.png").read_bytes()[:4] == b"\x89PNG"
    assert "| held-out accuracy |" in (out / "report.md").read_text()


def test_tiny_fig10_compares_the_role_switch_with_upper_bound_and_fixed_roles(tmp_path):
    out = tmp_path / "out" / "fig10"
    argv = ["fig10", "--budget", "tiny", "--output_dir", str(out), "--jobs", "1"]
    argv += ["--dataset.root", str(tmp_path / "fetch_quest_tiny")]
    assert commands.main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    assert len(results["runs"]) == 2  # the paper's recipe and the one beyond it
    for run in results["runs"]:
        assert run["status"] == "finished"
        assert run["command"].startswith("cogail train policy=cogail_role_switch")
    assert set(results["numbers"]) == {"alpha-2", "alpha-2, beyond the paper"}
    for variant in results["numbers"].values():
        robots = variant["robots"]
        assert set(robots) == {"role_switch", "upper_bound", "fixed_role_0", "fixed_role_1"}
        # The scripted human plays the budget's partner_episodes (2) per strategy of the 4 held-out ones:
        # 8 episodes, where replaying the 4 held-out demos would give 4.
        assert all(
            r["episodes"] == 8 and r["ci95"][0] <= r["success_rate"] <= r["ci95"][1] for r in robots.values()
        )
        assert variant["partner"] == "scripted"
    assert results["numbers"]["alpha-2, beyond the paper"]["settings"]["policy.action_gain"] == 1.2
    assert results["recipe"]["budget"]["partner_episodes"] == 2
    assert (out / "figure.png").read_bytes()[:4] == b"\x89PNG"
