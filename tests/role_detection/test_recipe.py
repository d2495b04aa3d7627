"""The alpha-2 recipe end to end at the tiny budget, its role subsets, and assembling from parts."""

from __future__ import annotations

import json

import numpy as np
import pytest
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import make_policy
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.metadata import load_metadata, load_split
from cogail_lerobot.data.recipes import default_root
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.configs import FetchQuestEnvConfig
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.role_detection import commands
from cogail_lerobot.role_detection.recipe import train_role_switch, write_role_subsets


def test_recipe_trains_both_roles_and_the_detector_and_assembles_a_loadable_checkpoint(tiny_recipe):
    run, root = tiny_recipe
    assert sorted(p.name for p in run.iterdir()) == [
        "datasets",
        "detector",
        "pretrained_model",
        "role_0",
        "role_1",
        "shared",
    ]
    checkpoint = run / "pretrained_model"
    assert sorted(p.name for p in checkpoint.iterdir()) == [
        "config.json",
        "detector",
        "policy_postprocessor.json",
        "policy_preprocessor.json",
        "role_0",
        "role_1",
    ]
    for role in (0, 1):  # each role policy is its run's best replay checkpoint
        best = run / f"role_{role}" / "checkpoints" / "best" / "pretrained_model" / "model.safetensors"
        assert (checkpoint / f"role_{role}" / "model.safetensors").read_bytes() == best.read_bytes()
        train_config = json.loads((best.parent / "train_config.json").read_text())
        assert train_config["dataset"]["root"] == str(run / "datasets" / f"role_{role}")
        assert train_config["policy"]["type"] == "cogail_alpha1" and train_config["seed"] == 0
        # Fine-tuned from the shared run's best checkpoint: no second cloning pass, a tenth of the budget.
        shared = run / "shared" / "checkpoints" / "best" / "pretrained_model"
        assert train_config["policy"]["pretrained_path"] == str(shared)
        assert train_config["bc_epochs"] == 0 and train_config["steps"] == 1
    shared_config = json.loads((shared / "train_config.json").read_text())
    assert shared_config["dataset"]["root"] == str(root) and shared_config["bc_epochs"] == 2
    assert shared_config["policy"]["pretrained_path"] is None and shared_config["steps"] == 3
    assert json.loads((run / "detector" / "role_detector.json").read_text())["training"]["epochs"] == 5
    config = PreTrainedConfig.from_pretrained(checkpoint)
    config.pretrained_path = checkpoint
    policy = make_policy(config, env_cfg=FetchQuestEnvConfig())
    assert isinstance(policy, CogailRoleSwitchPolicy) and policy.config.switch_rule == "follow"


def test_role_subsets_hold_each_roles_episodes_with_their_splits_and_frames(tiny_recipe):
    run, root = tiny_recipe
    source, source_meta = open_dataset(root), load_metadata(root)
    source_split = load_split(root)
    columns = source.hf_dataset.with_format("numpy", columns=[ACTION, OBS_STATE, "episode_index"])[:]
    for role in (0, 1):
        subset = run / "datasets" / f"role_{role}"
        meta = load_metadata(subset)
        assert meta.repo_id == f"{source.repo_id}_role{role}"
        origin = meta.provenance["source_episodes"]
        assert [source_meta.records[e].role for e in origin] == [role] * len(origin)
        assert {r.role for r in meta.episodes} == {role}
        for name, episodes in load_split(subset).items():
            assert [origin[e] for e in episodes] == [e for e in source_split[name] if e in origin]
        copy = open_dataset(subset).hf_dataset.with_format("numpy", columns=[ACTION, "episode_index"])[:]
        for new, old in enumerate(origin):
            np.testing.assert_array_equal(
                copy[ACTION][copy["episode_index"] == new], columns[ACTION][columns["episode_index"] == old]
            )


def test_recipe_refuses_an_existing_output_dir(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "file").write_text("x")
    with pytest.raises(FileExistsError, match="already exists"):
        train_role_switch("fetch_quest", "tiny", tmp_path / "run")


