"""A handover recipe names the arms' controller; its dataset replays in the controller that made it."""

import dataclasses

import pytest

from cogail_lerobot.data.recipes import load_recipe
from cogail_lerobot.envs.configs import HandoverEnvConfig
from cogail_lerobot.envs.simulators import FETCH_QUEST, HANDOVER


def test_handover_recipes_default_to_the_held_controller_and_refuse_unknown_ones():
    recipe = load_recipe("handover_tiny")
    assert recipe.controller == "osc_held"
    assert dataclasses.asdict(recipe)["controller"] == "osc_held"  # what the provenance records
    assert dataclasses.replace(recipe, controller="osc").controller == "osc"
    with pytest.raises(ValueError, match="controller must be one of"):
        dataclasses.replace(recipe, controller="pd")
    with pytest.raises(ValueError, match="'controller' applies to handover_scripted recipes only"):
        dataclasses.replace(load_recipe("fetch_quest_tiny"), controller="osc")


def test_an_env_takes_the_datasets_controller_or_refuses_another():
    where = "Dataset 'x' at /d"
    osc, held = {"recipe": {"controller": "osc"}}, {"recipe": {"controller": "osc_held"}}
    taken = HANDOVER.for_dataset(HandoverEnvConfig(role=1), osc, where)
    assert taken.controller == "osc" and taken.role == 1
    assert HANDOVER.for_dataset(None, held, where).controller == "osc_held"
    # Data from before the option was made with robosuite's OSC.
    assert HANDOVER.for_dataset(None, {"recipe": {"name": "handover"}}, where).controller == "osc"
    assert HANDOVER.for_dataset(HandoverEnvConfig(controller="osc"), {}, where).controller == "osc"
    with pytest.raises(ValueError, match=r"Dataset 'x' at /d was recorded with .*'osc'.*asks for 'osc_held'"):
        HANDOVER.for_dataset(HandoverEnvConfig(controller="osc_held"), {}, where)
    assert FETCH_QUEST.for_dataset(None, osc, where) is None


def test_sessions_appended_with_another_controller_are_never_mixed_silently():
    where = "Dataset 'x' at /d"
    sessions = {"sessions": [{"source": "play", "controller": "osc_held"}]}
    assert HANDOVER.for_dataset(None, sessions, where).controller == "osc_held"
    mixed = {"recipe": {"controller": "osc"}, **sessions}
    with pytest.raises(ValueError, match=r"controllers \['osc', 'osc_held'\].*dataset of their own"):
        HANDOVER.for_dataset(None, mixed, where)
