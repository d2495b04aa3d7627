"""``env.backend=ray``: the handover's simulator workers as Ray actors run the same episodes as the
process workers for the same seeds, actions, masked resets and role changes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cogail_lerobot.envs.configs import HandoverEnvConfig
from cogail_lerobot.envs.handover.state import ACTION_DIM
from cogail_lerobot.envs.handover.vector import HandoverVectorSim

MAX_STEPS = 4


def _episodes(sim: HandoverVectorSim, actions: np.ndarray) -> list[dict[str, np.ndarray]]:
    """Every step's result, a masked reset halfway and a role change that the next episodes pick up."""
    steps = [{"states": sim.reset(), "roles": sim.roles.copy()}]
    for t, action in enumerate(actions):
        if t == 3:
            steps.append({"states": sim.reset(mask=np.array([False, True])), "roles": sim.roles.copy()})
        if t == 5:
            sim.set_roles([1, None])  # env 1 now draws its role per episode, from its own seed stream
        steps.append({**dataclasses.asdict(sim.step(action)), "roles": sim.roles.copy()})
    return steps


def test_ray_actors_run_the_same_episodes_as_worker_processes(local_ray):
    rng = np.random.default_rng(7)
    actions = rng.uniform(-1, 1, (14, 2, ACTION_DIM)).astype(np.float32)  # three episode caps
    runs = {}
    # Soft resets (the default) draw every scene, the hammer included, from the seeds, as hard ones do.
    for backend in ("process", "ray"):
        with HandoverVectorSim(num_envs=2, roles=[0, 1], max_steps=MAX_STEPS, seed=3, backend=backend) as sim:
            runs[backend] = _episodes(sim, actions)
    assert len(runs["ray"]) == len(runs["process"]) == 16
    for t, (process, ray) in enumerate(zip(runs["process"], runs["ray"], strict=True)):
        assert process.keys() == ray.keys()
        for key in process:
            np.testing.assert_array_equal(ray[key], process[key], err_msg=f"step {t}, {key}")
    assert sum(step.get("truncated", np.zeros(2)).sum() for step in runs["ray"]) >= 4
    assert np.abs(np.diff([step["states"] for step in runs["ray"]], axis=0)).max() > 1e-3  # the arms moved


def test_unknown_backends_are_refused():
    with pytest.raises(ValueError, match=r"backend must be one of \('process', 'ray'\)"):
        HandoverEnvConfig(backend="threads")
    with pytest.raises(ValueError, match="backend must be one of"):
        HandoverVectorSim(num_envs=1, backend="threads")
    with pytest.raises(ValueError, match="in_process=True"):
        HandoverVectorSim(num_envs=1, backend="ray", in_process=True)


@pytest.mark.slow
def test_a_handover_run_trains_and_replays_on_ray_actors(local_ray, handover_tiny_root, tmp_path):
    # Self-play and replay workers are open together: on 2 CPUs, actors that held one each would wait.
    from cogail_lerobot.gail import commands
    from cogail_lerobot.gail.curves import read_metrics

    out = tmp_path / "run"
    args = ["policy=cogail", "env=handover", "budget=tiny", f"dataset.root={handover_tiny_root}"]
    assert commands.main([*args, f"output_dir={out}", "env.backend=ray"]) == 0
    rows = read_metrics(out / "metrics.jsonl")
    assert [r["update"] for r in rows] == [1, 2] and "replay_success" in rows[1]
