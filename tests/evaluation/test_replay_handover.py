"""Replay evaluation in the robosuite handover: each held-out demo restarts from its own scene (role and
seed), the human half replays open-loop and the robot half comes from the policy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE, PRETRAINED_MODEL_DIR

from cogail_lerobot.data.metadata import load_metadata, load_split
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.envs.configs import HandoverEnvConfig
from cogail_lerobot.envs.handover.state import ACTION_DIM, ARM_ACTION_DIM, HISTORY, STATE_DIM
from cogail_lerobot.envs.simulators import HANDOVER
from cogail_lerobot.evaluation import commands
from cogail_lerobot.evaluation.replay import ReplayDemos, load_replay_demos, replay_evaluate, replay_with
from cogail_lerobot.policies import CogailConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.rollouts.seats import ReplayedHuman

from .conftest import PlannedRobot

GRIPPER = ARM_ACTION_DIM - 1


@pytest.fixture(scope="module")
def heldout(handover_tiny_root):
    """The tiny dataset's held-out demos: one per role."""
    dataset = open_dataset(handover_tiny_root)
    episodes = load_split(handover_tiny_root)["heldout"]
    return episodes, load_replay_demos(dataset, episodes)


def test_demos_carry_the_scene_seed_and_role_each_was_recorded_with(heldout, handover_tiny_root):
    episodes, demos = heldout
    records = load_metadata(handover_tiny_root).records
    assert demos.env is HANDOVER and sorted(demos.roles.tolist()) == [0, 1]
    assert demos.seeds.tolist() == [records[e].source_id for e in episodes]
    assert all(a.shape[1] == ACTION_DIM for a in demos.actions)


def test_replaying_both_halves_from_the_demos_scene_reproduces_it_and_an_idle_robot_fails(heldout):
    _, demos = heldout
    lengths = np.array([len(a) for a in demos.actions])
    receiver = int(np.flatnonzero(demos.roles == 0)[0])  # the human gives: the robot must take the hammer
    giver = 1 - receiver
    plan = np.zeros((lengths.max(), 2, ARM_ACTION_DIM), dtype=np.float32)
    plan[: lengths[giver], giver] = demos.actions[giver][:, ARM_ACTION_DIM:]
    result = replay_evaluate(PlannedRobot(plan, ARM_ACTION_DIM, STATE_DIM, HISTORY), demos, workers=2)
    # The robot replaying its recorded half succeeds exactly when the demo did: the scene is the demo's.
    assert result.success[giver] and result.lengths[giver] == lengths[giver]
    # An idle receiver lets the released hammer drop: a failure, which ends the episode before the demo.
    assert not result.success[receiver] and result.lengths[receiver] < lengths[receiver]
    assert result.to_dict()["success_rate_by_role"] == {"0": 0.0, "1": 1.0}


def test_a_human_holding_still_after_its_demo_keeps_its_gripper_command():
    actions = np.zeros((4, ACTION_DIM), np.float32)
    actions[:, :ARM_ACTION_DIM] = 0.5
    actions[-1, GRIPPER] = 1.0  # the hand closed last
    demos = ReplayDemos(
        HANDOVER, [actions], seeds=np.array([0]), roles=np.array([0]), strategies=np.array([0])
    )
    human = ReplayedHuman(
        demos.actions, ARM_ACTION_DIM, hold_steps=3, hold_columns=HANDOVER.human_hold_columns, horizon=300
    ).actions
    assert human.shape == (7, 1, ARM_ACTION_DIM)
    np.testing.assert_array_equal(human[:4, 0], actions[:, :ARM_ACTION_DIM])
    np.testing.assert_array_equal(human[4:, 0, :GRIPPER], 0.0)
    np.testing.assert_array_equal(human[4:, 0, GRIPPER], 1.0)


def _random_checkpoint(root: Path) -> Path:
    config = CogailConfig(device="cpu", z_seed=0)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))}
    torch.manual_seed(0)
    path = root / PRETRAINED_MODEL_DIR
    CogailPolicy(config).save_pretrained(path)
    return path


def test_replay_command_finds_the_handover_in_the_dataset_and_reports_per_role(
    handover_tiny_root, heldout, tmp_path, capsys
):
    episodes, demos = heldout
    argv = ["replay", f"--policy.path={_random_checkpoint(tmp_path)}", f"--dataset.root={handover_tiny_root}"]
    assert commands.main([*argv, "--output_dir", str(tmp_path / "ev")]) == 0
    report = json.loads((tmp_path / "ev" / "replay_eval.json").read_text())
    assert report["env"] == "handover" and report["num_episodes"] == 2
    assert [e["episode_index"] for e in report["episodes"]] == episodes
    assert [e["role"] for e in report["episodes"]] == demos.roles.tolist()
    assert set(report["success_rate_by_role"]) == {"0", "1"}
    assert all(1 <= e["length"] <= e["demo_length"] for e in report["episodes"])
    assert "replay success" in capsys.readouterr().out


def test_the_dataset_records_its_controller_and_replays_refuse_another(handover_tiny_root, heldout):
    _, demos = heldout
    assert load_metadata(handover_tiny_root).recipe["controller"] == "osc_held"  # the default
    assert demos.provenance["recipe"]["controller"] == "osc_held"
    other = HandoverEnvConfig(controller="osc")
    with pytest.raises(ValueError, match="recorded with the arms' controller 'osc_held'.*asks for 'osc'"):
        replay_with(demos, make_robot=None, human_dim=ARM_ACTION_DIM, env_config=other)


def test_replay_command_refuses_a_checkpoint_of_the_other_env(
    handover_tiny_root, make_tiny_dataset, tmp_path, capsys
):
    fetch_root = make_tiny_dataset(num_train=1, num_heldout=1)
    argv = ["replay", f"--policy.path={_random_checkpoint(tmp_path)}", f"--dataset.root={fetch_root}"]
    assert commands.main(argv) == commands.EXIT_BAD_INPUT
    assert "fetch_quest" in capsys.readouterr().err
