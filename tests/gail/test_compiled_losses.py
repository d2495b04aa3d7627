"""Compiled losses: when a run compiles them, and that compiled and eager losses train the same way."""

from __future__ import annotations

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.gail import commands
from cogail_lerobot.gail.config import COMPILE_MIN_UPDATES
from cogail_lerobot.gail.discriminator import Discriminator, discriminator_loss
from cogail_lerobot.gail.expert import ExpertData
from cogail_lerobot.gail.presets import expand_short_form
from cogail_lerobot.gail.trainer import LossFunctions, ppo_minibatch_loss
from cogail_lerobot.policies import CogailAlpha1Config
from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy


def parsed(tmp_path, *extra: str):
    return commands.parse_config(
        expand_short_form(["policy=cogail", "env=fetch_quest", f"output_dir={tmp_path}/r", *extra])
    )


def test_losses_compile_by_default_only_in_runs_long_enough_to_pay_the_compilation_back(
    tmp_path, monkeypatch
):
    monkeypatch.setattr("cogail_lerobot.gail.config.cpp_compiler", lambda: "/usr/bin/g++")
    assert parsed(tmp_path).compiles_losses  # the paper's 1000 updates
    assert not parsed(tmp_path, "budget=tiny").compiles_losses
    assert not parsed(tmp_path, "compile_losses=false").compiles_losses
    short = f"total_env_steps={6000 * (COMPILE_MIN_UPDATES - 1)}"
    assert not parsed(tmp_path, short).compiles_losses
    assert parsed(tmp_path, short, "compile_losses=true").compiles_losses
    monkeypatch.setattr("cogail_lerobot.gail.config.cpp_compiler", lambda: None)
    assert not parsed(tmp_path).compiles_losses  # no compiler: eager, not a crash


def test_asking_for_compiled_losses_without_a_compiler_names_the_fix(tmp_path, monkeypatch):
    monkeypatch.setenv("CXX", "no-such-compiler-here")
    with pytest.raises(ValueError, match=r"needs a C\+\+ compiler.*compile_losses=false"):
        parsed(tmp_path, "compile_losses=true")


def test_eager_loss_functions_are_the_plain_ones():
    losses = LossFunctions.build(compiled=False)
    assert losses.ppo is ppo_minibatch_loss and losses.discriminator is discriminator_loss


def alpha1_policy() -> CogailAlpha1Policy:
    config = CogailAlpha1Config(device="cpu", z_seed=0)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    torch.manual_seed(0)
    return CogailAlpha1Policy(config)


def ppo_inputs(n: int = 24, m: int = 16):
    gen = torch.Generator().manual_seed(0)
    mb = {
        "obs": torch.rand(n, 100, generator=gen),
        "z": torch.rand(n, 2, generator=gen) * 2 - 1,
        "actions": torch.rand(n, 4, generator=gen) * 2 - 1,
        "log_probs": torch.rand(n, generator=gen) - 3,
        "values": torch.rand(n, generator=gen),
        "returns": torch.rand(n, generator=gen),
        "advantages": torch.randn(n, generator=gen),
    }
    expert = ExpertData(
        torch.rand(m, 100, generator=gen), torch.rand(m, 4, generator=gen), torch.arange(m) % 4
    )
    return mb, expert


@pytest.mark.slow
def test_compiled_losses_give_the_eager_values_and_gradients(tmp_path):
    cfg = parsed(tmp_path)
    compiled = LossFunctions.build(compiled=True)
    policy = alpha1_policy()
    mb, expert = ppo_inputs()
    for _ in range(2):  # the second call runs the cached compiled code
        grads = []
        for fn in (ppo_minibatch_loss, compiled.ppo):
            loss, terms = fn(policy, mb, expert, cfg)
            grads.append(torch.autograd.grad(loss, list(policy.parameters()), allow_unused=True))
            assert set(terms) == {"policy_loss", "value_loss", "lz_loss", "la_loss", "classifier_loss"}
        for eager, fast in zip(*grads, strict=True):
            if eager is not None:
                torch.testing.assert_close(fast, eager, rtol=1e-4, atol=1e-6)

    disc = Discriminator(obs_dim=100, action_dim=4, hidden=16, loss="bce")
    args = (mb["obs"][:16], mb["actions"][:16], expert.obs, expert.actions, 10.0, torch.rand(16, 1))
    (eager_loss, eager_info), (fast_loss, fast_info) = (
        fn(disc, *args) for fn in (discriminator_loss, compiled.discriminator)
    )
    torch.testing.assert_close(fast_loss, eager_loss, rtol=1e-5, atol=1e-6)
    assert fast_info.keys() == eager_info.keys()
