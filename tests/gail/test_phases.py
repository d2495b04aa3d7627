"""The trainer's building blocks: prior, streams, reward scaling, advantages, discriminator, expert data."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.constants import ACTION, OBS_STATE

from cogail_lerobot.data.expert import ExpertData, load_expert_data
from cogail_lerobot.data.writer import load_split
from cogail_lerobot.envs.fetch_quest.layout import MAX_STEPS, STATE_DIM
from cogail_lerobot.envs.fetch_quest.simulator import FetchQuestSim
from cogail_lerobot.gail.discriminator import Discriminator, discriminator_loss
from cogail_lerobot.gail.normalizer import ReturnScaler, RunningMeanStd
from cogail_lerobot.gail.rollout import EpisodeStreams, ExpertCodePrior, Rollout, StratifiedPrior
from cogail_lerobot.gail.trainer import co_gail_losses, compute_advantages
from cogail_lerobot.policies.cogail.configuration_cogail import CogailConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy, ConcatMLP


def test_prior_visits_every_grid_pivot_once_per_cycle_with_bounded_jitter():
    prior = StratifiedPrior(2, np.random.default_rng(0))
    codes = np.concatenate([prior.sample(7), prior.sample(18)])  # 25 codes over two calls
    cells = np.rint(codes / 0.4).astype(int)  # pivots are the multiples of 0.4 in [-0.8, 0.8]
    assert sorted(map(tuple, cells.tolist())) == [(i, j) for i in range(-2, 3) for j in range(-2, 3)]
    assert np.abs(codes - prior.pivots).max() <= 0.2
    assert np.abs(prior.sample(1) - prior.pivots[0]).max() <= 0.2  # the 26th starts the cycle again


def test_running_mean_std_merging_batches_equals_the_whole_stream():
    values = np.random.default_rng(1).normal(3.0, 2.0, size=1000)
    stats = RunningMeanStd(epsilon=0.0)
    stats.count = 0.0
    for chunk in np.array_split(values, 7):
        stats.update(chunk)
    assert stats.mean == pytest.approx(values.mean())
    assert stats.var == pytest.approx(values.var())


def test_reward_scaler_divides_by_std_of_discounted_returns_that_restart_after_done():
    rewards = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    dones = np.array([[False, True], [False, False], [False, False]])
    scaler = ReturnScaler(num_envs=2, gamma=0.5)
    scaled = scaler(rewards, dones)
    # Stream 0: 1, 1.5, 1.75; stream 1 ends at t=0: 2, then 2, 3.
    seen = np.array([1.0, 2.0, 1.5, 2.0, 1.75, 3.0])
    expected = RunningMeanStd()
    expected.update(seen)
    np.testing.assert_allclose(scaled, rewards / np.sqrt(expected.var + 1e-8), rtol=1e-6)
    np.testing.assert_allclose(scaler.returns, [1.75, 3.0])


def _rollout(rewards, values, success, truncated, bootstrap, last_value) -> Rollout:
    t, n = np.shape(rewards)
    rollout = Rollout.empty(t, n, obs_dim=1, latent_dim=0, action_dim=1)
    rollout.rewards = torch.tensor(rewards, dtype=torch.float32)
    rollout.values = torch.tensor(values, dtype=torch.float32)
    rollout.success = torch.tensor(success)
    rollout.truncated = torch.tensor(truncated)
    rollout.bootstrap = torch.tensor(bootstrap, dtype=torch.float32)
    rollout.last_value = torch.tensor(last_value, dtype=torch.float32)
    return rollout


def test_advantages_bootstrap_truncations_end_successes_and_never_cross_episodes():
    gamma, lam = 0.9, 0.8
    rollout = _rollout(
        rewards=[[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]],
        values=[[0.5, 0.5, 0.5], [0.3, 0.3, 0.3]],
        success=[[True, False, False], [False, False, False]],
        truncated=[[False, True, False], [False, False, False]],
        bootstrap=[[0.0, 4.0, 0.0], [0.0, 0.0, 0.0]],
        last_value=[7.0, 7.0, 7.0],
    )
    adv, returns = compute_advantages(rollout, gamma, lam)
    tail = 2.0 + gamma * 7.0 - 0.3  # every stream's second step bootstraps from last_value
    expected = torch.tensor(
        [
            [1.0 - 0.5, 1.0 + gamma * 4.0 - 0.5, 1.0 + gamma * 0.3 - 0.5 + gamma * lam * tail],
            [tail, tail, tail],
        ]
    )
    torch.testing.assert_close(adv, expected)
    torch.testing.assert_close(returns, expected + rollout.values)


def test_streams_report_the_capped_state_and_draw_a_new_code_only_for_finished_episodes():
    streams = EpisodeStreams(FetchQuestSim(3), history=4, latent_dim=2, rng=np.random.default_rng(0))
    streams.sim.steps[1] = MAX_STEPS - 1  # stream 1 hits the cap on the next step
    before_obs, before_z = streams.obs.copy(), streams.z.copy()
    step = streams.step(np.full((3, 4), 0.3, dtype=np.float32))
    assert step.truncated.tolist() == [False, True, False]
    assert step.final_obs.shape == (1, 4 * STATE_DIM)
    np.testing.assert_array_equal(step.final_obs[0, :-STATE_DIM], before_obs[1, STATE_DIM:])
    assert not np.array_equal(step.final_obs[0, -STATE_DIM:], streams.obs[1, -STATE_DIM:])  # it was reset
    assert not streams.obs[1, :-STATE_DIM].any()  # the new episode's history is zero-padded
    np.testing.assert_array_equal(streams.z[[0, 2]], before_z[[0, 2]])
    assert not np.array_equal(streams.z[1], before_z[1])


def test_streams_restored_from_a_state_dict_continue_identically():
    actions = np.random.default_rng(3).uniform(-1, 1, size=(40, 5, 4)).astype(np.float32)
    first = EpisodeStreams(FetchQuestSim(5), 10, 2, np.random.default_rng(0))
    for a in actions[:20]:
        first.step(a)
    second = EpisodeStreams(FetchQuestSim(5), 10, 2, np.random.default_rng(0))
    second.load_state_dict(first.state_dict())
    second.prior.rng = np.random.default_rng(9)
    first.prior.rng = np.random.default_rng(9)
    for a in actions[20:]:
        first.step(a)
        second.step(a)
    np.testing.assert_array_equal(first.obs, second.obs)
    np.testing.assert_array_equal(first.z, second.z)


def test_discriminator_loss_is_bce_plus_gradient_penalty_on_interpolates():
    torch.manual_seed(0)
    disc = Discriminator(obs_dim=6, action_dim=2, hidden=8)
    e_obs, e_act, p_obs, p_act = torch.randn(5, 6), torch.randn(5, 2), torch.randn(5, 6), torch.randn(5, 2)
    alpha = torch.rand(5, 1, generator=torch.Generator().manual_seed(4))
    loss, info = discriminator_loss(disc, e_obs, e_act, p_obs, p_act, 10.0, alpha)
    mixed = (
        alpha * torch.cat([e_obs, e_act], 1) + (1 - alpha) * torch.cat([p_obs, p_act], 1)
    ).requires_grad_()
    (grad,) = torch.autograd.grad(disc.net(mixed).sum(), mixed, create_graph=True)
    penalty = 10.0 * ((grad.norm(dim=1) - 1) ** 2).mean()
    bce = (
        -torch.nn.functional.logsigmoid(disc(e_obs, e_act)).mean()
        - torch.nn.functional.logsigmoid(-disc(p_obs, p_act)).mean()
    )
    torch.testing.assert_close(info["grad_penalty"], penalty.detach())
    torch.testing.assert_close(loss, bce + penalty)
    # The written-out input gradient trains the discriminator exactly as autograd's double backward would.
    expected = torch.autograd.grad(bce + penalty, list(disc.parameters()))
    torch.testing.assert_close(torch.autograd.grad(loss, list(disc.parameters())), expected)


def test_discriminator_input_gradient_matches_autograd():
    torch.manual_seed(1)
    disc = Discriminator(obs_dim=6, action_dim=2, hidden=8)
    inputs = torch.randn(7, 8, requires_grad=True)
    logits, grad = disc.logits_and_input_gradient(inputs)
    (expected,) = torch.autograd.grad(disc.net(inputs).sum(), inputs)
    torch.testing.assert_close(logits, disc(inputs[:, :6], inputs[:, 6:]))
    torch.testing.assert_close(grad, expected)


def _policy(history: int) -> CogailPolicy:
    config = CogailConfig(device="cpu", push_to_hub=False, history=history)
    config.input_features = {OBS_STATE: PolicyFeature(FeatureType.STATE, (STATE_DIM,))}
    config.output_features = {ACTION: PolicyFeature(FeatureType.ACTION, (4,))}
    return CogailPolicy(config)


def test_expert_histories_equal_lerobot_windows_read_by_the_policy(make_tiny_dataset):
    root = make_tiny_dataset(num_train=3, num_heldout=1, steps=12)
    history = 4
    policy = _policy(history)
    train = load_split(root)["train"]
    expert = load_expert_data(
        LeRobotDataset("cogail/tiny", root=root, video_backend="pyav"), train, history, with_labels=True
    )
    deltas = {OBS_STATE: [i / 10 for i in range(1 - history, 1)]}
    windows = LeRobotDataset(
        "cogail/tiny", root=root, episodes=train, delta_timestamps=deltas, video_backend="pyav"
    )
    batch = next(iter(torch.utils.data.DataLoader(windows, batch_size=len(windows), shuffle=False)))
    torch.testing.assert_close(expert.obs, policy.history_from_batch(batch))
    torch.testing.assert_close(expert.actions, batch[ACTION])
    torch.testing.assert_close(expert.labels, batch["strategy_label"].reshape(-1))
    assert expert.obs[0, :-STATE_DIM].abs().sum() == 0  # first frame: only itself, zero-padded before


def test_expert_minibatches_are_the_rows_the_indexing_operator_picks_for_any_index():
    gen = torch.Generator().manual_seed(0)
    expert = ExpertData(
        torch.rand(50, 6, generator=gen), torch.rand(50, 4, generator=gen), torch.arange(50) % 4
    )
    for index in (torch.randint(50, (7,), generator=gen), torch.randint(50, (3, 5), generator=gen), 4):
        batch = expert[index]
        for name in ("obs", "actions", "labels"):
            assert torch.equal(getattr(batch, name), getattr(expert, name)[index]), name


def test_expert_code_prior_draws_psis_codes_of_expert_samples():
    psi = ConcatMLP(6, (8,), 2, torch.nn.ReLU, out_activation=torch.nn.Tanh)
    obs, human = torch.rand(50, 4), torch.rand(50, 2)
    prior = ExpertCodePrior(psi, obs, human, np.random.default_rng(0))
    codes = prior.sample(7)
    rows = np.random.default_rng(0).integers(50, size=7)
    with torch.no_grad():
        expected = psi(obs[rows], human[rows]).numpy()
    np.testing.assert_allclose(codes, expected, rtol=1e-6)
    with torch.no_grad():
        psi.net[-2].bias += 1.0  # ψ moves on during training, and so do the codes it gives new episodes
    assert not np.allclose(ExpertCodePrior(psi, obs, human, np.random.default_rng(0)).sample(7), codes)


def test_streams_with_the_expert_prior_start_and_restart_episodes_on_its_codes():
    class Fixed:
        next_pivot = 0

        def sample(self, n):
            return np.full((n, 2), 0.25, dtype=np.float32)

    streams = EpisodeStreams(FetchQuestSim(3), 4, 2, np.random.default_rng(0), prior=Fixed())
    assert (streams.z == 0.25).all()
    streams.z[...] = 0.0
    streams.redraw_codes()
    assert (streams.z == 0.25).all()


def _alpha1(**fields) -> CogailPolicy:
    from cogail_lerobot.policies.cogail_alpha1.configuration_cogail_alpha1 import CogailAlpha1Config
    from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy

    config = CogailAlpha1Config(device="cpu", z_seed=0, **fields)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    torch.manual_seed(0)
    return CogailAlpha1Policy(config)


def test_the_gail_cloning_term_clones_the_joint_action_for_psis_codes():
    policy = _alpha1(bc_code="psi", lambda_bc=0.5)
    gen = torch.Generator().manual_seed(0)
    expert = ExpertData(
        torch.rand(16, 100, generator=gen), torch.rand(16, 4, generator=gen) - 0.5, torch.arange(16) % 4
    )
    mb = {"obs": torch.rand(8, 100, generator=gen), "z": torch.rand(8, 2, generator=gen)}
    terms = co_gail_losses(policy, mb, policy.model.actor(mb["obs"], mb["z"]), expert)
    weight, value = terms["bc_loss"]
    codes = policy.model.psi(expert.obs, expert.actions[:, :2])
    assert weight == 0.5
    torch.testing.assert_close(value, F.mse_loss(policy.model.actor(expert.obs, codes), expert.actions))
    assert "bc_loss" not in co_gail_losses(
        _alpha1(bc_code="psi"), mb, policy.model.actor(mb["obs"], mb["z"]), expert
    )


def test_the_gail_cloning_term_needs_psi_codes():
    with pytest.raises(ValueError, match="bc_code='psi'"):
        CogailConfig(device="cpu", lambda_bc=1.0)
