"""The Co-GAIL policy type: networks, history handling, z modes, offline losses and input checks."""

from __future__ import annotations

import logging
import math

import pytest
import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.policies.factory import make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import nn

from cogail_lerobot.data.schema import ROLE_LABEL, STRATEGY_LABEL
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.policies import OBS_HUMAN_ACTION, CogailConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy

PAD = OBS_STATE + "_is_pad"


def make_config(cls=CogailConfig, state_dim: int = 10, action_dim: int = 4, **fields) -> CogailConfig:
    config = cls(device="cpu", **fields)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(state_dim,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(action_dim,))}
    return config


def window_batch(batch_size: int = 8, history: int = 10, seed: int = 0) -> dict[str, torch.Tensor]:
    """A dataset-like batch: (B, K, S) windows, the first sample padded over its 4 oldest frames."""
    gen = torch.Generator().manual_seed(seed)
    pad = torch.zeros(batch_size, history, dtype=torch.bool)
    pad[0, :4] = True
    return {
        OBS_STATE: torch.rand(batch_size, history, 10, generator=gen),
        PAD: pad,
        ACTION: torch.rand(batch_size, 4, generator=gen) * 1.8 - 0.9,
        STRATEGY_LABEL: torch.randint(0, 4, (batch_size,), generator=gen),
        ROLE_LABEL: torch.randint(0, 2, (batch_size,), generator=gen),
    }


@pytest.fixture
def policy() -> CogailPolicy:
    torch.manual_seed(0)
    return CogailPolicy(make_config(z_seed=7))


def test_config_defaults_are_the_original_2d_task():
    config = CogailConfig(device="cpu")
    assert config.observation_delta_indices == list(range(-9, 1))
    assert config.action_delta_indices is None
    assert (config.history, config.latent_dim, config.lambda_a, config.lambda_z) == (10, 2, 0.1, 0.1)
    assert config.normalization_mapping == {
        "STATE": NormalizationMode.IDENTITY,
        "ACTION": NormalizationMode.IDENTITY,
    }
    optimizer = config.get_optimizer_preset()
    assert (optimizer.type, optimizer.lr, optimizer.eps) == ("adam", 3e-4, 1e-5)


def test_a_normalising_config_is_refused_where_raw_states_are_fed():
    CogailConfig(device="cpu").check_raw_units("cogail")  # the presets' IDENTITY mapping passes
    mapping = {"STATE": NormalizationMode.MEAN_STD, "ACTION": NormalizationMode.IDENTITY}
    with pytest.raises(ValueError, match="normalises STATE with .*IDENTITY"):
        CogailConfig(device="cpu", normalization_mapping=mapping).check_raw_units("cogail")


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"history": 0}, "history"),
        ({"z_mode": "posterior"}, "z_mode"),
        ({"actor_hidden": ()}, "actor_hidden"),
        ({"unstick_noise": -1.0}, "unstick_noise"),
        ({"unstick_noise": 5.0, "history": 1}, "unstick_noise"),
        ({"unstick_lookback": 0}, "unstick_lookback"),
        ({"unstick_lookback": 10}, "unstick_lookback"),
        ({"action_gain": 0.0}, "action_gain"),
        ({"action_gain": float("nan")}, "action_gain"),
    ],
)
def test_config_rejects_bad_values(fields, message):
    with pytest.raises(ValueError, match=message):
        CogailConfig(device="cpu", **fields)


def test_policy_rejects_an_odd_joint_action():
    with pytest.raises(ValueError, match="even size"):
        CogailPolicy(make_config(action_dim=5))


def test_networks_have_the_contract_shapes(policy):
    obs, z = torch.rand(5, 100), torch.rand(5, 2) * 2 - 1
    assert policy.model.actor(obs, z).shape == (5, 4)
    assert policy.model.critic(obs, z).shape == (5, 1)
    assert torch.equal(policy.model.log_std.detach(), torch.zeros(4))
    codes = policy.model.psi(obs * 100, torch.rand(5, 2) * 100)
    assert codes.shape == (5, 2) and codes.abs().max() <= 1
    psi_layers = [type(m) for m in policy.model.psi.net]
    assert psi_layers == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU, nn.Linear, nn.Tanh]
    assert policy.model.psi.net[0].in_features == 100 + 2
    assert [type(m) for m in policy.model.actor.net] == [nn.Linear, nn.Tanh, nn.Linear, nn.Tanh, nn.Linear]
    assert policy.model.actor.net[0].in_features == 100 + 2


