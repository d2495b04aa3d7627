"""alpha-1: Co-GAIL plus a strategy classifier on ψ's codes, trained from the demonstrations' labels."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_policy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import nn

from cogail_lerobot.data.schema import ROLE_LABEL, STRATEGY_LABEL
from cogail_lerobot.data.writer import open_dataset
from cogail_lerobot.policies import OBS_HUMAN_ACTION, CogailAlpha1Config, CogailConfig
from cogail_lerobot.policies.cogail.modeling_cogail import CogailPolicy
from cogail_lerobot.policies.cogail_alpha1.modeling_cogail_alpha1 import CogailAlpha1Policy, strategy_anchors

PAD = OBS_STATE + "_is_pad"


def make_policy_here(**fields) -> CogailAlpha1Policy:
    config = CogailAlpha1Config(device="cpu", z_seed=0, **fields)
    config.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    config.output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(4,))}
    torch.manual_seed(0)
    return CogailAlpha1Policy(config)


def window_batch(batch_size: int = 16, seed: int = 0) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    return {
        OBS_STATE: torch.rand(batch_size, 10, 10, generator=gen),
        PAD: torch.zeros(batch_size, 10, dtype=torch.bool),
        ACTION: torch.rand(batch_size, 4, generator=gen) * 1.8 - 0.9,
        STRATEGY_LABEL: torch.arange(batch_size) % 4,
        ROLE_LABEL: torch.arange(batch_size) % 2,
    }


def seeded_forward(policy: CogailAlpha1Policy, batch: dict) -> tuple[torch.Tensor, dict]:
    torch.manual_seed(3)  # the same behaviour-cloning z for every call
    return policy.forward(batch)


def test_alpha1_extends_cogail():
    assert issubclass(CogailAlpha1Config, CogailConfig) and issubclass(CogailAlpha1Policy, CogailPolicy)
    config = CogailAlpha1Config(device="cpu")
    assert config.type == "cogail_alpha1"
    assert (config.n_strategies, config.classifier_hidden, config.lambda_classifier) == (4, 8, 1.0)
    assert config.observation_delta_indices == CogailConfig(device="cpu").observation_delta_indices


def test_classifier_is_a_three_layer_mlp_from_code_to_strategy_logits():
    policy = make_policy_here()
    layers = list(policy.model.classifier.net)
    assert [type(m) for m in layers] == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU, nn.Linear]
    assert [(m.in_features, m.out_features) for m in layers[::2]] == [(2, 8), (8, 8), (8, 4)]
    assert policy.model.classifier(torch.rand(5, 2)).shape == (5, 4)


def test_loss_adds_weighted_cross_entropy_of_psis_codes():
    policy = make_policy_here(lambda_classifier=0.3)
    batch = window_batch()
    obs, actions, labels = policy.history_from_batch(batch), batch[ACTION], batch[STRATEGY_LABEL]
    loss, info = policy.offline_losses(obs, actions, labels)
    codes = policy.model.psi(obs, actions[:, :2])
    ce = F.cross_entropy(policy.model.classifier(codes), labels)
    assert info["classifier_loss"] == pytest.approx(ce.item())
    expected = info["bc_loss"] + 0.1 * info["la_loss"] + 0.3 * ce.item()
    assert loss.item() == pytest.approx(expected, rel=1e-5)


def test_permuting_labels_changes_the_loss_but_no_action():
    policy = make_policy_here()
    batch = window_batch()
    permuted = dict(
        batch, **{STRATEGY_LABEL: batch[STRATEGY_LABEL].roll(1), ROLE_LABEL: batch[ROLE_LABEL].roll(1)}
    )
    loss, info = seeded_forward(policy, batch)
    loss_permuted, info_permuted = seeded_forward(policy, permuted)
    assert info["bc_loss"] == info_permuted["bc_loss"] and info["la_loss"] == info_permuted["la_loss"]
    assert abs(loss.item() - loss_permuted.item()) > 1e-4

    obs = policy.history_from_batch(batch)
    z = torch.rand(16, 2) * 2 - 1
    assert torch.equal(policy.model.actor(obs, z), policy.model.actor(policy.history_from_batch(permuted), z))
    for mode in ("prior", "infer"):
        policy.config.z_mode = mode
        actions = []
        for inputs in (batch, permuted):
            policy.reset()
            policy.set_z_seed(5)
            actions.append(policy.select_action({**inputs, OBS_HUMAN_ACTION: inputs[ACTION][:, :2]}))
        assert torch.equal(*actions), mode


def test_classifier_gradient_shapes_psi():
    policy = make_policy_here(lambda_a=0.0)
    policy.forward(window_batch())[0].backward()
    assert policy.model.psi.net[0].weight.grad.abs().sum() > 0
    assert policy.model.classifier.net[0].weight.grad.abs().sum() > 0

    off = make_policy_here(lambda_a=0.0, lambda_classifier=0.0)
    loss, info = off.forward(window_batch())
    loss.backward()
    assert off.model.psi.net[0].weight.grad is None and "classifier_loss" not in info


def test_anchor_classifier_has_no_weights_and_scores_codes_by_their_nearest_anchor():
    policy = make_policy_here(classifier="anchors", anchor_temperature=0.2)
    classifier = policy.model.classifier
    assert not list(classifier.parameters()) and "model.classifier.anchors" not in policy.state_dict()
    anchors = strategy_anchors(4, 2)
    assert anchors.abs().max() < 1  # inside ψ's tanh range, one per quadrant
    assert sorted(map(tuple, anchors.sign().tolist())) == [(-1, -1), (-1, 1), (1, -1), (1, 1)]
    z = torch.tensor([[0.1, 0.2], [-0.4, -0.3]])
    expected = -((z[:, None] - anchors[None]) ** 2).sum(-1) / 0.2
    torch.testing.assert_close(classifier(z), expected)
    assert classifier(anchors).argmax(dim=1).tolist() == [0, 1, 2, 3]


def test_the_anchor_classifier_pulls_each_strategys_codes_towards_its_anchor():
    policy = make_policy_here(classifier="anchors", lambda_a=0.0, bc_weight=0.0)
    optimizer = torch.optim.Adam(policy.model.psi.parameters(), lr=1e-2)
    batch = window_batch(batch_size=32)
    obs, actions, labels = policy.history_from_batch(batch), batch[ACTION], batch[STRATEGY_LABEL]

    def distance() -> float:
        codes = policy.model.psi(obs, actions[:, :2])
        return (codes - strategy_anchors(4, 2)[labels]).norm(dim=1).mean().item()

    before = distance()
    for _ in range(100):
        optimizer.zero_grad()
        policy.offline_losses(obs, actions, labels)[0].backward()
        optimizer.step()
    assert distance() < before / 2


@pytest.mark.parametrize(
    "fields",
    [{"classifier": "linear"}, {"classifier": "anchors", "latent_dim": 1}, {"anchor_temperature": 0}],
)
def test_config_rejects_a_bad_classifier(fields):
    with pytest.raises(ValueError, match="classifier"):
        CogailAlpha1Config(device="cpu", **({"classifier": "anchors"} | fields))


def test_negative_lambda_classifier_subtracts_the_cross_entropy():
    policy = make_policy_here(lambda_classifier=-0.5)
    loss, info = seeded_forward(policy, window_batch())
    expected = info["bc_loss"] + 0.1 * info["la_loss"] - 0.5 * info["classifier_loss"]
    assert loss.item() == pytest.approx(expected, rel=1e-5)


def test_a_batch_without_strategy_labels_names_the_feature_and_the_recipe():
    policy = make_policy_here()
    batch = window_batch()
    del batch[STRATEGY_LABEL]
    with pytest.raises(ValueError, match=r"strategy_label.*cogail dataset build fetch_quest"):
        policy.forward(batch)


def test_labels_outside_n_strategies_are_rejected():
    policy = make_policy_here(n_strategies=3)
    with pytest.raises(ValueError, match=r"\[0, 3\].*n_strategies"):
        policy.forward(window_batch())


def test_config_needs_a_latent_code():
    with pytest.raises(ValueError, match="latent_dim"):
        CogailAlpha1Config(device="cpu", latent_dim=0)


def test_make_policy_rejects_a_dataset_without_strategy_labels(tmp_path):
    features = {
        OBS_STATE: {"dtype": "float32", "shape": (10,), "names": None},
        ACTION: {"dtype": "float32", "shape": (4,), "names": None},
    }
    dataset = LeRobotDataset.create(
        "cogail/unlabelled", fps=10, features=features, root=tmp_path / "ds", use_videos=False
    )
    for _ in range(3):
        dataset.add_frame({OBS_STATE: np.zeros(10, np.float32), ACTION: np.zeros(4, np.float32), "task": "t"})
    dataset.save_episode()
    dataset.finalize()
    with pytest.raises(
        ValueError, match=r"strategy_label.*'cogail/unlabelled'.*cogail dataset build fetch_quest"
    ):
        make_policy(CogailAlpha1Config(device="cpu"), ds_meta=dataset.meta)


def test_make_policy_checks_n_strategies_against_the_dataset(make_tiny_dataset):
    meta = open_dataset(make_tiny_dataset(num_train=4, num_heldout=0)).meta
    with pytest.raises(ValueError, match=r"up to 3.*n_strategies=3"):
        make_policy(CogailAlpha1Config(device="cpu", n_strategies=3), ds_meta=meta)
    policy = make_policy(CogailAlpha1Config(device="cpu"), ds_meta=meta)
    assert isinstance(policy, CogailAlpha1Policy) and policy.config.state_dim == 10


def test_psi_code_cloning_conditions_the_clone_on_psis_codes_and_trains_psi_through_it():
    policy = make_policy_here(bc_code="psi", lambda_a=0.0, lambda_classifier=0.0)
    batch = window_batch()
    obs, actions = policy.history_from_batch(batch), batch[ACTION]
    loss, info = policy.offline_losses(obs, actions, batch[STRATEGY_LABEL])
    codes = policy.model.psi(obs, actions[:, :2])
    assert info["bc_loss"] == pytest.approx(F.mse_loss(policy.model.actor(obs, codes), actions).item())
    loss.backward()  # the only term is the clone, so ψ learns from the clone alone
    assert policy.model.psi.net[0].weight.grad.abs().sum() > 0


def test_prior_code_cloning_does_not_read_psi():
    policy = make_policy_here(lambda_a=0.0, lambda_classifier=0.0)
    batch = window_batch()
    policy.offline_losses(policy.history_from_batch(batch), batch[ACTION])[0].backward()
    assert policy.model.psi.net[0].weight.grad is None


def test_psi_code_cloning_needs_a_code():
    with pytest.raises(ValueError, match="bc_code='psi'.*latent_dim"):
        CogailConfig(device="cpu", latent_dim=0, bc_code="psi")
    with pytest.raises(ValueError, match="bc_code"):
        CogailConfig(device="cpu", bc_code="random")
