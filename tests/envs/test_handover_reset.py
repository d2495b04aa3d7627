"""A soft reset swaps the seed's hammer into the compiled scene: the model and episode of a hard reset."""

import mujoco
import numpy as np
import pytest

from cogail_lerobot.envs.handover.env import HandoverEnv
from cogail_lerobot.envs.handover.task import HAMMER_SIZES

PHYSICS_FIELDS = [
    name
    for name in dir(mujoco.MjModel)
    if name.startswith(("body_", "geom_", "dof_", "jnt_", "bvh_", "actuator_", "qpos"))
]


@pytest.fixture(scope="module")
def envs():
    envs = {"hard": HandoverEnv(hard_reset=True), "swap": HandoverEnv(hard_reset=False)}
    envs["swap"].reset(seed=99)  # an earlier episode with another hammer
    yield envs
    for env in envs.values():
        env.close()


@pytest.mark.parametrize(("seed", "role"), [(5, 0), (6, 1)])
def test_soft_reset_gives_the_hard_reset_scene_of_a_seed(envs, seed, role):
    first = {name: env.reset(seed=seed, options={"role": role})[0]["agent_pos"] for name, env in envs.items()}
    hard, swap = envs["hard"].sim, envs["swap"].sim
    for attribute in ("handle_length", "handle_radius", "head_halfsize"):
        assert getattr(swap.hammer, attribute) == getattr(hard.hammer, attribute)
    assert HAMMER_SIZES["handle_length"][0] <= swap.hammer.handle_length <= HAMMER_SIZES["handle_length"][1]
    np.testing.assert_array_equal(swap.sim.data.qpos, hard.sim.data.qpos)  # joints and the hammer's pose
    np.testing.assert_array_equal(first["swap"], first["hard"])
    for name in PHYSICS_FIELDS:
        np.testing.assert_array_equal(
            getattr(swap.sim.model._model, name), getattr(hard.sim.model._model, name), err_msg=name
        )
    assert swap.sim.model._model.stat.meaninertia == hard.sim.model._model.stat.meaninertia


def test_episodes_after_soft_and_hard_resets_are_the_same(envs):
    actions = np.repeat(np.random.default_rng(2).uniform(-0.6, 0.6, (4, 14)), 3, axis=0)
    runs = {}
    for name, env in envs.items():
        env.reset(seed=8)
        runs[name] = np.stack([env.step(a)[0]["agent_pos"] for a in actions])
    np.testing.assert_array_equal(runs["swap"], runs["hard"])


def test_each_soft_reset_draws_its_own_hammer(envs):
    env = envs["swap"]
    lengths = set()
    for seed in (1, 2):
        env.reset(seed=seed)
        lengths.add(env.sim.hammer.handle_length)
        body = env.sim.sim.model._model.body("hammer_root").id
        assert env.sim.sim.model._model.body_mass[body] > 0
    assert len(lengths) == 2
