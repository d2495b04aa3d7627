"""Compiled loop steps: when a run compiles them, that the optimiser steps step as the eager reference
does (autograd, clip_grad_norm_, torch.optim.Adam: same start, same minibatches, same gradients, updates
and optimiser state), and that the rollout samples the actions eager code does."""

from __future__ import annotations

import copy
from functools import partial

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.expert import ExpertData
from cogail_lerobot.gail.config import COMPILE_MIN_UPDATES
from cogail_lerobot.gail.discriminator import discriminator_loss
from cogail_lerobot.gail.optim_step import OptimiserStep
from cogail_lerobot.gail.parsing import parse_config
from cogail_lerobot.gail.presets import expand_short_form
from cogail_lerobot.gail.trainer import (
    LoopSteps,
    build_discriminator_and_optimizers,
    ppo_minibatch_loss,
    sample_actions,
)
from cogail_lerobot.policies import CogailAlpha1Config, MaGailConfig
from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy
from cogail_lerobot.policies.ma_gail.modeling_ma_gail import MaGailPolicy

STATE_DIM, ACTION_DIM, HISTORY = 6, 4, 3
STEPS = 3


def parsed(tmp_path, *extra: str):
    return parse_config(
        expand_short_form(["policy=cogail", "env=fetch_quest", f"output_dir={tmp_path}/r", *extra])
    )


def test_steps_compile_by_default_only_in_runs_long_enough_to_pay_the_compilation_back(tmp_path, monkeypatch):
    monkeypatch.setattr("cogail_lerobot.gail.config.cpp_compiler", lambda: "/usr/bin/g++")
    assert parsed(tmp_path).compiles_losses  # the paper's 1000 updates
    assert not parsed(tmp_path, "budget=tiny").compiles_losses
    assert not parsed(tmp_path, "compile_losses=false").compiles_losses
    short = f"total_env_steps={6000 * (COMPILE_MIN_UPDATES - 1)}"
    assert not parsed(tmp_path, short).compiles_losses
    assert parsed(tmp_path, short, "compile_losses=true").compiles_losses
    monkeypatch.setattr("cogail_lerobot.gail.config.cpp_compiler", lambda: None)
    assert not parsed(tmp_path).compiles_losses  # no compiler: eager, not a crash


def test_asking_for_compiled_steps_without_a_compiler_names_the_fix(tmp_path, monkeypatch):
    monkeypatch.setenv("CXX", "no-such-compiler-here")
    with pytest.raises(ValueError, match=r"needs a C\+\+ compiler.*compile_losses=false"):
        parsed(tmp_path, "compile_losses=true")


def relative_error(value: torch.Tensor, reference: torch.Tensor) -> float:
    return ((value - reference).norm() / reference.norm()).item()


def setup(tmp_path, policy_type: str, *extra: str):
    """A trainer config, a small policy of ``policy_type`` and the trainer's discriminator and optimisers."""
    cfg = parse_config(expand_short_form([f"policy={policy_type}", f"output_dir={tmp_path / 'run'}", *extra]))
    config_class, policy_class = {
        "cogail_alpha1": (CogailAlpha1Config, CogailAlpha1Policy),
        "ma_gail": (MaGailConfig, MaGailPolicy),
    }[policy_type]
    config = config_class(device="cpu", z_seed=0, history=HISTORY)
    for name in ("actor_hidden", "critic_hidden"):
        setattr(config, name, getattr(cfg.policy, name))
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))}
    torch.manual_seed(0)
    policy = policy_class(config)
    disc, optimizers = build_discriminator_and_optimizers(cfg, policy)
    return cfg, policy, disc, optimizers


