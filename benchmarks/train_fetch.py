"""Throughput of the whole GAIL training loop on the default Fetch-Quest dataset, at the paper's settings.

Runs ``--updates`` steady-state updates (6000 env steps each, 5 discriminator epochs, 10 PPO epochs of
32 minibatches) after the 30-epoch BC warm start, plus one update with the warm-up's 50 discriminator
epochs, and projects the paper's full run (1000 updates, the first 10 with 50 discriminator epochs).
Prints a final JSON line: env steps/s of the loop, the share of loop time per phase, and the projection.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from cogail_lerobot.gail.commands import parse_config
from cogail_lerobot.gail.trainer import train

PAPER_UPDATES = 1000
PAPER_WARMUP_UPDATES = 10


def _run(root: Path, out: Path, updates: int, warmup: bool, extra: list[str]):
    args = [
        "--policy.type=cogail",
        "--policy.push_to_hub=false",
        "--dataset.repo_id=cogail/fetch_quest",
        f"--dataset.root={root}",
        "--dataset_recipe=fetch_quest",
        f"--output_dir={out}",
        f"--total_env_steps={6000 * updates}",
        f"--disc_warmup_updates={updates if warmup else 0}",
        f"--bc_epochs={0 if warmup else 30}",
        "--env_eval_freq=0",
        f"--save_freq={updates}",
        "--log_freq=0",
        "--seed=0",
        *extra,
    ]
    cfg = parse_config(args)
    start = time.perf_counter()
    result = train(cfg)
    return result, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--updates", type=int, default=5, help="steady-state updates to time (default 5)")
    parser.add_argument("--dataset-root", type=Path, help="default: a temporary build of recipe fetch_quest")
    args, extra = parser.parse_known_args()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("HF_LEROBOT_HOME", str(Path(tmp) / "home"))
        root = args.dataset_root or Path(tmp) / "fetch_quest"
        steady, steady_wall = _run(root, Path(tmp) / "steady", args.updates, warmup=False, extra=extra)
        warm, _ = _run(root, Path(tmp) / "warm", 1, warmup=True, extra=extra)
    phases = ("rollout", "discriminator", "ppo", "checkpoint")
    loop = sum(steady.seconds.get(p, 0.0) for p in phases)
    per_update = loop / args.updates
    warm_extra = warm.seconds["discriminator"] - steady.seconds["discriminator"] / args.updates
    projected = steady.seconds["bc"] + PAPER_UPDATES * per_update + PAPER_WARMUP_UPDATES * warm_extra
    report = {
        "steps_per_s": round(steady.env_steps / loop, 1),
        "update_s": round(per_update, 3),
        "share": {p: round(steady.seconds.get(p, 0.0) / loop, 3) for p in phases},
        "bc_warm_start_s": round(steady.seconds["bc"], 2),
        "warmup_update_s": round(sum(warm.seconds.get(p, 0.0) for p in phases), 3),
        "projected_paper_run_min": round(projected / 60, 1),
        "updates_timed": args.updates,
        "wall_s": round(steady_wall, 1),
        "cpu_count": os.cpu_count(),
    }
    print(
        f"{report['steps_per_s']} env steps/s ({per_update:.2f} s per 6000-step update); "
        f"projected paper run (6M steps): {report['projected_paper_run_min']} min",
        file=sys.stderr,
    )
    print(json.dumps(report))


if __name__ == "__main__":
    main()
