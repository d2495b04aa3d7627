"""Handover speed: our env against raw robosuite, batched rollouts over processes, demonstrations per minute.

- env: ``HandoverEnv.step`` against ``TwoArmHandover.step`` with the same controller (robosuite's OSC)
  and the same random actions, timed in alternating blocks so that load from other processes hits both
  alike. ``overhead`` is the fraction by which ours is slower (0.1 = 10% slower; negative = faster).
- controllers: ``HandoverEnv.step`` with ``controller="osc"`` (robosuite's OSC_POSE) against
  ``"osc_held"`` (its matrices held over each control step), alternating blocks of the same actions;
  ``speedup`` is osc_held's steps/s over osc's.
- resets: CPU ms of one ``HandoverEnv.reset`` with a hard reset (the model rebuilt) and without (the
  hammer swapped into the compiled scene), alternating.
- scripted: the scripted demonstrator's success per role with each controller on the same seeds, and
  how closely osc_held follows osc: the stock episodes' actions replayed open-loop with osc_held from the
  same scene, hand position (mm) and orientation (degrees) apart, worst over the first 30 steps and
  over whole episodes.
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
from scipy.spatial.transform import Rotation

from cogail_lerobot.data.recipes import build_dataset, load_recipe
from cogail_lerobot.envs.handover import CONTROLLERS
from cogail_lerobot.envs.handover.controller import STOCK, controller_config
from cogail_lerobot.envs.handover.env import HandoverEnv
from cogail_lerobot.envs.handover.state import ACTION_DIM, AGENT_DIM
from cogail_lerobot.envs.handover.vector import HandoverVectorSim
from cogail_lerobot.experts import handover as scripted

BLOCK = 25
"""Steps per timed block; the two envs alternate blocks."""


def make_raw_env():
    """robosuite's TwoArmHandover with robosuite's world-frame OSC, state only, as our env configures it."""
    return robosuite.make(
        "TwoArmHandover",
        robots=["Panda", "Panda"],
        env_configuration="opposed",
        controller_configs=controller_config(STOCK),
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        hard_reset=False,
        ignore_done=True,
    )


def env_rates(seconds: float, rng: np.random.Generator) -> tuple[float, float]:
    """(ours, raw) steps/s on one core."""
    raw = make_raw_env()
    ours = HandoverEnv(controller=STOCK)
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


def controller_rates(seconds: float, rng: np.random.Generator) -> dict[str, float]:
    """Steps/s on one core of the env with each controller, the same actions in alternating blocks."""
    envs = {name: HandoverEnv(controller=name) for name in CONTROLLERS}
    for env in envs.values():
        env.reset(seed=0)
    spent = dict.fromkeys(envs, 0.0)
    steps = 0
    while sum(spent.values()) < 2 * seconds:
        actions = rng.uniform(-1, 1, (BLOCK, ACTION_DIM))
        for name, env in envs.items():
            start = time.perf_counter()
            for action in actions:
                if env.step(action)[2]:
                    env.reset()
            spent[name] += time.perf_counter() - start
        steps += BLOCK
    for env in envs.values():
        env.close()
    return {name: steps / spent[name] for name in envs}


def reset_costs(resets: int) -> dict[str, float]:
    """CPU ms of one reset with and without rebuilding the model, alternating (new seeds each time)."""
    envs = {"hard": HandoverEnv(hard_reset=True), "swap": HandoverEnv(hard_reset=False)}
    spent = dict.fromkeys(envs, 0.0)
    for env in envs.values():
        env.reset(seed=0)
    for seed in range(1, resets + 1):
        for name, env in envs.items():
            start = time.process_time()
            env.reset(seed=seed)
            spent[name] += time.process_time() - start
    for env in envs.values():
        env.close()
    return {name: 1000 * spent[name] / resets for name in envs}


def scripted_check(episodes: int) -> dict:
    """Scripted success per role and controller on the same seeds, and osc_held replaying osc's actions."""
    seeds = list(range(episodes))
    strategies = [seed % scripted.NUM_STRATEGIES for seed in seeds]
    result: dict = {"episodes_per_role": episodes, "success": {}}
    played = {}
    for name in CONTROLLERS:
        played[name] = {
            role: scripted.demonstrate(strategies, [role] * episodes, seeds, workers=None, controller=name)
            for role in (0, 1)
        }
        result["success"][name] = {
            str(role): sum(e.success for e in eps) / episodes for role, eps in played[name].items()
        }
    same = sum(
        a.success == b.success
        for role in (0, 1)
        for a, b in zip(played[STOCK][role], played["osc_held"][role], strict=True)
    )
    result["same_outcome"] = same / (2 * episodes)
    result["tracking"] = tracking([e for eps in played[STOCK].values() for e in eps])
    return result