def ppo_batches(policy, count: int, n: int = 24, m: int = 16):
    """``count`` ((rollout minibatch, expert minibatch), {}) step arguments."""
    gen = torch.Generator().manual_seed(1)
    obs_dim, latent = HISTORY * STATE_DIM, policy.config.latent_dim
    batches = []
    for _ in range(count):
        mb = {
            "obs": torch.rand(n, obs_dim, generator=gen),
            "z": torch.rand(n, latent, generator=gen) * 2 - 1,
            "actions": torch.rand(n, ACTION_DIM, generator=gen) * 2 - 1,
            "log_probs": torch.rand(n, generator=gen) - 3,
            "values": torch.rand(n, generator=gen),
            "returns": 5 * torch.rand(n, generator=gen),
            "advantages": 3 * torch.randn(n, generator=gen),
        }
        labels = torch.arange(m) % 4
        expert = ExpertData(
            torch.rand(m, obs_dim, generator=gen), torch.rand(m, ACTION_DIM, generator=gen), labels
        )
        batches.append(((mb, expert), {}))
    return batches


def disc_batches(count: int, n: int = 16):
    gen = torch.Generator().manual_seed(2)
    obs_dim = HISTORY * STATE_DIM
    return [
        (
            (torch.rand(n, obs_dim, generator=gen), torch.rand(n, ACTION_DIM, generator=gen) * 2 - 1)
            + (torch.rand(n, obs_dim, generator=gen), torch.rand(n, ACTION_DIM, generator=gen) * 2 - 1),
            {"alpha": torch.rand(n, 1, generator=gen)},
        )
        for _ in range(count)
    ]


def assert_same_steps(module, optimizer, loss_fn, clip: float | None, batches) -> OptimiserStep:
    """Steps the eager reference and the compiled step from copies of the same start and compares the
    gradients (Adam's first moment after step one is (1 - β1) g), the updates and the optimiser state."""
    steps = {}
    for compiled in (False, True):
        twin = copy.deepcopy(module)
        twin_optimizer = type(optimizer)(twin.parameters(), **optimizer.defaults)
        steps[compiled] = OptimiserStep(twin, twin_optimizer, loss_fn, clip, compiled=compiled)
    start = {name: p.detach().clone() for name, p in module.named_parameters()}
    beta1, weight_decay = optimizer.defaults["betas"][0], optimizer.defaults["weight_decay"]
    for k, (args, kwargs) in enumerate(batches):
        for group in (*steps[False].optimizer.param_groups, *steps[True].optimizer.param_groups):
            group["lr"] = optimizer.defaults["lr"] * (1 - k / len(batches))  # as linear_lr_decay does
        losses = [steps[compiled](*args, **kwargs)[0] for compiled in (False, True)]
        torch.testing.assert_close(losses[1], losses[0], rtol=1e-5, atol=0)
        eager, fast = (dict(steps[compiled].module.named_parameters()) for compiled in (False, True))
        for name, p in eager.items():
            if k == 0:  # gradients, clipped, plus Adam's (L2) weight decay
                moment = steps[True].optimizer.state[fast[name]]["exp_avg"] / (1 - beta1)
                assert relative_error(moment, p.grad + weight_decay * start[name]) < 1e-5, name
            assert relative_error(fast[name] - start[name], p - start[name]) < 1e-5, name
    eager_state, fast_state = (steps[compiled].optimizer.state_dict() for compiled in (False, True))
    assert fast_state["param_groups"] == eager_state["param_groups"]
    for index, state in eager_state["state"].items():
        assert set(fast_state["state"][index]) == set(state)
        assert fast_state["state"][index]["step"].item() == state["step"].item() == len(batches)
        for key in ("exp_avg", "exp_avg_sq"):
            assert relative_error(fast_state["state"][index][key], state[key]) < 1e-5
    return steps[True]


