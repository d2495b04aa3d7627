"""Joint steps/s of the batched Fetch-Quest simulator against the per-agent reference, in one run.

Prints one line per measurement and a final JSON line with every figure.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cogail_lerobot.envs.fetch_quest.reference import ReferenceFetchQuest
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.envs.history import StateHistory

HISTORY = 10
"""Frames of history the policies read (K)."""


def simulator_rate(num_envs: int, seconds: float, with_history: bool, rng: np.random.Generator) -> float:
    sim = FetchQuestSim(num_envs)
    history = StateHistory(num_envs, HISTORY, sim.states().shape[1])
    history.reset(sim.states())
    actions = rng.uniform(-1, 1, (64, num_envs, 4)).astype(np.float32)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for a in actions:
            result = sim.step(a)
            if with_history:
                history.push(result.states, result.done)
        steps += len(actions)
    return steps * num_envs / (time.perf_counter() - start)


def reference_rate(seconds: float, rng: np.random.Generator) -> float:
    game = ReferenceFetchQuest()
    actions = rng.uniform(-1, 1, (256, 4)).astype(np.float32)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for a in actions:
            _, success, truncated = game.step(a)
            if success or truncated:
                game.reset()
        steps += len(actions)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=2.0, help="time per measurement")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    FetchQuestSim(1)  # build or load the move table outside the timings
    rates = {f"n{n}": simulator_rate(n, args.seconds, False, rng) for n in (1, 64, 1024)}
    rates["reference"] = reference_rate(args.seconds, rng)
    with_history = {f"n{n}": simulator_rate(n, args.seconds, True, rng) for n in (64, 1024)}
    for name, rate in rates.items():
        print(f"step only   {name:>9}: {rate:14,.0f} joint steps/s")
    for name, rate in with_history.items():
        print(f"+ history   {name:>9}: {rate:14,.0f} joint steps/s")
    result = {
        "steps_per_s": {k: round(v) for k, v in rates.items()},
        "steps_per_s_with_history": {k: round(v) for k, v in with_history.items()},
        "speedup_vs_reference": round(rates["n1024"] / rates["reference"], 1),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
