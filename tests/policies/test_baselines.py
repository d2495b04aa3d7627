"""Baselines built on Co-GAIL's modules (MA-GAIL, behaviour cloning) and LeRobot's discovery of all types
(the latent baselines' behaviour: ``test_latent_baselines.py``)."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F  # noqa: N812
import yaml
from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.policies import (
    CogailAlpha1Config,
    CogailBcConfig,
    CogailConfig,
    CogailDiaynConfig,
    MaGailConfig,
    MaInfoGailConfig,
)
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy

PRESETS = Path(__file__).resolve().parents[2] / "policies"
TYPES = {
    "cogail": CogailConfig,
    "cogail_alpha1": CogailAlpha1Config,
    "ma_gail": MaGailConfig,
    "cogail_bc": CogailBcConfig,
    "ma_infogail": MaInfoGailConfig,
    "cogail_diayn": CogailDiaynConfig,
}


def make_config(cls, **fields):
    config = cls(device="cpu", z_seed=0, **fields)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    return config


def build(cls, **fields) -> CogailPolicy:
    torch.manual_seed(0)
    config = make_config(cls, **fields)
    return get_policy_class(config.type)(config)


def window_batch(batch_size: int = 8) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(0)
    return {
        OBS_STATE: torch.rand(batch_size, 10, 10, generator=gen),
        ACTION: torch.rand(batch_size, 4, generator=gen) - 0.5,
    }


@pytest.mark.parametrize("name", TYPES)
def test_lerobot_finds_every_type_by_its_name(name):
    assert PreTrainedConfig.get_choice_class(name) is TYPES[name]
    policy_cls = get_policy_class(name)
    assert issubclass(policy_cls, CogailPolicy) and policy_cls.name == name
    preprocessor, postprocessor = make_pre_post_processors(make_config(TYPES[name]))
    assert preprocessor.name == "policy_preprocessor" and postprocessor.name == "policy_postprocessor"


def test_ma_gail_has_no_latent_code_and_trains_bc_only():
    policy = build(MaGailConfig)
    assert policy.model.psi is None and policy.config.latent_dim == 0
    assert policy.model.actor.net[0].in_features == 100
    batch = window_batch()
    loss, info = policy.forward(batch)
    obs = policy.history_from_batch(batch)
    expected = F.mse_loss(policy.model.actor(obs, obs.new_zeros(8, 0)), batch[ACTION])
    torch.testing.assert_close(loss, expected)
    assert set(info) == {"loss", "bc_loss"}


def test_ma_gail_acts_without_a_code_in_both_modes():
    policy = build(MaGailConfig)
    frame = {OBS_STATE: torch.rand(3, 10)}
    joint = policy.select_action(frame)
    policy.reset()
    policy.config.z_mode = "infer"
    robot = policy.select_action(frame)  # no human action needed: there is no code to infer
    assert joint.shape == (3, 4) and torch.equal(robot, joint[:, 2:])


@pytest.mark.parametrize("fields", [{"latent_dim": 2}, {"lambda_a": 0.1}])
def test_ma_gail_rejects_a_latent_code(fields):
    with pytest.raises(ValueError, match="ma_gail has no strategy code"):
        MaGailConfig(device="cpu", **fields)


def test_cogail_bc_is_cogails_network_fitted_by_mse_only():
    bc, cogail = build(CogailBcConfig), build(CogailConfig)
    assert {k: v.shape for k, v in bc.state_dict().items()} == {
        k: v.shape for k, v in cogail.state_dict().items()
    }
    batch = window_batch()
    torch.manual_seed(2)
    loss, info = bc.forward(batch)
    torch.manual_seed(2)
    obs = bc.history_from_batch(batch)
    z = torch.rand(8, 2) * 2 - 1
    torch.testing.assert_close(loss, F.mse_loss(bc.model.actor(obs, z), batch[ACTION]))
    assert set(info) == {"loss", "bc_loss"}


def test_only_the_bc_baseline_is_complete_without_the_gail_trainer(caplog):
    assert [name for name, cls in TYPES.items() if not cls(device="cpu").uses_gail] == ["cogail_bc"]
    with caplog.at_level(logging.WARNING):
        build(CogailBcConfig).forward(window_batch())
    assert not [r for r in caplog.records if "offline part" in r.getMessage()]


@pytest.mark.parametrize("name", TYPES)
def test_preset_is_a_flat_map_of_the_2d_defaults(name):
    preset = yaml.safe_load((PRESETS / f"{name}.yaml").read_text())
    assert preset.pop("type") == name
    assert not [key for key, value in preset.items() if isinstance(value, dict)]
    config = TYPES[name](device="cpu", **preset)  # an unknown field would raise here
    defaults = TYPES[name](device="cpu")
    assert {key: getattr(config, key) for key in preset} == {key: getattr(defaults, key) for key in preset}
