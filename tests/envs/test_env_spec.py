"""Each env's facts live in its spec (``envs.simulators.TrainingEnv``): the LeRobot env configs read theirs
from it, and a new env is found once its spec is in ``ENVS``."""

import dataclasses
import pkgutil

import pytest
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION

from cogail_lerobot.envs import simulators
from cogail_lerobot.envs.simulators import ENVS, FETCH_QUEST, env_named


@pytest.mark.parametrize("env", ENVS.values(), ids=ENVS)
def test_the_lerobot_env_config_takes_its_rate_cap_gym_id_and_sizes_from_the_spec(env):
    config = EnvConfig.get_choice_class(env.env_type)()
    assert config.type == env.env_type and config.gym_id == env.gym_id
    assert config.fps == env.fps and config.episode_length == env.max_steps
    assert config.features[ACTION].shape == (env.action_dim,)
    assert config.features["agent_pos"].shape == (env.state_dim,)


def test_an_episode_picture_a_spec_names_is_a_function():
    pictures = [env.episode_picture for env in ENVS.values() if env.episode_picture is not None]
    assert pictures and all(callable(pkgutil.resolve_name(path)) for path in pictures)


def test_a_third_spec_in_envs_is_found_by_its_short_name(monkeypatch):
    third = dataclasses.replace(FETCH_QUEST, name="third", env_type="cogail_third", title="a third env")
    monkeypatch.setitem(simulators.ENVS, third.name, third)
    assert env_named("third") is third
    with pytest.raises(ValueError, match="third"):
        env_named("fourth")