@pytest.mark.parametrize(
    ("policy_type", "extra"),
    [("cogail_alpha1", ("env=fetch_quest",)), ("ma_gail", ("env=handover",))],
    ids=["cogail_alpha1-fetch_quest", "ma_gail-handover"],
)
def test_compiled_ppo_step_matches_autograd_clipping_and_adam(tmp_path, policy_type, extra):
    cfg, policy, _, optimizers = setup(tmp_path, policy_type, *extra)
    if policy_type == "ma_gail":  # Adam's other settings, as an optimiser preset could set them
        optimizers["policy"] = torch.optim.Adam(
            policy.parameters(), lr=1e-3, betas=(0.8, 0.99), eps=1e-6, weight_decay=1e-2, fused=True
        )
    batches = ppo_batches(policy, STEPS + 1)
    loss = partial(ppo_minibatch_loss, cfg=cfg)
    step = assert_same_steps(
        policy, optimizers["policy"], loss, cfg.optimizer.grad_clip_norm, batches[:STEPS]
    )

    (mb, expert), _ = batches[STEPS]
    before = {name: p.detach().clone() for name, p in step.module.named_parameters()}
    moments = [s["exp_avg"].clone() for s in step.optimizer.state.values()]
    value, terms = step(mb | {"advantages": mb["advantages"] * float("nan")}, expert)
    assert value.isnan() and terms["policy_loss"].isnan()
    assert all(torch.equal(p, before[name]) for name, p in step.module.named_parameters())
    assert all(
        torch.equal(s["exp_avg"], m) for s, m in zip(step.optimizer.state.values(), moments, strict=True)
    )
    assert all(s["step"].item() == STEPS for s in step.optimizer.state.values())


@pytest.mark.parametrize(("env", "disc_loss"), [("fetch_quest", "bce"), ("handover", "ls")])
def test_compiled_discriminator_step_matches_autograd_and_adam(tmp_path, env, disc_loss):
    cfg, _, disc, optimizers = setup(tmp_path, "cogail_alpha1", f"env={env}")
    assert disc.loss == disc_loss
    loss = partial(discriminator_loss, penalty_weight=cfg.grad_penalty)
    assert_same_steps(disc, optimizers["discriminator"], loss, None, disc_batches(STEPS))


def test_compiled_steps_of_a_loop_are_the_steps_one_at_a_time_written_back_however_the_loop_ends(tmp_path):
    cfg, _, disc, optimizers = setup(tmp_path, "cogail_alpha1", "env=fetch_quest")
    loss = partial(discriminator_loss, penalty_weight=cfg.grad_penalty)
    steps, adam = [], optimizers["discriminator"]
    for _ in range(2):
        twin = copy.deepcopy(disc)
        optimizer = type(adam)(twin.parameters(), **adam.defaults)
        steps.append(OptimiserStep(twin, optimizer, loss, compiled=True))
    single, looped = steps
    batches = disc_batches(STEPS)
    for args, kwargs in batches:
        single(*args, **kwargs)
    with pytest.raises(RuntimeError, match="stopped"), looped.loop():
        for args, kwargs in batches:
            looped(*args, **kwargs)
        raise RuntimeError("stopped")  # as the trainer stops on a NaN
    for (name, p), q in zip(single.module.named_parameters(), looped.module.parameters(), strict=True):
        assert torch.equal(p, q), name
    for a, b in zip(single.optimizer.state.values(), looped.optimizer.state.values(), strict=True):
        assert all(torch.equal(a[key], b[key]) for key in ("exp_avg", "exp_avg_sq", "step"))
    assert looped.optimizer.state_dict()["state"][0]["step"].item() == STEPS


def test_compiled_rollout_step_samples_the_eager_actions_log_probabilities_and_values(tmp_path):
    cfg, policy, disc, optimizers = setup(tmp_path, "cogail_alpha1", "env=fetch_quest")
    act = LoopSteps.build(cfg, policy, disc, optimizers, compiled=True).rollout
    gen = torch.Generator().manual_seed(3)
    obs, z = torch.rand(20, HISTORY * STATE_DIM, generator=gen), torch.rand(20, 2, generator=gen) * 2 - 1
    noise = torch.randn(20, ACTION_DIM, generator=gen)
    with torch.no_grad():
        for fast, eager in zip(
            act(policy, obs, z, noise), sample_actions(policy, obs, z, noise), strict=True
        ):
            torch.testing.assert_close(fast, eager, rtol=1e-5, atol=1e-6)