def tracking(episodes: list, head: int = 30) -> dict[str, float]:
    """Worst hand distance (mm) and turn (degrees) between each stock episode and its actions replayed
    open-loop with osc_held from the same scene: over the first ``head`` steps and whole episodes."""
    env = HandoverEnv(controller="osc_held")
    worst = {"pos_mm_first_30": 0.0, "ori_deg_first_30": 0.0, "pos_mm_episode": 0.0, "ori_deg_episode": 0.0}
    for episode in episodes:
        obs, _ = env.reset(seed=episode.source_id, options={"role": episode.role})
        states = [obs["agent_pos"]]
        for action in episode.actions[:-1]:
            obs, _, terminated, _, _ = env.step(action)
            states.append(obs["agent_pos"])
            if terminated:
                break
        n = len(states)
        held = np.array(states).reshape(n, 2, AGENT_DIM)
        stock = episode.states[:n].reshape(n, 2, AGENT_DIM)
        pos = 1000 * np.linalg.norm(held[..., 0:3] - stock[..., 0:3], axis=-1).max(axis=1)
        # hand_rx/ry/rz: each hand's rotation vector from the home pose in its arm's frame.
        turn = Rotation.from_rotvec(stock[..., 3:6].reshape(-1, 3)).inv() * Rotation.from_rotvec(
            held[..., 3:6].reshape(-1, 3)
        )
        ori = np.degrees(turn.magnitude()).reshape(n, 2).max(axis=1)
        for key, values in (("pos_mm", pos), ("ori_deg", ori)):
            worst[f"{key}_first_30"] = max(worst[f"{key}_first_30"], float(values[:head].max()))
            worst[f"{key}_episode"] = max(worst[f"{key}_episode"], float(values.max()))
    env.close()
    return {key: round(value, 2) for key, value in worst.items()}


def rollout_rates(seconds: float, rng: np.random.Generator) -> dict[str, float]:
    """Joint env-steps/s of the batched simulator with 1 and 2 worker processes, in alternating blocks."""
    sims = {n: HandoverVectorSim(num_envs=n, seed=0) for n in (1, 2)}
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
    parser.add_argument("--resets", type=int, default=5, help="resets timed per kind")
    parser.add_argument(
        "--scripted", type=int, default=20, help="scripted episodes per role and controller (0: skip)"
    )
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    ours, raw = env_rates(args.seconds, rng)
    overhead = raw / ours - 1
    print(f"env steps/s     ours {ours:8.1f}   raw TwoArmHandover {raw:8.1f}   overhead {overhead:+.1%}")
    controllers = controller_rates(args.seconds, rng)
    controller_speedup = controllers["osc_held"] / controllers[STOCK]
    print(
        f"controllers     osc {controllers[STOCK]:8.1f}   osc_held {controllers['osc_held']:8.1f} steps/s   "
        f"speedup {controller_speedup:.2f}x"
    )
    resets = reset_costs(args.resets)
    print(f"reset CPU ms    hard {resets['hard']:8.1f}   hammer swap {resets['swap']:8.1f}")
    check = scripted_check(args.scripted) if args.scripted else None
    if check is not None:
        print(
            f"scripted        success per role {check['success']}, same outcome {check['same_outcome']:.0%}"
        )
        print(f"tracking        osc_held replaying osc's actions: {check['tracking']}")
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
        "controller_steps_per_s": {k: round(v, 1) for k, v in controllers.items()},
        "speedup": round(controller_speedup, 2),
        "reset_cpu_ms": {k: round(v, 1) for k, v in resets.items()},
        "scripted": check,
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
