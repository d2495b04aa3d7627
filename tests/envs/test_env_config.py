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

from cogail_lerobot.envs.configs import FetchQuestEnvConfig
from cogail_lerobot.envs.fetch_quest.gym_env import GYM_ID


@pytest.fixture
def vec_env():
    envs = make_env(FetchQuestEnvConfig(), n_envs=2)
    yield envs["cogail_fetch"][0]
    close_envs(envs)


def test_env_type_is_registered_with_lerobot():
    cfg = make_env_config("cogail_fetch")
    assert isinstance(cfg, FetchQuestEnvConfig)
    assert EnvConfig.get_choice_class("cogail_fetch") is FetchQuestEnvConfig
    assert cfg.type == "cogail_fetch"
    assert cfg.gym_id == GYM_ID
    assert cfg.gym_kwargs == {"render_mode": "rgb_array", "max_episode_steps": 300}


def test_policy_features_are_a_4d_action_and_10d_state():
    features = env_to_policy_features(FetchQuestEnvConfig())
    assert set(features) == {ACTION, OBS_STATE}
    assert features[ACTION].type is FeatureType.ACTION and features[ACTION].shape == (4,)
    assert features[OBS_STATE].type is FeatureType.STATE and features[OBS_STATE].shape == (10,)


def test_env_type_parses_from_lerobot_style_cli_flags():
    @dataclass
    class Pipeline:
        env: EnvConfig

    cfg = draccus.parse(Pipeline, args=["--env.type=cogail_fetch", "--env.episode_length=50"]).env
    assert isinstance(cfg, FetchQuestEnvConfig)
    assert cfg.gym_kwargs["max_episode_steps"] == 50


@pytest.mark.parametrize(
    ("kwargs", "field_name"),
    [({"episode_length": 0}, "episode_length"), ({"render_mode": "human"}, "render_mode")],
)
def test_invalid_settings_are_rejected(kwargs, field_name):
    with pytest.raises(ValueError, match=field_name):
        FetchQuestEnvConfig(**kwargs)


def test_make_env_builds_a_vector_env_whose_obs_become_observation_state(vec_env):
    obs, info = vec_env.reset(seed=[0, 1])
    batch = preprocess_observation(obs)
    assert set(batch) == {OBS_STATE}
    assert batch[OBS_STATE].shape == (2, 10) and batch[OBS_STATE].dtype == torch.float32

    actions = np.random.default_rng(0).uniform(-1, 1, (2, 4)).astype(np.float32)
    obs, reward, terminated, truncated, info = vec_env.step(actions)
    assert obs["agent_pos"].shape == (2, 10)
    assert reward.shape == terminated.shape == truncated.shape == (2,)
    assert info["is_success"].tolist() == [False, False]


def test_what_lerobot_eval_reads_from_the_vector_env(vec_env):
    vec_env.reset()
    assert vec_env.call("_max_episode_steps") == (300, 300)
    assert vec_env.metadata["render_fps"] == FetchQuestEnvConfig().fps
    frames = vec_env.call("render")
    assert len(frames) == 2 and frames[0].shape == (500, 500, 3)


def test_success_reaches_lerobot_through_final_info(vec_env):
    vec_env.reset()
    sim = vec_env.envs[0].unwrapped.sim
    # Env 0 stands one step from success: human below flag (1,1) with D0, robot above (8,8) with D1.
    sim.agents[:, :, 0] = [[10, 12], [80, 78]]
    sim.diamonds[:, :, 0] = [[10, 12], [80, 78]]
    sim.held[:, 0] = [0, 1]
    actions = np.array([[0.0, -0.2, 0.0, 0.2], [0.0, 0.0, 0.0, 0.0]], dtype=np.float32)
    obs, reward, terminated, truncated, info = vec_env.step(actions)
    assert terminated.tolist() == [True, False]
    assert reward.tolist() == [1.0, 0.0]
    # lerobot-eval's rollout reads info["final_info"]["is_success"] once an env finished.
    assert info["final_info"]["is_success"].tolist() == [True, False]
    np.testing.assert_allclose(info["final_obs"][0]["agent_pos"][:4], [0.1, 0.1, 0.8, 0.8], atol=1e-6)
    # The vector env then auto-resets env 0 to the start.
    np.testing.assert_allclose(obs["agent_pos"][0, :4], [0.3, 0.2, 0.5, 0.7], atol=1e-6)


class RandomPolicy(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.generator = torch.Generator().manual_seed(0)

    def reset(self):
        pass

    def select_action(self, batch: dict) -> torch.Tensor:
        return torch.rand(batch[OBS_STATE].shape[0], 4, generator=self.generator) * 2 - 1


def test_lerobot_eval_rollout_runs_to_the_time_limit(vec_env):
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
    from lerobot.scripts.lerobot_eval import rollout

    identity = PolicyProcessorPipeline(steps=[])
    actions_identity = PolicyProcessorPipeline(
        steps=[], to_transition=policy_action_to_transition, to_output=transition_to_policy_action
    )
    result = rollout(
        vec_env,
        RandomPolicy(),
        env_preprocessor=identity,
        env_postprocessor=identity,
        preprocessor=identity,
        postprocessor=actions_identity,
        seeds=[0, 1],
        return_observations=True,
    )
    assert result[ACTION].shape == (2, 300, 4)
    assert result["done"][:, -1].all()
    assert result["observation"][OBS_STATE].shape == (2, 301, 10)
