"""Where one optimiser step of the trainer's two inner loops goes, and what it costs a paper run.

A paper-budget update runs ``ppo_epochs x num_minibatches`` (320) PPO steps and ``disc_epochs x 6000 //
batch_size`` (230) discriminator steps, each a forward, a backward and an Adam step on networks of a few
thousand weights. This times those steps on the trainer's own objects (policy, expert samples, fused
Adam, gradient clipping) three ways, in turn within one process so that they share the machine's load:

- ``eager``: the loss, autograd, ``clip_grad_norm_`` and ``torch.optim.Adam``, each part timed apart;
- ``compiled_loss``: the same with only the loss compiled (the trainer's compiled mode before the
  whole step was);
- ``compiled_step``: the trainer's compiled mode, the whole step one program (``optim_step.py``).

Each is multiplied by the steps of the original's full 2D budget (1000 updates). The ``floor`` of the
split variants is what they would spend if the optimiser, clipping and zero_grad cost nothing: forward
and backward only. Rollouts, rewards and advantages come on top (see ``train_fetch.py``).

Prints one line per loop and variant, and a final JSON line with every figure (milliseconds per step,
minutes per paper run, the speed-up of ``compiled_step`` over ``compiled_loss``).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from contextlib import AbstractContextManager
from functools import partial
from pathlib import Path

import torch
from lerobot.policies.factory import make_policy

from cogail_lerobot.data.expert import ExpertData, load_expert_data
from cogail_lerobot.gail.discriminator import discriminator_loss
from cogail_lerobot.gail.optim_step import OptimiserStep
from cogail_lerobot.gail.parsing import parse_config
from cogail_lerobot.gail.trainer import (
    build_discriminator_and_optimizers,
    ppo_minibatch_loss,
    prepare_dataset,
)

PAPER_UPDATES = 1000
PARTS = ("forward", "zero_grad", "backward", "clip", "optimizer")
VARIANTS = ("eager", "compiled_loss", "compiled_step")


Run = Callable[[int], dict[str, float]]
"""``run(steps)``: seconds spent in each part of ``steps`` optimiser steps."""


def split_run(
    forward: Callable[[], torch.Tensor],
    optimizer: torch.optim.Optimizer,
    params: list[torch.Tensor],
    clip_norm: float | None,
) -> Run:
    """Steps run part by part. CPU kernels are synchronous, so wall clocks split the parts."""

    def run(steps: int) -> dict[str, float]:
        total: dict[str, float] = defaultdict(float)
        for _ in range(steps):
            marks = [time.perf_counter()]
            value = forward()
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
            for part, start, end in zip(PARTS, marks[:-1], marks[1:], strict=True):
                total[part] += end - start
        return total

    return run


def whole_run(step: Callable[[], object], loop: Callable[[], AbstractContextManager]) -> Run:
    """Steps run as the trainer's inner loops run them: one ``loop()`` around consecutive steps."""

    def run(steps: int) -> dict[str, float]:
        clock = time.perf_counter()
        with loop():
            for _ in range(steps):
                step()
        return {"step": time.perf_counter() - clock}

    return run


def loop_runs(
    make: Callable[[], tuple[torch.nn.Module, torch.optim.Optimizer]],
    loss: Callable,
    clip_norm: float | None,
    *batch,
    **kwargs,
) -> dict[str, Run]:
    """The three variants of one loop's step on ``batch``, each on its own ``make()``: the same start."""
    runs = {}
    for variant in VARIANTS:
        module, optimizer = make()
        if variant == "compiled_step":
            step = OptimiserStep(module, optimizer, loss, clip_norm, compiled=True)
            runs[variant] = whole_run(lambda step=step: step(*batch, **kwargs), step.loop)
        else:
            fn = torch.compile(loss, dynamic=False) if variant == "compiled_loss" else loss
            forward = partial(lambda fn, module: fn(module, *batch, **kwargs)[0], fn, module)
            runs[variant] = split_run(forward, optimizer, list(module.parameters()), clip_norm)
    return runs