def test_hidden_layers_start_orthogonal(policy):
    weight = policy.model.actor.net[2].weight.detach()
    torch.testing.assert_close(weight @ weight.T, 2 * torch.eye(64), atol=1e-4, rtol=0)
    assert not policy.model.actor.net[0].bias.any()


def test_distribution_is_the_gaussian_around_the_actor_mean(policy):
    obs, z = torch.rand(3, 100), torch.zeros(3, 2)
    with torch.no_grad():
        policy.model.log_std.fill_(-1.0)
    dist = policy.distribution(obs, z)
    torch.testing.assert_close(dist.mean, policy.model.actor(obs, z))
    torch.testing.assert_close(dist.stddev, torch.full((3, 4), torch.e**-1))
    # One standard deviation off in every dim: -1/2 - log(sigma) - log(2 pi)/2 each, with log(sigma) = -1.
    log_prob = dist.log_prob(dist.mean + dist.stddev).sum(-1)
    torch.testing.assert_close(log_prob, torch.full((3,), 4 * (0.5 - 0.5 * math.log(2 * math.pi))))


def test_history_zeroes_padded_frames_and_flattens_oldest_first(policy):
    batch = window_batch()
    obs = policy.history_from_batch(batch)
    assert obs.shape == (8, 100)
    assert not obs[0, :40].any()
    torch.testing.assert_close(obs[0, 40:], batch[OBS_STATE][0, 4:].reshape(-1))
    torch.testing.assert_close(obs[1:], batch[OBS_STATE][1:].reshape(7, -1))


def test_online_history_matches_the_dataset_windows(make_tiny_dataset):
    root = make_tiny_dataset(num_train=2, num_heldout=0, steps=12)
    config = make_config(z_seed=3)
    dataset = open_dataset(root, delta_timestamps=resolve_delta_timestamps(config, open_dataset(root).meta))
    policy = CogailPolicy(config)
    # Episode 1 starts after episode 0: its first windows must pad rather than reach into episode 0.
    start = int(dataset.meta.episodes["dataset_from_index"][1])
    end = int(dataset.meta.episodes["dataset_to_index"][1])
    frames = [dataset[i] for i in range(start, end)]
    assert end - start > config.history
    single = [{OBS_STATE: f[OBS_STATE][-1:]} for f in frames]
    windows = [{OBS_STATE: f[OBS_STATE][None], PAD: f[PAD][None]} for f in frames]

    def histories(inputs):
        policy.reset()
        return [policy.history_from_batch(batch) for batch in inputs]

    def actions(inputs):
        policy.reset()
        policy.set_z_seed(3)
        return torch.cat([policy.select_action(batch) for batch in inputs])

    online = histories(single)
    for t, (a, b) in enumerate(zip(online, histories(windows), strict=True)):
        assert torch.equal(a, b), f"frame {t} of the episode"
    assert not online[0][0, :90].any() and online[0][0, 90:].any()
    assert torch.equal(actions(single), actions(windows))


def test_online_history_keeps_its_frames_when_the_caller_reuses_its_buffer(policy):
    frames = torch.rand(5, 3, 10, generator=torch.Generator().manual_seed(0))
    policy.reset()
    fresh = [policy.history_from_batch({OBS_STATE: frame.clone()}) for frame in frames]
    policy.reset()
    buffer = torch.empty(3, 10)
    reused = []
    for frame in frames:  # one observation buffer, overwritten in place at every step
        buffer.copy_(frame)
        reused.append(policy.history_from_batch({OBS_STATE: buffer}))
    for a, b in zip(fresh, reused, strict=True):
        assert torch.equal(a, b)


