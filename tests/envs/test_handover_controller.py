"""The osc_held controller (robosuite's OSC, its matrices held over a control step) tracks the stock one."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cogail_lerobot.envs.handover.controller import (
    HeldOperationalSpaceController,
    HeldOSCComposite,
    controller_config,
)
from cogail_lerobot.envs.handover.env import HandoverEnv
from cogail_lerobot.envs.handover.state import AGENT_DIM
from cogail_lerobot.envs.handover.task import HandoverTask
from cogail_lerobot.experts.handover import play

SEGMENT = 30
"""Steps of the scripted segment compared: reach, grasp and the start of the lift (1.5 s)."""


@pytest.fixture(scope="module")
def envs():
    envs = {name: HandoverEnv(controller=name) for name in ("osc", "osc_held")}
    yield envs
    for env in envs.values():
        env.close()


def _hands(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2, 3) hand positions and (T, 2, 3) rotation vectors of a (T, 28) state sequence."""
    per_agent = states.reshape(len(states), 2, AGENT_DIM)
    return per_agent[..., 0:3], per_agent[..., 3:6]


@pytest.mark.parametrize("role", [0, 1])
def test_held_controller_tracks_robosuite_osc_over_a_scripted_segment(envs, role):
    stock = play(envs["osc"], strategy=2, role=role, seed=3, max_steps=SEGMENT)
    env = envs["osc_held"]
    states = [env.reset(seed=3, options={"role": role})[0]["agent_pos"]]
    for action in stock.actions[:-1]:  # the same start and the same actions, open-loop
        states.append(env.step(action)[0]["agent_pos"])
    (held_pos, held_rot), (stock_pos, stock_rot) = _hands(np.stack(states)), _hands(stock.states)
    apart_mm = 1000 * np.linalg.norm(held_pos - stock_pos, axis=-1)
    turn = Rotation.from_rotvec(stock_rot.reshape(-1, 3)).inv() * Rotation.from_rotvec(
        held_rot.reshape(-1, 3)
    )
    assert 1000 * np.linalg.norm(stock_pos[-1] - stock_pos[0], axis=-1).max() > 50  # the hands travelled
    assert apart_mm.max() < 5.0
    assert np.degrees(turn.magnitude()).max() < 0.5
    assert apart_mm.max() > 0  # a different controller, not the stock one again


def test_held_controller_plugs_in_as_a_robosuite_composite_controller():
    assert controller_config("osc")["type"] == "BASIC"
    assert controller_config("osc_held")["type"] == HeldOSCComposite.name
    task = HandoverTask(controller="osc_held")
    for robot in task.robots:
        assert type(robot.composite_controller) is HeldOSCComposite
        assert type(robot.part_controllers["right"]) is HeldOperationalSpaceController
        assert robot.part_controllers["right"].input_ref_frame == "world"
    task.close()


def test_held_controller_is_robosuite_osc_when_it_recomputes_every_substep(monkeypatch):
    # Dropping the held matrices at every substep must give robosuite's controller back exactly: the
    # held law differs from the stock one in what it holds, nothing else.
    original = HeldOperationalSpaceController.run_controller

    def recompute_every_substep(self):
        self._held, self.new_update = None, True
        return original(self)

    actions = np.repeat(np.random.default_rng(0).uniform(-0.5, 0.5, (3, 14)), 3, axis=0)
    runs = {}
    for name in ("osc", "osc_held"):
        if name == "osc_held":
            monkeypatch.setattr(HeldOperationalSpaceController, "run_controller", recompute_every_substep)
        env = HandoverEnv(controller=name)
        env.reset(seed=1)
        runs[name] = np.stack([env.step(a)[0]["agent_pos"] for a in actions])
        env.close()
    np.testing.assert_allclose(runs["osc_held"], runs["osc"], atol=1e-5)


def test_unknown_controller_is_refused():
    with pytest.raises(ValueError, match="Unknown handover controller 'pd'.*'osc'.*'osc_held'"):
        HandoverEnv(controller="pd")
