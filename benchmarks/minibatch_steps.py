"""Where one optimiser step of the trainer's two inner loops goes, and the floor it sets on a paper run.

A paper-budget update runs ``ppo_epochs x num_minibatches`` (320) PPO steps and ``disc_epochs x 6000 //
batch_size`` (230) discriminator steps, each a forward, a backward and an Adam step on networks of a few
thousand weights. This times each part of those steps on the trainer's own objects (policy, expert
samples, compiled losses, fused Adam, gradient clipping) and multiplies by the steps of the original's
full 2D budget (1000 updates). The ``floor`` is what a paper run spends in these steps even if the
optimiser, clipping and zero_grad cost nothing: forward and backward only. Rollouts, rewards and
advantages come on top (see ``train_fetch.py`` for the whole loop).

Prints one line per loop and a final JSON line with every figure (milliseconds per step, minutes per
paper run).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import torch
from lerobot.policies.factory import make_policy

from cogail_lerobot.gail.commands import parse_config
from cogail_lerobot.gail.expert import ExpertData, load_expert_data
from cogail_lerobot.gail.trainer import LossFunctions, build_discriminator_and_optimizers, prepare_dataset

PAPER_UPDATES = 1000
PARTS = ("forward", "zero_grad", "backward", "clip", "optimizer")


def time_steps(
    loss: Callable[[], torch.Tensor],
    optimizer: torch.optim.Optimizer,
    params: list[torch.Tensor],
    clip_norm: float | None,
    steps: int,
    warmup: int,
) -> dict[str, float]:
    """Mean milliseconds of each part of ``steps`` optimiser steps, after ``warmup`` untimed ones (they
    hold torch.compile's compilation). CPU kernels are synchronous, so wall clocks split the parts."""
    total: dict[str, float] = defaultdict(float)
    for step in range(warmup + steps):
        marks = [time.perf_counter()]
        value = loss()
        marks.append(time.perf_counter())
        optimizer.zero_grad()
        marks.append(time.perf_counter())
        value.backward()
        marks.append(time.perf_counter())
        if clip_norm is not None:
            torch.nn.utils.clip_grad_norm_(params, clip_norm, foreach=True)
        marks.append(time.perf_counter())
        optimizer.step()
        marks.append(time.perf_counter())
        if step >= warmup:
            for part, start, end in zip(PARTS, marks[:-1], marks[1:], strict=True):
                total[part] += end - start
    return {part: 1000 * total[part] / steps for part in PARTS}


def summary(ms: dict[str, float], steps_per_update: int) -> dict:
    step_ms = sum(ms.values())
    per_run_min = PAPER_UPDATES * steps_per_update / 60_000
    return {
        "steps_per_update": steps_per_update,
        "ms": {part: round(value, 3) for part, value in ms.items()},
        "step_ms": round(step_ms, 3),
        "paper_run_min": round(step_ms * per_run_min, 1),
        "floor_min": round((ms["forward"] + ms["backward"]) * per_run_min, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=300, help="timed steps per loop (default 300)")
    parser.add_argument("--warmup", type=int, default=30, help="untimed steps first (default 30)")
    parser.add_argument("--eager", action="store_true", help="time the losses uncompiled")
    parser.add_argument("--dataset-root", type=Path, help="default: a temporary build of recipe fetch_quest")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("HF_LEROBOT_HOME", str(Path(tmp) / "home"))
        cfg = parse_config(
            [
                "--policy.type=cogail_alpha1",
                "--policy.push_to_hub=false",
                "--dataset.repo_id=cogail/fetch_quest",
                f"--dataset.root={args.dataset_root or Path(tmp) / 'fetch_quest'}",
                "--dataset_recipe=fetch_quest",
                f"--output_dir={Path(tmp) / 'run'}",
                "--seed=0",
            ]
        )
        torch.set_num_threads(cfg.torch_threads)
        torch.manual_seed(0)
        dataset = prepare_dataset(cfg)
        policy = make_policy(cfg.policy, ds_meta=dataset.meta)
        expert = load_expert_data(
            dataset, list(range(dataset.meta.total_episodes)), policy.config.history, True
        )
    losses = LossFunctions.build(compiled=not args.eager)
    report: dict = {"compiled": not args.eager, "timed_steps": args.steps, "cpu_count": os.cpu_count()}

    # PPO: a rollout-sized minibatch sampled from the policy itself, paired with an expert minibatch.
    size = cfg.steps_per_update // cfg.num_minibatches

    def expert_batch(n: int) -> ExpertData:
        return expert[torch.randint(len(expert), (n,))]

    rollout = expert_batch(size)
    with torch.no_grad():
        z = torch.randn(size, policy.config.latent_dim)
        dist = policy.distribution(rollout.obs, z)
        actions = dist.sample()
        values = policy.model.critic(rollout.obs, z).squeeze(-1)
        mb = {
            "obs": rollout.obs,
            "z": z,
            "actions": actions,
            "log_probs": dist.log_prob(actions).sum(-1),
            "values": values,
            "returns": values + 0.1 * torch.randn(size),
            "advantages": torch.randn(size),
        }
    ppo_expert = expert_batch(cfg.batch_size)
    disc, optimizers = build_discriminator_and_optimizers(cfg, policy)
    ppo_ms = time_steps(
        lambda: losses.ppo(policy, mb, ppo_expert, cfg)[0],
        optimizers["policy"],
        list(policy.parameters()),
        cfg.optimizer.grad_clip_norm,
        args.steps,
        args.warmup,
    )
    report["ppo"] = summary(ppo_ms, cfg.ppo_epochs * cfg.num_minibatches)

    # Discriminator: paired expert / policy minibatches with the gradient penalty.
    real, fake = expert_batch(cfg.batch_size), expert_batch(cfg.batch_size)
    alpha = torch.rand(cfg.batch_size, 1)
    disc_ms = time_steps(
        lambda: losses.discriminator(
            disc, real.obs, real.actions, fake.obs, fake.actions, cfg.grad_penalty, alpha
        )[0],
        optimizers["discriminator"],
        list(disc.parameters()),
        None,
        args.steps,
        args.warmup,
    )
    report["discriminator"] = summary(disc_ms, cfg.disc_epochs * (cfg.steps_per_update // cfg.batch_size))

    for loop in ("ppo", "discriminator"):
        numbers = report[loop]
        parts = ", ".join(f"{part} {ms:.3f}" for part, ms in numbers["ms"].items())
        print(
            f"{loop}: {numbers['step_ms']:.3f} ms per step ({parts}); x{numbers['steps_per_update']} per "
            f"update x{PAPER_UPDATES} updates = {numbers['paper_run_min']} min, forward+backward alone "
            f"{numbers['floor_min']} min",
            file=sys.stderr,
        )
    report["paper_run_min"] = round(
        report["ppo"]["paper_run_min"] + report["discriminator"]["paper_run_min"], 1
    )
    report["floor_min"] = round(report["ppo"]["floor_min"] + report["discriminator"]["floor_min"], 1)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