def test_prior_z_is_drawn_once_per_episode_from_the_seeded_generator(policy):
    frames = torch.rand(6, 3, 10)
    expected_z = torch.rand(3, 2, generator=torch.Generator().manual_seed(7)) * 2 - 1
    actions = [policy.select_action({OBS_STATE: frame}) for frame in frames]
    policy.reset()
    check = [policy.history_from_batch({OBS_STATE: frame}) for frame in frames]
    for action, obs in zip(actions, check, strict=True):
        torch.testing.assert_close(action, policy.model.actor(obs, expected_z))
    assert actions[0].shape == (3, 4)

    policy.reset()
    after_reset = policy.select_action({OBS_STATE: frames[0]})
    assert not torch.allclose(after_reset, actions[0])


def test_prior_mode_is_reproducible_from_the_seed():
    torch.manual_seed(0)
    first = CogailPolicy(make_config(z_seed=11))
    second = CogailPolicy(make_config(z_seed=11))
    second.load_state_dict(first.state_dict())
    other = CogailPolicy(make_config(z_seed=12))
    other.load_state_dict(first.state_dict())
    frame = {OBS_STATE: torch.rand(4, 10)}
    assert torch.equal(first.select_action(frame), second.select_action(frame))
    assert not torch.equal(first.select_action(frame), other.select_action(frame))


def test_infer_mode_returns_the_robot_half_for_psis_code(policy):
    policy.config.z_mode = "infer"
    state, human = torch.rand(3, 10), torch.rand(3, 2) - 0.5
    robot = policy.select_action({OBS_STATE: state, OBS_HUMAN_ACTION: human})
    policy.reset()
    obs = policy.history_from_batch({OBS_STATE: state})
    expected = policy.model.actor(obs, policy.model.psi(obs, human))[:, 2:]
    assert robot.shape == (3, 2)
    torch.testing.assert_close(robot, expected)


def test_unstick_noise_moves_only_the_rows_whose_game_froze_and_only_the_robot_half(policy):
    policy.config.z_mode, policy.config.unstick_noise = "infer", 5.0
    human = torch.zeros(3, 2)
    first, second = torch.rand(3, 10), torch.rand(3, 10)
    second[0] = first[0]  # row 0: nothing moved on the last step
    policy.select_action({OBS_STATE: first, OBS_HUMAN_ACTION: human})
    robot = policy.select_action({OBS_STATE: second, OBS_HUMAN_ACTION: human})
    policy.reset()
    policy.history_from_batch({OBS_STATE: first})
    obs = policy.history_from_batch({OBS_STATE: second})
    mean = policy.model.actor(obs, policy.model.psi(obs, human))[:, 2:]
    torch.testing.assert_close(robot[1:], mean[1:])
    assert (robot[0] - mean[0]).abs().min() > 0
    assert robot.shape == (3, 2)


def test_unstick_noise_is_reproducible_from_the_seed_and_off_by_default(policy):
    assert CogailConfig(device="cpu").unstick_noise == 0.0
    frozen = torch.rand(2, 10)

    def frozen_actions(scale: float) -> torch.Tensor:
        policy.reset()
        policy.set_z_seed(3)
        policy.config.unstick_noise = scale
        policy.select_action({OBS_STATE: frozen})
        return policy.select_action({OBS_STATE: frozen})

    noisy = frozen_actions(5.0)
    torch.testing.assert_close(noisy, frozen_actions(5.0))
    mean = frozen_actions(0.0)
    assert not torch.allclose(noisy, mean)


def test_unstick_lookback_also_leaves_a_loop_the_frame_before_would_not_see(policy):
    here, there = torch.rand(1, 10), torch.rand(1, 10)
    human = torch.zeros(1, 2)

    def last_action(lookback: int, scale: float) -> torch.Tensor:
        policy.reset()
        policy.set_z_seed(3)
        policy.config.z_mode, policy.config.unstick_noise = "infer", scale
        policy.config.unstick_lookback = lookback
        for state in (here, there, here):  # a loop of two states: never the same frame twice in a row
            action = policy.select_action({OBS_STATE: state, OBS_HUMAN_ACTION: human})
        return action

    mean = last_action(1, 0.0)
    torch.testing.assert_close(last_action(1, 5.0), mean)
    assert (last_action(2, 5.0) - mean).abs().min() > 0


