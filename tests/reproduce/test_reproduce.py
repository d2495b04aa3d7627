"""`cogail reproduce`: recipes, shared and resumable runs, and the figures drawn from them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from cogail_lerobot.reproduce import commands
from cogail_lerobot.reproduce.figures import KINDS
from cogail_lerobot.reproduce.recipes import FIGURE_KINDS, available_experiments, load_experiment
from cogail_lerobot.reproduce.runs import FINISHED, NEW, RESUMABLE, RUN_FILE, plan_runs

ROOT = Path("/data/fetch_quest")


def test_recipes_in_eval_describe_the_papers_experiments():
    assert {"fig6", "fig7", "fig8"} <= set(available_experiments())
    fig7 = load_experiment("fig7")
    assert [v.policy for v in fig7.variants] == ["cogail", "cogail_alpha1"] and fig7.kind == "curves"
    paper = fig7.budgets["paper"]
    assert paper.seeds == 5 and paper.train == {"total_env_steps": 3_000_000, "env_eval_freq": 30}
    sweep = [v.train["policy.lambda_classifier"] for v in load_experiment("fig8").variants]
    assert {0.3, 0.1, 0.01, 0.0} <= set(sweep) and min(sweep) < 0
    assert load_experiment("fig6").kind == "strategy_space"
    assert fig7.reference == load_experiment("fig8").reference == "scripted_replay"


def test_every_figure_kind_a_recipe_may_name_has_a_builder():
    assert set(KINDS) == set(FIGURE_KINDS)
    assert {load_experiment(name).kind for name in available_experiments()} <= set(FIGURE_KINDS)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"kind": "pie"}, "kind must be one of"),
        ({"variants": []}, "non-empty list"),
        ({"budgets": {"huge": {"budget": "tiny", "dataset": "d", "seeds": 1}}}, "budgets must map"),
        ({"colour": "red"}, "unknown fields"),
        ({"reference": "oracle"}, "reference must be one of"),
        ({"partner": "robot"}, "partner must be one of"),
    ],
)
def test_bad_recipes_name_the_field_at_fault(tmp_path, change, message):
    raw = yaml.safe_load(Path(load_experiment("fig7").path).read_text()) | change
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError, match=message):
        load_experiment(path)


def test_runs_are_named_by_what_they_train_so_experiments_share_them(tmp_path):
    fig6, fig7 = load_experiment("fig6"), load_experiment("fig7")
    plan6 = plan_runs(fig6, fig6.budgets["paper"], 2, tmp_path, ROOT, "cogail/fetch_quest")
    plan7 = plan_runs(fig7, fig7.budgets["paper"], 2, tmp_path, ROOT, "cogail/fetch_quest")
    assert {r.root for r in plan6} == {r.root for r in plan7} and len(plan7) == 4
    run = next(r for r in plan7 if r.variant.policy == "cogail_alpha1" and r.seed == 1)
    assert run.root.relative_to(tmp_path).parts[:3] == (
        "fetch_quest",
        "paper+env_eval_freq=30+total_env_steps=3000000",
        "cogail_alpha1",
    )
    assert {"seed=1", "budget=paper", "total_env_steps=3000000", f"output_dir={run.output_dir}"} <= set(
        run.args
    )
    fig8 = load_experiment("fig8")
    roots = {r.root for r in plan_runs(fig8, fig8.budgets["tiny"], 1, tmp_path, ROOT, "cogail/fetch_quest")}
    assert len(roots) == len(fig8.variants)  # each lambda_3 its own run
    # fig8_space draws the strategy space of exactly fig8's runs, at every budget.
    fig8_space = load_experiment("fig8_space")
    assert fig8_space.kind == "strategy_space" and set(fig8_space.budgets) == set(fig8.budgets)
    for name in fig8.budgets:
        plans = [
            plan_runs(e, e.budgets[name], 2, tmp_path, ROOT, "cogail/fetch_quest") for e in (fig8, fig8_space)
        ]
        assert [(r.root, r.args) for r in plans[0]] == [(r.root, r.args) for r in plans[1]], name


def test_a_killed_run_resumes_and_a_foreign_folder_is_refused(tmp_path):
    fig7 = load_experiment("fig7")
    run = plan_runs(fig7, fig7.budgets["tiny"], 1, tmp_path, ROOT, "cogail/fetch_quest_tiny")[0]
    assert run.state() == NEW
    run.root.mkdir(parents=True)
    (run.root / RUN_FILE).write_text(json.dumps({"args": list(run.args), "status": "running"}))
    assert run.state() == NEW  # killed before its first checkpoint: starts over
    run.checkpoint.mkdir(parents=True)
    assert run.state() == RESUMABLE and run.command(RESUMABLE)[-1] == "resume=true"
    (run.root / RUN_FILE).write_text(json.dumps({"args": list(run.args), "status": FINISHED}))
    assert run.state() == FINISHED
    (run.root / RUN_FILE).write_text(json.dumps({"args": ["seed=9"], "status": FINISHED}))
    with pytest.raises(ValueError, match="other arguments"):
        run.state()
    (run.root / RUN_FILE).unlink()
    with pytest.raises(ValueError, match="not a run this command made"):
        run.state()


def _one_run_recipe(tmp_path: Path, policy: str = "cogail_alpha1", kind: str = "curves") -> Path:
    raw = yaml.safe_load(Path(load_experiment("fig7").path).read_text())
    raw |= {"name": "one", "kind": kind, "variants": [{"label": "alpha-1", "policy": policy}]}
    path = tmp_path / "one.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_tiny_reproduce_trains_draws_the_curve_and_skips_finished_runs_when_run_again(tmp_path, capsys):
    recipe, out = _one_run_recipe(tmp_path), tmp_path / "out" / "one"
    argv = [str(recipe), "--budget", "tiny", "--seeds", "1", "--output_dir", str(out), "--jobs", "1"]
    assert commands.main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["experiment"] == "one" and results["budget"] == "tiny" and results["seeds"] == [0]
    (run,) = results["runs"]
    assert run["status"] == "finished" and Path(run["dir"]).parent.parent == tmp_path / "out" / "runs" / (
        "fetch_quest_tiny/tiny"
    )
    series = results["numbers"]["alpha-1"]
    assert series["updates"] == [2, 3]  # the tiny budget evaluates every 2 updates and at the end
    assert len(series["mean"]) == 2 and series["per_seed"].keys() == {"0"}
    assert (out / "figure.png").read_bytes()[:4] == b"\x89PNG"
    report = (out / "report.md").read_text()
    assert "![figure.png](figure.png)" in report
    # The scripted demonstrator's robot on the same held-out demos, as the dashed reference.
    reference = results["numbers"]["reference"]
    assert reference["num_episodes"] == 4 and 0.0 <= reference["success_rate"] <= 1.0
    assert reference["noise_seeds"][0] >= 10**9 and "Reference (dashed)" in report
    log = Path(run["dir"]) / "train.log"
    trained = log.stat().st_mtime_ns

    assert commands.main(argv) == 0  # everything finished: nothing is trained again
    assert log.stat().st_mtime_ns == trained
    assert json.loads((out / "results.json").read_text())["numbers"] == results["numbers"]


def test_a_failing_run_is_reported_with_its_log_and_no_figure(tmp_path, capsys):
    recipe, out = _one_run_recipe(tmp_path, policy="no_such_preset"), tmp_path / "out" / "one"
    argv = [str(recipe), "--budget", "tiny", "--seeds", "1", "--output_dir", str(out)]
    assert commands.main(argv) == commands.EXIT_FAILED
    err = capsys.readouterr().err
    assert "1 of 1 runs failed" in err and "train.log" in err
    assert not (out / "results.json").exists()


def test_unknown_experiments_and_budgets_are_refused(capsys, tmp_path):
    assert commands.main(["fig99"]) == commands.EXIT_BAD_INPUT
    assert "Unknown experiment 'fig99'" in capsys.readouterr().err
    raw = yaml.safe_load(Path(load_experiment("fig7").path).read_text())
    raw["budgets"] = {"tiny": raw["budgets"]["tiny"]}
    (tmp_path / "only_tiny.yaml").write_text(yaml.safe_dump(raw))
    assert commands.main([str(tmp_path / "only_tiny.yaml"), "--budget", "paper"]) == commands.EXIT_BAD_INPUT
    assert "no 'paper' budget" in capsys.readouterr().err


@pytest.mark.slow
def test_fig7_tiny_end_to_end_with_two_seeds(tmp_path):
    out = tmp_path / "fig7"
    assert commands.main(["fig7", "--budget", "tiny", "--seeds", "2", "--output_dir", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert set(results["numbers"]) == {"Co-GAIL", "alpha-1", "reference"} and len(results["runs"]) == 4
    for label in ("Co-GAIL", "alpha-1"):
        series = results["numbers"][label]
        assert series["per_seed"].keys() == {"0", "1"} and series["final"]["seeds"] == 2
    assert (out / "figure.png").stat().st_size > 0
    fig6 = tmp_path / "fig6"  # the same runs: only the figure is computed
    assert commands.main(["fig6", "--budget", "tiny", "--seeds", "2", "--output_dir", str(fig6)]) == 0
    numbers = json.loads((fig6 / "results.json").read_text())["numbers"]
    assert all({"silhouette", "knn_accuracy", "nmi"} <= set(n) for n in numbers.values())
