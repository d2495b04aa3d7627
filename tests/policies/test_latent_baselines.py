"""The latent-strategy baselines of Fig. 2: MA-InfoGAIL (a posterior over the joint state-action) and DIAYN
(a skill discriminator over states), each recovering the episode's code and paying it as reward."""

from __future__ import annotations

import math

import pytest
import torch
from lerobot.policies.factory import get_policy_class
from lerobot.utils.constants import OBS_STATE

from cogail_lerobot.policies import CogailDiaynConfig, MaInfoGailConfig
from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION
from cogail_lerobot.policies.ma_infogail.modeling_ma_infogail import MaInfoGailPolicy

from .test_baselines import build, window_batch

LATENT = {"ma_infogail": MaInfoGailConfig, "cogail_diayn": CogailDiaynConfig}


def coded_samples(n: int = 256, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(obs, z, actions) whose codes show in both the history and the action, as a rollout's would."""
    gen = torch.Generator().manual_seed(seed)
    z = torch.rand(n, 2, generator=gen) * 2 - 1
    obs = torch.rand(n, 100, generator=gen) * 0.1
    obs[:, -10:-8] += z  # the newest frame's first agent sits where its code sends it
    actions = torch.cat([z, -z], dim=1) + 0.05 * torch.randn(n, 4, generator=gen)
    return obs, z, actions


@pytest.mark.parametrize("name", LATENT)
def test_the_posterior_learns_the_codes_and_its_bonus_rises_with_it(name):
    policy = build(LATENT[name])
    assert policy.model.psi is None and policy.recognises_codes
    obs, z, actions = coded_samples()
    before = policy.code_reward(obs, z, actions).mean().item()
    optimizer = torch.optim.Adam(policy.model.posterior.parameters(), lr=3e-3)
    for _ in range(300):
        (weight, nll) = policy.rollout_code_terms(obs, z, actions)["posterior_loss"]
        optimizer.zero_grad()
        (weight * nll).backward()
        optimizer.step()
    held_obs, held_z, held_actions = coded_samples(seed=1)
    after = policy.code_reward(held_obs, held_z, held_actions)
    assert after.mean().item() > before + 2.0  # nats: the episode's code is now much more probable
    error = (policy.frame_codes(held_obs, held_actions) - held_z).abs().mean().item()
    assert error < 0.15
    # The bonus is lambda_info * (log q - log p), log p = -2 log 2 for the uniform prior on [-1, 1]^2.
    log_q = policy.code_log_likelihood(held_obs, held_z, held_actions)
    torch.testing.assert_close(after, policy.config.lambda_info * (log_q + 2 * math.log(2.0)))
    assert policy.rollout_code_terms(obs, z, actions)["posterior_loss"][1].grad_fn is not None


def test_infogail_reads_the_joint_action_and_diayn_the_states_only():
    info, diayn = build(MaInfoGailConfig), build(CogailDiaynConfig)
    assert info.model.posterior.mean.net[0].in_features == 104
    assert diayn.model.posterior.mean.net[0].in_features == 100
    obs, z, actions = coded_samples(8)
    moved = actions + 1.0
    assert not torch.allclose(info.frame_codes(obs, actions), info.frame_codes(obs, moved))
    torch.testing.assert_close(diayn.frame_codes(obs, actions), diayn.frame_codes(obs, moved))
    # Asked the ψ question (history and the human's action alone), each answers what it can.
    with pytest.raises(ValueError, match="frame_codes"):
        info.infer_codes(obs, actions[:, :2])
    torch.testing.assert_close(diayn.infer_codes(obs, actions[:, :2]), diayn.frame_codes(obs, None))


def test_a_zero_bonus_weight_leaves_the_reward_to_the_discriminator():
    policy = build(MaInfoGailConfig, lambda_info=0.0)
    assert policy.code_reward(*coded_samples(4)) is None


def test_infogail_with_a_partner_asks_the_posterior_about_the_last_complete_step():
    policy = build(MaInfoGailConfig, z_mode="infer")
    frames = torch.rand(3, 2, 10)
    humans = torch.rand(3, 2, 2) - 0.5
    first = policy.select_action({OBS_STATE: frames[0], OBS_HUMAN_ACTION: humans[0]})
    assert first.shape == (2, 2) and torch.equal(policy.last_codes, torch.zeros(2, 2))
    policy.select_action({OBS_STATE: frames[1], OBS_HUMAN_ACTION: humans[1]})
    history = torch.zeros(2, 100)
    history[:, -10:] = frames[0]  # the first step's history: one frame, zero-padded before it
    expected = policy.frame_codes(history, torch.cat([humans[0], first], dim=1))
    torch.testing.assert_close(policy.last_codes, expected)
    policy.reset()
    policy.select_action({OBS_STATE: frames[2], OBS_HUMAN_ACTION: humans[2]})
    assert torch.equal(policy.last_codes, torch.zeros(2, 2))  # a new episode has no step behind it
    with pytest.raises(ValueError, match="observation.human_action"):
        policy.select_action({OBS_STATE: frames[0]})


def test_diayn_with_a_partner_reads_the_recent_states_and_no_action():
    policy = build(CogailDiaynConfig, z_mode="infer")
    frame = torch.rand(2, 10)
    robot = policy.select_action({OBS_STATE: frame})
    history = torch.zeros(2, 100)
    history[:, -10:] = frame
    torch.testing.assert_close(policy.last_codes, policy.frame_codes(history, None))
    torch.testing.assert_close(robot, policy.model.actor(history, policy.last_codes)[:, 2:])


@pytest.mark.parametrize("name", LATENT)
def test_save_and_from_pretrained_keep_the_posterior(name, tmp_path):
    policy = build(LATENT[name], lambda_info=0.3)
    with torch.no_grad():
        policy.model.posterior.log_std.fill_(-1.2)
    policy.save_pretrained(tmp_path / name)
    loaded = get_policy_class(name).from_pretrained(tmp_path / name)
    assert isinstance(loaded, MaInfoGailPolicy) and loaded.config.lambda_info == 0.3
    obs, z, actions = coded_samples(5)
    torch.testing.assert_close(loaded.code_reward(obs, z, actions), policy.code_reward(obs, z, actions))
    loss, info = loaded.forward(window_batch())
    assert set(info) == {"loss", "bc_loss"}  # offline: the warm start's cloning with random codes only


@pytest.mark.parametrize("name", LATENT)
@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"latent_dim": 0}, "latent_dim"),
        ({"lambda_z": 0.1}, "has no ψ"),
        ({"lambda_a": 0.1}, "has no ψ"),
        ({"bc_code": "psi"}, "has no ψ"),
        ({"posterior_min_std": 0.0}, "posterior_min_std"),
        ({"lambda_posterior": 0.0}, "lambda_posterior"),
        ({"lambda_info": -1.0}, "lambda_info"),
    ],
)
def test_bad_fields_are_refused_naming_the_fix(name, fields, message):
    with pytest.raises(ValueError, match=message):
        LATENT[name](device="cpu", **fields)