def test_action_gain_scales_the_robots_moves_only_and_not_its_gripper(policy):
    assert CogailConfig(device="cpu").action_gain == 1.0
    state, human = torch.rand(3, 10), torch.rand(3, 2) - 0.5
    batch = {OBS_STATE: state, OBS_HUMAN_ACTION: human}

    def played(z_mode: str, gain: float, gripper_dims: tuple[int, ...] = ()) -> torch.Tensor:
        policy.reset()
        policy.fix_codes(torch.zeros(3, 2))
        policy.config.z_mode, policy.config.action_gain = z_mode, gain
        policy.config.gripper_dims = gripper_dims
        return policy.select_action(batch)

    torch.testing.assert_close(played("infer", 1.5), 1.5 * played("infer", 1.0))
    joint, fitted = played("prior", 1.5), played("prior", 1.0)
    torch.testing.assert_close(joint[:, :2], fitted[:, :2])  # self-play's human half is the policy's model
    torch.testing.assert_close(joint[:, 2:], 1.5 * fitted[:, 2:])
    gripped, fitted = played("infer", 1.5, (3,)), played("infer", 1.0, (3,))
    torch.testing.assert_close(gripped, fitted * torch.tensor([1.5, 1.0]))


def test_infer_mode_without_the_human_action_names_the_key(policy):
    policy.config.z_mode = "infer"
    with pytest.raises(ValueError, match=r"observation\.human_action.*\(B, 2\)"):
        policy.select_action({OBS_STATE: torch.rand(2, 10)})


def test_offline_losses_are_bc_plus_weighted_la(policy):
    batch = window_batch()
    obs, actions = policy.history_from_batch(batch), batch[ACTION]
    loss, info = policy.offline_losses(obs, actions, generator=torch.Generator().manual_seed(5))

    z = torch.rand(8, 2, generator=torch.Generator().manual_seed(5)) * 2 - 1
    bc = F.mse_loss(policy.model.actor(obs, z), actions)
    human = actions[:, :2]
    la = (human - policy.model.actor(obs, policy.model.psi(obs, human))[:, :2]).norm(dim=1).mean()
    torch.testing.assert_close(loss, bc + 0.1 * la)
    assert info["bc_loss"] == pytest.approx(bc.item()) and info["la_loss"] == pytest.approx(la.item())
    assert info["loss"] == pytest.approx(loss.item())


def test_la_is_what_trains_psi(policy):
    batch = window_batch()
    obs = policy.history_from_batch(batch)
    policy.offline_losses(obs, batch[ACTION])[0].backward()
    assert policy.model.psi.net[0].weight.grad.abs().sum() > 0

    policy.zero_grad(set_to_none=True)
    policy.config.lambda_a = 0.0
    loss, info = policy.offline_losses(obs, batch[ACTION])
    loss.backward()
    assert policy.model.psi.net[0].weight.grad is None
    assert "la_loss" not in info


def test_labels_change_neither_actions_nor_the_cogail_loss(policy):
    batch = window_batch()
    permuted = dict(
        batch, **{STRATEGY_LABEL: batch[STRATEGY_LABEL].flip(0) + 1, ROLE_LABEL: 1 - batch[ROLE_LABEL]}
    )
    torch.manual_seed(1)
    loss, _ = policy.forward(batch)
    torch.manual_seed(1)
    loss_permuted, _ = policy.forward(permuted)
    assert torch.equal(loss, loss_permuted)
    for mode in ("prior", "infer"):
        policy.config.z_mode = mode
        actions = []
        for inputs in (batch, permuted):
            policy.reset()
            policy.set_z_seed(7)
            actions.append(policy.select_action({**inputs, OBS_HUMAN_ACTION: inputs[ACTION][:, :2]}))
        assert torch.equal(*actions), mode


def test_forward_logs_once_that_it_trains_the_offline_part(policy, caplog):
    with caplog.at_level(logging.WARNING):
        policy.forward(window_batch())
        policy.forward(window_batch(seed=1))
    messages = [r.getMessage() for r in caplog.records if "offline part" in r.getMessage()]
    assert len(messages) == 1 and "cogail train" in messages[0] and "la_loss" in messages[0]


