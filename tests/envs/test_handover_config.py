from dataclasses import dataclass

import draccus
import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env, make_env_config
from lerobot.envs.utils import close_envs, env_to_policy_features, preprocess_observation
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.envs.configs import HandoverEnvConfig
from cogail_lerobot.envs.handover import GYM_ID


@pytest.fixture(scope="module")
def vec_env():
    envs = make_env(HandoverEnvConfig(role=1, hard_reset=False, episode_length=5), n_envs=1)
    yield envs["cogail_handover"][0]
    close_envs(envs)


def test_env_type_is_registered_with_lerobot():
    cfg = make_env_config("cogail_handover")
    assert isinstance(cfg, HandoverEnvConfig)
    assert EnvConfig.get_choice_class("cogail_handover") is HandoverEnvConfig
    assert cfg.gym_id == GYM_ID
    assert cfg.gym_kwargs == {
        "render_mode": "rgb_array",
        "max_episode_steps": 300,
        "role": 0,
        "hard_reset": False,
        "controller": "osc_held",
    }
    assert HandoverEnvConfig(controller="osc").gym_kwargs["controller"] == "osc"
    with pytest.raises(ValueError, match="controller must be one of.*'osc_held'.*or null"):
        HandoverEnvConfig(controller="pd")


def test_policy_features_are_a_14d_action_and_28d_state():
    features = env_to_policy_features(HandoverEnvConfig())
    assert features[ACTION].type is FeatureType.ACTION and features[ACTION].shape == (14,)
    assert features[OBS_STATE].type is FeatureType.STATE and features[OBS_STATE].shape == (28,)


def test_env_type_parses_from_lerobot_style_cli_flags():
    @dataclass
    class Pipeline:
        env: EnvConfig

    args = ["--env.type=cogail_handover", "--env.role=1", "--env.episode_length=50"]
    cfg = draccus.parse(Pipeline, args=args).env
    assert isinstance(cfg, HandoverEnvConfig)
    assert cfg.gym_kwargs["role"] == 1 and cfg.gym_kwargs["max_episode_steps"] == 50


@pytest.mark.parametrize(
    ("kwargs", "field_name"),
    [
        ({"episode_length": 0}, "episode_length"),
        ({"role": 2}, "role"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_invalid_settings_are_rejected(kwargs, field_name):
    with pytest.raises(ValueError, match=field_name):
        HandoverEnvConfig(**kwargs)


def test_lerobot_vector_env_runs_to_its_time_limit(vec_env):
    obs, info = vec_env.reset(seed=[0])
    assert info["role"].tolist() == [1]
    batch = preprocess_observation(obs)
    assert batch[OBS_STATE].shape == (1, 28) and batch[OBS_STATE].dtype == torch.float32
    assert vec_env.call("_max_episode_steps") == (5,)
    for _ in range(5):
        obs, reward, terminated, truncated, info = vec_env.step(np.zeros((1, 14), np.float32))
    assert truncated.tolist() == [True] and terminated.tolist() == [False]
    assert info["final_info"]["is_success"].tolist() == [False]
