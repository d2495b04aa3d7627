"""The shipped folders are found through one helper, in a checkout as in an installed package."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from cogail_lerobot.data.recipes import RECIPES_DIR
from cogail_lerobot.demo import SHIPPED_CHECKPOINT
from cogail_lerobot.envs.simulators import FETCH_QUEST
from cogail_lerobot.evaluation.diversity import strategy_diversity
from cogail_lerobot.evaluation.interactive import MAX_STEPS, play
from cogail_lerobot.evaluation.partners import ScriptedPartner, partner_seeds
from cogail_lerobot.gail.presets import POLICY_PRESETS_DIR
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy
from cogail_lerobot.policies.cogail_role_switch.modeling_cogail_role_switch import CogailRoleSwitchPolicy
from cogail_lerobot.reproduce.recipes import EXPERIMENTS_DIR
from cogail_lerobot.resources import FOLDERS, resource

REPO = Path(__file__).resolve().parents[1]
LINKS = REPO / "cogail_lerobot" / "resources"


def test_every_lookup_finds_its_shipped_folder():
    assert resource("policies", "cogail_alpha1.yaml").is_file()
    assert resource("datasets_cfg", "fetch_quest_tiny.yaml").is_file()
    assert resource("eval", "fig6.yaml").is_file()
    assert resource("pretrained", "fetch_quest", "cogail_alpha1", "model.safetensors").is_file()
    assert resource("policies") == POLICY_PRESETS_DIR
    assert resource("datasets_cfg") == RECIPES_DIR
    assert resource("eval") == EXPERIMENTS_DIR
    assert resource("pretrained", "fetch_quest", "cogail_alpha1") == SHIPPED_CHECKPOINT


def test_in_a_checkout_the_shipped_folders_are_the_repository_folders():
    # An editable install reads the repository's own files: an edited preset shows without reinstalling.
    for folder in FOLDERS:
        assert resource(folder) == REPO / folder


def test_each_shipped_folder_is_linked_and_packaged():
    package_data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    for folder in FOLDERS:
        assert os.readlink(LINKS / folder) == f"../../{folder}", folder
        assert f"{folder}/**/*" in package_data["cogail_lerobot.resources"], folder


def test_a_missing_resource_is_named_in_the_error():
    with pytest.raises(FileNotFoundError, match="'policies/no_such_preset.yaml'"):
        resource("policies", "no_such_preset.yaml")
    with pytest.raises(FileNotFoundError, match="'configs'.*ships policies, datasets_cfg, eval, pretrained"):
        resource("configs")


@pytest.mark.parametrize("policy_type", ["cogail_bc", "cogail", "cogail_alpha1"])
def test_the_shipped_handover_robots_load_with_their_data_statistics(policy_type):
    from cogail_lerobot.policies.loading import load_policy

    policy = load_policy(resource("pretrained", "handover", policy_type))
    assert policy.config.type == policy_type
    assert policy.config.state_norm_from_data and policy.config.bc_norm_from_data
    policy.model.check_data_stats()  # the standardisations' statistics came with the weights


def test_the_shipped_handover_role_switch_loads_its_detector_and_both_role_policies():
    policy = CogailRoleSwitchPolicy.from_pretrained(resource("pretrained", "handover", "cogail_role_switch"))
    assert len(policy.role_policies) == 2 and policy.detector.config.human_action_dim == 7
    for role_policy in policy.role_policies:
        assert role_policy.config.type == "cogail_alpha1"
        role_policy.model.check_data_stats()
    # The receiving policy is the fine-tuned one, the giving one the shipped alpha-1 robot itself.
    shipped = load_file(resource("pretrained", "handover", "cogail_alpha1", "model.safetensors"))
    giving = policy.role_policies[1].state_dict()
    receiving = policy.role_policies[0].state_dict()
    assert set(giving) == set(receiving) == set(shipped)
    assert all(torch.equal(giving[k], v) for k, v in shipped.items())
    assert not all(torch.equal(receiving[k], v) for k, v in shipped.items())
    # The giver plays at the alpha-1 robot's pace (its card: 1.05 lifts replay giving 15.2% -> 21.2%).
    alpha1 = CogailAlpha1Policy.from_pretrained(resource("pretrained", "handover", "cogail_alpha1"))
    assert policy.role_policies[1].config.action_gain == alpha1.config.action_gain == 1.05
    assert policy.role_policies[0].config.action_gain == 1.0


def scripted_wins(policy, per_strategy: int) -> np.ndarray:
    """(4,) episodes won beside the scripted human in each strategy, ``per_strategy`` each."""
    strategies = np.repeat(np.arange(4), per_strategy)
    result = play(policy, ScriptedPartner(strategies, partner_seeds(0, len(strategies))), len(strategies))
    return np.bincount(strategies[result.success], minlength=4)


def test_the_shipped_fetch_quest_cogail_robot_wins_beside_the_scripted_human_in_every_strategy():
    policy = CogailPolicy.from_pretrained(resource("pretrained", "fetch_quest", "cogail"))
    assert policy.config.type == "cogail" and policy.config.unstick_noise == 5.0
    wins = scripted_wins(policy, per_strategy=2)
    # Its card: 93.3% over 120 such episodes, 86.7-100% per strategy; each strategy is won here.
    assert wins.sum() >= 7 and all(wins >= 1)


def test_the_shipped_diverse_fetch_quest_robot_plays_every_strategy_for_a_share_of_its_codes():
    policy = CogailAlpha1Policy.from_pretrained(
        resource("pretrained", "fetch_quest", "cogail_alpha1_diverse")
    )
    assert policy.config.unstick_noise == 5.0 and policy.config.z_seed == 0
    assert policy.config.action_gain == 1.2  # its card: the pace that doubles its replay success
    assert policy.config.unstick_lookback == 9  # the frozen-game rule also leaves loops in its window
    # Its card: 17.2% of the 64 codes play the rarest strategy in the partner evaluations.
    assert strategy_diversity(policy, FETCH_QUEST, MAX_STEPS)["min_share"] >= 0.15
    wins = scripted_wins(policy, per_strategy=5)
    # Its card: 96.7-97.5% over 120 such episodes, 93.3-100% per strategy.
    assert wins.sum() >= 17 and all(wins >= 4)