def test_wrong_state_size_names_both_shapes(policy):
    batch = window_batch()
    batch[OBS_STATE] = torch.rand(8, 10, 12)
    with pytest.raises(ValueError, match=r"\(8, 10, 12\).*\(B, 10, 10\)"):
        policy.forward(batch)
    with pytest.raises(ValueError, match=r"\(2, 12\).*\(B, 10\)"):
        policy.select_action({OBS_STATE: torch.rand(2, 12)})


def test_wrong_action_size_names_both_shapes(policy):
    batch = window_batch()
    batch[ACTION] = torch.rand(8, 6)
    with pytest.raises(ValueError, match=r"\(8, 6\).*\(8, 4\)"):
        policy.forward(batch)


def test_forward_rejects_single_frames(policy):
    with pytest.raises(ValueError, match="observation_delta_indices"):
        policy.forward({OBS_STATE: torch.rand(8, 10), ACTION: torch.rand(8, 4)})


def test_nan_in_a_batch_says_where(policy):
    batch = window_batch()
    batch[OBS_STATE][3, 9, 2] = float("nan")
    with pytest.raises(ValueError, match=r"observation\.state.*index \(3, 9, 2\)"):
        policy.forward(batch)
    batch = window_batch()
    batch[ACTION][5, 1] = float("inf")
    with pytest.raises(ValueError, match=r"batch\['action'\].*index \(5, 1\)"):
        policy.forward(batch)


def test_changing_the_batch_size_mid_episode_asks_for_reset(policy):
    policy.select_action({OBS_STATE: torch.rand(3, 10)})
    with pytest.raises(ValueError, match="reset"):
        policy.select_action({OBS_STATE: torch.rand(2, 10)})
    policy.reset()
    assert policy.select_action({OBS_STATE: torch.rand(2, 10)}).shape == (2, 4)


def test_processors_keep_labels_batch_single_frames_and_return_actions_on_cpu(policy):
    preprocessor, postprocessor = make_pre_post_processors(policy.config)
    batch = window_batch()
    processed = preprocessor(batch)
    assert torch.equal(processed[STRATEGY_LABEL], batch[STRATEGY_LABEL])
    assert torch.equal(processed[ROLE_LABEL], batch[ROLE_LABEL])
    assert torch.equal(processed[OBS_STATE], batch[OBS_STATE])  # identity normalisation
    single = preprocessor({OBS_STATE: torch.rand(10)})
    assert single[OBS_STATE].shape == (1, 10)
    action = postprocessor(policy.select_action(single))
    assert action.shape == (1, 4) and action.device.type == "cpu"


def test_initial_std_follows_the_data_and_the_gripper_has_its_own():
    stats = {ACTION: {"std": torch.tensor([0.2, 0.01, 0.9, 0.0])}}
    config = make_config(std_from_data=0.5, gripper_dims=(2,), gripper_std=0.05)
    policy = CogailPolicy(config, dataset_stats=stats)
    torch.testing.assert_close(policy.model.log_std.exp(), torch.tensor([0.1, 0.005, 0.05, 1e-3]))
    # Without stats (a checkpoint being loaded) the constant applies until the saved weights replace it.
    assert CogailPolicy(make_config(std_from_data=0.5)).model.log_std.tolist() == [0.0] * 4
    # The default ignores the stats: the original's log_std_init for every dimension.
    assert CogailPolicy(make_config(), dataset_stats=stats).model.log_std.tolist() == [0.0] * 4


def test_gripper_mean_is_bounded_and_sampled_commands_rarely_flip():
    torch.manual_seed(0)
    policy = CogailPolicy(make_config(gripper_dims=(1, 3), gripper_std=0.1))
    with torch.no_grad():
        policy.model.actor.net[-2].bias.copy_(torch.tensor([0.0, 50.0, 0.0, -50.0]))  # a decided command
        obs, z = torch.rand(512, 100), torch.rand(512, 2) * 2 - 1
        mean = policy.model.actor(obs, z)
        samples = policy.distribution(obs, z).sample()
    assert mean[:, [1, 3]].abs().max() <= 1.0 and mean[:, [0, 2]].abs().max() > 1.0
    assert (samples[:, 1] > 0).all() and (samples[:, 3] < 0).all()


