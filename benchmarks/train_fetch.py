"""Throughput of the whole GAIL training loop on the default Fetch-Quest dataset, at the paper's settings.

Runs ``--updates`` steady-state updates (6000 env steps each, 5 discriminator epochs, 10 PPO epochs of
32 minibatches) after the 30-epoch BC warm start, plus updates with the warm-up's 50 discriminator
epochs, and projects the paper's full run (1000 updates, the first 10 with 50 discriminator epochs).
The first update of each run is timed apart: it holds the one-off costs (the compilation of the loop programs,
first-call allocations), which the projection adds once.

Both modes run in the same process, one after the other, so their ratio is measured on the same load:
``eager`` and ``compiled`` (``compile_losses=true``, what a 1000-update run uses by default: each PPO and
discriminator optimiser step one compiled program). Prints a final JSON line: env steps/s of the loop,
the share of loop time per phase, the projection for each mode, the speed-up of compiled over eager,
and ``steps_per_s``, that of the last mode timed (compiled by default).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from cogail_lerobot.gail.curves import read_metrics
from cogail_lerobot.gail.parsing import parse_config
from cogail_lerobot.gail.trainer import train

PAPER_UPDATES = 1000
PAPER_WARMUP_UPDATES = 10
PHASES = ("rollout", "discriminator", "ppo")


def _run(root: Path, out: Path, updates: int, warmup: bool, compiled: bool, extra: list[str]):
    """Train ``updates`` updates; the BC seconds and each update's per-phase seconds."""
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
        f"--compile_losses={str(compiled).lower()}",
        "--env_eval_freq=0",
        f"--save_freq={updates}",
        "--log_freq=0",
        "--seed=0",
        *extra,
    ]
    result = train(parse_config(args))
    rows = [{phase: row[f"{phase}_s"] for phase in PHASES} for row in read_metrics(out / "metrics.jsonl")]
    return result.seconds.get("bc", 0.0), rows


def _measure(root: Path, tmp: Path, updates: int, compiled: bool, extra: list[str]) -> dict:
    mode = "compiled" if compiled else "eager"
    bc, rows = _run(root, tmp / f"{mode}_steady", updates + 1, warmup=False, compiled=compiled, extra=extra)
    _, warm_rows = _run(root, tmp / f"{mode}_warm", 2, warmup=True, compiled=compiled, extra=extra)
    first, steady = rows[0], rows[1:]
    phase_s = {phase: sum(row[phase] for row in steady) / len(steady) for phase in PHASES}
    per_update = sum(phase_s.values())
    warm_update = sum(warm_rows[1].values())
    one_off = sum(first.values()) - per_update
    projected = bc + one_off + PAPER_UPDATES * per_update + PAPER_WARMUP_UPDATES * (warm_update - per_update)
    return {
        "steps_per_s": round(6000 / per_update, 1),
        "update_s": round(per_update, 3),
        "share": {phase: round(phase_s[phase] / per_update, 3) for phase in PHASES},
        "first_update_extra_s": round(one_off, 2),
        "bc_warm_start_s": round(bc, 2),
        "warmup_update_s": round(warm_update, 3),
        "projected_paper_run_min": round(projected / 60, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--updates", type=int, default=5, help="steady-state updates to time (default 5)")
    parser.add_argument("--dataset-root", type=Path, help="default: a temporary build of recipe fetch_quest")
    parser.add_argument(
        "--modes", default="eager,compiled", help="comma-separated modes to time: eager, compiled"
    )
    args, extra = parser.parse_known_args()
    modes = args.modes.split(",")
    if unknown := set(modes) - {"eager", "compiled"}:
        parser.error(f"unknown --modes {sorted(unknown)}; choose from eager, compiled")
    report: dict = {"updates_timed": args.updates, "cpu_count": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("HF_LEROBOT_HOME", str(Path(tmp) / "home"))
        root = args.dataset_root or Path(tmp) / "fetch_quest"
        for mode in modes:
            numbers = report[mode] = _measure(root, Path(tmp), args.updates, mode == "compiled", extra)
            print(
                f"{mode}: {numbers['steps_per_s']} env steps/s ({numbers['update_s']:.2f} s per 6000-step "
                f"update); projected paper run (6M steps): {numbers['projected_paper_run_min']} min",
                file=sys.stderr,
            )
    if len(modes) == 2:
        report["compiled_speedup"] = round(report["eager"]["update_s"] / report["compiled"]["update_s"], 2)
    report["steps_per_s"] = report[modes[-1]]["steps_per_s"]
    print(json.dumps(report))


if __name__ == "__main__":
    main()
