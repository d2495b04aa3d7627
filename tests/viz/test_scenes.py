"""Each env's spec names the scene that draws it, and a dataset's env is found from its state names."""

import dataclasses

import pytest

from cogail_lerobot.envs import simulators
from cogail_lerobot.envs.simulators import ENVS, FETCH_QUEST
from cogail_lerobot.viz.scenes import env_for_state, scene_of


@pytest.mark.parametrize("env", ENVS.values(), ids=ENVS)
def test_every_env_has_one_scene_and_its_state_names_find_the_env(env):
    scene = scene_of(env)
    assert all(callable(getattr(scene, hook, None)) for hook in ("log_static", "log_frames", "view"))
    assert scene_of(env) is scene
    assert env_for_state(list(env.state_names), "data") is env


def test_a_third_spec_is_found_by_its_state_and_drawn_by_the_scene_it_names(monkeypatch):
    third = dataclasses.replace(FETCH_QUEST, name="third", state_names=("x", "y"))
    monkeypatch.setitem(simulators.ENVS, third.name, third)
    assert env_for_state(["x", "y"], "data") is third
    assert scene_of(third) is scene_of(FETCH_QUEST)


def test_a_state_of_no_env_is_refused_naming_every_envs_state():
    with pytest.raises(ValueError, match="no scene draws") as error:
        env_for_state(["x"], "Dataset at d")
    assert all(f"{name}: " in str(error.value) for name in ENVS)