def time_runs(runs: dict[str, Run], steps: int, warmup: int, rounds: int) -> dict[str, dict[str, float]]:
    """Milliseconds per step of each part of each variant: ``warmup`` untimed steps each (they hold
    the compilation), then ``rounds`` rounds of ``steps // rounds`` steps of every variant in
    turn, so that a change in the machine's load hits all of them alike. Each variant's median round
    counts."""
    for run in runs.values():
        run(warmup)
    per_round = max(1, steps // rounds)
    samples: dict[str, list[dict[str, float]]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, run in runs.items():
            samples[name].append(run(per_round))
    timed = {}
    for name, timed_rounds in samples.items():
        totals = [sum(parts.values()) for parts in timed_rounds]
        median = timed_rounds[totals.index(statistics.median_low(totals))]
        timed[name] = {part: 1000 * seconds / per_round for part, seconds in median.items()}
    return timed


def summary(ms: dict[str, float], steps_per_update: int) -> dict:
    step_ms = sum(ms.values())
    per_run_min = PAPER_UPDATES * steps_per_update / 60_000
    numbers = {"ms": {part: round(value, 3) for part, value in ms.items()}, "step_ms": round(step_ms, 3)}
    numbers["paper_run_min"] = round(step_ms * per_run_min, 1)
    if "forward" in ms:
        numbers["floor_min"] = round((ms["forward"] + ms["backward"]) * per_run_min, 1)
    return numbers


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=300, help="timed steps per loop and variant (300)")
    parser.add_argument("--warmup", type=int, default=30, help="untimed steps first (default 30)")
    parser.add_argument("--rounds", type=int, default=5, help="rounds the timed steps are split into (5)")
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
    report: dict = {"timed_steps": args.steps, "cpu_count": os.cpu_count()}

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
    disc = build_discriminator_and_optimizers(cfg, policy)[0]

    def policy_and_optimizer():
        twin = copy.deepcopy(policy)
        return twin, build_discriminator_and_optimizers(cfg, twin)[1]["policy"]

    def disc_and_optimizer():
        twin, optimizers = build_discriminator_and_optimizers(cfg, policy)
        twin.load_state_dict(disc.state_dict())
        return twin, optimizers["discriminator"]

    ppo_loss = partial(ppo_minibatch_loss, cfg=cfg)
    runs = loop_runs(
        policy_and_optimizer, ppo_loss, cfg.optimizer.grad_clip_norm, mb, expert_batch(cfg.batch_size)
    )
    ppo_steps = cfg.ppo_epochs * cfg.num_minibatches
    report["ppo"] = {"steps_per_update": ppo_steps}
    for variant, ms in time_runs(runs, args.steps, args.warmup, args.rounds).items():
        report["ppo"][variant] = summary(ms, ppo_steps)

    # Discriminator: paired expert / policy minibatches with the gradient penalty.
    real, fake = expert_batch(cfg.batch_size), expert_batch(cfg.batch_size)
    disc_loss = partial(discriminator_loss, penalty_weight=cfg.grad_penalty)
    batch = (real.obs, real.actions, fake.obs, fake.actions)
    runs = loop_runs(disc_and_optimizer, disc_loss, None, *batch, alpha=torch.rand(cfg.batch_size, 1))
    disc_steps = cfg.disc_epochs * (cfg.steps_per_update // cfg.batch_size)
    report["discriminator"] = {"steps_per_update": disc_steps}
    for variant, ms in time_runs(runs, args.steps, args.warmup, args.rounds).items():
        report["discriminator"][variant] = summary(ms, disc_steps)

    for loop in ("ppo", "discriminator"):
        numbers = report[loop]
        numbers["speedup"] = round(
            numbers["compiled_loss"]["step_ms"] / numbers["compiled_step"]["step_ms"], 2
        )
        for variant in VARIANTS:
            timed = numbers[variant]
            parts = ", ".join(f"{part} {ms:.3f}" for part, ms in timed["ms"].items())
            print(
                f"{loop} {variant}: {timed['step_ms']:.3f} ms per step ({parts}); "
                f"x{numbers['steps_per_update']} per update x{PAPER_UPDATES} updates = "
                f"{timed['paper_run_min']} min",
                file=sys.stderr,
            )
        print(f"{loop}: compiled_step is {numbers['speedup']}x compiled_loss", file=sys.stderr)
    report["paper_run_min"] = {
        variant: round(sum(report[loop][variant]["paper_run_min"] for loop in ("ppo", "discriminator")), 1)
        for variant in VARIANTS
    }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
