"""The trainer's handover-specific pieces without robosuite: presets, the least-squares discriminator,
failures in rollouts and advantages, and what a checkpoint keeps of episodes it cannot save."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pytest
import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.envs.fetch_quest.simulator import StepResult
from cogail_lerobot.envs.simulators import FETCH_QUEST, HANDOVER, dataset_env, replay_batch_size
from cogail_lerobot.evaluation.replay import spread_episodes
from cogail_lerobot.gail import commands
from cogail_lerobot.gail.discriminator import Discriminator, discriminator_loss
from cogail_lerobot.gail.normalizer import ReturnScaler
from cogail_lerobot.gail.parsing import parse_config
from cogail_lerobot.gail.presets import BUDGETS, HANDOVER_BUDGETS, expand_short_form
from cogail_lerobot.gail.rollout import EpisodeStreams, Rollout
from cogail_lerobot.gail.trainer import collect_rollout, compute_advantages, discriminator_reward
from cogail_lerobot.policies.cogail.configuration_cogail import CogailConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy

STATE_DIM, ACTION_DIM = 3, 2


def _parse(tmp_path, *args: str):
    return parse_config(expand_short_form([*args, f"output_dir={tmp_path / 'run'}"]))


def test_env_handover_sets_the_original_handover_run_over_any_policy_preset(tmp_path):
    for preset in ("cogail", "cogail_alpha1"):
        cfg = _parse(tmp_path, f"policy={preset}", "env=handover")
        assert cfg.env.type == "cogail_handover" and cfg.env.role is None  # both roles, drawn per episode
        assert cfg.policy.actor_hidden == cfg.policy.critic_hidden == (64, 128, 128, 64)
        assert cfg.policy.psi_hidden == 64
        run = (cfg.disc_loss, cfg.bc_epochs, cfg.total_env_steps, cfg.steps_per_update, cfg.steps)
        assert run == ("ls", 5, 1_800_000, 6000, 300)
        assert (cfg.dataset_recipe, cfg.dataset.repo_id) == ("handover", "cogail/handover")
    fetch = _parse(tmp_path, "policy=cogail", "env=fetch_quest")
    assert fetch.disc_loss == "bce" and fetch.policy.actor_hidden == (64, 64) and fetch.bc_epochs == 30


def test_handover_budgets_are_their_own_and_explicit_values_still_win(tmp_path):
    tiny = _parse(tmp_path, "policy=cogail", "env=handover", "budget=tiny")
    assert tiny.dataset_recipe == "handover_tiny" and tiny.dataset.repo_id == "cogail/handover_tiny"
    assert (tiny.num_envs, tiny.steps_per_env, tiny.steps) == (2, 40, 2)
    assert tiny.disc_loss == "ls" and tiny.bc_epochs == HANDOVER_BUDGETS["tiny"]["bc_epochs"]
    small = _parse(
        tmp_path, "policy=cogail", "env=handover", "budget=small", "dataset=handover_tiny", "seed=2"
    )
    assert small.dataset_recipe == "handover_tiny" and small.total_env_steps == 12_000 and small.seed == 2
    mine = _parse(tmp_path, "policy=cogail", "env=handover", "budget=tiny", "env.role=1", "disc_loss=bce")
    assert mine.env.role == 1 and mine.disc_loss == "bce"
    fetch = _parse(tmp_path, "policy=cogail", "env=fetch_quest", "budget=tiny")
    assert fetch.num_envs == BUDGETS["tiny"]["num_envs"] and fetch.dataset_recipe == "fetch_quest"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["policy=cogail", "env=handover", "disc_loss=wgan"], "`disc_loss` must be one of"),
        (["policy=cogail", "dataset=fetch_quest_tiny", "--env.type=pusht"], "simulates the env types"),
    ],
)
def test_bad_handover_settings_exit_2_with_the_reason(args, message, capsys):
    assert commands.main(args) == commands.EXIT_BAD_INPUT
    assert message in capsys.readouterr().err


def test_dataset_env_is_read_from_the_robot_type_the_recipes_write():
    assert dataset_env("cogail_handover_panda", "d") is HANDOVER
    assert dataset_env("cogail_fetch_quest", "d") is FETCH_QUEST
    with pytest.raises(ValueError, match="robot_type 'aloha'.*--env.type"):
        dataset_env("aloha", "d")


def test_handover_replays_in_even_batches_of_one_process_per_core():
    assert replay_batch_size(FETCH_QUEST, 66) == 66
    assert replay_batch_size(HANDOVER, 66, workers=2) == 2
    assert replay_batch_size(HANDOVER, 5, workers=4) == 3  # 3 + 2 rather than 4 + 1
    assert replay_batch_size(HANDOVER, 1, workers=4) == 1


@pytest.mark.parametrize("loss", ["bce", "ls"])
def test_written_out_input_gradient_matches_autograd_for_both_networks(loss):
    torch.manual_seed(1)
    disc = Discriminator(obs_dim=6, action_dim=2, hidden=8, loss=loss)
    inputs = torch.randn(7, 8, requires_grad=True)
    scores, grad = disc.logits_and_input_gradient(inputs)
    (expected,) = torch.autograd.grad(disc.net(inputs).sum(), inputs)
    torch.testing.assert_close(scores, disc(inputs[:, :6], inputs[:, 6:]))
    torch.testing.assert_close(grad, expected)


def test_least_squares_loss_pulls_expert_scores_to_one_and_policy_scores_to_minus_one():
    torch.manual_seed(0)
    disc = Discriminator(obs_dim=6, action_dim=2, hidden=8, loss="ls")
    e_obs, e_act, p_obs, p_act = torch.randn(5, 6), torch.randn(5, 2), torch.randn(5, 6), torch.randn(5, 2)
    loss, info = discriminator_loss(disc, e_obs, e_act, p_obs, p_act, 10.0, torch.rand(5, 1))
    expected = F.mse_loss(disc(e_obs, e_act), torch.ones(5)) + F.mse_loss(disc(p_obs, p_act), -torch.ones(5))
    torch.testing.assert_close(info["disc_loss"], expected.detach())
    torch.testing.assert_close(loss, expected + info["grad_penalty"])
    optimizer = torch.optim.Adam(disc.parameters(), lr=1e-2)
    for _ in range(200):
        loss, _ = discriminator_loss(disc, e_obs, e_act, p_obs, p_act, 0.0)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert info["disc_accuracy"] <= 1.0 and loss.item() < 0.05
    assert disc(e_obs, e_act).min() > 0.8 and disc(p_obs, p_act).max() < -0.8


@pytest.mark.parametrize("loss", ["bce", "ls"])
def test_reward_is_the_discriminators_raw_score_scaled_by_the_returnspread_episodes(loss):
    torch.manual_seed(0)
    disc = Discriminator(obs_dim=4, action_dim=2, hidden=8, loss=loss)
    rollout = Rollout.empty(6, 3, obs_dim=4, latent_dim=0, action_dim=2)
    rollout.obs.normal_(0.0, 3.0)
    rollout.actions.normal_(0.0, 3.0)
    scaler = ReturnScaler(3, gamma=0.9)
    rewards = discriminator_reward(disc, rollout, scaler)
    scores = disc(rollout.flat("obs"), rollout.flat("actions")).view(6, 3).detach()
    torch.testing.assert_close(rewards * np.sqrt(scaler.stats.var + 1e-8), scores, rtol=1e-5, atol=1e-6)
    if loss == "ls":  # the least-squares reward is the bounded output itself, not a logit of it
        assert scores.abs().max() < 1.0
        assert not torch.allclose(scores, torch.logit((scores + 1) / 2))


@dataclass
class _FailingStep(StepResult):
    failure: np.ndarray

    @property
    def done(self) -> np.ndarray:
        return self.success | self.truncated | self.failure


class _ScriptedSim:
    """Two episodes: stream 0 fails (a dropped hammer) on its 2nd step, stream 1 hits the cap on its 3rd."""

    num_envs, max_steps = 2, 3

    def __init__(self):
        self.t = 0

    def reset(self, mask=None) -> np.ndarray:
        return np.full((2, STATE_DIM), 0.1, np.float32)

    def step(self, actions: np.ndarray) -> _FailingStep:
        self.t += 1
        states = np.full((2, STATE_DIM), 0.1 * (self.t + 1), np.float32)
        final = states.copy()
        failure = np.array([self.t == 2, False])
        truncated = np.array([False, self.t == 3])
        final[truncated] = 9.0  # the capped state, which the next episode's first state replaces
        states[failure | truncated] = 0.1
        return _FailingStep(states, np.zeros(2, bool), truncated, final, failure)


def _policy() -> CogailPolicy:
    config = CogailConfig(device="cpu", push_to_hub=False, history=2, latent_dim=2)
    config.input_features = {OBS_STATE: PolicyFeature(FeatureType.STATE, (STATE_DIM,))}
    config.output_features = {ACTION: PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))}
    torch.manual_seed(0)
    return CogailPolicy(config)


def test_a_failure_ends_the_return_and_only_a_truncation_bootstraps():
    policy, gamma, lam = _policy(), 0.9, 0.8
    streams = EpisodeStreams(_ScriptedSim(), history=2, latent_dim=2, rng=np.random.default_rng(0))
    rollout = collect_rollout(policy, streams, steps=3, generator=torch.Generator().manual_seed(0))
    assert rollout.failure.tolist() == [[False, False], [True, False], [False, False]]
    assert rollout.truncated.tolist() == [[False, False], [False, False], [False, True]]
    assert rollout.done.sum() == 2 and not rollout.success.any()
    # The truncated episode's last history ends in the capped state; the failed one gets no value.
    capped = torch.cat([rollout.obs[2, 1, STATE_DIM:], torch.full((STATE_DIM,), 9.0)])
    with torch.no_grad():
        tail = policy.model.critic(capped[None], rollout.z[2, 1][None]).squeeze()
    torch.testing.assert_close(rollout.bootstrap[2, 1], tail)
    assert rollout.bootstrap[1, 0] == 0

    rollout.rewards = torch.tensor([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    adv, _ = compute_advantages(rollout, gamma, lam)
    v, r = rollout.values, rollout.rewards
    torch.testing.assert_close(adv[1, 0], r[1, 0] - v[1, 0])  # nothing follows a dropped hammer
    torch.testing.assert_close(adv[2, 1], r[2, 1] + gamma * tail - v[2, 1])
    torch.testing.assert_close(adv[0, 0], r[0, 0] + gamma * v[1, 0] - v[0, 0] + gamma * lam * adv[1, 0])


def test_streams_that_cannot_save_their_episodes_keep_the_prior_and_resume_fresh(caplog):
    streams = EpisodeStreams(_ScriptedSim(), history=2, latent_dim=2, rng=np.random.default_rng(0))
    assert not streams.resumes_exactly
    streams.prior.next_pivot = 7
    state = streams.state_dict()
    assert set(state) == {"next_pivot"}
    fresh = EpisodeStreams(_ScriptedSim(), history=2, latent_dim=2, rng=np.random.default_rng(1))
    before = fresh.obs.copy()
    with caplog.at_level(logging.INFO):
        fresh.load_state_dict(state)
    assert fresh.prior.next_pivot == 7
    np.testing.assert_array_equal(fresh.obs, before)
    assert "starts fresh episodes" in caplog.text


def test_a_partial_replay_evaluation_spreads_over_every_role_and_strategy():
    # The default recipe's held-out split: role by role, strategy by strategy ([9, 8, 8, 8] per role).
    labels = [(role, s) for role in (0, 1) for s, count in enumerate([9, 8, 8, 8]) for _ in range(count)]
    episodes = list(range(100, 100 + len(labels)))
    chosen = spread_episodes(episodes, 8)
    assert len(set(chosen)) == 8 and set(chosen) <= set(episodes)
    assert {labels[e - 100] for e in chosen} == {(role, s) for role in (0, 1) for s in range(4)}
    assert spread_episodes(episodes, 0) == episodes and spread_episodes(episodes[:3], 5) == episodes[:3]