def test_recipe_from_scratch_trains_each_role_with_the_whole_budget_and_its_detector_elsewhere(
    tiny_recipe, tmp_path
):
    _, root = tiny_recipe
    run = tmp_path / "scratch"
    argv = ["recipe", "env=fetch_quest", "budget=tiny", f"output_dir={run}", "warm_start=none"]
    argv += ["dataset=fetch_quest_tiny", f"dataset.root={root}", "detector.epochs=2", "detector.device=cpu"]
    # A recipe name: built at LeRobot's default place first (the test's own HF_LEROBOT_HOME).
    assert commands.main([*argv, "detector_dataset=fetch_quest_tiny"]) == 0
    detector_root = default_root("cogail/fetch_quest_tiny")
    assert (detector_root / "meta" / "info.json").is_file() and detector_root != root
    assert json.loads((run / "detector" / "role_detector.json").read_text())["dataset"] == str(detector_root)
    assert not (run / "shared").exists()
    for role in (0, 1):
        config = json.loads(
            (
                run / f"role_{role}" / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
            ).read_text()
        )
        assert (
            config["policy"]["pretrained_path"] is None and config["bc_epochs"] == 2 and config["steps"] == 3
        )


def test_recipe_refuses_a_warm_start_or_detector_dataset_that_is_not_there_before_training(
    tiny_recipe, tmp_path, capsys
):
    _, root = tiny_recipe
    argv = ["recipe", "env=fetch_quest", "budget=tiny", f"output_dir={tmp_path / 'run'}"]
    argv += ["dataset=fetch_quest_tiny", f"dataset.root={root}"]
    assert commands.main([*argv, f"warm_start={tmp_path}"]) == 2
    assert "neither `shared`, `none` nor a checkpoint" in capsys.readouterr().err
    other_type = tmp_path / "other_type"
    other_type.mkdir()
    (other_type / "config.json").write_text(json.dumps({"type": "ma_gail"}))
    assert commands.main([*argv, f"warm_start={other_type}"]) == 2
    assert "holds a 'ma_gail' policy but policy=cogail_alpha1" in capsys.readouterr().err
    assert commands.main([*argv, "detector_dataset=fetch_quest_huge"]) == 2
    assert "Unknown dataset recipe 'fetch_quest_huge'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_recipe_rejects_unknown_role_switch_fields(tmp_path):
    with pytest.raises(ValueError, match="Unknown role_switch fields \\['colour'\\]"):
        train_role_switch("fetch_quest", "tiny", tmp_path / "run", overrides=["role_switch.colour=red"])


def test_role_subsets_need_both_roles(make_role_dataset, tmp_path):
    root = make_role_dataset(num_train=3, num_heldout=1, roles=[0, 0, 0, 0])
    with pytest.raises(ValueError, match="has roles \\[0\\]; a role switch needs episodes of every role"):
        write_role_subsets(open_dataset(root), tmp_path / "subsets", progress=False)
    assert not (tmp_path / "subsets").exists()


def test_assemble_command_packs_the_recipes_parts_again(tiny_recipe, tmp_path, capsys):
    run, _ = tiny_recipe
    roles = [
        str(run / "role_1" / "checkpoints" / "last" / "pretrained_model"),
        str(run / "pretrained_model" / "role_0"),
    ]
    argv = [
        "assemble",
        f"--detector.path={run / 'detector' / 'pretrained_model'}",
        "--role_policy.paths",
        *roles,
    ]
    assert commands.main([*argv, f"--output_dir={tmp_path / 'swapped'}", "--switch_rule", "commit"]) == 0
    assert "cogail_role_switch checkpoint" in capsys.readouterr().out
    policy = CogailRoleSwitchPolicy.from_pretrained(tmp_path / "swapped")
    assert policy.config.switch_rule == "commit"
    assert commands.main([*argv, f"--output_dir={tmp_path / 'swapped'}"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert (
        commands.main(
            [
                "assemble",
                "--detector.path=/nonexistent",
                "--role_policy.paths",
                "a",
                "b",
                f"--output_dir={tmp_path / 'x'}",
            ]
        )
        == 2
    )
    assert "is not a checkpoint" in capsys.readouterr().err


def test_recipe_command_names_missing_arguments(capsys):
    assert commands.main(["recipe", "env=fetch_quest"]) == 2
    assert "budget=..., output_dir=..." in capsys.readouterr().err
