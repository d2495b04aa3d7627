"""`cogail reproduce fig2`: the strategy spaces of the latent baselines, Co-GAIL and alpha-1, with what
each method's codes do when played (diversity over a code grid, success with the scripted human)."""

from __future__ import annotations

import json

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.policies.factory import get_policy_class
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.recipes import build_if_missing, load_recipe
from cogail_lerobot.gail.presets import load_policy_preset
from cogail_lerobot.reproduce import commands
from cogail_lerobot.reproduce.recipes import load_experiment
from cogail_lerobot.reproduce.runs import FINISHED, RUN_FILE, plan_runs

FIG2_POLICIES = ["ma_infogail", "cogail_diayn", "cogail", "cogail_alpha1"]


def test_fig2_compares_the_two_baselines_with_cogail_and_alpha1_on_fig6s_runs(tmp_path):
    fig2, fig6 = load_experiment("fig2"), load_experiment("fig6")
    assert [v.policy for v in fig2.variants] == FIG2_POLICIES and fig2.kind == "strategy_comparison"
    for budget in ("tiny", "small", "paper"):  # Co-GAIL's and alpha-1's runs are fig6's
        roots = {r.root for r in plan_runs(fig2, fig2.budgets[budget], 2, tmp_path, tmp_path, "c/f")}
        shared = {r.root for r in plan_runs(fig6, fig6.budgets[budget], 2, tmp_path, tmp_path, "c/f")}
        assert shared <= roots, budget


def _finished_untrained_runs(runs, seed: int = 0) -> None:
    """Each run's folder as a finished run holding an untrained checkpoint of its policy preset."""
    for run in runs:
        preset = load_policy_preset(run.variant.policy)
        config = PreTrainedConfig.get_choice_class(preset.pop("type"))(device="cpu", **preset)
        config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
        config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
        torch.manual_seed(seed + run.seed)
        get_policy_class(config.type)(config).save_pretrained(run.checkpoint)
        record = {"args": list(run.args), "status": FINISHED, "seconds": 0.0}
        (run.root / RUN_FILE).write_text(json.dumps(record))


def test_fig2_draws_four_spaces_and_tables_separability_diversity_and_partner_success(tmp_path, capsys):
    recipe = load_recipe("fetch_quest_tiny")
    dataset = tmp_path / "dataset"
    build_if_missing(recipe, dataset)
    fig2 = load_experiment("fig2")
    runs = plan_runs(fig2, fig2.budgets["tiny"], 1, tmp_path / "runs", dataset, recipe.repo_id)
    _finished_untrained_runs(runs)
    out = tmp_path / "out"
    argv = ["fig2", "--budget", "tiny", "--seeds", "1", "--output_dir", str(out)]
    argv += ["--runs_dir", str(tmp_path / "runs"), "--dataset.root", str(dataset), "--jobs", "1"]
    assert commands.main(argv) == 0
    assert (out / "figure.png").stat().st_size > 0
    numbers = json.loads((out / "results.json").read_text())["numbers"]
    labels = ["MA-InfoGAIL", "DIAYN", "Co-GAIL", "alpha-1"]
    assert set(numbers) == {*labels, "separability_vs_success"}
    for label in labels:
        n = numbers[label]
        assert {"silhouette", "knn_accuracy", "nmi", "diversity_min_share", "scripted"} <= set(n)
        assert set(n["scripted_strategy"]) == {"0", "1", "2", "3"}
        (play,) = n["play"]
        assert play["scripted"]["episodes"] == 8  # the tiny budget: 2 episodes per strategy
        assert play["diversity"]["codes"] == 64
        assert sum(n["diversity_share"].values()) == pytest.approx(1.0)
    assert numbers["separability_vs_success"]["runs"] == 4
    report = (out / "report.md").read_text()
    table = [line for line in report.splitlines() if line.startswith("| ")]
    assert len({line.count("|") for line in table}) == 1  # header, separator and rows line up
    assert [row.split(" | ")[0].removeprefix("| ") for row in table[2:]] == labels


@pytest.mark.slow
def test_fig2_tiny_trains_all_four_methods_end_to_end(tmp_path):
    out = tmp_path / "fig2"
    argv = ["fig2", "--budget", "tiny", "--seeds", "1", "--output_dir", str(out), "--jobs", "1"]
    assert commands.main(argv + ["--runs_dir", str(tmp_path / "runs")]) == 0
    results = json.loads((out / "results.json").read_text())
    assert [run["status"] for run in results["runs"]] == [FINISHED] * 4
    assert (out / "figure.png").stat().st_size > 0
