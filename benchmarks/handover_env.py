"""Handover speed: our env against raw robosuite, batched rollouts over processes, demonstrations per minute.

- env: ``HandoverEnv.step`` against ``TwoArmHandover.step`` with the same controller and the same random
  actions, timed in alternating blocks so that load from other processes hits both alike. ``overhead``
  is the fraction by which ours is slower (0.1 = 10% slower; negative = faster).
- rollouts: env-steps/s of ``HandoverVectorSim`` with 1 and 2 worker processes, alternating blocks too.
- parallel ceiling: what the machine itself gives two processes: raw ``TwoArmHandover`` stepped in one
  process alone, then in two independent processes at once (no vector env, no pipes). Cores that share
  a physical core or its memory bandwidth give less than 2x; ``rollout_efficiency`` is the vector env's
  speed-up as a fraction of this ceiling.
- demonstrations: episodes per minute of ``build_dataset`` on a small recipe (process pool, one worker
  per core), everything included: workers starting, the scripted episodes, writing the dataset.

Prints one line per measurement and a final JSON line with every figure.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import robosuite

from cogail_lerobot.data.recipes import build_dataset, load_recipe
from cogail_lerobot.envs.handover.env import HandoverEnv
from cogail_lerobot.envs.handover.state import ACTION_DIM
from cogail_lerobot.envs.handover.task import controller_config
from cogail_lerobot.envs.handover.vector import HandoverVectorSim

BLOCK = 25
"""Steps per timed block; the two envs alternate blocks."""


def make_raw_env():
    """robosuite's TwoArmHandover with our controller, state only, as our env configures it."""
    return robosuite.make(
        "TwoArmHandover",
        robots=["Panda", "Panda"],
        env_configuration="opposed",
        controller_configs=controller_config(),
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        hard_reset=False,
        ignore_done=True,
    )


def env_rates(seconds: float, rng: np.random.Generator) -> tuple[float, float]:
    """(ours, raw) steps/s on one core."""
    raw = make_raw_env()
    ours = HandoverEnv(hard_reset=False)
    raw.reset()
    ours.reset(seed=0)
    spent = {"ours": 0.0, "raw": 0.0}
    steps = 0
    while spent["ours"] + spent["raw"] < 2 * seconds:
        actions = rng.uniform(-1, 1, (BLOCK, ACTION_DIM))
        start = time.perf_counter()
        for action in actions:
            raw.step(action)
        spent["raw"] += time.perf_counter() - start
        start = time.perf_counter()
        for action in actions:
            terminated = ours.step(action)[2]
            if terminated:  # the arms knocked the hammer off the table
                ours.reset()
        spent["ours"] += time.perf_counter() - start
        steps += BLOCK
    raw.close()
    ours.close()
    return steps / spent["ours"], steps / spent["raw"]


def rollout_rates(seconds: float, rng: np.random.Generator) -> dict[str, float]:
    """Joint env-steps/s of the batched simulator with 1 and 2 worker processes, in alternating blocks."""
    sims = {n: HandoverVectorSim(num_envs=n, hard_reset=False, seed=0) for n in (1, 2)}
    try:
        spent = dict.fromkeys(sims, 0.0)
        blocks = 0
        while sum(spent.values()) < 2 * seconds or blocks < 2:
            for n, sim in sims.items():
                actions = rng.uniform(-1, 1, (BLOCK, n, ACTION_DIM)).astype(np.float32)
                start = time.perf_counter()
                for action in actions:
                    sim.step(action)
                # The first block of each warms its workers up and is not counted.
                spent[n] += time.perf_counter() - start if blocks else 0.0
            blocks += 1
        return {f"workers_{n}": (blocks - 1) * BLOCK * n / spent[n] for n in sims}
    finally:
        for sim in sims.values():
            sim.close()


def _raw_worker(seconds: float, seed: int, start, results) -> None:
    """Step raw TwoArmHandover with random actions for ``seconds`` once every worker is ready."""
    env = make_raw_env()
    env.reset()
    actions = np.random.default_rng(seed).uniform(-1, 1, (BLOCK, ACTION_DIM))
    env.step(actions[0])
    start.wait()
    steps, begin = 0, time.perf_counter()
    while time.perf_counter() - begin < seconds:
        for action in actions:
            env.step(action)
        steps += BLOCK
    results.put(steps / (time.perf_counter() - begin))


def parallel_ceiling(seconds: float, rounds: int = 3) -> float:
    """Total raw steps/s of two independent processes at once over that of one process alone, from
    ``rounds`` alternating rounds of each (so that a change of load hits both alike)."""
    context = multiprocessing.get_context("spawn")
    rates = {1: 0.0, 2: 0.0}
    for _ in range(rounds):
        for n in rates:
            start, results = context.Barrier(n), context.Queue()
            args = [(seconds / rounds, 0, start, results)] * n  # the same work in each
            workers = [context.Process(target=_raw_worker, args=a) for a in args]
            for worker in workers:
                worker.start()
            rates[n] += sum(results.get() for _ in workers)
            for worker in workers:
                worker.join()
    return rates[2] / rates[1]


def demonstrations_per_minute(recipe_name: str) -> tuple[float, int]:
    recipe = load_recipe(recipe_name)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        dataset = build_dataset(recipe, root=Path(tmp) / recipe.name, progress=False)
        elapsed = time.perf_counter() - start
        episodes = dataset.meta.total_episodes
    return episodes / elapsed * 60, episodes


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    parser.add_argument(
        "--recipe", default="handover_tiny", help="recipe timed for demonstrations per minute"
    )
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    ours, raw = env_rates(args.seconds, rng)
    overhead = raw / ours - 1
    print(f"env steps/s     ours {ours:8.1f}   raw TwoArmHandover {raw:8.1f}   overhead {overhead:+.1%}")
    rollouts = rollout_rates(args.seconds, rng)
    speedup = rollouts["workers_2"] / rollouts["workers_1"]
    print(
        f"rollout steps/s 1 worker {rollouts['workers_1']:8.1f}   2 workers {rollouts['workers_2']:8.1f}   "
        f"speedup {speedup:.2f}x"
    )
    ceiling = parallel_ceiling(args.seconds)
    print(
        f"parallel ceiling 2 raw processes give {ceiling:.2f}x one; the vector env reaches "
        f"{speedup / ceiling:.0%} of it"
    )
    per_minute, episodes = demonstrations_per_minute(args.recipe)
    print(f"demonstrations  {per_minute:.1f} episodes/min ({episodes} episodes of recipe {args.recipe!r})")
    result = {
        "env_steps_per_s": {"ours": round(ours, 1), "raw": round(raw, 1)},
        "overhead": round(overhead, 3),
        "rollout_steps_per_s": {k: round(v, 1) for k, v in rollouts.items()},
        "rollout_speedup_2_workers": round(speedup, 2),
        "parallel_ceiling_2_processes": round(ceiling, 2),
        "rollout_efficiency": round(speedup / ceiling, 3),
        "demonstrations_per_min": round(per_minute, 1),
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