def test_exploration_fields_survive_a_checkpoint(tmp_path):
    stats = {ACTION: {"std": torch.tensor([0.2, 0.4, 0.6, 0.8])}}
    policy = CogailPolicy(make_config(std_from_data=0.5, gripper_dims=(3,)), dataset_stats=stats)
    policy.save_pretrained(tmp_path)
    loaded = CogailPolicy.from_pretrained(tmp_path)
    assert (loaded.config.std_from_data, loaded.config.gripper_dims) == (0.5, (3,))
    torch.testing.assert_close(loaded.model.log_std, policy.model.log_std)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"std_from_data": 0.0}, "std_from_data"),
        ({"gripper_std": -1.0}, "gripper_std"),
        ({"gripper_dims": (1, 1)}, "distinct"),
        ({"gripper_dims": (4,)}, r"lie beyond the 4-D action"),
    ],
)
def test_bad_exploration_fields_are_named(fields, message):
    with pytest.raises(ValueError, match=message):
        CogailPolicy(make_config(**fields))


def _data_stats() -> dict[str, dict[str, torch.Tensor]]:
    gen = torch.Generator().manual_seed(3)
    return {
        OBS_STATE: {"mean": torch.rand(10, generator=gen), "std": torch.tensor([0.5] * 9 + [1e-4])},
        ACTION: {"mean": torch.zeros(4), "std": torch.tensor([0.4, 0.01, 1.0, 0.2])},
    }


def test_state_standardisation_feeds_the_networks_data_scaled_inputs():
    torch.manual_seed(0)
    stats = _data_stats()
    policy = CogailPolicy(make_config(state_norm_from_data=True, history=2), dataset_stats=stats)
    raw = CogailPolicy(make_config(history=2))
    raw.model.load_state_dict(policy.model.state_dict(), strict=False)
    mean, std = stats[OBS_STATE]["mean"], stats[OBS_STATE]["std"].clamp_min(1e-2)
    obs, z, human = torch.rand(5, 20), torch.rand(5, 2) * 2 - 1, torch.rand(5, 2)
    scaled = (obs - mean.repeat(2)) / std.repeat(2)
    # The standardised networks equal the raw ones fed scaled states; z passes through unscaled, ψ's
    # human action is scaled by the action stats' human half.
    torch.testing.assert_close(policy.model.actor(obs, z), raw.model.actor(scaled, z))
    torch.testing.assert_close(policy.model.critic(obs, z), raw.model.critic(scaled, z))
    human_std = stats[ACTION]["std"][:2]
    torch.testing.assert_close(policy.model.psi(obs, human), raw.model.psi(scaled, human / human_std))


def test_cloning_error_weighs_each_action_dimension_by_its_data_std():
    stats = _data_stats()
    policy = CogailPolicy(make_config(bc_norm_from_data=True), dataset_stats=stats)
    mean, actions = torch.zeros(3, 4), torch.tensor([[0.0, 0.01, 0.0, 0.0]] * 3)
    # A miss of one std in the 0.01-std dimension: 1 / 4 of the per-dimension mean, not 0.01^2 / 4.
    assert policy.model.cloning_error(mean, actions).item() == pytest.approx(0.25)
    assert CogailPolicy(make_config()).model.cloning_error(mean, actions).item() == pytest.approx(0.01**2 / 4)


def test_data_stats_travel_in_the_checkpoint_and_missing_ones_are_refused(tmp_path):
    config = make_config(state_norm_from_data=True, bc_norm_from_data=True)
    policy = CogailPolicy(config, dataset_stats=_data_stats())
    policy.save_pretrained(tmp_path)
    loaded = CogailPolicy.from_pretrained(tmp_path)
    for name, value in policy.model.state_dict().items():
        torch.testing.assert_close(loaded.model.state_dict()[name], value)
    batch = window_batch()
    loaded.offline_losses(loaded.history_from_batch(batch), batch[ACTION])
    fresh = CogailPolicy(make_config(state_norm_from_data=True))
    with pytest.raises(ValueError, match="statistics"):
        fresh.select_action({OBS_STATE: torch.zeros(1, 10)})
    with pytest.raises(ValueError, match="statistics"):
        fresh.offline_losses(fresh.history_from_batch(batch), batch[ACTION])
